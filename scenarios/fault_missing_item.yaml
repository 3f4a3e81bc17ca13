# Fault: m1 is taken away (by a customer) when the second plan action (the pick-up) starts.
name: fault_missing_item
description: A customer takes the misplaced milk before the robot reaches it; the robot finds its slot empty, learns that the item is gone, drops that goal and reports it.
seed: 7
map:
  resolution: 0.5
  # top row of the grid is the north wall; `S` is shelving or a table, `#` a wall
  grid:
    - "##############"
    - "#...SS.......#"
    - "#............#"
    - "#............#"
    - "#............#"
    - "#...........S#"
    - "#............#"
    - "##############"
groups:
  - { id: juice, colour: [236, 140, 30] }
  - { id: milk, colour: [40, 90, 200] }
shelves:
  - id: shelf-a
    origin: [2.0, 3.0]
    facing: south
    slot_width: 0.1
    depth: 0.3
    rows:
      - id: a-bottom
        height: 0.45
        group: milk
        slots: [m2, m3, m4, ~, m5, m6, m7, ~]
      - id: a-top
        height: 0.85
        group: juice
        slots: [j1, j2, j3, m1, j4, j5, j6, j7]
items:
  - { id: j1, group: juice }
  - { id: j2, group: juice }
  - { id: j3, group: juice }
  - { id: j4, group: juice }
  - { id: j5, group: juice }
  - { id: j6, group: juice }
  - { id: j7, group: juice }
  - { id: m1, group: milk }
  - { id: m2, group: milk }
  - { id: m3, group: milk }
  - { id: m4, group: milk }
  - { id: m5, group: milk }
  - { id: m6, group: milk }
  - { id: m7, group: milk }
robot:
  id: robot
  start: [1.0, 1.0]
buffer:
  id: buffer
  position: [5.7, 1.25]
  table: [6.25, 1.25]
  height: 0.7
goal:
  policy: group-row
expect:
  - { item: j1, at: a-top }
  - { item: m2, at: a-bottom }
faults:
  - missing-item: { item: m1, from-action: 2 }

# Both rows were shuffled: each holds three of its own product and two of the other.
# The robot regroups them by count: each row keeps its majority, the others swap rows.
name: rearrangement
description: One shelf, two shuffled rows (3 + 2 each), regrouped by count.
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
        slots: [m1, j2, m2, j3, m3, ~, ~, ~]
      - id: a-top
        height: 0.85
        group: juice
        slots: [j1, m4, j4, m5, j5, ~, ~, ~]
items:
  - { id: j1, group: juice }
  - { id: j2, group: juice }
  - { id: j3, group: juice }
  - { id: j4, group: juice }
  - { id: j5, group: juice }
  - { id: m1, group: milk }
  - { id: m2, group: milk }
  - { id: m3, group: milk }
  - { id: m4, group: milk }
  - { id: m5, group: milk }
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
  - { item: j2, at: a-top }
  - { item: j3, at: a-top }
  - { item: m4, at: a-bottom }
  - { item: m5, at: a-bottom }
  - { item: m1, at: a-bottom }
  - { item: j1, at: a-top }

# The milk row is empty; the backroom buffer holds three cartons of milk.
# The robot reports the vacant row and restocks it from the backroom.
name: out_of_stock
description: One shelf, the milk row sold out; three cartons of milk in the backroom are put on it.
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
        slots: [~, ~, ~, ~, ~, ~, ~, ~]
      - id: a-top
        height: 0.85
        group: juice
        slots: [j1, j2, j3, j4, j5, j6, j7, ~]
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
robot:
  id: robot
  start: [1.0, 1.0]
buffer:
  id: buffer
  position: [5.7, 1.25]
  table: [6.25, 1.25]
  height: 0.7
  stock: [m1, m2, m3]
goal:
  policy: group-row
expect:
  - { item: m1, at: a-bottom }
  - { item: m2, at: a-bottom }
  - { item: m3, at: a-bottom }
  - { item: j1, at: a-top }

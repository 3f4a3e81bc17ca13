# A juice bottle has fallen over in the juice row. The robot stands it up in its row.
name: misalignment
description: One shelf, a fallen juice bottle (lying on its side) stood up in its row.
seed: 7
map:
  resolution: 0.5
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
    rows:
      - id: a-bottom
        height: 0.45
        group: milk
        slots: [m1, m2, m3, m4, m5, m6, m7, ~]
      - id: a-top
        height: 0.85
        group: juice
        slots: [j1, j2, j3, ~, j4, j5, j6, j7]
items:
  - { id: j1, group: juice }
  - { id: j2, group: juice }
  - { id: j3, group: juice, orientation: lying }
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
  - { item: j3, at: a-top, orientation: upright }
  - { item: j1, at: a-top }
  - { item: m1, at: a-bottom }

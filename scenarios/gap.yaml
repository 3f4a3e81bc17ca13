# Two facings are missing inside the milk row (slots 2 and 3, between products); the backroom
# buffer holds milk and juice. The robot reports the gap and fills it with milk from the
# backroom. The `gap` type is files only: its rule and goal template are in
# domains/store/anomalies.yaml.
name: gap
description: One shelf, a gap of two facings inside the milk row, filled with milk from the backroom.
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
        slots: [m1, m2, ~, ~, m3, m4, m5, m6]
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
  - { id: j8, group: juice }
  - { id: m1, group: milk }
  - { id: m2, group: milk }
  - { id: m3, group: milk }
  - { id: m4, group: milk }
  - { id: m5, group: milk }
  - { id: m6, group: milk }
  - { id: m7, group: milk }
  - { id: m8, group: milk }
robot:
  id: robot
  start: [1.0, 1.0]
buffer:
  id: buffer
  position: [5.7, 1.25]
  table: [6.25, 1.25]
  height: 0.7
  stock: [j8, m7, m8]
goal:
  policy: group-row
expect:
  - { item: m7, at: a-bottom }
  - { item: m8, at: a-bottom }
  - { item: j8, at: buffer }
  - { item: m1, at: a-bottom }

# Two shelves facing each other across the store: a carton of milk among the juice on shelf A,
# a juice bottle among the cereal on shelf B. The juice row is full until the milk leaves it,
# so the plan must take the milk out before it can put the juice back.
name: two_misplaced
description: Two shelves, two misplaced items (milk among juice on shelf A, juice among cereal on shelf B), each returned to its group's row.
seed: 11
map:
  resolution: 0.5
  grid:
    - "##############"
    - "#...SS.......#"
    - "#............#"
    - "#............#"
    - "#............#"
    - "#...........S#"
    - "#.....SS.....#"
    - "##############"
groups:
  - { id: juice, colour: [236, 140, 30] }
  - { id: milk, colour: [40, 90, 200] }
  - { id: cereal, colour: [60, 170, 70] }
shelves:
  - id: shelf-a
    origin: [2.0, 3.0]
    facing: south
    rows:
      - id: a-bottom
        height: 0.45
        group: milk
        slots: [m2, m3, m4, ~, m5, m6, m7, ~]
      - id: a-top
        height: 0.85
        group: juice
        slots: [j1, j2, j3, m1, j4, j5, j6, j7]
  - id: shelf-b
    origin: [3.8, 1.0]
    facing: north
    rows:
      - id: b-bottom
        height: 0.45
        group: cereal
        slots: [c1, c2, j8, c3, c4, c5, c6, ~]
      - id: b-top
        height: 0.85
        group: cereal
        slots: [c7, c8, c9, c10, c11, c12, ~, ~]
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
  - { id: c1, group: cereal }
  - { id: c2, group: cereal }
  - { id: c3, group: cereal }
  - { id: c4, group: cereal }
  - { id: c5, group: cereal }
  - { id: c6, group: cereal }
  - { id: c7, group: cereal }
  - { id: c8, group: cereal }
  - { id: c9, group: cereal }
  - { id: c10, group: cereal }
  - { id: c11, group: cereal }
  - { id: c12, group: cereal }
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
  - { item: m1, at: a-bottom }
  - { item: j8, at: a-top }
  - { item: j1, at: a-top }
  - { item: c1, at: b-bottom }
  - { item: c7, at: b-top }

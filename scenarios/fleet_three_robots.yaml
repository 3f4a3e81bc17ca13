# Three robots share a generated store (`shelfbot scenario generate --shelves 3 --rows 2 --slots 8
# --anomalies 4 --seed 2 --robots 3`): run with `shelfbot fleet` and three `shelfbot agent`s (docs/fleet.md).
name: fleet_three_robots
description: Generated store, 3 shelves of 2 rows of 8 slots, 32 items, 4 anomalies.
seed: 2
map:
  resolution: 0.5
  grid:
    - "############"
    - "#.SS.......#"
    - "#..........#"
    - "#..........#"
    - "#..........#"
    - "#.SS.SS....#"
    - "#..........#"
    - "#..........#"
    - "#.........S#"
    - "############"
groups:
  - { id: juice, colour: [236, 140, 30] }
  - { id: milk, colour: [40, 90, 200] }
  - { id: cereal, colour: [60, 170, 70] }
shelves:
  - id: s1
    origin: [1.0, 2.0]
    facing: south
    rows:
      - id: s1-r1
        height: 0.35
        group: juice
        slots: [juice1, juice2, juice3, juice4, juice37, juice6, ~, ~]
      - id: s1-r2
        height: 0.65
        group: milk
        slots: [~, ~, ~, ~, ~, ~, ~, ~]
  - id: s2
    origin: [2.5, 2.0]
    facing: south
    rows:
      - id: s2-r1
        height: 0.35
        group: cereal
        slots: [cereal13, cereal14, cereal15, cereal16, cereal17, cereal18, ~, ~]
      - id: s2-r2
        height: 0.65
        group: juice
        slots: [juice19, juice20, juice21, milk39, juice23, milk38, ~, ~]
  - id: s3
    origin: [1.0, 4.0]
    facing: south
    rows:
      - id: s3-r1
        height: 0.35
        group: milk
        slots: [milk25, milk26, milk27, milk28, milk29, milk30, ~, ~]
      - id: s3-r2
        height: 0.65
        group: cereal
        slots: [juice40, cereal32, cereal33, cereal34, cereal35, cereal36, ~, ~]
items:
  - { id: juice1, group: juice }
  - { id: juice2, group: juice }
  - { id: juice3, group: juice }
  - { id: juice4, group: juice }
  - { id: juice6, group: juice }
  - { id: cereal13, group: cereal }
  - { id: cereal14, group: cereal }
  - { id: cereal15, group: cereal }
  - { id: cereal16, group: cereal }
  - { id: cereal17, group: cereal }
  - { id: cereal18, group: cereal }
  - { id: juice19, group: juice }
  - { id: juice20, group: juice }
  - { id: juice21, group: juice }
  - { id: juice23, group: juice }
  - { id: milk25, group: milk }
  - { id: milk26, group: milk }
  - { id: milk27, group: milk }
  - { id: milk28, group: milk }
  - { id: milk29, group: milk }
  - { id: milk30, group: milk }
  - { id: cereal32, group: cereal }
  - { id: cereal33, group: cereal }
  - { id: cereal34, group: cereal }
  - { id: cereal35, group: cereal }
  - { id: cereal36, group: cereal }
  - { id: juice37, group: juice, orientation: lying }
  - { id: milk38, group: milk }
  - { id: milk39, group: milk }
  - { id: juice40, group: juice }
  - { id: milk41, group: milk }
  - { id: milk42, group: milk }
robots:
  - { id: bot1, start: [0.75, 0.75] }
  - { id: bot2, start: [1.75, 0.75] }
  - { id: bot3, start: [2.75, 0.75] }
buffer:
  id: backroom
  position: [4.70, 0.75]
  table: [5.25, 0.75]
  height: 0.7
  stock: [milk41, milk42]
goal:
  policy: group-row
expect:
  - { item: juice37, at: s1-r1, orientation: upright }
  - { item: milk38, at: milk }
  - { item: milk39, at: milk }
  - { item: juice40, at: juice }
  - { item: milk41, at: s1-r2 }
  - { item: milk42, at: s1-r2 }

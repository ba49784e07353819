# The Nav2 depot (30 x 15 m) with a start in its open west half and three goals: the north-west
# corner, the aisle south of the shelf blocks, and between the two rows of blocks in the east.
name: nav2_depot
map: ../maps/nav2_depot.yaml
start: [2.0, 2.0, 0.0]
targets: {A: [5.0, 12.0], B: [16.0, 1.2], C: [24.0, 4.4]}
scenarios:
  1: {target: A, max_steps: 1000}
  2: {target: B, max_steps: 1500}
  3: {target: C, max_steps: 2500}

# The default maze of the project, named `paper`.
#
# The paper's exact layout is unpublished ("interconnected rooms and corridors separated by
# walls"); this one meets every constraint of SPEC section 2 (tests/test_maze.py checks them):
# start (0.5, 0.5) facing +x; targets S1 (-2.5, 2.5), S2 (-2.5, 4.5), S3 (4.5, 4.5) at cell
# centres; the straight line from the start to each target crosses a wall; BFS path lengths
# 5 < 13 < 14 cells; four rooms joined by 1-cell corridors.
#
# Copy this file to make your own maze: `hddpg sim --maze my_maze.yaml --check` validates it and
# `hddpg sim --maze my_maze.yaml --show my_maze.png` draws it.
name: paper
description: >-
  Four rooms joined by one-cell corridors. S1 lies in the start room behind a 1 m wall (the
  paper's "much easier and nearer" target); S2 is reached along the north corridor and around
  the west; S3 lies on the far side of the maze, reached only through the south-east room.
cell_size: 1.0
origin: [-5.0, -5.0]
start: {x: 0.5, y: 0.5, yaw: 0.0}
targets:
  S1: [-2.5, 2.5]
  S2: [-2.5, 4.5]
  S3: [4.5, 4.5]
scenarios:
  1: {target: S1, max_steps: 500}
  2: {target: S2, max_steps: 600}
  3: {target: S3, max_steps: 1000}
subgoal_margin: 0.3
layout: |
  +--+--+--+--+--+--+--+--+--+--+
  |        |           |        |
  +  +--+--+  +--+--+--+  +  +  +
  |                    |        |
  +--+--+--+--+--+--+  +  +  +  +
  |  |  |              |        |
  +  +  +  +  +  +  +  +--+--+  +
  |  |  |     |        |     |  |
  +  +  +  +  +  +  +  +  +  +  +
  |  |  |              |  |  |  |
  +--+  +  +  +  +  +  +  +  +  +
  |     |              |  |  |  |
  +  +--+  +--+--+  +--+  +  +  +
  |  |  |  |     |  |  |     |  |
  +  +--+  +--+  +  +--+  +--+  +
  |           |  |              |
  +  +  +  +  +--+--+  +  +  +  +
  |           |                 |
  +  +  +  +  +  +  +  +  +  +  +
  |              |  |           |
  +--+--+--+--+--+--+--+--+--+--+

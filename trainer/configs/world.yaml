# The maze-wide recipe on any world: on top of maze.yaml (and its companions), the cell keys
# mapped to metres of geodesic (a cell move of the paper maze is 1 m): goals first at most 2 m
# away, the bound growing by 1 m at a 50 % success rate, 60 steps per metre of the pair plus one
# metre's worth. Name the world with --set bridge.world=..., e.g.
#   hddpg train --algo hddpg --config trainer/configs/improved.yaml --config trainer/configs/maze.yaml \
#       --config trainer/configs/world.yaml --set bridge.world=tests/data/worlds/tb3_world.yaml --out runs/tb3
anywhere:
  max_cells: 0
  steps_per_move: 0
  max_distance: 2.0
  grow_distance: 1.0
  steps_per_metre: 60

# The maze-wide policy (any start, any goal): on top of improved.yaml,
#   hddpg train --algo hddpg --config trainer/configs/improved.yaml --config trainer/configs/maze.yaml \
#       --seed 1 --out runs/maze
# Each episode starts in a random free cell with a random yaw and drives to another one (HIRO's
# AntMaze protocol), first at most two cell moves away; the bound grows by one move whenever half
# of the last 50 episodes reached their goal (a curriculum); a pair gets steps for its length.
# The high level's progress term is measured along the maze (geodesic). Every 200 episodes, 20 seeded pairs over the whole maze are
# evaluated deterministically and the best checkpoint is kept as best.pt (docs/training.md,
# "The maze-wide policy", has what these runs showed).
run:
  episodes: 3000
  max_steps: 600
  eval_every: 200
  eval_episodes: 20
  checkpoint_every: 20
anywhere:
  enabled: true
  max_cells: 2
  grow: 0.5
  window: 50
  steps_per_move: 60            # a pair k cell moves apart gets 60 (k + 1) steps, at most max_steps
learn:
  goal_distance: geodesic

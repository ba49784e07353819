# A scenario's far target learned by a reverse curriculum: on top of a scenario's config and improved.yaml,
#   hddpg train --algo hddpg --config trainer/configs/hddpg_s2.yaml --config trainer/configs/improved.yaml \
#       --config trainer/configs/to_target.yaml --seed 1 --out runs/s2_reverse
# Every episode drives to the scenario's target from a random free cell with a random yaw, first at
# most two cell moves away; the bound grows by one move whenever half of the last 30 episodes reached
# the target, until the maze's start is among the starts (Florensa et al. 2017). A start k moves
# away gets 60 (k + 1) steps, at most the scenario's. The progress term is measured along the maze,
# subgoals are tested against its walls (a blocked proposal costs its penalty on top of what the
# state is worth, not a terminal one), and the high networks see Fourier features of their
# coordinates. Every 50 episodes, 10 seeded episodes of the scenario from the maze's start are
# evaluated deterministically and the best checkpoint is kept as best.pt (docs/training.md).
run:
  eval_every: 50
  eval_episodes: 10
  checkpoint_every: 20
anywhere:
  enabled: true
  to_target: true
  max_cells: 2
  grow: 0.5
  window: 30
  steps_per_move: 60
learn:
  goal_distance: geodesic
hierarchy:
  subgoal_test: line_of_sight
  position_features: 8
  blocked_subgoal_bootstrap: true

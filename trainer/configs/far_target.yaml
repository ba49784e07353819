# HDDPG toward a far target: on top of a scenario's config, improved.yaml and to_target.yaml,
#   hddpg train --algo hddpg --config trainer/configs/hddpg_s2.yaml --config trainer/configs/improved.yaml \
#       --config trainer/configs/to_target.yaml --config trainer/configs/far_target.yaml --seed 1 --out runs/s2
# The low level: TD3's twin critic, OU noise on its commands while training, and the collision guard
# (the forward speed capped from the scan's points in the path ahead; the policy server applies the
# same). The high level: its critic learns each segment's own reward (high_gamma 0), the geodesic
# progress along the maze, also from subgoals imagined on the map around the robot and anywhere in the
# maze; its actor is guided toward the best of 8 drawn subgoals; a proposal blocked by the walls'
# clearance alone moves to the nearest clear point within 0.3 m. Why each exists and what it changed:
# docs/training.md ("A collision guard" and the sections before it).
learn:
  low_critic: twin
  high_gamma: 0.0
  high_action_search: 8
  high_updates_per_step: 0.25
noise:
  low_action_noise: ou
hierarchy:
  subgoal_snap: 0.3
  imagined_subgoals: 8
  imagined_anywhere: 8
  blocked_subgoal_reward: -60.0
correction:
  max_age: 10000
task:
  guard_stop: 0.3
  guard_slow: 0.6

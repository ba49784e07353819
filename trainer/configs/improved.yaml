# The named improvements over the paper-faithful HDDPG that make scenario 1 learnable here
# (docs/training.md says why each exists and what it changed). On top of a scenario's config:
#   hddpg train --algo hddpg --scenario 1 --config trainer/configs/improved.yaml --out runs/x
learn:
  preact_penalty: 0.01        # keep the actors' sigmoid/tanh heads out of saturation
  her_ratio: 0.8              # hindsight relabelling of low-level transitions
  high_updates_per_step: 0.05 # about one high-level update per high-level transition
noise:
  adapt_interval: 50          # adapt the parameter-noise sigma every 50 steps, not per episode
hierarchy:
  subgoal_frame: goal         # the high actor's output is polar, relative to the goal's bearing
  min_subgoal_distance: 0.5   # subgoals on the ring 0.5-1 m around the robot
  high_reward: extrinsic      # kappa weighs the progress toward the final goal
  high_warmup: 64             # the high level learns from 64 transitions on

run:
  algo: hddpg
  scenario: 1
  episodes: 437
  max_steps: 600
  seed: 1
  trials: 1
  envs: 1
  checkpoint_every: 20
  eval_every: 100
  eval_episodes: 20
  eval_first: false
  step_budget: 0
  wall_budget_min: 0.0
  start_jitter_xy: 0.0
  start_jitter_yaw: 0.0
  goal: []
  init_from: ''
  init_levels: all
  worlds: []
  world_every: 10
  world_seed: 1000
  eval_worlds: []
  init_low_bundle: ''
  torch_threads: 1
  device: auto
  tensorboard_every: 100
anywhere:
  enabled: true
  to_target: false
  max_cells: 2
  grow: 0.5
  window: 50
  targets: 0.0
  steps_per_move: 60
  max_distance: 0.0
  grow_distance: 1.0
  steps_per_metre: 0.0
learn:
  gamma: 0.99
  tau: 0.005
  lr_actor: 0.001
  lr_critic: 0.001
  batch_size: 256
  buffer_size: 200000
  max_grad_norm: 1.0
  updates_per_step: 1.0
  high_updates_per_step: 0.25
  high_gamma: 0.0
  high_action_search: 8
  high_search_weight: 100.0
  low_critic: twin
  freeze_low: false
  low_critic_warmup: 0
  preact_penalty: 0.01
  reward_scale: 1.0
  her_ratio: 0.8
  policy_delay: 2
  goal_distance: geodesic
  update_path: fused
  fused_from_steps: 20000
  matmul_dtype: fp32
noise:
  ou_theta: 0.15
  ou_sigma: 0.1
  param_sigma: 0.2
  param_target: 0.2
  param_alpha: 1.01
  adapt_batch: 256
  adapt_interval: 50
  smoothing_noise: 0.2
  smoothing_clip: 0.5
  gaussian_sigma: 0.1
  low_action_noise: ou
hierarchy:
  subgoal_radius: 1.0
  subgoal_steps: 100
  subgoal_frame: goal
  low_frame_span: 7.0
  min_subgoal_distance: 0.5
  kappa: 0.4
  high_reward: extrinsic
  high_buffer_size: 200000
  position_features: 8
  high_warmup: 64
  subgoal_test: line_of_sight
  subgoal_clearance: 0.4
  subgoal_snap: 0.3
  blocked_subgoal_reward: -60.0
  blocked_subgoal_penalty: share
  imagined_subgoals: 8
  imagined_anywhere: 8
  imagined_goals: 0
  blocked_subgoal_bootstrap: true
  map_pretrain: 0
  map_pretrain_transitions: 150000
  map_view: false
  map_view_size: 15
  map_view_cell: 0.2
  imagined_goal_pool: 256
  map_pretrain_worlds: 1
  high_hidden: 250
  high_depth: 2
correction:
  enabled: true
  candidates: 10
  max_age: 10000
task:
  v_max: 0.22
  w_max: 1.0
  reach_radius: 0.2
  guard_stop: 0.3
  guard_slow: 0.6
  guard_half_width: 0.2
obs:
  n_beams: 10
  range_max: 3.5
  map_view: false
bridge:
  embedded: true
  discover: false
  namespace: sim
  step_timeout: 10.0
  fault_timeout: 60.0
  maze: paper
  world: ''
eval:
  episodes: 100
  jitter_xy: 0.1
  jitter_yaw: 0.785
  seed: 10000
realism:
  randomize: false
  ranges:
    lidar.noise_per_m:
    - 0.0
    - 0.008
    lidar.per_revolution_std:
    - 0.0
    - 2.0
    lidar.dropout_prob:
    - 0.0
    - 0.25
    lidar.dropout_run:
    - 1.0
    - 2.5
    lidar.blind_range:
    - 0.0
    - 0.2
    lidar.period_jitter:
    - 0.0
    - 0.06
    odom.scale_error_std:
    - 0.0
    - 0.02
    odom.scale_walk:
    - 0.0
    - 0.004
    odom.heading_walk:
    - 0.0
    - 0.0015
    odom.twist_noise_w:
    - 0.0
    - 0.015
    odom.spike_prob:
    - 0.0
    - 0.002
    base.latency:
    - 0.0
    - 0.1
    base.time_constant_v:
    - 0.0
    - 0.3
    base.time_constant_w:
    - 0.0
    - 0.16
    base.gain_v:
    - 0.85
    - 1.0
    base.gain_w:
    - 0.7
    - 1.05
    base.slip_std:
    - 0.0
    - 0.04
  fixed:
    lidar.beams: 202
    lidar.random_phase: true
    lidar.missing_beams:
    - 0.3682
    - 0.485
    - 0.0444
    - 0.0172
    lidar.short_scan_missing:
    - 4
    - 49
    lidar.dropout_value: nan

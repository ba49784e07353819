format: 1
kind: hierarchical
algo: hddpg
created: '2026-12-21T21:54:31+00:00'
models:
  low:
    file: low.onnx
    inputs:
      state:
      - null
      - 16
      goal:
      - null
      - 2
    outputs:
      action:
      - null
      - 2
    sha256: 564d7a1f26c47c9faf8ffdb8cbae9b806ab288825b6d6bd919aada2a0f6de945
  high:
    file: high.onnx
    inputs:
      state:
      - null
      - 4
    outputs:
      subgoal:
      - null
      - 2
    sha256: a4aa89532cc2c54833ce41e3f876e6b5414bbb90ae2c19680f7c6a060a2ce9b0
observation:
  low:
    layout:
    - beam_0
    - beam_1
    - beam_2
    - beam_3
    - beam_4
    - beam_5
    - beam_6
    - beam_7
    - beam_8
    - beam_9
    - prev_v
    - prev_w
    - subgoal_heading
    - subgoal_distance
    - goal_x
    - goal_y
    n_beams: 10
    fov_min_deg: -90.0
    fov_max_deg: 90.0
    range_max: 3.5
    beam_tolerance: 1.5
    beam_mode: nearest
  high:
    layout:
    - x
    - y
    - goal_x
    - goal_y
action:
  v:
  - 0.0
  - 0.22
  w:
  - -1.0
  - 1.0
subgoal:
  radius: 1.0
  steps: 100
  rule: a new subgoal when the current one is reached or after `steps` low-level steps
thresholds:
  reach_radius: 0.2
  collision_range: 0.13
workspace:
- -4.7
- 4.7
- -4.7
- 4.7
goal:
- -2.5
- 2.5
maze: paper
training:
  checkpoint: /work/runs/cand/t2_261/checkpoint.pt
  episodes: 260
  steps: 100889
  train_sr: 0.6423
  as: -966.0
  wall_s: 4758.8
  config:
    run:
      algo: hddpg
      scenario: 1
      episodes: 3000
      max_steps: 600
      seed: 2
      trials: 1
      envs: 1
      checkpoint_every: 10
      eval_every: 50
      eval_episodes: 20
      step_budget: 0
      start_jitter_xy: 0.0
      start_jitter_yaw: 0.0
      goal: []
      init_from: /work/runs/cand/maze_640/checkpoint.pt
      init_levels: all
      anywhere: true
      anywhere_to_target: false
      anywhere_max_cells: 22
      anywhere_grow: 0.5
      anywhere_window: 50
      anywhere_frontier: 0.0
      anywhere_targets: 0.3
      anywhere_steps_per_move: 60
      torch_threads: 1
      device: auto
      tensorboard_every: 100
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
      warmup: 0
      layer_norm: false
      preact_penalty: 0.01
      reward_scale: 1.0
      her_high_ratio: 0.0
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
      high_param_target: 0.0
      adapt_batch: 256
      adapt_interval: 50
      adapt_against: probe
      smoothing_noise: 0.2
      smoothing_clip: 0.5
      gaussian_sigma: 0.1
      low_action_noise: ou
    hierarchy:
      subgoal_radius: 1.0
      subgoal_steps: 100
      subgoal_frame: goal
      min_subgoal_distance: 0.5
      kappa: 0.4
      high_reward: extrinsic
      high_buffer_size: 200000
      goal_shaping: 0.0
      random_subgoal_steps: 0
      hindsight_window: 0
      hindsight_stride: 5
      random_subgoal_prob: 0.0
      position_features: 8
      high_warmup: 64
      subgoal_test: line_of_sight
      subgoal_clearance: 0.4
      subgoal_snap: 0.3
      blocked_subgoal_reward: -60.0
      blocked_subgoal_penalty: share
      imagined_subgoals: 8
      imagined_anywhere: 8
      imagined_goals: 8
      blocked_subgoal_bootstrap: true
      map_pretrain: 20000
      map_pretrain_transitions: 150000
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
      beam_mode: nearest
    bridge:
      embedded: true
      discover: false
      namespace: sim
      step_timeout: 10.0
      fault_timeout: 60.0
      maze: paper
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
metrics:
  bundle: /work/runs/cand/t2_261/bundle
  seed: 1
  algo: hddpg
  pairs: 100
  episodes: 100
  eval_sr: 0.93
  as: -443.50254540785204
  mean_episode_length: 294.27
  mean_success_length: 241.1505376344086
  mean_path_length: 8.767686206767683
  collisions: 0
  timeouts: 7
  plot: /work/runs/cand/t2_261/served/pairs.png
versions:
  hddpg: 0.1.0
  torch: 2.13.0+cpu
  onnx: 1.24.0
  onnxruntime: 1.32.0
  opset: 17
  python: 3.11.7

format: 1
kind: hierarchical
algo: hddpg
created: '2026-12-12T08:44:42+00:00'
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
    sha256: 6554e7203e1ba1fc2eb617de2405ad01ab8fbe4731ad7d9a9e650cd627c040f9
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
    sha256: fa1f67d1790a0bc3dedf413b7d4ec7d275abf3ba661d81a7777c7e986c7cb279
observation:
  low:
    layout:
    - beams / range_max
    - beams / range_max
    - beams / range_max
    - beams / range_max
    - beams / range_max
    - beams / range_max
    - beams / range_max
    - beams / range_max
    - beams / range_max
    - beams / range_max
    - prev_v
    - prev_w
    - heading_to_subgoal
    - distance_to_subgoal
    - goal_x
    - goal_y
    n_beams: 10
    fov_deg:
    - -90.0
    - 90.0
    range_max: 3.5
    beam_mode: nearest
    beam_pick: 'inf, nan and <= 0 read as range_max; ''nearest'': the beam nearest
      each angle; ''sector_min'': the smallest range within half the spacing'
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
  checkpoint: runs/hddpg_s1/trial_0/checkpoint.pt
  episodes: 400
  steps: 92730
  train_sr: 0.2475
  as: -697.47
  wall_s: 1027.7
  config:
    run:
      algo: hddpg
      scenario: 1
      episodes: 400
      max_steps: 500
      seed: 1
      trials: 1
      envs: 1
      checkpoint_every: 10
      step_budget: 0
      start_jitter_xy: 0.0
      start_jitter_yaw: 0.0
      goal: []
      torch_threads: 2
    learn:
      gamma: 0.99
      tau: 0.005
      lr_actor: 0.001
      lr_critic: 0.001
      batch_size: 256
      buffer_size: 200000
      max_grad_norm: 1.0
      updates_per_step: 1.0
      high_updates_per_step: 0.05
      warmup: 0
      layer_norm: false
      preact_penalty: 0.01
      reward_scale: 1.0
      her_high_ratio: 0.0
      her_ratio: 0.8
    noise:
      ou_theta: 0.15
      ou_sigma: 0.1
      param_sigma: 0.2
      param_target: 0.2
      param_alpha: 1.01
      high_param_target: 0.0
      adapt_batch: 256
      adapt_interval: 50
      smoothing_noise: 0.2
      smoothing_clip: 0.5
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
      high_warmup: 64
    correction:
      enabled: true
      candidates: 10
      max_age: 1000
    task:
      v_max: 0.22
      w_max: 1.0
      reach_radius: 0.2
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
metrics:
  checkpoint: runs/hddpg_s1/trial_0/checkpoint.pt
  seed: 1
  algo: hddpg
  scenario: 1
  episodes: 100
  eval_sr: 1.0
  as: 122.93356873518955
  mean_episode_length: 171.14
  mean_success_length: 171.14
  mean_path_length: 4.290433890133571
  collisions: 0
  timeouts: 0
versions:
  hddpg: 0.1.0
  torch: 2.13.0+cpu
  onnx: 1.23.2
  onnxruntime: 1.32.0
  opset: 17
  python: 3.11.7

format: 1
kind: hierarchical
algo: hddpg
created: '2026-12-12T06:06:33+00:00'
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
    sha256: efa717eb37d6c18980ed0079ec72f9a55f07e8d61f09d1e23aecc9bea9bf7ae9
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
    sha256: 062489f20e9d645bc6eaf45818464a257bf765b9d874bd92ebcdef833dc0de04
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
    beam_pick: nearest beam to each angle; inf, nan and <= 0 read as range_max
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
  checkpoint: /tmp/run1/trial_0/checkpoint.pt
  episodes: 6
  steps: 1579
  config:
    run:
      algo: hddpg
      scenario: 1
      episodes: 6
      max_steps: 500
      seed: 0
      trials: 1
      envs: 1
      checkpoint_every: 10
      start_jitter_xy: 0.0
      start_jitter_yaw: 0.0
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
      high_updates_per_step: 1.0
      warmup: 0
      layer_norm: false
    noise:
      ou_theta: 0.15
      ou_sigma: 0.1
      param_sigma: 0.2
      param_target: 0.2
      param_alpha: 1.01
      adapt_batch: 256
      smoothing_noise: 0.2
      smoothing_clip: 0.5
    hierarchy:
      subgoal_radius: 1.0
      subgoal_steps: 100
      kappa: 0.4
      high_buffer_size: 200000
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
    bridge:
      embedded: true
      namespace: sim
      step_timeout: 10.0
      fault_timeout: 60.0
      maze: paper
    eval:
      episodes: 100
      jitter_xy: 0.1
      jitter_yaw: 0.785
      seed: 10000
metrics: {}
versions:
  hddpg: 0.1.0
  torch: 2.13.0+cpu
  onnx: 1.23.2
  onnxruntime: 1.32.0
  opset: 17
  python: 3.11.7

# The simulator's default configuration (these are the built-in defaults, written out).
# Pass your own with `hddpg sim --config my.yaml`, or override one value with --set KEY=VALUE.
physics:
  timestep: 0.005        # MuJoCo physics step (s)
  control_period: 0.2    # simulated time per environment step = one lidar period (s)
  odom_period: 0.05      # realtime mode: odometry every 50 ms (20 Hz)
robot:                   # TurtleBot3 Waffle
  wheel_radius: 0.033
  wheel_separation: 0.287
  v_limit: 0.26          # hardware limits; cmd_vel beyond them is clipped (and counted)
  w_limit: 1.82
lidar:                   # LDS-01 as simulated by ROBOTIS
  beams: 360
  range_min: 0.12
  range_max: 3.5
  noise_std: 0.0
  scan_period: 0.0       # realtime mode: a scan every this many s of sim time (0: one per control period)
  # realism (lidar; sim_bridge/configs/realistic.yaml has the values fitted to the real bags)
  noise_per_m: 0.0       # Gaussian range noise growing with the range (m per m)
  per_revolution_std: 0.0  # scan-to-scan spread of the beams per revolution
  random_phase: false    # the first beam's angle drawn within one increment
  missing_beams: []      # P(0, 1, 2, ... beams missing from a scan); the rest is a short scan
  short_scan_missing: [] # a short scan misses a uniform number of beams in [low, high]
  dropout_prob: 0.0      # share of ranges with no return
  dropout_run: 1.0       # mean length (beams) of a run of dropouts
  dropout_value: nan     # what a dropout reads
  blind_range: 0.0       # returns closer than this read as dropouts (m)
  period_jitter: 0.0     # relative spread of the scan period
odom:
  xy_noise_std: 0.0
  yaw_noise_std: 0.0
  # realism (odometry)
  scale_error_std: 0.0   # distance scale error at the episode's start, N(0, this)
  scale_walk: 0.0        # random walk of that scale error, std per sqrt(m) travelled
  heading_walk: 0.0      # random walk of the odometry heading, rad per sqrt(s)
  twist_noise_w: 0.0     # Gaussian noise on the published yaw rate (rad/s)
  spike_prob: 0.0        # share of messages whose yaw rate is a bogus spike
  spike_rate: 125.0      # size of such a spike (rad/s, random sign)
base:                    # realism (response and slip) of the drive
  latency: 0.0           # a command takes effect this long after it arrives (s)
  time_constant_v: 0.0   # first-order lag of the forward speed (s; 0: none)
  time_constant_w: 0.0   # first-order lag of the yaw rate (s; 0: none)
  gain_v: 1.0            # steady-state forward speed per commanded one
  gain_w: 1.0            # steady-state yaw rate per commanded one
  slip_std: 0.0          # each wheel loses |N(0, this)| of its speed to slip, per command
realism:
  parts: [lidar, odometry, response, slip]  # parts in force; a part not listed keeps its defaults
task:
  collision_range: 0.13  # l_a
  reach_radius: 0.2      # l_b
walls:
  thickness: 0.1
  height: 0.5

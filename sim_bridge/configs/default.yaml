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
odom:
  xy_noise_std: 0.0
  yaw_noise_std: 0.0
task:
  collision_range: 0.13  # l_a
  reach_radius: 0.2      # l_b
walls:
  thickness: 0.1
  height: 0.5

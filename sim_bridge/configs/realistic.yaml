# The real TurtleBot3 in the sim: the realism model (sim_bridge/realism.py) with the values fitted
# to the real recordings in tests/data/real_tb3 by `hddpg sim --fit-realism BAGS --json`
# (docs/simulator.md, "Realism", has the method and the plots). Values marked "assumed" are not
# measurable from those recordings (no ground truth of the robot's pose).
#   hddpg sim --config sim_bridge/configs/realistic.yaml
#   hddpg evaluate --bundle models/hddpg_s1 --sim-config sim_bridge/configs/realistic.yaml --json
#   one part alone: add --set 'realism.parts=[lidar]' (or odometry, response, slip)
realism:
  parts: [lidar, odometry, response, slip]
lidar:                        # LDS-02
  beams: 202                  # beams per revolution: 2 pi / increment, mean 202.41
  per_revolution_std: 1.03    # its spread from scan to scan
  random_phase: true          # the first beam lies anywhere within one increment
  missing_beams: [0.3682, 0.485, 0.0444, 0.0172]   # P(0, 1, 2, 3 beams missing)
  short_scan_missing: [4, 49] # the other 8.5 %: short scans missing 4 to 49 beams
  dropout_prob: 0.1461        # NaN ranges (no inf, no zero in the recordings)
  dropout_run: 1.633          # mean run of NaNs along a scan
  dropout_value: nan
  blind_range: 0.16           # the smallest range ever returned
  noise_per_m: 0.004          # range noise std per metre of range (standing still)
  period_jitter: 0.0301       # scan period spread / mean (88.2 ms +- 2.7 ms)
  scan_period: 0.09           # realtime mode: a scan every 90 ms (11 Hz), whatever the control period
odom:
  scale_error_std: 0.01       # assumed: distance scale error (wheel radius, tyres) of 1 %
  scale_walk: 0.002           # assumed: its random walk per sqrt(m)
  heading_walk: 0.00075       # rad per sqrt(s): heading drift standing still
  twist_noise_w: 0.00738      # yaw-rate noise standing still (rad/s)
  spike_prob: 0.000812        # 2 of 2463 messages carry a bogus yaw rate ...
  spike_rate: 125.13          # ... of this size (rad/s)
base:
  latency: 0.05               # command to motion dead time (one for both axes)
  time_constant_v: 0.1536     # first-order lag of the forward speed (s)
  time_constant_w: 0.0823     # ... and of the yaw rate (s)
  gain_v: 0.9367              # steady-state forward speed per commanded one
  gain_w: 0.7952              # steady-state yaw rate per commanded one
  slip_std: 0.02              # assumed: each wheel loses |N(0, 2 %)| of its speed

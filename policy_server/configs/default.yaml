# The policy server's default configuration (the built-in defaults, written out).
# `hddpg serve --config my.yaml` or `--set KEY=VALUE` changes them.
stale_after: 0.5        # s without a fresh scan or odometry: publish zero, report 'stale'
watchdog_period: 0.05   # s between freshness checks
status_period: 0.5      # s between status messages (also sent on every state change)
spike_speed: 1.5        # m/s: odometry implying faster motion is a spike and is skipped
spike_rate: 10.0        # |twist| above this is a spike (real bags carry 123 rad/s glitches)
odom_confirm: 3         # consecutive consistent messages after a jump: a new origin (reset, restart)
odom_max_gap: 1.0       # s: a stamp advancing this much more than the arrival time did is a jump
arrival_margin: 0.05    # m: stop at the goal only this far inside l_b by odometry (it drifts and jitters)
max_v: 0.26             # m/s: the robot's hardware limit, clamps every command whatever the bundle says
max_w: 1.82             # rad/s: the robot's hardware limit
workspace: []           # [x_min, x_max, y_min, y_max] for goals; empty: the bundle's
low_frame_span: 7.0     # m: the low level reads map coordinates within this of the origin; beyond, a frame on the robot
latency_window: 10000   # scans over which latency percentiles are reported
control_period: 0.2     # s of robot time per policy step, whatever the scan rate (the bundles' trained period)
goal_frames: [map, odom]  # goal_pose frames taken (RViz and Foxglove send 'map'); others are refused
cmd_type: twist         # or twist_stamped (ROS 2 Jazzy robots)
quiet_warning: 3.0      # s without a scan: a console warning naming the key, and a zero command
trusted_key: ""         # ed25519 public key (PEM): serve only bundles signed by it; "": checksums only
robot:                  # the body, for the collision monitor and the localiser
  footprint: [-0.2045, 0.0765, -0.153, 0.153]  # m in base_footprint: x_min, x_max, y_min, y_max (Waffle)
  lidar_x: -0.064       # m: the lidar ahead of base_footprint (TurtleBot3 Waffle: 0.064 m behind)
monitor:                # the collision monitor on the raw scan and the footprint
  enabled: true
  time_before_collision: 1.0  # s: commands are slowed so they would reach the margin no sooner
  margin: 0.04          # m kept between the body and every scan point
  min_scale: 0.1        # below this share of the command: stop
recovery:               # progress checker and recoveries
  enabled: true
  progress_timeout: 15.0  # s of robot time without progress that start a recovery
  min_progress: 0.3     # m the distance to the goal must fall below its best to count as progress
  blocked_timeout: 2.0  # s held still away from the goal (monitor or policy): an escape at once
  max_recoveries: 5     # recoveries without progress before the goal is aborted
  behaviours: [map_subgoal, map_drive, back_up, spin, replan]  # cycling
  guided_steps: 25      # a new map subgoal every this many steps while it leads
  back_up_distance: 0.25  # m
  back_up_speed: 0.08   # m/s
  spin_angle: 1.57      # rad
  spin_speed: 0.8       # rad/s
  map_drive_speed: 0.1  # m/s: map_drive turns to the map's way and drives it straight, without the policy
map:                    # what is accepted on map, and goal and scan checks against it
  max_cells: 4000000    # larger maps are refused (100 x 100 m at 0.05 m)
  min_resolution: 0.01  # m per cell: finer maps are refused
  clearance: 0.2        # m a goal must keep from walls and unknown space
  unknown_is_wall: true
  goal_policy: refuse   # or 'nearest': move a goal the map rules out to the nearest free point
  agreement_window: 25  # scans over which the scans' agreement with the map is judged
  min_agreement: 0.7    # share of scan points on the map's walls below which the map disagrees
  on_disagreement: stop # or 'ignore': drive on odometry without the map
localize:               # scan-to-map correction of the odometry's drift
  mode: auto            # auto: once a map has come and the robot's tf has no map -> odom; always: wait for the map; never
  map_key: map          # nav_msgs/OccupancyGrid under the namespace (latched), in frame 'map'
  stride: 2             # match every 2nd valid beam
  iterations: 6         # Gauss-Newton steps per scan
  inlier_distance: 0.1  # m: endpoints farther from the walls are left out
  min_inliers: 0.6      # share of valid beams that must end on walls for a match to count
  max_rms: 0.03         # m: the inliers' RMS distance from the walls for a match to count
  max_step: 0.15        # m: a match moving the pose farther from the corrected odometry is refused
  prior_sigma: 0.05     # m, rad: the prior holding what a scan cannot see (along a corridor)
  gain: 0.5             # share of each accepted match taken into the correction
sight:                  # the subgoal filter on the map (policy_server/subgoal_sight.py)
  mode: auto            # auto: for bundles trained with hierarchy.subgoal_test; always; never
  clearance: 0.35       # m from the walls' surface for a subgoal and its way (auto: the bundle's subgoal_clearance - 0.05)
guard:                  # the collision guard on the forward speed (hddpg/guard.py)
  mode: auto            # auto: as the bundle was trained (task.guard_stop); always: the values below; never
  stop: 0.3             # m from the scanner: v capped at 0 when a scan point in the path ahead is this close
  slow: 0.6             # m: the cap rises linearly to the full speed here
  half_width: 0.2       # m: half the width of the path watched

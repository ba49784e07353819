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
latency_window: 10000   # scans over which latency percentiles are reported
goal_frame: odom        # goal_pose in any other frame (RViz sends 'map') is refused with a reason
cmd_type: twist         # or twist_stamped (ROS 2 Jazzy robots)
quiet_warning: 3.0      # s without a scan: a console warning naming the key, and a zero command
trusted_key: ""         # ed25519 public key (PEM): serve only bundles signed by it; "": checksums only
localize:               # scan-to-map correction of the odometry's drift (hddpg serve --localize)
  enabled: false        # on: the pose is the odometry corrected against the map; stopped ('no_map') until it comes
  map_key: map          # nav_msgs/OccupancyGrid under the namespace (latched), in the odometry's frame at the start
  lidar_x: -0.064       # m: the lidar ahead of base_footprint (TurtleBot3 Waffle: 0.064 m behind)
  stride: 2             # match every 2nd valid beam
  iterations: 6         # Gauss-Newton steps per scan
  inlier_distance: 0.1  # m: endpoints farther from the walls are left out
  min_inliers: 0.6      # share of valid beams that must end on walls for a match to count
  max_rms: 0.03         # m: the inliers' RMS distance from the walls for a match to count
  max_step: 0.15        # m: a match moving the pose farther from the corrected odometry is refused
  prior_sigma: 0.05     # m, rad: the prior holding what a scan cannot see (along a corridor)
  gain: 0.5             # share of each accepted match taken into the correction
guard:                  # the collision guard on the forward speed (hddpg/guard.py)
  mode: auto            # auto: as the bundle was trained (task.guard_stop); always: the values below; never
  stop: 0.3             # m from the scanner: v capped at 0 when a scan point in the path ahead is this close
  slow: 0.6             # m: the cap rises linearly to the full speed here
  half_width: 0.2       # m: half the width of the path watched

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

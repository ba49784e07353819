"""Serve an ONNX policy bundle on a TurtleBot over Zenoh: scan and odom in, cmd_vel out.

Feeds: 'bridge' (default) uses the zenoh-bridge-ros2dds key layout ([NS/]scan, [NS/]odom,
[NS/]cmd_vel), as the simulator does; 'rmw' uses rmw_zenoh keys (<domain>/<topic>/<type>/<hash>)
and attaches rmw_zenoh's metadata to every command. Without a goal the server stands still
and says it waits for one; goals come on [NS/]goal_pose (PoseStamped in 'map', as RViz's and
Foxglove's 2D Goal Pose send them, or 'odom'; goals in other frames, outside the workspace, in a
wall of the map or unreachable on it are refused, see the console and the status).
A std_msgs/msg/Bool true (or the word 'true') on [NS/]policy/estop latches zero velocity; only
an explicit false ('false', '0', 'clear') clears it (anything else, an empty payload or a delete
included, latches it). Goal outcomes: action_msgs/msg/GoalStatusArray on [NS/]policy/goal_status;
status: diagnostic_msgs/msg/DiagnosticArray on [NS/]policy/diagnostics. docs/robot.md has all keys.
Every state change is logged; no scan for a few seconds is a warning naming the key. Against a
lockstep sim (hddpg sim), the zero command sent with that warning makes the sim take its first step.
Status JSON is published on [NS/]policy/status; a liveliness token on [NS/]policy/alive.
Once a map comes (nav_msgs/OccupancyGrid on [NS/]map, latched, as hddpg sim and a ROS map_server
publish it) and the robot publishes no map -> odom of its own on tf, the odometry's drift is
corrected on every scan by matching it against the map, and that map -> odom is published on tf
(--localize: wait for the map before driving; --no-localize: never).

examples:
  hddpg serve --bundle models/hddpg_s1 --goal -2.5,2.5 --namespace sim
  hddpg serve --bundle models/hddpg_s1 --goal -2.5,2.5 --connect tcp/192.168.1.20:7447
  hddpg serve --bundle models/hddpg_s1 --goal 1.0,0.5 --feed rmw --domain 0
  hddpg serve --bundle models/hddpg_maze --namespace sim     # then send goals from RViz or Foxglove
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading
from typing import Any

from hddpg import config as cfgmod
from hddpg.cli import parse_point
from hddpg.errors import ConfigError
from hddpg.zenoh_link import add_zenoh_arguments, config_from_args, open_session
from policy_server.config import ServeConfig
from policy_server.feeds import make_feed

log = logging.getLogger("policy_server")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg serve``."""
    parser.add_argument("--bundle", required=True, help="policy bundle folder (policy.yaml + ONNX)")
    parser.add_argument("--public-key", metavar="PEM",
                        help="serve only a bundle signed by this ed25519 key (default: the config's trusted_key)")
    add_serving_arguments(parser)


def add_serving_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of ``hddpg serve`` that do not concern the bundle: goal, feed, config, Zenoh."""
    parser.add_argument("--goal", type=parse_point, metavar="X,Y",
                        help="a first goal in the odom frame, e.g. --goal -2.5,2.5, for the sim (else stand "
                             "still until one comes on goal_pose)")
    parser.add_argument("--feed", choices=("bridge", "rmw"), default="bridge", help="key layout (default: bridge)")
    parser.add_argument("--domain", type=int, default=0, help="ROS domain id of the rmw feed")
    parser.add_argument("--twist-stamped", action="store_true",
                        help="publish geometry_msgs/msg/TwistStamped on cmd_vel (ROS 2 Jazzy robots; "
                             "= --set cmd_type=twist_stamped)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--localize", action="store_const", const="always", dest="localize",
                       help="wait for the map on [NS/]map and always correct the odometry against it "
                            "(= --set localize.mode=always; the default, auto, does once a map has come)")
    where.add_argument("--no-localize", action="store_const", const="never", dest="localize",
                       help="never correct the odometry against a map (= --set localize.mode=never)")
    parser.add_argument("--config", action="append", default=[], metavar="FILE",
                        help="YAML serve config (see policy_server/configs/default.yaml)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a serve config value, e.g. --set stale_after=1.0")
    parser.add_argument("--json", action="store_true", help="print a JSON ready line and final status")
    add_zenoh_arguments(parser, default_namespace="", private=True)


def run(args: argparse.Namespace) -> int:
    """Run ``hddpg serve``."""
    from policy_server.bundle import Bundle
    from policy_server.controller import NavigationController

    serve_cfg = serve_config(args)
    bundle = Bundle.load(args.bundle, trusted_key=args.public_key or serve_cfg.trusted_key or None)
    try:
        controller = NavigationController(bundle, serve_cfg, goal=args.goal)
    except ValueError as err:
        raise ConfigError(f"--goal: {err}") from None
    return serve(controller, args, {"bundle": str(bundle.path)})


def serve_config(args: argparse.Namespace) -> Any:
    """The :class:`policy_server.config.ServeConfig` of ``--config``, ``--set`` and ``--localize``."""
    serve_cfg = cfgmod.load(ServeConfig, args.config, args.set)
    if args.localize:
        serve_cfg.localize.mode = args.localize
    return serve_cfg


def serve(controller: Any, args: argparse.Namespace, ready: dict[str, Any]) -> int:
    """Serve ``controller`` (a :class:`policy_server.controller.NavigationController`) on the feed
    and Zenoh session ``args`` name (the flags of ``hddpg serve`` but the bundle's) until SIGINT or
    SIGTERM; with ``args.json`` a JSON ready line (``ready`` added to it) and the final status."""
    import json

    from policy_server.server import PolicyServer

    serve_cfg = controller.config
    if args.twist_stamped:
        serve_cfg.cmd_type = "twist_stamped"
    feed = make_feed(args.feed, args.namespace, args.domain, stamped=serve_cfg.cmd_type == "twist_stamped",
                     map_topic=serve_cfg.localize.map_key)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    session = open_session(config_from_args(args))
    try:
        server = PolicyServer(session, controller, feed)
        try:
            line = {"event": "ready", **ready, "feed": feed.kind, "scan": feed.scan, "odom": feed.odom,
                    "cmd_vel": feed.cmd_vel, "status": feed.status, "goal": list(args.goal) if args.goal else None}
            if args.json:
                print(json.dumps(line), flush=True)
            log.info("ready: %s feed, scan %s -> cmd_vel %s, goal %s", feed.kind, feed.scan,
                     feed.cmd_vel, args.goal)
            server.run(stop)
            if args.json:
                print(json.dumps({"event": "stopped", **server.status()}), flush=True)
        finally:
            server.close()
    finally:
        session.close()
    return 0

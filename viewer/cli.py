"""Watch a sim or a robot live in Foxglove, without ROS: forward its Zenoh keys over Foxglove's
WebSocket protocol (ROS 2 schemas, CDR messages as on the wire).

Open the Foxglove app, choose "Open connection", "Foxglove WebSocket", ws://localhost:8765 (or
--port), and load docs/foxglove_layout.json (Layouts, Import from file; --layout FILE writes one for
another namespace) for a 3D view of the maze, the robot, the lidar and the subgoals. Every key under the namespace is forwarded as its
ROS topic (sim/scan -> /sim/scan): scan, odom, tf, tf_static, map, clock, cmd_vel, goal_pose,
sim/goal, policy/subgoal, policy/markers, and our JSON keys (sim/events, policy/status). The
maze (map) and other latched keys reach a window opened late. The server binds to 127.0.0.1
unless --host says otherwise. Ctrl-C or SIGTERM stops it.

examples:
  hddpg view                                            # the default sim (namespace sim)
  hddpg view --namespace tb3_0 --connect tcp/192.168.1.20:7447   # a robot behind zenoh-bridge-ros2dds
  hddpg view --namespace sim/0 --port 8766              # one environment of 'hddpg sim --envs 4'
  hddpg view --namespace tb3_0 --layout tb3_0.json      # the layout for that namespace
  hddpg view --draw run.mcap --out run.png --at 0.5     # that view, drawn from a recording
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading
from pathlib import Path

from hddpg.errors import ConfigError
from hddpg.jsonout import emit
from hddpg.zenoh_link import add_zenoh_arguments, config_from_args, open_session

log = logging.getLogger("viewer")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg view``."""
    parser.add_argument("--port", type=int, default=8765, help="WebSocket port for Foxglove (default: 8765)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address the WebSocket server binds to (default: 127.0.0.1, this machine only)")
    parser.add_argument("--layout", type=Path, metavar="FILE",
                        help="write the Foxglove layout for --namespace to FILE (Layouts, Import from file), then exit")
    parser.add_argument("--draw", type=Path, metavar="RECORDING",
                        help="draw what the layout shows from an MCAP recording of the namespace's keys to --out PNG "
                             "(without Foxglove), then exit")
    parser.add_argument("--out", type=Path, metavar="PNG", help="the picture of --draw")
    parser.add_argument("--at", type=float, default=1.0, metavar="FRACTION",
                        help="the instant --draw shows, as a fraction of the recording (default: 1, its end)")
    parser.add_argument("--force", action="store_true", help="replace an existing --layout FILE or --out PNG")
    parser.add_argument("--json", action="store_true", help="print a JSON ready line and, at the end, the counts")
    add_zenoh_arguments(parser, default_namespace="sim", private=True)


def run(args: argparse.Namespace) -> int:
    """Run ``hddpg view``."""
    import json

    if args.layout:
        from viewer.layout import write_layout

        emit({"layout": str(write_layout(args.layout, args.namespace, force=args.force))}, args.json)
        return 0
    if args.draw:
        from viewer.scene import draw_scene

        if args.out is None:
            raise ConfigError("--draw RECORDING needs --out PNG")
        emit({"picture": str(draw_scene(args.draw, args.out, namespace=args.namespace, fraction=args.at,
                                        force=args.force))}, args.json)
        return 0
    if not 0 < args.port < 65536:
        raise ConfigError(f"--port {args.port}: expected a TCP port between 1 and 65535")
    from viewer.forward import Forwarder

    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    session = open_session(config_from_args(args))
    try:
        try:
            forwarder = Forwarder(session, args.namespace, host=args.host, port=args.port)
        except RuntimeError as err:  # foxglove: the port is taken, or the host cannot be bound
            raise ConfigError(f"cannot start the Foxglove WebSocket server on {args.host}:{args.port}: {err}") from None
        try:
            ready = {"event": "ready", "url": forwarder.url, "keys": forwarder.pattern}
            if args.json:
                print(json.dumps(ready), flush=True)
            log.info("ready: forwarding %s to Foxglove at %s", forwarder.pattern, forwarder.url)
            forwarder.run(stop)
        finally:
            forwarder.close()
    finally:
        session.close()
    emit({"event": "stopped", **forwarder.stats()}, args.json)
    return 0

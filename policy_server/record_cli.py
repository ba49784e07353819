"""Record Zenoh keys to MCAP (ros2msg schemas, CDR messages) or to a rosbag2 folder.

A key's message type comes from the rmw key itself, from a KEY:TYPE argument, or from the
standard names (scan, odom, cmd_vel, goal_pose, clock, tf, tf_static, map) and our own
(sim/goal, policy/subgoal, policy/markers); our JSON keys (sim/events, policy/status) are
recorded as JSON channels. Latched keys (tf_static, map, the goal and subgoal) published before
the recorder started are received too, as a transient-local ROS 2 subscription would. Keys may hold wildcards (sim/**): each concrete
key becomes its own channel; keys of unknown type are skipped with one warning each.
Ctrl-C or SIGTERM finishes the file. The file is flushed at least every second; after a hard
kill, 'hddpg record --recover FILE' writes its messages into a new, complete file beside it
(FILE.recovered.mcap, or --out), leaving FILE as it was. An existing --out is never replaced
without --force. When nothing arrives in the first seconds, the recorder says so (wrong
endpoint or namespace?) and keeps listening. When the disk fills, the recorder stops with one
line: the MCAP file finished in the room kept for it (or, without that room, cut back to its
last complete message, the line saying where to recover it to), the rosbag2 bag with every
message committed before. Damaged chunks of a file given to --recover are reported (where, what
they held) and the intact chunks after them recovered.

examples:
  hddpg record --keys sim/scan sim/odom sim/cmd_vel sim/sim/events --out run.mcap
  hddpg record --keys 'tb3_0/**' --out lab.mcap --connect tcp/192.168.1.20:7447
  hddpg record --keys scan odom my/pose:geometry_msgs/msg/PoseStamped --format rosbag2 --out bag
  hddpg record --recover run.mcap                      # writes run.recovered.mcap
"""

from __future__ import annotations

import argparse
import logging
import queue
import signal
import threading
import time
from pathlib import Path

from hddpg import keys as keymod
from hddpg.errors import ConfigError
from hddpg.jsonout import emit
from hddpg.messages import TYPESTORE, decode, stamp_ns
from hddpg.zenoh_link import (DEFAULT_ENDPOINT, add_zenoh_arguments, config_from_args, declare_latched_subscriber,
                              open_session)

log = logging.getLogger("recording")

QUIET_WARNING_S = 3.0
"""Seconds without any message after which the recorder warns that it receives nothing."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg record``."""
    parser.add_argument("--keys", nargs="+", default=[], metavar="KEY[:TYPE]", help="Zenoh keys to record")
    parser.add_argument("--out", type=Path, help="output .mcap file (or folder with --format rosbag2); "
                                                 "with --recover, the recovered file")
    parser.add_argument("--format", choices=("mcap", "rosbag2"), default="mcap", help="container (default mcap)")
    parser.add_argument("--duration", type=float, help="stop after this many seconds")
    parser.add_argument("--recover", type=Path, metavar="FILE",
                        help="write a killed recorder's MCAP file into a new, complete one")
    parser.add_argument("--force", action="store_true", help="replace an existing --out")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_zenoh_arguments(parser, default_namespace="")


def run(args: argparse.Namespace) -> int:
    """Run ``hddpg record``."""
    from policy_server.recording import (
        McapRecorder,
        Rosbag2Recorder,
        parse_key_types,
        recover,
        summary,
        topic_of,
        type_of,
    )

    if args.recover:
        emit(recover(args.recover, args.out, force=args.force), args.json)
        return 0
    if not args.keys or args.out is None:
        raise ConfigError("--keys KEY... and --out FILE are required (or --recover FILE)")
    key_list, explicit = parse_key_types(args.keys)

    key_list = [keymod.join(args.namespace, k) for k in key_list]
    explicit = {keymod.join(args.namespace, k): t for k, t in explicit.items()}
    recorder = (McapRecorder(args.out, replace=args.force) if args.format == "mcap"
                else Rosbag2Recorder(args.out, replace=args.force))
    inbox: queue.SimpleQueue = queue.SimpleQueue()
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    session = open_session(config_from_args(args))
    skipped: set[str] = set()
    try:
        subs = [declare_latched_subscriber(session, k, lambda s: inbox.put((str(s.key_expr), s.payload.to_bytes(),
                                                                            time.time_ns()))) for k in key_list]
        log.info("recording %s to %s", ", ".join(key_list), args.out)
        if args.json:
            print('{"event": "ready"}', flush=True)
        started = time.monotonic()
        deadline = started + args.duration if args.duration else None
        silence_checked = False  # a message came, or the warning was given

        def write(key: str, data: bytes, log_time: int) -> None:
            typename = type_of(key, explicit)
            if typename is None:
                if key not in skipped:
                    skipped.add(key)
                    log.warning("%s: unknown message type, skipped (give it as KEY:TYPE)", key)
                return
            recorder.write(topic_of(key), typename, data, log_time, _publish_time(data, typename, log_time))

        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            try:
                item = inbox.get(timeout=0.2)
            except queue.Empty:
                recorder.maybe_flush()
                if not silence_checked and time.monotonic() - started >= QUIET_WARNING_S:
                    silence_checked = True
                    log.warning("nothing received on %s from %s in %.0f s: wrong --connect endpoint or "
                                "--namespace? (still recording)", ", ".join(key_list), _endpoints(args),
                                QUIET_WARNING_S)
                continue
            silence_checked = True
            write(*item)
        for sub in subs:
            sub.undeclare()
        while not inbox.empty():  # what was received before the stop is written, not dropped
            write(*inbox.get())
    finally:
        session.close()
        recorder.close()
    result = summary(recorder.counts, args.out)
    result["skipped_keys"] = sorted(skipped)
    emit(result, args.json)
    return 0


def _endpoints(args: argparse.Namespace) -> str:
    """The endpoints the recorder's session uses, as the user would name them."""
    named = [f"connect {e}" for e in args.connect] + [f"listen {e}" for e in args.listen]
    if args.zenoh_config:
        named.append(f"config {args.zenoh_config}")
    return ", ".join(named) or f"connect {DEFAULT_ENDPOINT} (the default)"


def _publish_time(data: bytes, typename: str, log_time: int) -> int:
    """The header stamp of stamped messages, else the log time."""
    from policy_server.recording import JSON

    if typename == JSON or TYPESTORE.get_msgdef(typename).fields[0][0] != "header":
        return log_time
    try:
        return stamp_ns(decode(data, typename).header.stamp)  # type: ignore[attr-defined]
    except Exception:  # a malformed payload is still recorded as received
        return log_time

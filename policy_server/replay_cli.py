"""Publish a recording onto Zenoh with its original timing (or as fast as possible).

Inputs: our MCAP files and ROS 2 bags (rosbag2 folders with sqlite3 or MCAP storage). Each
topic goes to its bridge-layout key: the topic name without its leading slash, under
--namespace if one is given (none by default). Topics of unknown types are skipped with one
warning each. Payloads are published exactly as recorded.

examples:
  hddpg replay run.mcap --namespace replay
  hddpg replay tests/data/real_tb3/sesasr_yousefh112_lab07_real_17_22_58 --max
  hddpg replay run.mcap --rate 2 --remap /sim/scan:=/scan --remap /sim/odom:=/odom --loop
"""

from __future__ import annotations

import argparse
import signal
import threading
from pathlib import Path

from hddpg.jsonout import emit
from hddpg.zenoh_link import add_zenoh_arguments, config_from_args, open_session


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg replay``."""
    parser.add_argument("input", type=Path, help="an .mcap file or a rosbag2 folder")
    timing = parser.add_mutually_exclusive_group()
    timing.add_argument("--rate", type=float, default=1.0, help="speed factor of the original timing")
    timing.add_argument("--max", action="store_true", help="publish as fast as possible")
    parser.add_argument("--remap", action="append", default=[], metavar="FROM:=TO",
                        help="publish topic FROM as TO (repeatable), e.g. /sim/scan:=/scan")
    parser.add_argument("--loop", action="store_true", help="start again at the end (until Ctrl-C)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_zenoh_arguments(parser, default_namespace="")


def run(args: argparse.Namespace) -> int:
    """Run ``hddpg replay``."""
    from policy_server.recording import open_recording
    from policy_server.replay import parse_remaps, replay

    recording = open_recording(args.input)
    remaps = parse_remaps(args.remap)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    session = open_session(config_from_args(args))
    try:
        result = replay(session, recording, namespace=args.namespace, rate=None if args.max else args.rate,
                        remaps=remaps, loop=args.loop, stop=stop)
    finally:
        session.close()
    emit(result, args.json)
    return 0

"""Run a Zenoh router with the pip wheel (no separate zenohd binary needed).

Bridges and trainers on several machines join through it: start the router on one machine,
then connect everything to it, e.g.

  hddpg router --listen tcp/0.0.0.0:7447                       # on the router machine
  hddpg sim --namespace sim/host_a --zenoh-mode client --connect tcp/ROUTER:7447   # machine A
  hddpg sim --namespace sim/host_b --envs 2 --zenoh-mode client --connect tcp/ROUTER:7447
  hddpg train --discover --envs 3 --zenoh-mode client --connect tcp/ROUTER:7447 --out runs/x
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import threading

from hddpg.zenoh_link import add_zenoh_arguments, config_from_args, open_session

log = logging.getLogger("router")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg router``."""
    parser.add_argument("--json", action="store_true", help="print a JSON ready line")
    add_zenoh_arguments(parser, serves=True)


def run(args: argparse.Namespace) -> int:
    """Run ``hddpg router`` until Ctrl-C or SIGTERM."""
    args.zenoh_mode = "router"
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    session = open_session(config_from_args(args))
    try:
        info = {"event": "ready", "mode": "router", "zid": str(session.zid()), "listen": args.listen}
        if args.json:
            print(json.dumps(info), flush=True)
        log.info("router %s listening on %s", info["zid"], args.listen or "tcp/127.0.0.1:7447")
        stop.wait()
    finally:
        session.close()
    return 0

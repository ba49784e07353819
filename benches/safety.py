"""``hddpg bench safety``: the policy server's safety figures (:mod:`benches.server_safety`, a
real ``hddpg serve`` fed over loopback) and the sim bridge's under a ``cmd_vel`` flood
(:mod:`benches.sim_flood`, a real ``hddpg sim``), printed as one object. They are gathered here
because the serving side imports nothing of the simulator."""

from __future__ import annotations

import argparse

from benches import sim_flood
from hddpg.jsonout import emit
from benches import server_safety


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg bench safety``: the server's, and the two floods of the sim."""
    server_safety.add_arguments(parser)
    parser.add_argument("--sim-flood", type=int, default=100_000,
                        help="cmd_vel commands flooding the sim while its queries are timed (default 100000)")
    parser.add_argument("--sim-memory-flood", type=int, default=1_000_000,
                        help="cmd_vel commands after which the sim's memory is read (default 1000000)")


def run(args: argparse.Namespace) -> int:
    """Measure and print every figure."""
    emit(server_safety.measure(args) | sim_flood.measure(args.sim_flood, args.sim_memory_flood), args.json)
    return 0

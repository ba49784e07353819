"""Plot learning curves (AS and SR per episode, standard-error bands across trials) of runs.

examples:
  hddpg plot runs/hddpg_s1 runs/ddpg_s1 runs/d4pg_s1 --out docs/curves_s1.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hddpg.jsonout import emit


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg plot``."""
    parser.add_argument("runs", nargs="+", type=Path, help="run or trial folders")
    parser.add_argument("--out", type=Path, default=Path("curves.png"), help="PNG to write")
    parser.add_argument("--window", type=int, default=20, help="moving-average window of AS")
    parser.add_argument("--json", action="store_true", help="machine-readable output")


def run(args: argparse.Namespace) -> int:
    """Run ``hddpg plot``."""
    from trainer.plot import plot

    emit({"picture": str(plot(args.runs, args.out, args.window))}, args.json)
    return 0

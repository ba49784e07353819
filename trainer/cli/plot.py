"""Plot learning curves (AS and SR per episode, standard-error bands across trials) of runs.

examples:
  hddpg plot runs/hddpg_s1 runs/ddpg_s1 runs/d4pg_s1 --out docs/curves_s1.png

An existing output is never replaced without --force; the picture is written atomically.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hddpg.jsonout import emit
from hddpg.overwrite import atomic_output, refuse_existing


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg plot``."""
    parser.add_argument("runs", nargs="+", type=Path, help="run or trial folders")
    parser.add_argument("--out", type=Path, default=Path("curves.png"), help="PNG to write (default curves.png)")
    parser.add_argument("--force", action="store_true", help="replace an existing --out")
    parser.add_argument("--window", type=int, default=20, help="moving-average window of AS")
    parser.add_argument("--json", action="store_true", help="machine-readable output")


def run(args: argparse.Namespace) -> int:
    """Run ``hddpg plot``."""
    from trainer.evaluation.plot import plot

    refuse_existing(args.out, args.force, "plot")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(args.out) as tmp:
        plot(args.runs, tmp, args.window)
    emit({"picture": str(args.out)}, args.json)
    return 0

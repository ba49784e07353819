"""Benchmarks: ``hddpg bench WHAT`` measures one part of the stack and prints its figures."""

from __future__ import annotations

import argparse

from hddpg.cli import BENCHES, _load


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """One sub-subcommand per benchmark."""
    sub = parser.add_subparsers(dest="bench", metavar="WHAT", required=True)
    for name, module, help_text in BENCHES:
        mod = _load(module)
        if mod is None:
            continue
        p = sub.add_parser(name, help=help_text, description=(mod.__doc__ or help_text).strip(),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.add_arguments(p)
        p.set_defaults(_bench=mod.run)


def run(args: argparse.Namespace) -> int:
    """Run the chosen benchmark."""
    return int(args._bench(args) or 0)

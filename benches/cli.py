"""Benchmarks: ``hddpg bench WHAT`` measures one part of the stack and prints its figures."""

from __future__ import annotations

import argparse

from hddpg.cli import BENCHES, add_subcommands


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """One sub-subcommand per benchmark."""
    add_subcommands(parser, BENCHES, dest="bench", metavar="WHAT", run_attr="_bench")


def run(args: argparse.Namespace) -> int:
    """Run the chosen benchmark."""
    return int(args._bench(args) or 0)

"""Evaluate a policy deterministically: a training checkpoint against the simulator.

Each episode starts at the maze start jittered by up to 0.1 m, with a random yaw in
[-pi/4, pi/4] (seeded). Prints eval_sr, AS, mean episode length, collisions and time-outs.

examples:
  hddpg evaluate --checkpoint runs/hddpg_s1/trial_0/checkpoint.pt --episodes 100 --seed 1 --json
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hddpg.jsonout import emit
from hddpg.zenoh_link import add_zenoh_arguments


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg evaluate``."""
    parser.add_argument("--checkpoint", type=Path, required=True, help="a training checkpoint.pt")
    parser.add_argument("--episodes", type=int, help="episodes (default: the config's eval.episodes, 100)")
    parser.add_argument("--seed", type=int, help="seed of the first episode's start jitter")
    parser.add_argument("--scenario", type=int, choices=(1, 2, 3), help="scenario (default: the checkpoint's)")
    parser.add_argument("--envs", type=int, default=1, help="environments evaluated at once")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    add_zenoh_arguments(parser, default_namespace="sim")


def run(args: argparse.Namespace) -> int:
    """Run ``hddpg evaluate``."""
    from trainer.evaluate import evaluate

    result = evaluate(args.checkpoint, episodes=args.episodes, seed=args.seed, envs=args.envs,
                      connect=args.connect, listen=args.listen, scenario=args.scenario)
    emit(result, args.json)
    return 0

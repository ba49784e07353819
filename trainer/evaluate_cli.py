"""Evaluate a policy: a training checkpoint against the simulator, or a bundle offline on a
recording.

--checkpoint: the deterministic policy for N episodes; each starts at the maze start jittered by
up to 0.1 m, with a random yaw in [-pi/4, pi/4] (seeded). Prints eval_sr, AS, mean episode
length, collisions and time-outs. Needs torch.
--recording --bundle: runs the bundle over every recorded scan and odometry message, offline and
as fast as possible, through the policy server's controller; compares its actions with the
recorded cmd_vel and reports the trajectory's metrics. Needs no torch.

examples:
  hddpg evaluate --checkpoint runs/hddpg_s1/trial_0/checkpoint.pt --episodes 100 --seed 1 --json
  hddpg evaluate --recording run.mcap --bundle models/hddpg_s1 --plot run.png --json
  hddpg evaluate --recording ../shared/data/real_tb3/sesasr_yousefh112_lab07_real_17_22_58 \
      --bundle models/hddpg_s1 --goal 1.0,0.5
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hddpg.jsonout import emit
from hddpg.zenoh_link import add_zenoh_arguments
from trainer.config import EMBEDDED_SIM


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg evaluate``."""
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--checkpoint", type=Path, help="a training checkpoint.pt (against the sim)")
    source.add_argument("--recording", type=Path, help="an .mcap file or rosbag2 folder (offline)")
    parser.add_argument("--bundle", type=Path, help="with --recording: the policy bundle")
    parser.add_argument("--goal", type=_point, metavar="X,Y", help="with --recording: goal (default: the bundle's)")
    parser.add_argument("--plot", type=Path, help="with --recording: PNG of trajectory, subgoals, lidar")
    parser.add_argument("--episodes", type=int, help="episodes (default: the config's eval.episodes, 100)")
    parser.add_argument("--seed", type=int, help="seed of the first episode's start jitter")
    parser.add_argument("--scenario", type=int, choices=(1, 2, 3), help="scenario (default: the checkpoint's)")
    parser.add_argument("--envs", type=int, default=1, help="environments evaluated at once")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    add_zenoh_arguments(parser, default_namespace="sim", without_flags=EMBEDDED_SIM)


def _point(text: str) -> tuple[float, float]:
    from policy_server.cli import parse_point

    return parse_point(text)


def run(args: argparse.Namespace) -> int:
    """Run ``hddpg evaluate``."""
    if args.recording is not None:
        from hddpg.errors import ConfigError
        from policy_server.offline import evaluate_recording

        if args.bundle is None:
            raise ConfigError("--recording needs --bundle DIR")
        emit(evaluate_recording(args.recording, args.bundle, goal=args.goal, plot=args.plot), args.json)
        return 0
    from trainer.evaluate import evaluate

    result = evaluate(args.checkpoint, episodes=args.episodes, seed=args.seed, envs=args.envs,
                      connect=args.connect, listen=args.listen, scenario=args.scenario, quiet=args.quiet)
    emit(result, args.json)
    return 0

"""Evaluate a policy: a training checkpoint or a bundle against the simulator, or a bundle
offline on a recording.

--checkpoint: the deterministic policy for N episodes; each starts at the maze start jittered by
up to 0.1 m, with a random yaw in [-pi/4, pi/4] (seeded), and lasts at most the scenario's
max_steps (or --max-steps). Prints eval_sr, AS, mean episode length, collisions and time-outs,
the mean measured forward speed and, for a checkpoint, the mean forward speed its policy asked for
and the share of its commands the collision guard capped (task.guard_stop).
--bundle alone: the same episodes and metrics, the bundle run the way it ships: 'hddpg serve'
in a process of its own per environment drives the sim over Zenoh; each episode is a seeded
reset, then the goal on goal_pose (the first steps of an episode can be stops while the server
re-acquires the odometry that jumped back to the start).
--plot PNG: every episode's path on the maze, coloured by outcome, with the subgoals the high
level chose. --gif FILE: the first episode as an animated GIF (robot, path, subgoals); an
existing FILE is replaced only with --force.
--recording --bundle: runs the bundle over every recorded scan and odometry message, offline and
as fast as possible, through the policy server's controller; compares its actions with the
recorded cmd_vel and reports the trajectory's metrics. Needs no torch.
--tour N (with --bundle): goal after goal on one running server, no reset: N seeded goals in
turn from the maze's start, each next one sent once the server gives the current one's outcome
(policy/goal_status); prints reached / aborted / collisions / without an outcome per goal (--plot:
the path and the goals; hddpg bench tour runs many tours).
--pairs N: anywhere in the maze instead of the scenario: N seeded pairs, each from a random free
cell with a random yaw to another random free cell, at most 1000 steps (--max-steps); --plot
marks each pair's start and goal in its outcome's colour; --world runs the sim and draws the pairs
in another world (a generated one, a map, a maze). Besides eval_sr, every evaluation reports SPL
(success weighted by the shortest path on the inflated grid over the path driven) and the time to
the goal, and, without --json, a table of them per world.
--sim-config FILE / --set KEY=VALUE: the embedded sim's configuration, for instance the
realistic TurtleBot3 (sim_bridge/configs/realistic.yaml); the result names them.

examples:
  hddpg evaluate --checkpoint runs/hddpg_s1/trial_0/checkpoint.pt --episodes 100 --seed 1 --json
  hddpg evaluate --bundle models/hddpg_s1 --episodes 20 --seed 1 --plot eval.png --json
  hddpg evaluate --bundle models/hddpg_s1 --sim-config sim_bridge/configs/realistic.yaml --json
  hddpg evaluate --bundle models/hddpg_s1 --sim-config sim_bridge/configs/realistic.yaml \
      --serve-set localize.mode=always --json
  hddpg evaluate --bundle models/hddpg_s1 --pairs 100 --seed 1 --plot pairs.png --json
  hddpg evaluate --bundle models/hddpg_s1 --tour 10 --seed 1 --plot tour.png --json
  hddpg evaluate --bundle models/hddpg_s1 --set odom.xy_noise_std=0.02 --episodes 50 --json
  hddpg evaluate --recording run.mcap --bundle models/hddpg_s1 --plot run.png --json
  hddpg evaluate --recording tests/data/real_tb3/sesasr_yousefh112_lab07_real_17_22_58 \
      --bundle models/hddpg_s1 --goal 1.0,0.5
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hddpg.cli import parse_point
from hddpg.errors import ConfigError
from hddpg.jsonout import emit
from hddpg.overwrite import refuse_existing
from hddpg.zenoh_link import add_zenoh_arguments
from trainer.config import EMBEDDED_SIM


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg evaluate``."""
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--checkpoint", type=Path, help="a training checkpoint.pt (against the sim)")
    source.add_argument("--recording", type=Path, help="an .mcap file or rosbag2 folder (offline, with --bundle)")
    parser.add_argument("--bundle", type=Path, help="a policy bundle: against the sim, or on --recording")
    parser.add_argument("--goal", type=parse_point, metavar="X,Y",
                        help="with --recording: goal (default: the bundle's)")
    parser.add_argument("--plot", type=Path, metavar="PNG",
                        help="the episodes' paths on the maze (with --recording: trajectory, subgoals, lidar)")
    parser.add_argument("--gif", type=Path, metavar="FILE", help="the first episode as an animated GIF (in the sim)")
    parser.add_argument("--episodes-out", type=Path, metavar="JSONL",
                        help="every episode as a JSON line: world, start, goal, outcome, steps, path driven, "
                             "shortest path and its SPL term")
    parser.add_argument("--force", action="store_true", help="replace an existing --gif FILE or --episodes-out FILE")
    parser.add_argument("--episodes", type=int, help="episodes (default: the config's eval.episodes, 100)")
    parser.add_argument("--seed", type=int, help="seed of the first episode's start jitter")
    parser.add_argument("--scenario", type=int, choices=(1, 2, 3), help="scenario (default: the policy's)")
    parser.add_argument("--tour", type=int, metavar="N",
                        help="with --bundle: one running server, N seeded goals in turn from the maze's start "
                             "(each next one from where the robot stands, once the server gave the last one's outcome; "
                             "at most 60 s + 4 s per metre of geodesic distance each, or --max-steps)")
    parser.add_argument("--pairs", type=int, metavar="N",
                        help="N seeded random start/goal pairs over the maze (a random free cell and yaw to a "
                             "random free cell, at most 1000 steps unless --max-steps) instead of the scenario")
    parser.add_argument("--pair-cells", type=int, metavar="K",
                        help="with --pairs: goals at most K cell moves from their start along the maze's shortest "
                             "path (default: anywhere)")
    parser.add_argument("--world", metavar="NAME",
                        help="the embedded sim's world, where --pairs are drawn: random:SEED[:KIND], a map or world "
                             "file, or a maze name such as paper (default: the policy's own)")
    parser.add_argument("--max-steps", type=int, help="steps per episode (default: the scenario's)")
    parser.add_argument("--envs", type=int, default=1, help="environments evaluated at once")
    parser.add_argument("--sim-config", action="append", default=[], type=Path, metavar="FILE",
                        help="YAML config of the embedded sim (repeatable; e.g. sim_bridge/configs/realistic.yaml)")
    parser.add_argument("--set", dest="sim_set", action="append", default=[], metavar="KEY=VALUE",
                        help="override one value of the embedded sim's config, e.g. odom.xy_noise_std=0.02")
    parser.add_argument("--serve-set", action="append", default=[], metavar="KEY=VALUE",
                        help="with --bundle: override a value of the servers' config, e.g. "
                             "localize.mode=always (see policy_server/configs/default.yaml)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    add_zenoh_arguments(parser, default_namespace="sim", without_flags=EMBEDDED_SIM)


def run(args: argparse.Namespace) -> int:
    """Run ``hddpg evaluate``."""
    if args.world is not None and (args.recording is not None or args.tour is not None):
        raise ConfigError("--world names the sim's world of an evaluation in the sim (episodes or --pairs); "
                          "not with --recording or --tour")
    if args.episodes_out is not None and (args.recording is not None or args.tour is not None):
        raise ConfigError("--episodes-out logs episodes in the sim (a checkpoint's or a bundle's, of the scenario "
                          "or --pairs); --recording and --tour report their own")
    if args.recording is not None:
        from policy_server.offline import evaluate_recording

        if args.bundle is None:
            raise ConfigError("--recording needs --bundle DIR")
        if args.gif is not None:
            raise ConfigError("--gif animates an episode in the sim; with --recording use --plot PNG")
        emit(evaluate_recording(args.recording, args.bundle, goal=args.goal, plot=args.plot), args.json)
        return 0
    from trainer.evaluation.evaluate import evaluate

    if args.gif is not None:
        refuse_existing(args.gif, args.force, "GIF")
    if args.episodes_out is not None:
        refuse_existing(args.episodes_out, args.force, "episode log")

    if args.tour is not None:
        from trainer.evaluation.evaluate import embedded_sim_args
        from trainer.evaluation.tour import evaluate_tour

        if args.bundle is None or args.checkpoint is not None or args.pairs is not None:
            raise ConfigError("--tour runs a served bundle goal after goal: give --bundle DIR (no --checkpoint, "
                              "no --pairs)")
        emit(evaluate_tour(args.bundle, args.tour, seed=1 if args.seed is None else args.seed,
                           max_steps=args.max_steps, connect=args.connect, listen=args.listen,
                           plot=args.plot, quiet=args.quiet, serve_set=args.serve_set,
                           sim_args=embedded_sim_args(args.sim_config, args.sim_set, args.connect or args.listen)),
             args.json)
        return 0
    if args.checkpoint is not None and args.bundle is not None:
        raise ConfigError("--checkpoint and --bundle: give one (a bundle alone is evaluated in the sim)")
    if args.checkpoint is None and args.bundle is None:
        raise ConfigError("give --checkpoint FILE or --bundle DIR (with --recording FILE: offline)")
    if args.max_steps is not None and args.max_steps < 1:
        raise ConfigError(f"--max-steps must be a positive number of steps, got {args.max_steps}")
    result = evaluate(args.checkpoint, bundle=args.bundle, episodes=args.episodes, seed=args.seed,
                      envs=args.envs, connect=args.connect, listen=args.listen, scenario=args.scenario,
                      max_steps=args.max_steps, plot=args.plot, gif=args.gif, quiet=args.quiet,
                      sim_config=args.sim_config, sim_set=args.sim_set, pairs=args.pairs, pair_cells=args.pair_cells,
                      serve_set=args.serve_set, world=args.world,
                      namespace=args.namespace, episodes_out=args.episodes_out)
    from trainer.evaluation.nav_metrics import emit_with_table, world_rows

    emit_with_table(result, args.json, world_rows(result["worlds"]))
    return 0

"""Policies on many worlds, on the same random pairs: success, SPL, collisions, time-outs and the
time to the goal, per world and policy.

For each world of --worlds (a generated one, random:SEED[:KIND]; a map_server YAML or a world
file such as tests/data/worlds/tb3_world.yaml; a maze name such as paper) each --bundle is
evaluated as 'hddpg evaluate --bundle B --pairs N --seed S --world W' evaluates it: 'hddpg sim'
on that world and the policy's server, each in a process of its own over Zenoh, on N seeded
start/goal pairs drawn over the free space where the robot fits with its margin, the goal
reachable from the start (a maze: cell centres). The same seed draws the same pairs for every
policy. '--bundle classical' is the benchmarks' classical reference (benches/classical.py): the
shortest way on the map's inflated grid followed by pure pursuit at the Waffle's limits, through
the policy server's own safety layer, served like a bundle. A bundle's servers keep its workspace
where it holds the world's pairs, else take the free space where the robot fits (--serve-set
workspace=... sets another). SPL is success weighted by the
geodesic on the inflated grid over the path driven (Anderson et al. 2018). Prints one table; with
--json one object with the table's rows and each evaluation's full result per world and policy.
With --connect or --listen the sim is the one you started: give the one world it runs.

examples:
  hddpg bench worlds --bundle classical --bundle models/hddpg_maze --worlds random:1:maze \\
      random:2:rooms tests/data/worlds/tb3_world.yaml paper --pairs 100 --seed 1 --json
  hddpg bench worlds --bundle models/hddpg_maze --worlds paper --pairs 20
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from hddpg.errors import ConfigError, HddpgError
from hddpg.zenoh_link import add_zenoh_arguments
from trainer.config import TrainConfig

CLASSICAL = "classical"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg bench worlds``."""
    parser.add_argument("--bundle", action="append", required=True, metavar="DIR",
                        help="a policy bundle, or 'classical' for the classical reference (repeatable)")
    parser.add_argument("--worlds", nargs="+", required=True, metavar="WORLD",
                        help="worlds: random:SEED[:KIND], map_server YAMLs or world files, maze names (paper)")
    parser.add_argument("--pairs", type=int, default=100, help="start/goal pairs per world (default 100)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the first pair; pair k has seed + k (default 1)")
    parser.add_argument("--max-steps", type=int, help="steps per pair (default: 1000)")
    parser.add_argument("--serve-set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a value of every server's config, e.g. recovery.enabled=false")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    add_zenoh_arguments(parser, default_namespace="sim", without_flags="starts its own sim for each world (embedded)")


def served(name: str) -> Any:
    """The served policy ``--bundle`` names: the classical reference or a bundle (checked here)."""
    from trainer.evaluation.evaluate import bundle_config
    from trainer.evaluation.served_policy import Served, bundle_server

    if name == CLASSICAL:
        from benches.classical import launch

        return Served(CLASSICAL, TrainConfig(), launch)
    return Served(name, bundle_config(Path(name)), bundle_server(Path(name)), bundle=True)


def free_box(world: Any, roomy: bool) -> list[float]:
    """``[x_min, x_max, y_min, y_max]`` of the cells where the robot fits in ``world`` (with its
    margin, where pairs are drawn, when ``roomy``)."""
    from trainer.worlds.world_source import free_space_of

    space = free_space_of(world)
    rows, cols = np.nonzero(space.roomy if roomy else space.passable)
    corners = world.to_world(np.array([[cols.min(), rows.min()], [cols.max() + 1, rows.max() + 1]]) * world.resolution)
    (x0, y0), (x1, y1) = corners.min(axis=0), corners.max(axis=0)
    return [round(float(v), 3) for v in (x0, x1, y0, y1)]


def workspace_override(bundle: Path, world: Any) -> list[str]:
    """The servers' workspace on ``world``: the bundle's own where it holds every point a pair may
    be drawn at, else the free space where the robot fits (a bundle trained in one maze would
    refuse goals beyond it; a user serving it on a map of their own sets the same)."""
    from hddpg.manifest import Manifest

    own = Manifest.read(bundle).workspace
    x0, x1, y0, y1 = free_box(world, roomy=True)
    if own.contains(x0, y0) and own.contains(x1, y1):
        return []
    return [f"workspace={free_box(world, roomy=False)}"]


def check_worlds(worlds: list[str]) -> None:
    """Every world loads (a ConfigError naming the one that does not)."""
    from trainer.worlds.world_source import named_world

    for w in worlds:
        try:
            named_world(w)
        except (HddpgError, OSError, ValueError) as err:
            raise ConfigError(f"--worlds {w}: {err}") from None


def run(args: argparse.Namespace) -> int:
    """Run ``hddpg bench worlds``."""
    from tqdm import tqdm

    from trainer.evaluation.evaluate import evaluate
    from trainer.evaluation.nav_metrics import emit_with_table
    from trainer.worlds.world_source import named_world

    if args.pairs < 1:
        raise ConfigError(f"--pairs must be a positive number of start/goal pairs, got {args.pairs}")
    if (args.connect or args.listen) and len(args.worlds) != 1:
        raise ConfigError("with --connect or --listen the sim is the one you started: --worlds names its one world")
    check_worlds(args.worlds)
    policies = [served(name) for name in args.bundle]
    started = time.perf_counter()
    rows: list[dict[str, Any]] = []
    results: dict[str, dict[str, Any]] = {}
    with tqdm(total=len(args.worlds) * len(policies) * args.pairs, disable=args.quiet, unit="pair",
              desc="worlds", dynamic_ncols=True) as bar:
        for world in args.worlds:
            for policy in policies:
                bar.set_description(f"{world} {policy.name}")
                own_workspace = not policy.bundle or any(kv.startswith("workspace=") for kv in args.serve_set)
                serve_set = [*([] if own_workspace else workspace_override(Path(policy.name), named_world(world))),
                             *args.serve_set]
                result = evaluate(served=policy, pairs=args.pairs, seed=args.seed, world=world,
                                  max_steps=args.max_steps, connect=args.connect, listen=args.listen,
                                  namespace=args.namespace, serve_set=serve_set, progress=bar)
                (metrics,) = result.pop("worlds").values()
                rows.append({"world": world, "policy": policy.name, **metrics})
                results.setdefault(world, {})[policy.name] = result
    out = {"pairs": args.pairs, "seed": args.seed, "policies": [p.name for p in policies], "worlds": results,
           "rows": rows, "wall_s": round(time.perf_counter() - started, 1)}
    emit_with_table(out, args.json, rows)
    return 0

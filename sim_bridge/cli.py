"""Serve the MuJoCo simulator over Zenoh in a maze, a map or a generated world, or draw or check it.

By default: maze `paper`, scenario 1 (a world without scenarios: goals drawn by each reset), lockstep mode, namespace `sim`, listening on
tcp/127.0.0.1:7447 as a peer with multicast scouting off; the episode is already reset to the
scenario's start when the bridge comes up. Ctrl-C or SIGTERM closes Zenoh cleanly.

examples:
  hddpg sim                                     # one env, lockstep, keys sim/scan, sim/odom ...
  hddpg sim --mode realtime --speed 10          # ten times faster than real time
  hddpg sim --envs 4                            # four envs: sim/0/... sim/3/...
  hddpg sim --maze paper --check                # the generic checks, and SPEC section 2's for paper
  hddpg sim --maze paper --show maze.png        # draw the maze and the lidar at the start
  hddpg sim --map my_map.yaml --start 1,2,0     # a map_server map (YAML + PGM/PNG)
  hddpg sim --world my_world.yaml --check       # a world file: a map, its start and targets
  hddpg sim --world random:7:rooms --show w.png # a generated world (kinds: maze, rooms, hall, warehouse)
  hddpg sim --fit-realism tests/data/real_tb3/* --plots docs --json   # fit the realism model to bags
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from pathlib import Path

from hddpg import config as cfgmod
from hddpg import keys
from hddpg.jsonout import emit
from hddpg.world import World
from hddpg.zenoh_link import add_zenoh_arguments, config_from_args, open_session
from sim_bridge.config import SimConfig
from sim_bridge.maze_checks import paper_constraints
from sim_bridge.render import draw_maze

log = logging.getLogger("sim_bridge")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of ``hddpg sim``."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--maze", default="paper", help="maze name or file (default: paper)")
    where.add_argument("--map", metavar="YAML", help="a ROS map_server map (YAML naming a PGM or PNG image)")
    where.add_argument("--world", metavar="FILE|random:SEED[:KIND]",
                       help="a world file (a map with its start and targets), or a generated world "
                            "(KIND: maze, rooms, hall, warehouse; default: drawn from the seed)")
    parser.add_argument("--start", metavar="X,Y,YAW",
                        help="start pose (default: the world's; a map without one: drawn from its free space)")
    parser.add_argument("--unknown", choices=("wall", "free"), default=None,
                        help="what a map's unknown cells are (default: wall, or the world file's 'unknown')")
    parser.add_argument("--scenario", type=int, default=1,
                        help="scenario of the world (default: 1; a world without scenarios draws goals)")
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                        help="lockstep: one control period per cmd_vel (training); realtime: "
                             "wall-clock rate (default: lockstep)")
    parser.add_argument("--speed", type=float, default=1.0,
                        help="realtime mode: simulated seconds per wall second (default: 1)")
    parser.add_argument("--envs", type=int, default=1,
                        help="environments in this process; more than one get namespaces NS/0 .. NS/N-1")
    parser.add_argument("--seed", type=int, default=None, help="default seed of resets without one")
    parser.add_argument("--command-timeout", type=float, default=0.5,
                        help="realtime mode: a command older than this (sim seconds) counts as zero")
    parser.add_argument("--config", action="append", default=[], metavar="FILE",
                        help="YAML config of the simulator (repeatable; see sim_bridge/configs/default.yaml)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override one config value, e.g. --set lidar.noise_std=0.01")
    parser.add_argument("--show", metavar="PNG", help="draw the world with the lidar at the start, then exit")
    parser.add_argument("--check", action="store_true",
                        help="check the world (room for the robot at the start and the targets, targets "
                             "reachable, narrow passages; SPEC section 2 for the maze paper), then exit")
    parser.add_argument("--export-mjcf", metavar="DIR", help="write scene.xml and the robot MJCF, then exit")
    parser.add_argument("--no-visuals", action="store_true",
                        help="publish no tf, tf_static, map nor sim/goal (for RViz and Foxglove; on by default)")
    parser.add_argument("--fit-realism", nargs="+", metavar="BAG",
                        help="fit the realism model to real recordings (rosbag2 folders or MCAP), print the "
                             "numbers, then exit")
    parser.add_argument("--plots", type=Path, metavar="DIR",
                        help="with --fit-realism: draw command vs response and the beam-count histogram here")
    parser.add_argument("--force", action="store_true", help="with --plots: replace existing plots")
    parser.add_argument("--json", action="store_true", help="machine-readable output")
    parser.add_argument("--exit-with-parent", action="store_true",
                        help="stop when the process that started this one exits (for embedded bridges)")
    add_zenoh_arguments(parser, default_namespace="sim", serves=True)


def run(args: argparse.Namespace) -> int:
    """Run ``hddpg sim``."""
    from sim_bridge.worlds import parse_pose, sim_world

    if args.fit_realism:
        from sim_bridge.realism_fit import fit_and_plot

        emit(fit_and_plot(args.fit_realism, args.plots, force=args.force), args.json)
        return 0
    sim_config = cfgmod.load(SimConfig, args.config, args.set)
    try:
        start = parse_pose(args.start) if args.start else None
    except ValueError as err:
        print(f"hddpg sim: error: --start: {err}", file=sys.stderr)
        return 2
    world = sim_world(maze=args.maze, map_file=args.map, world=args.world, start=start, seed=args.seed,
                      thickness=sim_config.walls.thickness,
                      unknown_is_wall=None if args.unknown is None else args.unknown == "wall")
    if not world.scenarios:
        args.scenario = None
    if args.check or args.show:
        status = _check(world, args.json, args.show is None) if args.check else 0
        return _show(world, sim_config, args) if args.show else status
    if args.export_mjcf:
        from sim_bridge.model import export_mjcf

        path = export_mjcf(world, sim_config, args.export_mjcf)
        emit({"scene": str(path)}, args.json)
        return 0
    return _serve(world, sim_config, args)


def _check(world: World, as_json: bool, last: bool) -> int:
    """Print the world's checks (``last``: JSON as the only output); 0 when all hold."""
    from sim_bridge.world_checks import world_checks

    checks, passages = world_checks(world)
    if world.maze is not None and world.maze.name == "paper":
        checks += paper_constraints(world.maze)
    ok = all(c.ok for c in checks)
    if as_json:
        emit({"world": world.name, "maze": world.name, "ok": ok,
              "checks": [{"name": c.name, "ok": c.ok, "detail": c.detail} for c in checks],
              "narrow_passages": [[p.x, p.y, p.width] for p in passages]}, True)
    else:
        for c in checks:
            print(f"{'ok  ' if c.ok else 'FAIL'}  {c.name}: {c.detail}")
    if not last:
        sys.stdout.flush()
    return 0 if ok else 1


def _show(world: World, sim_config: object, args: argparse.Namespace) -> int:
    from sim_bridge.simulator import DRAW_GOAL, MazeSim

    sim = MazeSim(world, sim_config)  # type: ignore[arg-type]
    sim.reset(goal=world.scenario_goal(args.scenario) if args.scenario is not None else DRAW_GOAL, seed=args.seed)
    r = sim.observe()
    kind = "maze" if world.maze is not None else "world"
    path = draw_maze(world, args.show, pose=(r.pose.x, r.pose.y, r.pose.yaw), ranges=r.ranges,
                     range_max=sim.config.lidar.range_max,
                     title=f"{kind} '{world.name}': start, targets and the lidar at the start")
    emit({"picture": str(path)}, args.json)
    return 0


def _watch_parent(stop: threading.Event) -> None:
    """Set ``stop`` once the parent process is gone (its child is re-parented)."""
    import os

    parent = os.getppid()

    def watch() -> None:
        while not stop.wait(0.5):
            if os.getppid() != parent:
                log.warning("parent process %d exited; stopping", parent)
                stop.set()

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _serve(world: World, sim_config: object, args: argparse.Namespace) -> int:
    from sim_bridge.bridge import SimBridge

    if args.envs < 1:
        print("hddpg sim: error: --envs must be >= 1", file=sys.stderr)
        return 2
    namespaces = keys.env_namespaces(args.namespace, args.envs)
    conf = config_from_args(args)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    if args.exit_with_parent:
        _watch_parent(stop)
    session = open_session(conf)
    try:
        bridge = SimBridge(session, world, sim_config, namespaces=namespaces, mode=args.mode,  # type: ignore[arg-type]
                           speed=args.speed, scenario=args.scenario, seed=args.seed,
                           command_timeout=args.command_timeout, visuals=not args.no_visuals)

        def ready() -> None:
            info = {"event": "ready", "maze": world.name, "namespaces": namespaces,
                    "mode": args.mode, "speed": args.speed, "scenario": args.scenario,
                    "listen": args.listen, "connect": args.connect}
            if args.json:
                emit(info, True)
            else:
                log.info("ready: world %s, %d env(s) %s, %s mode, scenario %s",
                         info["maze"], len(namespaces), ", ".join(namespaces), args.mode, args.scenario)
            sys.stdout.flush()

        try:
            bridge.run(stop, ready=ready)
        finally:
            bridge.close()
    finally:
        session.close()
    log.info("stopped")
    return 0

"""Simulator speed: physics alone, full environment steps in process, and lockstep over Zenoh.

All figures come from one run on this machine. ``env_steps_per_s_zenoh`` drives a bridge in a
second process over loopback (cmd_vel out, scan and odom back); with ``--envs N`` (default 8)
the bridge serves N environments and the driver keeps each one busy: an environment's next
command leaves as soon as its previous step arrived. ``env_steps_per_s_zenoh_1env`` is the same
with a single environment, bound by the loopback round trip.

On a 2-core machine the rates drift by 10-20 % from second to second (CPU frequency, the other
core's load), so the in-process and Zenoh measurements alternate over ``--rounds`` rounds and the
figures are the medians; ``zenoh_to_inproc_ratio`` is the median of the per-round ratios, with
their range beside it.

On a loaded machine that ratio measures the scheduler more than the bridge: the in-process loop
never sleeps, while each lockstep round trip wakes half a dozen threads of two processes, and each
wake-up waits its turn behind the other work. So the bench also reports CPU time per step, which
the load changes far less: ``inproc_cpu_us_per_step`` (the in-process loop's thread) and
``bridge_loop_cpu_us_per_step`` (the bridge's busiest thread, its loop), read from
``/proc/<pid>/task``; ``zenoh_cpu_ratio``, their ratio, bounds ``zenoh_to_inproc_ratio`` from
above: it is what the ratio comes to when the bridge's loop has a core and never waits for a
command, which an idle 2-core machine approaches (Linux only; else null).

With ``--map FILE`` (or ``--world``) it measures instead, in process and alternating round by round,
the paper maze and that world (resets toward its first scenario's target, or drawn goals), and
prints both medians and their ratio (``map_to_maze_ratio``); nothing runs over Zenoh.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from pathlib import Path
from typing import Any

from hddpg import config as cfgmod
from hddpg import keys
from hddpg.jsonout import emit
from hddpg.sim_link import SimLink
from hddpg.zenoh_link import make_config, open_session
from sim_bridge.config import SimConfig
from sim_bridge.maze import load_maze
from sim_bridge.process import BridgeProcess


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg bench sim``."""
    parser.add_argument("--steps", type=int, default=3000, help="environment steps per measurement")
    parser.add_argument("--rounds", type=int, default=5, help="alternating measurement rounds (median)")
    parser.add_argument("--envs", type=int, default=8, help="environments driven over Zenoh (default: 8)")
    parser.add_argument("--maze", default="paper", help="maze name or file")
    parser.add_argument("--map", metavar="YAML", help="compare a map_server map with the maze, in process")
    parser.add_argument("--world", metavar="FILE|random:SEED[:KIND]", help="compare a world with the maze, in process")
    parser.add_argument("--config", action="append", default=[], metavar="FILE",
                        help="YAML config of the simulator, e.g. sim_bridge/configs/realistic.yaml (repeatable)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override one sim config value")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _command(k: int) -> tuple[float, float]:
    """A deterministic wandering command sequence."""
    return 0.22, 0.9 * math.sin(0.05 * k)


def _drive(links: list, steps: int) -> int:
    """Drive ``links`` in lockstep for about ``steps`` steps in all; each environment's next
    command leaves as soon as its previous step has arrived. Returns the steps done."""
    for link in links:
        link.reset({})
    counts = [0] * len(links)
    per_env = max(1, steps // len(links))
    for i, link in enumerate(links):
        link.send(*_command(0))
    while min(counts) < per_env:
        for i, link in enumerate(links):
            if counts[i] >= per_env:
                continue
            msg = link.receive()
            counts[i] += 1
            if msg.event:
                link.reset({})
            if counts[i] < per_env:
                link.send(*_command(counts[i]))
    return sum(counts)


def _thread_cpu(pid: int) -> dict[str, float]:
    """CPU seconds of each thread of process ``pid`` so far (``/proc/<pid>/task/<tid>/stat``);
    empty where /proc is not there."""
    tick = os.sysconf("SC_CLK_TCK")
    seconds = {}
    for stat in Path(f"/proc/{pid}/task").glob("*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # the thread ended meanwhile
            continue
        seconds[stat.parent.name] = (int(fields[11]) + int(fields[12])) / tick  # utime + stime
    return seconds


def _busiest_thread(before: dict[str, float], after: dict[str, float]) -> float:
    """CPU seconds the busiest thread spent between two :func:`_thread_cpu` readings."""
    return max((t - before.get(tid, 0.0) for tid, t in after.items()), default=math.nan)


def _inproc_rate(sim: Any, goal: Any, steps: int) -> tuple[float, int]:
    """Full environment steps per second in process (lidar included), and the resets done."""
    sim.reset(goal=goal, seed=0)
    resets = 0
    t0 = time.perf_counter()
    for k in range(steps):
        if sim.step(*_command(k)).event:
            resets += 1
            sim.reset(goal=goal, seed=resets)
    return steps / (time.perf_counter() - t0), resets


def run(args: argparse.Namespace) -> int:
    """Measure and print the figures."""
    import mujoco

    from sim_bridge.simulator import MazeSim

    maze = load_maze(args.maze)
    sim = MazeSim(maze, cfgmod.load(SimConfig, args.config, args.set))
    goal = maze.scenario_goal(1)
    if args.map or args.world:
        emit(_compare_world(args, sim, goal), args.json)
        return 0

    sim.set_command(0.22, 0.3)
    n_phys = args.steps * sim.steps_per_control
    t0 = time.perf_counter()
    mujoco.mj_step(sim.model, sim.data, n_phys)
    physics = n_phys / (time.perf_counter() - t0)

    sim_args = (*(a for f in args.config for a in ("--config", f)), *(a for o in args.set for a in ("--set", o)))
    bridge = BridgeProcess(envs=args.envs, maze=args.maze, extra_args=sim_args).start()
    assert bridge.proc is not None
    session = open_session(make_config(connect=[bridge.endpoint]))
    inproc, zenoh_rates, ratios, resets = [], [], [], 0
    inproc_cpu, loop_cpu = [], []
    try:
        links = [SimLink(session, ns) for ns in keys.env_namespaces("sim", args.envs)]
        _drive(links, 50)  # warm-up: connections, caches
        for _ in range(args.rounds):
            c0 = time.thread_time()
            rate, n_resets = _inproc_rate(sim, goal, args.steps)
            inproc_cpu.append((time.thread_time() - c0) / args.steps)
            resets += n_resets
            threads = _thread_cpu(bridge.proc.pid)
            t0 = time.perf_counter()
            done = _drive(links, args.steps)
            zenoh_rate = done / (time.perf_counter() - t0)
            loop_cpu.append(_busiest_thread(threads, _thread_cpu(bridge.proc.pid)) / done)
            inproc.append(rate)
            zenoh_rates.append(zenoh_rate)
            ratios.append(zenoh_rate / rate)
        t0 = time.perf_counter()
        single = _drive(links[:1], args.steps // 2)
        zenoh_single = single / (time.perf_counter() - t0)
        for link in links:
            link.close()
    finally:
        session.close()
        bridge.stop()
    cpu_ratios = [c / b for c, b in zip(inproc_cpu, loop_cpu) if b > 0]  # NaN (no /proc) is not > 0
    result = {
        "physics_steps_per_s": round(physics),
        "env_steps_per_s_inproc": round(statistics.median(inproc)),
        "env_steps_per_s_zenoh": round(statistics.median(zenoh_rates)),
        "zenoh_to_inproc_ratio": round(statistics.median(ratios), 3),
        "zenoh_to_inproc_ratio_range": [round(min(ratios), 3), round(max(ratios), 3)],
        "inproc_cpu_us_per_step": round(1e6 * statistics.median(inproc_cpu)),
        "bridge_loop_cpu_us_per_step": _rounded(1e6 * statistics.median(loop_cpu)),
        "zenoh_cpu_ratio": round(statistics.median(cpu_ratios), 3) if cpu_ratios else None,
        "realtime_factor_inproc": round(statistics.median(inproc) * sim.config.physics.control_period),
        "envs_over_zenoh": args.envs,
        "env_steps_per_s_zenoh_1env": round(zenoh_single),
        "steps": args.steps,
        "rounds": args.rounds,
        "physics_timestep_s": sim.model.opt.timestep,
        "control_period_s": sim.config.physics.control_period,
        "resets_inproc": resets,
        "sim_config": list(args.config), "sim_set": list(args.set),
    }
    emit(result, args.json)
    return 0


def _rounded(value: float) -> int | None:
    """``value`` rounded, or None where it could not be measured (NaN: no /proc)."""
    return None if math.isnan(value) else round(value)


def _compare_world(args: argparse.Namespace, maze_sim: Any, maze_goal: tuple[float, float]) -> dict[str, Any]:
    """In-process env steps/s of the maze and of the world of ``--map``/``--world``, alternating."""
    from sim_bridge.simulator import DRAW_GOAL, MazeSim
    from sim_bridge.worlds import sim_world

    t0 = time.perf_counter()
    world = sim_world(map_file=args.map, world=args.world, thickness=maze_sim.config.walls.thickness)
    sim = MazeSim(world, maze_sim.config)
    load_s = time.perf_counter() - t0
    goal = world.scenario_goal(min(world.scenarios)) if world.scenarios else DRAW_GOAL
    maze_rates, world_rates, ratios = [], [], []
    for _ in range(args.rounds):
        maze_rates.append(_inproc_rate(maze_sim, maze_goal, args.steps)[0])
        world_rates.append(_inproc_rate(sim, goal, args.steps)[0])
        ratios.append(world_rates[-1] / maze_rates[-1])
    return {
        "world": world.name, "world_source": world.source, "grid": [world.cols, world.rows],
        "resolution": world.resolution, "load_s": round(load_s, 3),
        "env_steps_per_s_inproc_maze": round(statistics.median(maze_rates)),
        "env_steps_per_s_inproc_map": round(statistics.median(world_rates)),
        "map_to_maze_ratio": round(statistics.median(ratios), 3),
        "map_to_maze_ratio_range": [round(min(ratios), 3), round(max(ratios), 3)],
        "steps": args.steps, "rounds": args.rounds, "maze": args.maze,
        "sim_config": list(args.config), "sim_set": list(args.set),
    }

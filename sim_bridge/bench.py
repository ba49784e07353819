"""Simulator speed: physics alone, full environment steps in process, and lockstep over Zenoh.

All figures come from one run on this machine. ``env_steps_per_s_zenoh`` drives a bridge in a
second process over loopback (cmd_vel out, scan and odom back); with ``--envs N`` (default 4)
the bridge serves N environments and the driver keeps each one busy: an environment's next
command leaves as soon as its previous step arrived. ``env_steps_per_s_zenoh_1env`` is the same
with a single environment, bound by the loopback round trip.
"""

from __future__ import annotations

import argparse
import math
import time

from hddpg.jsonout import emit


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg bench sim``."""
    parser.add_argument("--steps", type=int, default=3000, help="environment steps per measurement")
    parser.add_argument("--envs", type=int, default=4, help="environments driven over Zenoh (default: 4)")
    parser.add_argument("--maze", default="paper", help="maze name or file")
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


def run(args: argparse.Namespace) -> int:
    """Measure and print the figures."""
    import mujoco

    from hddpg import keys
    from hddpg.sim_link import SimLink
    from hddpg.zenoh_link import make_config, open_session
    from sim_bridge.maze import load_maze
    from sim_bridge.process import BridgeProcess
    from sim_bridge.simulator import MazeSim

    maze = load_maze(args.maze)
    sim = MazeSim(maze)
    goal = maze.scenario_goal(1)

    sim.set_command(0.22, 0.3)
    n_phys = args.steps * sim.steps_per_control
    t0 = time.perf_counter()
    mujoco.mj_step(sim.model, sim.data, n_phys)
    physics = n_phys / (time.perf_counter() - t0)

    sim.reset(goal=goal)
    resets = 0
    t0 = time.perf_counter()
    for k in range(args.steps):
        if sim.step(*_command(k)).event:
            sim.reset(goal=goal)
            resets += 1
    inproc = args.steps / (time.perf_counter() - t0)

    bridge = BridgeProcess(envs=args.envs, maze=args.maze).start()
    session = open_session(make_config(connect=[bridge.endpoint]))
    try:
        links = [SimLink(session, ns) for ns in keys.env_namespaces("sim", args.envs)]
        _drive(links, 50)  # warm-up: connections, caches
        t0 = time.perf_counter()
        done = _drive(links, args.steps)
        zenoh_rate = done / (time.perf_counter() - t0)
        t0 = time.perf_counter()
        single = _drive(links[:1], args.steps // 2)
        zenoh_single = single / (time.perf_counter() - t0)
        for link in links:
            link.close()
    finally:
        session.close()
        bridge.stop()
    result = {
        "physics_steps_per_s": round(physics),
        "env_steps_per_s_inproc": round(inproc),
        "env_steps_per_s_zenoh": round(zenoh_rate),
        "zenoh_to_inproc_ratio": round(zenoh_rate / inproc, 3),
        "realtime_factor_inproc": round(inproc * sim.config.physics.control_period),
        "envs_over_zenoh": args.envs,
        "env_steps_per_s_zenoh_1env": round(zenoh_single),
        "steps": args.steps,
        "physics_timestep_s": sim.model.opt.timestep,
        "control_period_s": sim.config.physics.control_period,
        "resets_inproc": resets,
    }
    emit(result, args.json)
    return 0

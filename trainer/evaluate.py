"""Deterministic evaluation of a checkpoint against the sim (SPEC section 3, "Metrics").

No exploration noise; each episode starts at the maze start jittered by up to 0.1 m with a yaw
drawn in [-pi/4, pi/4] (seeded, so two evaluations with the same seed see the same starts).
Reports ``eval_sr``, ``as`` (the flat score), episode and path lengths, collisions, time-outs.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from hddpg.config import from_dict
from trainer.bridges import Bridges
from trainer.checkpoint import load_checkpoint
from trainer.config import TrainConfig
from trainer.env import COLLISION, GOAL, TIMEOUT
from trainer.runner import make_agent, make_envs


def load_agent(checkpoint: Path, n_envs: int) -> tuple[Any, TrainConfig]:
    """The agent and config stored in a checkpoint."""
    state = load_checkpoint(checkpoint)
    cfg = from_dict(TrainConfig, state["config"])
    agent = make_agent(cfg, n_envs, cfg.run.seed, state["workspace"])
    agent.load_state_dict(state["agent"])
    return agent, cfg


def evaluate(checkpoint: Path, *, episodes: int | None = None, seed: int | None = None,
             envs: int = 1, connect: list[str] | None = None, listen: list[str] | None = None,
             scenario: int | None = None, quiet: bool = False) -> dict[str, Any]:
    """Run the checkpoint's deterministic policy for ``episodes`` episodes; the metrics (a
    progress bar on stderr unless ``quiet``)."""
    agent, cfg = load_agent(checkpoint, envs)
    if scenario is not None:
        cfg.run.scenario = scenario
    ec = cfg.eval
    episodes = episodes or ec.episodes
    seed = ec.seed if seed is None else seed
    bridges = Bridges(cfg, n_envs=envs, connect=connect or [], listen=listen or [])
    try:
        run_envs = make_envs(cfg, bridges.open(), jitter=(ec.jitter_xy, ec.jitter_yaw))
        with tqdm(total=episodes, disable=quiet, unit="ep", desc="evaluate", dynamic_ncols=True) as bar:
            records = _episodes(agent, run_envs, episodes, seed, bar)
    finally:
        bridges.close()
    return summarise(records, checkpoint=str(checkpoint), seed=seed, algo=cfg.run.algo,
                     scenario=cfg.run.scenario)


@torch.no_grad()
def _episodes(agent: Any, envs: list, episodes: int, seed: int, bar: tqdm) -> list[dict[str, Any]]:
    records: list[dict[str, Any]] = []
    frames: list[Any] = [None] * len(envs)
    stats: list[dict[str, Any]] = [{} for _ in envs]
    launched = 0
    while len(records) < episodes:
        for i, env in enumerate(envs):
            if frames[i] is None and launched < episodes:
                env.reset(seed=seed + launched)
                frames[i] = env.frame
                stats[i] = {"steps": 0, "score": 0.0, "path": 0.0, "seed": seed + launched}
                launched += 1
                agent.start_episode(i, frames[i])
        active = [i for i in range(len(envs)) if frames[i] is not None]
        actions = {i: agent.act(i, frames[i], explore=False) for i in active}
        for i in active:
            envs[i].send(actions[i])
        for i in active:
            _, reward, terminated, truncated, _info = envs[i].receive()
            nxt, s = envs[i].frame, stats[i]
            agent.observe(i, frames[i], actions[i], reward, nxt, terminated, store=False)
            s["steps"] += 1
            s["score"] += reward
            s["path"] += math.hypot(nxt.odom.x - frames[i].odom.x, nxt.odom.y - frames[i].odom.y)
            frames[i] = nxt
            if terminated or truncated:
                records.append({**s, "event": nxt.event})
                frames[i] = None
                bar.update(1)
                bar.set_postfix(SR=f"{sum(r['event'] == GOAL for r in records) / len(records):.0%}", refresh=False)
    return records[:episodes]


def summarise(records: list[dict[str, Any]], **extra: Any) -> dict[str, Any]:
    """Metrics of evaluation episodes."""
    n = len(records)
    success = [r for r in records if r["event"] == GOAL]
    return {
        **extra,
        "episodes": n,
        "eval_sr": len(success) / n,
        "as": float(np.mean([r["score"] for r in records])),
        "mean_episode_length": float(np.mean([r["steps"] for r in records])),
        "mean_success_length": float(np.mean([r["steps"] for r in success])) if success else None,
        "mean_path_length": float(np.mean([r["path"] for r in success])) if success else None,
        "collisions": sum(r["event"] == COLLISION for r in records),
        "timeouts": sum(r["event"] == TIMEOUT for r in records),
    }

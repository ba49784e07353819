"""The training loop: collect from N environments in lockstep, learn while they step, log every
episode, checkpoint atomically, resume after a kill. SIGINT or SIGTERM stops the loop between two
steps and writes the checkpoint (:mod:`trainer.runtime.interrupt`).

One tick: every environment's action is computed and sent; the agent learns (the updates the
new steps pay for) while the bridges simulate; then every environment's step is received and
stored. So simulation and transport overlap with learning instead of adding to it.
"""

from __future__ import annotations

import json
import logging
import random
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from hddpg.config import to_dict
from hddpg.sim_link import LinkError, LinkTimeout
from trainer.algos.agent import Agent, make_agent
from trainer.algos.hddpg import HDDPGAgent
from trainer.config import TrainConfig
from trainer.evaluation.periodic_eval import PeriodicEvaluation
from trainer.learning.compute import thread_count
from trainer.runtime.board import TrainingBoard
from trainer.runtime.bridges import BridgeLost, Bridges
from trainer.runtime.checkpoint import CHECKPOINT, EPISODES, EpisodeLog, load_checkpoint, restore, save_atomic
from trainer.runtime.collect import Collector, Episode
from trainer.runtime.env import COLLISION, GOAL, TIMEOUT, Frame, MazeNavEnv
from trainer.runtime.environments import make_env, make_envs
from trainer.runtime.interrupt import StopRequest
from trainer.training.map_pretrain import measure_pretraining, pretrain_on_map
from trainer.training.warm_start import low_from_bundle, warm_start
from trainer.worlds.anywhere_draw import anywhere_draw
from trainer.worlds.curriculum import Curriculum
from trainer.worlds.episode_draw import MazeDraw
from trainer.worlds.world_draw import WorldDraw
from trainer.worlds.world_schedule import WorldsDraw

log = logging.getLogger("trainer")


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


@dataclass
class Progress:
    """Counters a checkpoint carries."""

    episodes: int = 0
    successes: int = 0
    collisions: int = 0
    timeouts: int = 0
    score_sum: float = 0.0
    steps: int = 0
    wall: float = 0.0
    aborted: int = 0
    time_learn: float = 0.0
    """Seconds inside the agent's updates."""
    time_wait: float = 0.0
    """Seconds waiting for the bridges' steps (simulation and transport not hidden by learning)."""
    time_agent: float = 0.0
    """Seconds choosing actions, building observations and storing transitions."""
    learn_from_step: int = -1
    learn_from_wall: float = 0.0
    curriculum: dict[str, Any] | None = None
    """The curriculum's state (``run.anywhere_grow``)."""
    map_pretrained: bool = False
    """Whether ``hierarchy.map_pretrain`` has run to its end."""
    evaluated_at: int = 0
    """Training episodes at the last periodic evaluation (``run.eval_every``)."""
    best_eval: dict[str, Any] | None = None
    """The best periodic evaluation so far (kept as ``best.pt``)."""


def make_curriculum(cfg: TrainConfig) -> Curriculum | None:
    """The curriculum ``run.anywhere_grow`` asks for (None: no growing bound)."""
    draw = anywhere_draw(cfg)
    if draw is None or not cfg.run.anywhere_grow or not draw.bound:
        return None
    return Curriculum(draw, threshold=cfg.run.anywhere_grow, window=cfg.run.anywhere_window)


def train_trial(cfg: TrainConfig, out: Path, trial: int, *, resume: bool, connect: list[str],
                listen: list[str], quiet: bool = False) -> dict[str, Any]:
    """Train one trial into ``out``; returns its summary."""
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(thread_count(cfg.run.torch_threads))
    seed = cfg.run.seed + trial
    seed_everything(seed)
    n = cfg.run.envs
    bridges = Bridges(cfg, n_envs=n, connect=connect, listen=listen, log_dir=out)
    ckpt_path = out / CHECKPOINT
    try:
        with StopRequest() as stop:
            links = bridges.open()
            agent = make_agent(cfg, n, seed, bridges.maze["workspace"])
            if cfg.run.init_from and not (resume and ckpt_path.exists()):
                warm_start(agent, Path(cfg.run.init_from), cfg.run.init_levels)
                log.info("trial %d: networks (%s) from %s", trial, cfg.run.init_levels, cfg.run.init_from)
            if cfg.run.init_low_bundle and not (resume and ckpt_path.exists()):
                low_from_bundle(agent, Path(cfg.run.init_low_bundle))
                log.info("trial %d: low actor from the bundle %s", trial, cfg.run.init_low_bundle)
            progress = _resume(agent, ckpt_path, trial) if resume else Progress()
            if isinstance(agent, HDDPGAgent) and cfg.hierarchy.map_pretrain and not progress.map_pretrained:
                seconds, progress.map_pretrained = pretrain_on_map(agent, stop, quiet=quiet)
                progress.wall += seconds
                progress.time_learn += seconds
                if progress.map_pretrained and cfg.hierarchy.map_view and cfg.run.eval_worlds:
                    measure_pretraining(agent, out)
            curriculum = make_curriculum(cfg)
            if curriculum is not None:
                curriculum.load(progress.curriculum)
            draw = curriculum.draw if curriculum is not None else anywhere_draw(cfg)
            if isinstance(draw, WorldsDraw):
                draw.draws = progress.episodes  # the schedule's stint, where the trial left it
            envs = make_envs(cfg, links, jitter=(cfg.run.start_jitter_xy, cfg.run.start_jitter_yaw),
                             max_steps=cfg.run.max_steps, draw=draw)
            episode_log = EpisodeLog(out / EPISODES, keep=progress.episodes if resume else None)
            board = TrainingBoard(out, every=cfg.run.tensorboard_every, hierarchical="high" in agent.policies())
            try:
                evaluation = PeriodicEvaluation(cfg, out, progress.best_eval) if cfg.run.eval_every else None
                _loop(cfg, agent, envs, bridges, progress, episode_log, ckpt_path, seed, trial, quiet, stop, board,
                      curriculum, evaluation, draw)
            finally:
                episode_log.close()
                board.close()
        if stop.signal:
            log.warning("trial %d stopped by %s: checkpoint %s (episode %d, %d steps); continue with: "
                        "hddpg train --resume %s", trial, stop.signal, ckpt_path, progress.episodes,
                        progress.steps, out.parent)
            raise KeyboardInterrupt
        summary = {
            "trial": trial, "seed": seed, "algo": cfg.run.algo, "scenario": cfg.run.scenario,
            "episodes": progress.episodes, "train_sr": progress.successes / max(progress.episodes, 1),
            "as": progress.score_sum / max(progress.episodes, 1), "steps": progress.steps,
            "collisions": progress.collisions, "timeouts": progress.timeouts,
            "wall_time_s": round(progress.wall, 1), "aborted_episodes": progress.aborted,
            "bridge_restarts": bridges.restarts, "updates": agent.updates,
            "steps_per_s": round(progress.steps / max(progress.wall, 1e-9), 1),
            "learning_steps_per_s": _learning_rate(progress, agent.compile_seconds()),
            "compile_s": round(agent.compile_seconds(), 1),
            "time_shares": {k: round(v / max(progress.wall, 1e-9), 3) for k, v in
                            (("learning", progress.time_learn), ("waiting_for_bridges", progress.time_wait),
                             ("agent", progress.time_agent))},
            "checkpoint": str(ckpt_path),
            "bridge": bridges.stats(),
        }
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        return summary
    finally:
        bridges.close()


def _resume(agent: Agent, ckpt_path: Path, trial: int) -> Progress:
    """Load a trial's checkpoint into ``agent`` and the random generators; its counters (none
    without a checkpoint: the trial starts over, and says so)."""
    if not ckpt_path.exists():
        log.warning("trial %d: no checkpoint at %s; starting it from episode 0", trial, ckpt_path)
        return Progress()
    state = load_checkpoint(ckpt_path)
    restore(agent, state["agent"], ckpt_path)
    random.setstate(state["random"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])
    progress = Progress(**state["progress"])
    log.info("trial %d: resumed from %s: episode %d, %d steps", trial, ckpt_path, progress.episodes, progress.steps)
    return progress


def _learning_rate(p: Progress, compile_s: float = 0.0) -> float | None:
    """Steps per second since learning started, without the one-off compilation of fused updates
    (reported beside it as ``compile_s``; None if learning never started)."""
    if p.learn_from_step < 0 or p.wall - compile_s <= p.learn_from_wall:
        return None
    return round((p.steps - p.learn_from_step) / (p.wall - compile_s - p.learn_from_wall), 1)


def _save(agent: Agent, progress: Progress, cfg: TrainConfig, path: Path, trial: int,
          maze: dict[str, Any]) -> None:
    save_atomic({"agent": agent.state_dict(), "progress": progress.__dict__, "config": to_dict(cfg),
                 "trial": trial, "random": random.getstate(), "numpy": np.random.get_state(),
                 "torch": torch.get_rng_state(), "algo": cfg.run.algo,
                 "workspace": getattr(agent, "workspace_bounds", maze["workspace"]), "maze": maze["name"],
                 "goal": list(cfg.run.goal) or maze["scenarios"][str(cfg.run.scenario)]["goal"]}, path)


def _loop(cfg: TrainConfig, agent: Agent, envs: list[MazeNavEnv | None], bridges: Bridges,
          progress: Progress, episode_log: EpisodeLog, ckpt_path: Path, seed: int, trial: int,
          quiet: bool, stop: StopRequest, board: TrainingBoard, curriculum: Curriculum | None = None,
          evaluation: PeriodicEvaluation | None = None, draw: MazeDraw | WorldDraw | WorldsDraw | None = None) -> None:
    """Collect and learn until the trial's episodes are done, its step budget is spent or a stop
    is requested; then write the checkpoint. The collection tick is :mod:`trainer.runtime.collect`'s;
    this loop supervises the bridges around it (discovery, faults) and books the episodes."""
    jitter = (cfg.run.start_jitter_xy, cfg.run.start_jitter_yaw)
    collector = Collector(envs)
    started = time.monotonic() - progress.wall
    t_started = time.perf_counter() - progress.wall
    bar = tqdm(total=cfg.run.episodes, initial=progress.episodes, disable=quiet, unit="ep",
               desc=f"{cfg.run.algo} s{cfg.run.scenario} trial {trial}", dynamic_ncols=True)
    launched = progress.episodes

    def learn(n_active: int) -> dict[str, float]:
        asked = time.perf_counter() - t_started  # before the first update (and its compiling)
        learned = agent.learn(n_active)
        if learned and progress.learn_from_step < 0:
            progress.learn_from_step, progress.learn_from_wall = progress.steps, asked
        board.learned(learned, agent.updates, progress.steps)
        return learned

    def abandon(slot: int) -> int:
        """Forget a slot whose bridge went away; 1 if an episode was running there (not counted)."""
        collector.envs[slot] = None
        running = collector.abandon(slot)
        progress.aborted += running
        return int(running)

    def reset_failed(slot: int, err: LinkError) -> None:
        """A reset the bridge did not answer: a fault, or in discovery mode a bridge to drop."""
        if not bridges.discover:
            raise LinkTimeout(str(err)) from err
        bridges.drop(slot, str(err))
        collector.envs[slot] = None

    def observe(i: int, frame: Frame, action: Any, reward: float, nxt: Frame, terminal: bool) -> float:
        progress.steps += 1
        return agent.observe(i, frame, action, reward, nxt, terminal)

    def finished(i: int, episode: Episode) -> None:
        env = collector.envs[i]
        extra = env.episode_record
        if curriculum is not None:
            extra[f"max_{curriculum.draw.unit}"] = curriculum.bound
            if curriculum.book(episode.event == GOAL):
                log.info("curriculum: goals now up to %s %s away", curriculum.bound or "any number of",
                         "cell moves" if curriculum.draw.unit == "cells" else "metres")
            progress.curriculum = curriculum.state()
        record = _finish(agent, i, episode, progress, episode_log, started, env.link.namespace, extra)
        board.episode(record, agent.sigma(), average_score=progress.score_sum / progress.episodes)
        bar.update(1)
        bar.set_postfix(_postfix(agent, progress), refresh=False)
        if progress.episodes % cfg.run.checkpoint_every == 0:
            progress.wall = time.monotonic() - started
            _save(agent, progress, cfg, ckpt_path, trial, bridges.maze)

    def evaluate() -> None:
        """The periodic evaluation, once the running episodes have finished."""
        assert evaluation is not None
        progress.wall = time.monotonic() - started
        result = evaluation.run(agent, bridges.slots, progress.episodes, progress.steps,
                                lambda path: _save(agent, progress, cfg, path, trial, bridges.maze))
        progress.evaluated_at, progress.best_eval = progress.episodes, evaluation.best
        board.evaluation(result)
        bar.write(f"evaluation at episode {progress.episodes}: eval_sr {result['eval_sr']:.2f} over "
                  f"{result['episodes']} ({result['task']}); best at episode {result['best']}")

    try:
        while progress.episodes < cfg.run.episodes and not stop.signal:
            filled, emptied = bridges.sync()
            for i in emptied:
                launched -= abandon(i)
            for i in filled:
                collector.envs[i] = make_env(cfg, bridges.slots[i], jitter=jitter, max_steps=cfg.run.max_steps,
                                             draw=draw)
            pausing = evaluation is not None and evaluation.due(progress.episodes, progress.evaluated_at)
            try:
                launched = collector.fill(launched, launched if pausing else cfg.run.episodes,
                                          lambda k: seed * 100_003 + k, agent.start_episode, reset_failed)
                if not collector.active():
                    if pausing:
                        evaluate()
                    else:
                        _wait_for_bridges(bridges)
                    continue
                tick = collector.tick(agent.act, between=learn, tolerate_faults=bridges.discover)
                for i, err in tick.failed:
                    bridges.drop(i, str(err))
                    launched -= abandon(i)
                progress.time_agent += tick.seconds_acting
                progress.time_learn += tick.seconds_between
                progress.time_wait += tick.seconds_waiting
            except LinkTimeout as err:
                bridges.recover(str(err))
                dropped = collector.abandon_all()
                progress.aborted += dropped
                launched -= dropped
                continue
            t4 = time.perf_counter()

            collector.book(tick, observe, finished)
            progress.time_agent += time.perf_counter() - t4
            if cfg.run.step_budget and progress.steps >= cfg.run.step_budget:
                break
        if (evaluation is not None and not stop.signal and not collector.active()
                and evaluation.due(progress.episodes, progress.evaluated_at)):
            evaluate()  # the one due at the trial's last episode
        if stop.signal:
            progress.aborted += len(collector.active())  # running episodes are not resumed
        progress.wall = time.monotonic() - started
        _save(agent, progress, cfg, ckpt_path, trial, bridges.maze)
    finally:
        bar.close()


def _wait_for_bridges(bridges: Bridges) -> None:
    """Discovery mode with every slot empty: wait for a bridge, at most the fault timeout."""
    deadline = time.monotonic() + bridges.cfg.bridge.fault_timeout
    log.warning("no sim bridge left; waiting up to %.0f s for one to announce itself",
                bridges.cfg.bridge.fault_timeout)
    while time.monotonic() < deadline:
        filled, _ = bridges.sync()
        if filled:
            return
        time.sleep(0.2)

    raise BridgeLost(f"no sim bridge came back within {bridges.cfg.bridge.fault_timeout:.0f} s; "
                     "the run can be continued with --resume")


def _finish(agent: Agent, env: int, episode: Episode, progress: Progress, episode_log: EpisodeLog,
            started: float, namespace: str, extra: dict[str, Any]) -> dict[str, Any]:
    """Count a finished episode and log it; its line of the episode log."""
    success, collision, timeout = episode.event == GOAL, episode.event == COLLISION, episode.event == TIMEOUT
    progress.episodes += 1
    progress.successes += success
    progress.collisions += collision
    progress.timeouts += timeout
    progress.score_sum += episode.score
    agent.end_episode(env)
    sigma = agent.sigma()
    record = {
        "episode": progress.episodes, "env": env, "namespace": namespace, "steps": episode.steps,
        "return": round(episode.ret, 3),
        "score": round(episode.score, 3),
        "success": success, "collision": collision, "timeout": timeout,
        "train_sr": round(progress.successes / progress.episodes, 5),
        "path_length": round(episode.path, 3), "total_steps": progress.steps, "updates": agent.updates,
        "wall_time": round(time.monotonic() - started, 2), **{k: round(v, 6) for k, v in sigma.items()},
        **agent.episode_stats(env), **extra}
    episode_log.write(record)
    return record


def _postfix(agent: Agent, progress: Progress) -> dict[str, str]:
    out = {"SR": f"{progress.successes / max(progress.episodes, 1):.1%}",
           "AS": f"{progress.score_sum / max(progress.episodes, 1):.0f}"}
    for k, v in agent.sigma().items():
        out[k.replace("sigma", "σ")] = f"{v:.3f}"
    return out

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
from trainer.run_files import CHECKPOINT, EPISODES
from trainer.runtime.checkpoint import EpisodeLog, load_checkpoint, restore, save_atomic
from trainer.runtime.collect import Collector, Episode, Tick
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


def task_name(cfg: TrainConfig) -> str:
    """What a trial trains for, in a word for its progress bar: the scenario, pairs anywhere, or worlds."""
    if cfg.run.worlds:
        return "worlds"
    return "pairs" if cfg.anywhere.enabled else f"s{cfg.run.scenario}"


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
    """The curriculum's state (``anywhere.grow``)."""
    map_pretrained: bool = False
    """Whether ``hierarchy.map_pretrain`` has run to its end."""
    evaluated_at: int = 0
    """Training episodes at the last periodic evaluation (``run.eval_every``)."""
    best_eval: dict[str, Any] | None = None
    """The best periodic evaluation so far (kept as ``best.pt``)."""


def make_curriculum(cfg: TrainConfig) -> Curriculum | None:
    """The curriculum ``anywhere.grow`` asks for (None: no growing bound)."""
    draw = anywhere_draw(cfg)
    if draw is None or not cfg.anywhere.grow or not draw.bound:
        return None
    return Curriculum(draw, threshold=cfg.anywhere.grow, window=cfg.anywhere.window)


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
                TrainingLoop(Trial(cfg, agent, bridges, progress, ckpt_path, seed, trial), envs, stop, episode_log,
                             board, quiet=quiet, curriculum=curriculum, evaluation=evaluation, draw=draw).run()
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


@dataclass
class Trial:
    """One trial as its loop sees it: the config, the agent, the bridges, the counters a
    checkpoint carries, and where the checkpoint goes."""

    cfg: TrainConfig
    agent: Agent
    bridges: Bridges
    progress: Progress
    ckpt_path: Path
    seed: int
    index: int

    def save(self, path: Path) -> None:
        """Checkpoint the trial at ``path`` (atomically): the agent, the counters, the config and
        the random generators' states, all plain data."""
        cfg, agent, maze = self.cfg, self.agent, self.bridges.maze
        save_atomic({"agent": agent.state_dict(), "progress": self.progress.__dict__, "config": to_dict(cfg),
                     "trial": self.index, "random": random.getstate(), "numpy": np.random.get_state(),
                     "torch": torch.get_rng_state(), "algo": cfg.run.algo,
                     "workspace": getattr(agent, "workspace_bounds", maze["workspace"]), "maze": maze["name"],
                     "goal": list(cfg.run.goal) or maze["scenarios"][str(cfg.run.scenario)]["goal"]}, path)


class TrainingLoop:
    """Collect and learn until the trial's episodes are done, its step or wall-time budget is spent
    or a stop is requested; then write the checkpoint. The collection tick is :mod:`trainer.runtime.collect`'s;
    the loop supervises the bridges around it (discovery, faults), books the episodes and runs the
    periodic evaluation."""

    def __init__(self, trial: Trial, envs: list[MazeNavEnv | None], stop: StopRequest, episode_log: EpisodeLog,
                 board: TrainingBoard, *, quiet: bool, curriculum: Curriculum | None = None,
                 evaluation: PeriodicEvaluation | None = None,
                 draw: MazeDraw | WorldDraw | WorldsDraw | None = None) -> None:
        self.trial, self.cfg, self.agent, self.progress = trial, trial.cfg, trial.agent, trial.progress
        self.stop, self.episode_log, self.board = stop, episode_log, board
        self.curriculum, self.evaluation, self.draw = curriculum, evaluation, draw
        self.jitter = (self.cfg.run.start_jitter_xy, self.cfg.run.start_jitter_yaw)
        self.collector = Collector(envs)
        self.started = time.monotonic() - self.progress.wall
        self.t_started = time.perf_counter() - self.progress.wall
        self.bar = tqdm(total=self.cfg.run.episodes, initial=self.progress.episodes, disable=quiet, unit="ep",
                        desc=f"{self.cfg.run.algo} {task_name(self.cfg)} trial {trial.index}", dynamic_ncols=True)
        self.launched = self.progress.episodes

    def run(self) -> None:
        """Rounds until the trial ends, the evaluation due at its last episode, the checkpoint."""
        p = self.progress
        try:
            if self.evaluation is not None and self.cfg.run.eval_first and p.episodes == 0 and p.best_eval is None:
                self.evaluate()  # the networks the trial starts from
            while p.episodes < self.cfg.run.episodes and not self.stop.signal:
                if not self.round():
                    break
            if (self.evaluation is not None and not self.stop.signal and not self.collector.active()
                    and self.evaluation.due(p.episodes, p.evaluated_at)):
                self.evaluate()  # the one due at the trial's last episode
            if self.stop.signal:
                p.aborted += len(self.collector.active())  # running episodes are not resumed
            p.wall = time.monotonic() - self.started
            self.trial.save(self.trial.ckpt_path)
        finally:
            self.bar.close()

    def round(self) -> bool:
        """The bridges' slots brought up to date, then one tick and its booking; False once the
        step budget is spent."""
        self.sync_slots()
        try:
            tick = self.tick()
        except LinkTimeout as err:
            self.recover(err)
            return True
        if tick is None:
            return True
        booked = time.perf_counter()
        self.collector.book(tick, self.observe, self.finished)
        self.progress.time_agent += time.perf_counter() - booked
        return not self.budget_spent()

    def budget_spent(self) -> bool:
        """Whether the trial's step budget or wall-time budget is spent."""
        run = self.cfg.run
        if run.step_budget and self.progress.steps >= run.step_budget:
            return True
        if run.wall_budget_min and time.monotonic() - self.started >= 60.0 * run.wall_budget_min:
            log.info("trial %d: wall-time budget of %g min spent at episode %d", self.trial.index,
                     run.wall_budget_min, self.progress.episodes)
            return True
        return False

    def sync_slots(self) -> None:
        """Forget the slots whose bridge went away, give the new ones an environment."""
        filled, emptied = self.trial.bridges.sync()
        for i in emptied:
            self.launched -= self.abandon(i)
        for i in filled:
            self.collector.envs[i] = make_env(self.cfg, self.trial.bridges.slots[i], jitter=self.jitter,
                                              max_steps=self.cfg.run.max_steps, draw=self.draw)

    def tick(self) -> Tick | None:
        """Start the episodes due (none while an evaluation waits for the running ones to finish),
        then one collection tick, learning while the bridges step; None when no episode runs (the
        evaluation ran, or the bridges were waited for)."""
        p, bridges = self.progress, self.trial.bridges
        pausing = self.evaluation is not None and self.evaluation.due(p.episodes, p.evaluated_at)
        self.launched = self.collector.fill(self.launched, self.launched if pausing else self.cfg.run.episodes,
                                            lambda k: self.trial.seed * 100_003 + k, self.agent.start_episode,
                                            self.reset_failed)
        if not self.collector.active():
            if pausing:
                self.evaluate()
            else:
                _wait_for_bridges(bridges)
            return None
        tick = self.collector.tick(self.agent.act, between=self.learn, tolerate_faults=bridges.discover)
        for i, err in tick.failed:
            bridges.drop(i, str(err))
            self.launched -= self.abandon(i)
        p.time_agent += tick.seconds_acting
        p.time_learn += tick.seconds_between
        p.time_wait += tick.seconds_waiting
        return tick

    def recover(self, err: LinkTimeout) -> None:
        """A bridge stopped answering: bring the bridges back; the running episodes are lost."""
        self.trial.bridges.recover(str(err))
        dropped = self.collector.abandon_all()
        self.progress.aborted += dropped
        self.launched -= dropped

    def learn(self, n_active: int) -> dict[str, float]:
        """The agent's updates in a tick's ``between`` slot, while the bridges step."""
        p = self.progress
        asked = time.perf_counter() - self.t_started  # before the first update (and its compiling)
        learned = self.agent.learn(n_active)
        if learned and p.learn_from_step < 0:
            p.learn_from_step, p.learn_from_wall = p.steps, asked
        self.board.learned(learned, self.agent.updates, p.steps)
        return learned

    def abandon(self, slot: int) -> int:
        """Forget a slot whose bridge went away; 1 if an episode was running there (not counted)."""
        self.collector.envs[slot] = None
        running = self.collector.abandon(slot)
        self.progress.aborted += running
        return int(running)

    def reset_failed(self, slot: int, err: LinkError) -> None:
        """A reset the bridge did not answer: a fault, or in discovery mode a bridge to drop."""
        if not self.trial.bridges.discover:
            raise LinkTimeout(str(err)) from err
        self.trial.bridges.drop(slot, str(err))
        self.collector.envs[slot] = None

    def observe(self, i: int, frame: Frame, action: Any, reward: float, nxt: Frame, terminal: bool) -> float:
        """One step counted and stored by the agent."""
        self.progress.steps += 1
        return self.agent.observe(i, frame, action, reward, nxt, terminal)

    def finished(self, i: int, episode: Episode) -> None:
        """A finished episode: the curriculum, the episode log, the board, the bar, the checkpoint."""
        env, curriculum, p = self.collector.envs[i], self.curriculum, self.progress
        extra = env.episode_record
        if curriculum is not None:
            extra[f"max_{curriculum.draw.unit}"] = curriculum.bound
            if curriculum.book(episode.event == GOAL):
                log.info("curriculum: goals now up to %s %s away", curriculum.bound or "any number of",
                         "cell moves" if curriculum.draw.unit == "cells" else "metres")
            p.curriculum = curriculum.state()
        record = self.log_episode(i, episode, env.link.namespace, extra)
        self.board.episode(record, self.agent.sigma(), average_score=p.score_sum / p.episodes)
        self.bar.update(1)
        self.bar.set_postfix(_postfix(self.agent, p), refresh=False)
        if p.episodes % self.cfg.run.checkpoint_every == 0:
            p.wall = time.monotonic() - self.started
            self.trial.save(self.trial.ckpt_path)

    def log_episode(self, env: int, episode: Episode, namespace: str, extra: dict[str, Any]) -> dict[str, Any]:
        """Count a finished episode and log it; its line of the episode log."""
        p, agent = self.progress, self.agent
        success, collision, timeout = episode.event == GOAL, episode.event == COLLISION, episode.event == TIMEOUT
        p.episodes += 1
        p.successes += success
        p.collisions += collision
        p.timeouts += timeout
        p.score_sum += episode.score
        agent.end_episode(env)
        sigma = agent.sigma()
        record = {
            "episode": p.episodes, "env": env, "namespace": namespace, "steps": episode.steps,
            "return": round(episode.ret, 3),
            "score": round(episode.score, 3),
            "success": success, "collision": collision, "timeout": timeout,
            "train_sr": round(p.successes / p.episodes, 5),
            "path_length": round(episode.path, 3), "total_steps": p.steps, "updates": agent.updates,
            "wall_time": round(time.monotonic() - self.started, 2), **{k: round(v, 6) for k, v in sigma.items()},
            **agent.episode_stats(env), **extra}
        self.episode_log.write(record)
        return record

    def evaluate(self) -> None:
        """The periodic evaluation, once the running episodes have finished."""
        assert self.evaluation is not None
        p = self.progress
        p.wall = time.monotonic() - self.started
        result = self.evaluation.run(self.agent, self.trial.bridges.slots, p.episodes, p.steps, self.trial.save)
        p.evaluated_at, p.best_eval = p.episodes, self.evaluation.best
        self.board.evaluation(result)
        self.bar.write(f"evaluation at episode {p.episodes}: eval_sr {result['eval_sr']:.2f} over "
                       f"{result['episodes']} ({result['task']}); best at episode {result['best']}")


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


def _postfix(agent: Agent, progress: Progress) -> dict[str, str]:
    out = {"SR": f"{progress.successes / max(progress.episodes, 1):.1%}",
           "AS": f"{progress.score_sum / max(progress.episodes, 1):.0f}"}
    for k, v in agent.sigma().items():
        out[k.replace("sigma", "σ")] = f"{v:.3f}"
    return out

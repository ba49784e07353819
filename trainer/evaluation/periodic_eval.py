"""Periodic deterministic evaluation during training (``run.eval_every``).

A run's last checkpoint can be its worst policy (scenario 1, seed 0: eval_sr 0.57 after a better
policy earlier). Every ``run.eval_every`` training episodes the loop lets the running episodes
finish, then runs ``run.eval_episodes`` deterministic episodes of the task the trial is for, the
same seeded ones each time: the scenario from the jittered start (``eval.*``), or with
``anywhere.enabled`` seeded start/goal pairs over the whole maze (whatever bound a curriculum is at),
dealt over ``run.eval_worlds`` in turn when the run names held-out worlds.
Each evaluation is a line of ``evaluations.jsonl`` (success, AS, SPL, collisions, time-outs and
the time to the goal, overall and per world: :mod:`trainer.evaluation.nav_metrics`); the best one (eval_sr,
then the fewest collisions, then AS: a deployment cannot accept a policy that touches walls) is kept as
``best.pt`` beside the last ``checkpoint.pt``, with ``best.json``. ``hddpg export --checkpoint``
takes either.
"""

from __future__ import annotations

import copy
import json
import time
from pathlib import Path
from typing import Any, Callable

from tqdm import tqdm

from hddpg.overwrite import atomic_output
from trainer.algos.agent import Agent
from trainer.config import TrainConfig
from trainer.run_files import BEST, BEST_JSON, EVALUATIONS
from trainer.evaluation.episodes import CheckpointPolicy, run_episodes, summarise
from trainer.evaluation.nav_metrics import add_shortest_paths
from trainer.runtime.environments import make_env
from trainer.worlds.episode_draw import PAIR_STEPS
from trainer.worlds.world_schedule import evaluation_draw



def evaluation_config(cfg: TrainConfig) -> TrainConfig:
    """What a periodic evaluation runs: the trial's task, deterministic, in the sim as configured
    (no domain randomisation), over the whole maze when the trial draws pairs, the scenario from the
    maze's start when it drives to the scenario's target."""
    out = copy.deepcopy(cfg)
    aw = out.anywhere
    aw.max_cells = aw.steps_per_move = 0
    aw.max_distance = aw.steps_per_metre = aw.targets = 0.0
    aw.enabled = aw.enabled and not aw.to_target
    out.realism.randomize = False
    return out


class PeriodicEvaluation:
    """When to evaluate, how, and which evaluation was the best so far."""

    def __init__(self, cfg: TrainConfig, out: Path, best: dict[str, Any] | None = None) -> None:
        self.cfg = evaluation_config(cfg)
        self.every = cfg.run.eval_every
        self.episodes = cfg.run.eval_episodes
        self.out = out
        self.best = best

    def due(self, episodes: int, last_at: int) -> bool:
        """Whether an evaluation is due after ``episodes`` training episodes (the last at ``last_at``)."""
        return episodes // self.every > last_at // self.every

    def run(self, agent: Agent, links: list[Any], episodes: int, steps: int,
            save_best: Callable[[Path], None]) -> dict[str, Any]:
        """Evaluate ``agent`` on every live link; log it, and keep it as the best when it is."""
        ec = self.cfg.eval
        draw = evaluation_draw(self.cfg)
        envs = [make_env(self.cfg, link, jitter=(ec.jitter_xy, ec.jitter_yaw),
                         max_steps=PAIR_STEPS if self.cfg.anywhere.enabled else None, draw=draw)
                for link in links if link]
        began = time.monotonic()
        with tqdm(total=self.episodes, disable=True) as bar:
            records = run_episodes(CheckpointPolicy(agent), envs, self.episodes, ec.seed, bar)
        add_shortest_paths(records, self.cfg)
        result = {"episode": episodes, "total_steps": steps,
                  **summarise(records, task="pairs" if self.cfg.anywhere.enabled else f"scenario {self.cfg.run.scenario}"),
                  "seconds": round(time.monotonic() - began, 1)}
        if self.best is None or rank(result) > rank(self.best):
            self.best = result
            save_best(self.out / BEST)
            with atomic_output(self.out / BEST_JSON) as tmp:
                tmp.write_text(json.dumps(result, indent=2))
        result["best"] = self.best["episode"]
        with open(self.out / EVALUATIONS, "a") as f:
            f.write(json.dumps(result) + "\n")
        return result


def rank(result: dict[str, Any]) -> tuple[float, float, float]:
    """How an evaluation ranks for ``best.pt``: success, then the fewest collisions, then AS."""
    return result["eval_sr"], -result.get("collisions", 0), result["as"]

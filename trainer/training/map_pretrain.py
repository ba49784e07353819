"""The high level taught the way along the maze before the robot drives (``hierarchy.map_pretrain``).

Maze-wide, the high critic has to learn the maze's geodesic progress for every (position, goal)
pair, and a run's own segments and imagined subgoals give it too few updates for that: on the
paper maze its subgoals still pointed the wrong way in one case of five after 437 episodes. The
simulator knows the maze, so before a trial's first episode the high level takes
``map_pretrain`` of its ordinary updates (the same losses, the same sampled subgoal search) on
``map_pretrain_transitions`` transitions imagined as ``hierarchy.imagined_goals`` imagines them:
from points drawn over the maze, toward goals drawn over it, valued as if driven straight to
(:mod:`trainer.hierarchy.imagined`). The transitions stay in the high buffer for the trial. The policies
never see the map, unless the high level reads it (``hierarchy.map_view``); over many worlds
(``run.worlds``) the transitions are spread over the schedule's first ``map_pretrain_worlds``.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

from tqdm import tqdm

from trainer.algos.hddpg import HDDPGAgent
from trainer.hierarchy.subgoal_scores import world_subgoal_scores
from trainer.runtime.interrupt import StopRequest
from trainer.worlds.world_schedule import stint_world

log = logging.getLogger("trainer")


def pretrain_on_map(agent: HDDPGAgent, stop: StopRequest, *, quiet: bool = False) -> tuple[float, bool]:
    """Fill the high buffer with imagined maze-wide transitions and update the high level on
    them; returns the seconds it took and whether it ran to its end (a stop request cuts it short)."""
    cfg = agent.cfg
    hc = cfg.hierarchy
    worlds = [stint_world(cfg, k) for k in range(hc.map_pretrain_worlds)] if cfg.run.worlds else [agent.world_spec]
    began = time.monotonic()
    n = hc.map_pretrain_transitions
    for i in tqdm(range(n), desc="map: imagined transitions", unit="tr", disable=quiet, leave=False):
        if stop.signal:
            return time.monotonic() - began, False
        agent.use_world(worlds[i * len(worlds) // n])
        agent.imagination.over_maze()
    for _ in tqdm(range(hc.map_pretrain), desc="map: high-level updates", unit="upd", disable=quiet, leave=False):
        if stop.signal:
            return time.monotonic() - began, False
        agent.high_step()
    seconds = time.monotonic() - began
    log.info("map pretraining: %d imagined transitions, %d high-level updates in %.0f s",
             hc.map_pretrain_transitions, hc.map_pretrain, seconds)
    return seconds, True


PRETRAIN_SUBGOALS = "pretrain_subgoals.json"
HELD_OUT_PAIRS = 100


def measure_pretraining(agent: HDDPGAgent, out: Path) -> dict[str, Any]:
    """How far the map pretraining alone got, before any driving: ``bench subgoals``' scores on
    each of the run's held-out worlds (``run.eval_worlds``), written to ``out``/pretrain_subgoals.json."""
    scores = {spec: world_subgoal_scores(agent, spec, pairs=HELD_OUT_PAIRS, draws=16, seed=0)
              for spec in agent.cfg.run.eval_worlds}
    (out / PRETRAIN_SUBGOALS).write_text(json.dumps(scores, indent=2))
    for spec, s in scores.items():
        log.info("after map pretraining, %s: the actor's subgoals blocked %.0f%%, forward %.0f%%, backward %.0f%% "
                 "(the ring's best: forward %.0f%%)", spec, 100 * s["actor_blocked"], 100 * s["actor"]["forward"],
                 100 * s["actor"]["backward"], 100 * s["ring"]["forward"])
    return scores

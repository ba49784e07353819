"""The high level taught the way along the maze before the robot drives (``hierarchy.map_pretrain``).

Maze-wide, the high critic has to learn the maze's geodesic progress for every (position, goal)
pair, and a run's own segments and imagined subgoals give it too few updates for that: on the
paper maze its subgoals still pointed the wrong way in one case of five after 437 episodes. The
simulator knows the maze, so before a trial's first episode the high level takes
``map_pretrain`` of its ordinary updates (the same losses, the same sampled subgoal search) on
``map_pretrain_transitions`` transitions imagined as ``hierarchy.imagined_goals`` imagines them:
from points drawn over the maze, toward goals drawn over it, valued as if driven straight to
(:mod:`trainer.imagined`). The transitions stay in the high buffer for the trial. The policies
never see the map.
"""

from __future__ import annotations

import logging
import time

from tqdm import tqdm

from trainer.hddpg import HDDPGAgent
from trainer.interrupt import StopRequest

log = logging.getLogger("trainer")


def pretrain_on_map(agent: HDDPGAgent, stop: StopRequest, *, quiet: bool = False) -> tuple[float, bool]:
    """Fill the high buffer with imagined maze-wide transitions and update the high level on
    them; returns the seconds it took and whether it ran to its end (a stop request cuts it short)."""
    hc = agent.cfg.hierarchy
    began = time.monotonic()
    for _ in tqdm(range(hc.map_pretrain_transitions), desc="map: imagined transitions", unit="tr",
                  disable=quiet, leave=False):
        if stop.signal:
            return time.monotonic() - began, False
        agent.imagine_over_maze()
    for _ in tqdm(range(hc.map_pretrain), desc="map: high-level updates", unit="upd", disable=quiet, leave=False):
        if stop.signal:
            return time.monotonic() - began, False
        agent.high_step()
    seconds = time.monotonic() - began
    log.info("map pretraining: %d imagined transitions, %d high-level updates in %.0f s",
             hc.map_pretrain_transitions, hc.map_pretrain, seconds)
    return seconds, True

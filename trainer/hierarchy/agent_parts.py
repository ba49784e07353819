"""The parts HDDPG's agent is given beyond the paper's Algorithm 1, one per extension, so that
:mod:`trainer.algos.hddpg` reads as the algorithm: each part acts where the algorithm calls it and
does nothing when its option is off.

- :class:`SubgoalTest`: the subgoal the robot follows in place of a proposal the maze's walls
  block (``hierarchy.subgoal_test``), the blocked proposal stored with its penalty;
- :class:`Imagination`: imagined high transitions after each segment (``hierarchy.imagined_*``)
  and for the map pretraining;
- :class:`SubgoalCorrection`: HIRO's off-policy correction of sampled high transitions, cached
  (``correction.*``);
- :class:`Hindsight`: hindsight relabelling of low transitions (``learn.her_ratio``);
- :class:`SubgoalSearch`: the critic's best of drawn subgoals as a guide for the high actor
  (``learn.high_action_search``).

A part keeps no state of its own: what a checkpoint must carry stays on the agent
(:data:`trainer.algos.hddpg.HDDPGAgent.STATE`), so checkpoints keep their layout.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from hddpg.observation import HIGH_GOAL, HIGH_POSITION
from hddpg.sight import cut_subgoal, shortest_subgoal, unblocked
from hddpg.task import distance
from trainer.hierarchy.correction import off_policy_correction
from trainer.hierarchy.hindsight import relabel
from trainer.hierarchy.imagined import imagine
from trainer.learning.td_terms import to_device
from trainer.runtime.env import Frame
from trainer.worlds.episode_draw import named_target

Point = tuple[float, float]


def state_point(state: np.ndarray, part: slice) -> Point:
    """A point of a high-level state as Python floats."""
    x, y = state[part]
    return float(x), float(y)


class SubgoalTest:
    """The subgoal to follow in place of a proposal under ``hierarchy.subgoal_test``
    (:func:`hddpg.sight.clear_subgoal`, the rule the policy server follows on a map); without a
    sight the proposal itself."""

    def __init__(self, agent: Any) -> None:
        self.agent = agent

    def follow(self, env: int, frame: Frame, subgoal: Point, *, explore: bool) -> Point:
        """While training, a blocked proposal is also stored as a terminal high transition with
        ``blocked_subgoal_reward`` (times the way's blocked share, under
        ``blocked_subgoal_penalty: share``; bootstrapped from the same state under
        ``blocked_subgoal_bootstrap``); one whose way passes the final goal is not blocked: the
        robot follows it to the goal, and neither is one that ``hierarchy.subgoal_snap`` moves to
        a clear point."""
        agent = self.agent
        if agent.sight is None:
            return subgoal
        here, shortest = (frame.odom.x, frame.odom.y), shortest_subgoal(agent.task.reach_radius)
        followed = unblocked(agent.sight, here, subgoal, frame.goal, agent.task.reach_radius,
                             agent.cfg.hierarchy.subgoal_snap, shortest)
        if followed is not None:
            point, why = followed
            if why == "snapped":
                agent.counts[env]["subgoals_snapped"] += 1
            return point
        if explore:
            self.store_blocked(agent.high_obs(frame), here, subgoal)
        agent.counts[env]["subgoals_blocked"] += 1
        return cut_subgoal(agent.sight, here, subgoal, shortest)

    def store_blocked(self, state: np.ndarray, here: Point, subgoal: Point) -> None:
        """A blocked proposal as an untried high transition with its penalty (see :meth:`follow`)."""
        agent, hc = self.agent, self.agent.cfg.hierarchy
        clear = agent.sight.clip(here, subgoal)
        share = 1.0 - distance(*here, *clear) / max(distance(*here, *subgoal), 1e-9)
        agent.high_buffer.add_untried(state=state, subgoal=subgoal, reward=hc.blocked_subgoal_reward * (
            share if hc.blocked_subgoal_penalty == "share" else 1.0), terminal=not hc.blocked_subgoal_bootstrap)


class Imagination:
    """Imagined high transitions (:mod:`trainer.hierarchy.imagined`): after each real segment
    ``hierarchy.imagined_subgoals`` from its start, ``imagined_anywhere`` from points drawn over the
    maze toward its goal, ``imagined_goals`` from and toward points drawn over the maze."""

    def __init__(self, agent: Any) -> None:
        self.agent = agent

    def after_segment(self, start: np.ndarray) -> None:
        """The imagined transitions a real segment from ``start`` is followed by."""
        hc = self.agent.cfg.hierarchy
        for _ in range(hc.imagined_subgoals):
            self.store(start)
        for _ in range(hc.imagined_anywhere):
            self.store(self.elsewhere(start))
        for _ in range(hc.imagined_goals):
            self.over_maze()

    def over_maze(self) -> None:
        """One imagined transition from a point drawn over the maze toward a goal drawn over it
        (``hierarchy.imagined_goals`` after each segment, ``hierarchy.map_pretrain`` before the
        first episode)."""
        self.store(self.elsewhere(None))

    def elsewhere(self, state: np.ndarray | None) -> np.ndarray:
        """The high state at a point drawn over the maze's free space, toward ``state``'s goal
        (None: toward a goal drawn the same way)."""
        agent = self.agent
        point = agent.free_points.point(agent.rng)
        return agent.high_state(point, self.goal() if state is None else state_point(state, HIGH_GOAL))

    def goal(self) -> Point:
        """A goal imagined over the maze: one of its named targets in the share of draws
        ``anywhere.targets`` gives the episodes, else a point drawn over its free space."""
        agent = self.agent
        target = named_target(agent.world.targets, agent.rng, agent.cfg.anywhere.targets)
        return target if target is not None else agent.free_points.goal(agent.rng)

    def store(self, state: np.ndarray) -> None:
        """One imagined high transition from ``state``: a subgoal drawn on the ring, valued as if
        driven straight to, or stored as a blocked proposal."""
        agent = self.agent
        here, goal = state_point(state, HIGH_POSITION), state_point(state, HIGH_GOAL)
        subgoal = agent.random_subgoal(*here)
        followed = unblocked(agent.sight, here, subgoal, goal, agent.task.reach_radius,
                             agent.cfg.hierarchy.subgoal_snap, shortest_subgoal(agent.task.reach_radius))
        if followed is None:
            agent.subgoal_test.store_blocked(state, here, subgoal)
            return
        dream = imagine(here, followed[0], goal, agent.goal_distance, agent.task)
        end = agent.high_state(dream.end, goal)
        agent.high_buffer.add_untried(state=state, subgoal=subgoal, reward=dream.reward, next_state=end,
                                      terminal=dream.goal_reached)


class SubgoalCorrection:
    """The subgoals of sampled high transitions, relabelled under the current low actor
    (``correction.enabled``). Relabels are cached per transition and recomputed once older than
    ``correction.max_age`` high-level updates (0: recomputed at every sample, the paper's literal
    algorithm)."""

    def __init__(self, agent: Any) -> None:
        self.agent = agent

    def subgoals(self, positions: np.ndarray) -> torch.Tensor:
        """The (corrected) subgoals of the high transitions at ``positions``."""
        agent, cc = self.agent, self.agent.cfg.correction
        data = agent.high_buffer.data
        if not cc.enabled:
            return torch.from_numpy(data["subgoal"][positions])
        stamp = data["relabel_update"][positions]
        stale = (stamp < 0) | (agent.high_updates - stamp > cc.max_age) | (cc.max_age == 0)
        todo = np.unique(positions[stale & (data["seg_len"][positions] > 0)])  # untried ones keep theirs
        if todo.size:
            seg = agent.high_buffer.segments(todo, agent.low_buffer).to(agent.device)
            t = to_device(agent.high_buffer.tensors(todo, ("subgoal", "state", "next_state")), agent.device)
            best, _ = off_policy_correction(
                agent.low.actor, seg, t["subgoal"], t["state"][:, HIGH_POSITION], t["next_state"][:, HIGH_POSITION],
                radius=agent.task.subgoal_radius, low=agent.workspace_low, high=agent.workspace_high,
                scale=agent.scale, spec=agent.obs_spec, n_random=cc.candidates - 2,
                generator=agent.generator)
            data["relabeled"][todo] = best.cpu().numpy()
            data["relabel_update"][todo] = agent.high_updates
            agent.relabelled += int(todo.size)
        return torch.from_numpy(data["relabeled"][positions])


class Hindsight:
    """Hindsight relabelling of sampled low transitions toward subgoals reached later
    (``learn.her_ratio``)."""

    def __init__(self, agent: Any) -> None:
        self.agent = agent

    def relabel_low(self, positions: np.ndarray, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """A low batch sampled at ``positions``, a share relabelled."""
        agent, ratio = self.agent, self.agent.cfg.learn.her_ratio
        if ratio <= 0:
            return batch
        return relabel(agent.low_buffer, positions, batch, agent.rng, ratio=ratio, horizon=agent.task.subgoal_steps,
                       task=agent.task, spec=agent.obs_spec)


class SubgoalSearch:
    """For each high state of a batch, the subgoal the critic values most among the actor's own and
    ``learn.high_action_search`` drawn uniformly on the subgoal ring: the batch's guide actions."""

    def __init__(self, agent: Any) -> None:
        self.agent = agent

    def add_guide(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """``batch`` with its ``guide`` subgoals (unchanged when the search is off)."""
        n = self.agent.cfg.learn.high_action_search
        if n:
            batch["guide"] = self.best(batch["state"], n)
        return batch

    @torch.no_grad()
    def best(self, states: torch.Tensor, n: int) -> torch.Tensor:
        """The critic's best of the actor's subgoal and ``n`` ring draws, per state."""
        agent = self.agent
        s = states.to(agent.device)
        drawn = torch.from_numpy(agent.ring_draws(states[:, HIGH_POSITION].double().numpy(), n)).float()
        drawn = torch.maximum(torch.minimum(drawn.to(agent.device), agent.workspace_high), agent.workspace_low)
        candidates = torch.cat([agent.high.actor(s)[:, None], drawn], 1)               # (B, n + 1, 2)
        q = agent.high.critic.values(s, candidates)
        return candidates[torch.arange(len(s)), q.argmax(1)].cpu()

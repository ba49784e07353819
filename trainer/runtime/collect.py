"""The collection tick that training and evaluation share: N environments stepped in lockstep.

One tick: every running environment's action is computed and sent; ``between`` runs while the
bridges simulate (training learns there, so simulation and transport overlap with learning);
then every environment's step is received. :meth:`Collector.book` hands each step to the agent
(or policy) and books it into its episode. What to do about a bridge that went away (retry, drop, rediscover) is the caller's
supervision: a tick only reports which environments failed.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

from hddpg.sim_link import LinkError, LinkTimeout
from trainer.runtime.env import Frame, MazeNavEnv, Step

Observe = Callable[[int, Frame, Any, float, Frame, bool], "float | None"]
"""``observe(env, frame, action, reward, next_frame, terminal)``: an agent's or a policy's."""


@dataclass
class Drive:
    """How an episode drove, summed over its steps: the measured forward speed (odometry) and,
    where this process commanded the robot, the forward speed asked for and the one sent after
    the collision guard's cap (``task.guard_stop``)."""

    steps: int = 0
    speed: float = 0.0
    commands: int = 0
    asked: float = 0.0
    sent: float = 0.0
    capped: int = 0
    """Commands whose forward speed the guard lowered."""

    def add(self, measured: float, asked: float | None, sent: float) -> None:
        """Book one step: its measured forward speed and, when this process sent the command
        (``asked`` is None when another process did), the forward speed asked for and the one sent."""
        self.steps += 1
        self.speed += measured
        if asked is not None:
            self.commands += 1
            self.asked += asked
            self.sent += sent
            self.capped += sent < asked - 1e-6


@dataclass
class Episode:
    """One environment's episode as it runs: its latest frame and what it collected."""

    seed: int
    frame: Frame
    steps: int = 0
    score: float = 0.0
    """The flat score of SPEC section 3 (the sum of the environment's rewards)."""
    ret: float = 0.0
    """The sum of the rewards the agent learned from (its own, for HDDPG the low level's)."""
    path: float = 0.0
    points: list[tuple[float, float]] = field(default_factory=list)
    yaws: list[float] = field(default_factory=list)
    subgoals: list[tuple[float, float] | None] = field(default_factory=list)
    """The subgoal held at each step, when the tick was asked to record it."""
    drive: Drive = field(default_factory=Drive)
    event: str | None = None
    """What ended it (goal, collision, timeout), once it has ended."""


@dataclass
class Tick:
    """What one tick returned: each environment's action and step, the environments whose step
    did not come, and where the time went."""

    actions: dict[int, Any]
    steps: dict[int, Step]
    failed: list[tuple[int, LinkTimeout]]
    seconds_acting: float
    seconds_between: float
    seconds_waiting: float


class Collector:
    """Running episodes over ``envs`` (a ``None`` environment is an empty slot)."""

    def __init__(self, envs: list[MazeNavEnv | None]) -> None:
        self.envs = envs
        self.episodes: list[Episode | None] = [None] * len(envs)

    def start(self, slot: int, seed: int) -> Episode:
        """Reset the environment of ``slot`` (seeded) and begin its episode."""
        frame = self.envs[slot].reset_frame(seed=seed)  # type: ignore[union-attr]
        episode = self.episodes[slot] = Episode(seed, frame, points=[(frame.odom.x, frame.odom.y)],
                                                yaws=[frame.odom.yaw])
        return episode

    def fill(self, launched: int, total: int, seed_of: Callable[[int], int], begin: Callable[[int, Frame], None],
             on_fault: Callable[[int, LinkError], None] | None = None) -> int:
        """Start an episode (seeded ``seed_of(launched)``) in every free slot while fewer than
        ``total`` were launched, ``begin`` each with its first frame; returns the new number
        launched. A reset that fails goes to ``on_fault`` (without one it raises)."""
        for i, env in enumerate(self.envs):
            if self.episodes[i] is not None or env is None or launched >= total:
                continue
            try:
                episode = self.start(i, seed_of(launched))
            except LinkError as err:
                if on_fault is None:
                    raise
                on_fault(i, err)
                continue
            launched += 1
            begin(i, episode.frame)
        return launched

    def active(self) -> list[int]:
        """Slots with a running episode."""
        return [i for i, e in enumerate(self.episodes) if e is not None]

    def tick(self, act: Callable[[int, Frame], Any], *, between: Callable[[int], object] | None = None,
             subgoal: Callable[[int], tuple[float, float] | None] | None = None,
             tolerate_faults: bool = False) -> Tick:
        """Act in, send to, and receive from every running environment (module docstring).
        ``act`` returning None sends nothing (another process commands the robot); ``subgoal``
        records each episode's current subgoal; with ``tolerate_faults`` an environment whose
        step does not come is reported in :attr:`Tick.failed` instead of raising."""
        active = self.active()
        t0 = time.perf_counter()
        actions = {i: act(i, self.episodes[i].frame) for i in active}  # type: ignore[union-attr]
        if subgoal is not None:
            for i in active:
                self.episodes[i].subgoals.append(subgoal(i))  # type: ignore[union-attr]
        for i in active:
            if actions[i] is not None:
                self.envs[i].send(actions[i])  # type: ignore[union-attr]
        t1 = time.perf_counter()
        if between is not None:
            between(len(active))
        t2 = time.perf_counter()
        steps: dict[int, Step] = {}
        failed: list[tuple[int, LinkTimeout]] = []
        for i in active:
            try:
                steps[i] = self.envs[i].receive_step()  # type: ignore[union-attr]
            except LinkTimeout as err:
                if not tolerate_faults:
                    raise
                failed.append((i, err))
        return Tick(actions, steps, failed, t1 - t0, t2 - t1, time.perf_counter() - t2)

    def book(self, tick: Tick, observe: Observe, finished: Callable[[int, Episode], None]) -> None:
        """Hand each received step to ``observe`` (what it returns adds to the episode's
        :attr:`Episode.ret`), book it (:meth:`advance`), and call ``finished`` at once for an
        episode the step ended, before the next environment's step."""
        for i, step in tick.steps.items():
            episode = self.episodes[i]
            assert episode is not None, f"no episode runs in slot {i}"
            episode.ret += observe(i, episode.frame, tick.actions[i], step.reward, step.frame, step.terminated) or 0.0
            episode.drive.add(step.frame.odom.v, step.info["asked"], step.info["action"][0])
            if self.advance(i, step) is not None:
                finished(i, episode)

    def advance(self, slot: int, step: Step) -> Episode | None:
        """Book ``step`` into the episode of ``slot``; the episode when the step ended it."""
        episode = self.episodes[slot]
        assert episode is not None, f"no episode runs in slot {slot}"
        prev, nxt = episode.frame.odom, step.frame.odom
        episode.steps += 1
        episode.score += step.reward
        episode.path += math.hypot(nxt.x - prev.x, nxt.y - prev.y)
        episode.points.append((nxt.x, nxt.y))
        episode.yaws.append(nxt.yaw)
        episode.frame = step.frame
        if step.terminated or step.truncated:
            episode.event = step.frame.event
            self.episodes[slot] = None
            return episode
        return None

    def abandon(self, slot: int) -> bool:
        """Forget the episode of ``slot`` (its bridge went away); True if one was running."""
        running = self.episodes[slot] is not None
        self.episodes[slot] = None
        return running

    def abandon_all(self) -> int:
        """Forget every running episode; how many there were."""
        return sum(self.abandon(i) for i in range(len(self.episodes)))

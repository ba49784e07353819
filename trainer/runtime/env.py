"""The maze task as a Gymnasium environment over Zenoh (lockstep), and the per-step frame the
agents learn from.

:class:`MazeNavEnv` is the flat task for Gymnasium users: observation = the 16-value low-level
state with the final goal in place of a subgoal, reward = the flat score of SPEC section 3,
terminated on collision or goal, truncated on time-out. It talks to one environment of ``hddpg
sim`` through :class:`hddpg.sim_link.SimLink`; observations come from the shared builder
(:mod:`hddpg.observation`). The trainer's agents take :class:`Frame` s instead
(:meth:`MazeNavEnv.reset_frame`, :meth:`MazeNavEnv.receive_step`), from which each builds the
state it needs; :meth:`MazeNavEnv.send` and :meth:`MazeNavEnv.receive_step` split a step so that
several environments step at once while the learner works (:mod:`trainer.runtime.collect`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from hddpg.guard import Guard
from hddpg.low_frame import LowFrame
from hddpg.messages import Odom
from hddpg.observation import Beams, ObservationSpec, high_observation, low_observation, pick_beams
from hddpg.sim_link import SimLink, StepMessages
from hddpg.task import TaskSpec, distance, progress_reward
from trainer.runtime.randomization import RealismDraw

if TYPE_CHECKING:
    from trainer.worlds.episode_draw import MazeDraw

COLLISION = "collision"
GOAL = "goal"
TIMEOUT = "timeout"


@dataclass(frozen=True)
class Frame:
    """One observation of an environment: beams, odometry, the previous command, the final goal,
    the event that ended the episode on this step (if any), and the world the episode runs in
    (its reset's ``world`` field; '': the bridge's own)."""

    beams: Beams
    odom: Odom
    prev_action: tuple[float, float]
    goal: tuple[float, float]
    spec: ObservationSpec
    event: str | None = None
    cause: str | None = None
    world: str = ""
    _cache: dict[tuple[tuple[float, float], ...], np.ndarray] = field(default_factory=dict, compare=False, repr=False)

    @cached_property
    def flat_obs(self) -> np.ndarray:
        """The low-level state with the final goal as the subgoal (the flat task)."""
        return self.low_obs(self.goal)

    @cached_property
    def high_obs(self) -> np.ndarray:
        """(x, y, goal x, goal y)."""
        return high_observation(self.odom, self.goal)

    @cached_property
    def pose(self) -> np.ndarray:
        """(x, y, yaw) as float32."""
        return np.array((self.odom.x, self.odom.y, self.odom.yaw), dtype=np.float32)

    def low_obs(self, subgoal: tuple[float, float]) -> np.ndarray:
        """The low-level state toward ``subgoal``, in world coordinates."""
        return self._low_state(self.odom, subgoal, self.goal)

    def low_input(self, subgoal: tuple[float, float], frame: LowFrame) -> tuple[np.ndarray, tuple[float, float]]:
        """The low-level state toward ``subgoal`` and the subgoal, both in the low level's ``frame``
        (:mod:`hddpg.low_frame`, what the server feeds the low level)."""
        odom, target, goal = frame.view(self.odom, subgoal, self.goal)
        return self._low_state(odom, target, goal), target

    def _low_state(self, odom: Odom, subgoal: tuple[float, float], goal: tuple[float, float]) -> np.ndarray:
        key = ((odom.x, odom.y), subgoal, goal)
        obs = self._cache.get(key)
        if obs is None:
            obs = low_observation(self.beams, self.prev_action, odom, subgoal, goal, self.spec)
            self._cache[key] = obs
        return obs


@dataclass(frozen=True)
class Step:
    """What one step of an environment returned: the next frame, the flat score's reward, and
    whether the episode ended (terminated: collision or goal; truncated: time-out)."""

    frame: Frame
    reward: float
    terminated: bool
    truncated: bool
    info: dict[str, Any]


def frame_of(msg: StepMessages, prev_action: tuple[float, float], goal: tuple[float, float],
             spec: ObservationSpec, world: str = "") -> Frame:
    """The frame of a completed step in ``world``."""
    event = msg.event
    return Frame(beams=pick_beams(msg.scan, spec), odom=msg.odom, prev_action=prev_action, goal=goal,
                 spec=spec, event=event["event"] if event else None,
                 cause=event.get("cause") if event else None, world=world)


class MazeNavEnv(gym.Env):
    """The flat maze-navigation task of one sim-bridge environment, over Zenoh."""

    metadata = {"render_modes": []}

    def __init__(self, link: SimLink, *, scenario: int = 1, max_steps: int | None = None,
                 spec: ObservationSpec | None = None, task: TaskSpec | None = None,
                 start_jitter_xy: float = 0.0, start_jitter_yaw: float = 0.0,
                 options: dict[str, Any] | None = None, realism: RealismDraw | None = None,
                 anywhere: MazeDraw | None = None, guard: Guard | None = None) -> None:
        """``realism`` draws each episode's realism values (domain randomisation), ``anywhere``
        each episode's start and goal over the maze (in place of the scenario's), ``guard`` caps
        the forward speed of every command sent from the last scan (``task.guard_stop``)."""
        self.link = link
        self.realism = realism
        self.anywhere = anywhere
        self.guard = guard if guard is not None and guard.on else None
        self._ahead = float("inf")
        self.scenario = scenario
        self.max_steps = max_steps
        self.obs_spec = spec or ObservationSpec()
        self.task = task or TaskSpec()
        self.jitter = (start_jitter_xy, start_jitter_yaw)
        self.options = dict(options or {})
        self.observation_space = gym.spaces.Box(*self.obs_spec.low_bounds(self.task.v_max, self.task.w_max),
                                                dtype=np.float32)
        self.velocity_space = gym.spaces.Box(np.array([0.0, -self.task.w_max], np.float32),
                                             np.array([self.task.v_max, self.task.w_max], np.float32))
        """The policy limits of a (v, w) command (the action space of the flat task)."""
        self.action_space = self.velocity_space
        self.frame: Frame | None = None
        self.goal: tuple[float, float] = (0.0, 0.0)
        self.world = ""
        """The world of the running episode (its reset's ``world`` field; '': the bridge's own)."""
        self._sent: tuple[float, float] | None = None
        self._asked: float | None = None
        """The forward speed of the last command sent, before the guard's cap (None until one is sent in this episode)."""
        self.steps = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the bridge's episode (Gymnasium's API). ``options`` may carry any field of the
        reset request."""
        super().reset(seed=seed)
        frame = self.reset_frame(seed=seed, options=options)
        return frame.flat_obs, {"episode": self.link.episode_info}

    def reset_frame(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Frame:
        """Reset the bridge's episode; its first frame (what the agents take, no flat detour)."""
        request: dict[str, Any] = {"scenario": self.scenario}
        if self.max_steps is not None:
            request["max_steps"] = self.max_steps
        if self.jitter[0] > 0:
            request["jitter_xy"] = self.jitter[0]
        if self.jitter[1] > 0:
            request["jitter_yaw"] = self.jitter[1]
        if seed is not None:
            request["seed"] = int(seed)
        if self.realism is not None:
            request["realism"] = self.realism.draw(seed)
        if self.anywhere is not None:
            request.update(self.anywhere.draw(seed))
        request.update(self.options)
        request.update(options or {})
        if "goal" in request:
            request.pop("scenario", None)
        msg = self.link.reset(request)
        goal = self.link.episode_info["goal"]
        if goal is not None:  # an episode without a goal (a tour) keeps the one set from outside
            self.goal = (float(goal[0]), float(goal[1]))
        self.world = str(request.get("world", ""))
        self.frame = frame_of(msg, (0.0, 0.0), self.goal, self.obs_spec, self.world)
        self._watch(msg)
        self.steps = 0
        self._sent = self._asked = None
        return self.frame

    @property
    def episode_record(self) -> dict[str, Any]:
        """What the episode log adds for this episode: the realism values the sim used, the start
        and goal drawn anywhere in the maze."""
        info, record = self.link.episode_info, {}
        if self.realism is not None:
            record["realism"] = info.get("realism")
        if self.anywhere is not None:
            record["start"], record["goal"] = info.get("start"), info.get("goal")
        if self.world:
            record["world"] = self.world
        return record

    def _watch(self, msg: StepMessages) -> None:
        """What the collision guard sees ahead in this step's scan."""
        if self.guard is not None:
            self._ahead = self.guard.ahead(msg.scan)

    def send(self, action: np.ndarray) -> None:
        """Publish the command of this step (clipped to the policy limits, the forward speed
        capped by the collision guard)."""
        a = np.clip(np.asarray(action, dtype=np.float64), self.velocity_space.low, self.velocity_space.high)
        v = float(a[0]) if self.guard is None else self.guard.cap(float(a[0]), self._ahead, self.task.v_max)
        self._sent, self._asked = (v, float(a[1])), float(a[0])
        self.link.send(*self._sent)

    def receive(self) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Wait for the step :meth:`send` caused; Gymnasium's step result."""
        step = self.receive_step()
        return step.frame.flat_obs, step.reward, step.terminated, step.truncated, step.info

    def receive_step(self) -> Step:
        """Wait for the step :meth:`send` caused. When another process commands the robot (a
        policy server) and nothing was sent here, the next step it caused, with the measured
        twist as the previous action."""
        assert self.frame is not None, "reset() comes first"
        prev = self.frame
        msg = self.link.receive()
        sent = self._sent if self._sent is not None else (msg.odom.v, msg.odom.w)
        nxt = frame_of(msg, sent, self.goal, self.obs_spec, self.world)
        self._watch(msg)
        self.frame, self.steps = nxt, self.steps + 1
        reward = progress_reward(distance(prev.odom.x, prev.odom.y, *self.goal),
                                 distance(nxt.odom.x, nxt.odom.y, *self.goal),
                                 collided=nxt.event == COLLISION, arrived=nxt.event == GOAL, spec=self.task)
        terminated = nxt.event in (COLLISION, GOAL)
        truncated = nxt.event == TIMEOUT
        info = {"event": nxt.event, "cause": nxt.cause, "action": sent,
                "asked": self._asked,
                "pose": [nxt.odom.x, nxt.odom.y, nxt.odom.yaw]}
        return Step(nxt, reward, terminated, truncated, info)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.send(action)
        return self.receive()

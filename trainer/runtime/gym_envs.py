"""The maze task for Gymnasium users: ``gymnasium.make("hddpg/MazeNav-v0", scenario=2)`` and
``gymnasium.make("hddpg/MazeNavHierarchical-v0", scenario=2)``.

Each environment made this way starts its own ``hddpg sim`` child process (lockstep, on a free
loopback port, multicast off) and links to it over Zenoh; ``env.close()`` closes the link and the
session and stops the child. The ids are registered on importing this module: Gymnasium 1.x
no longer loads ``gymnasium.envs`` entry points, so either ``import trainer.runtime.gym_envs`` first or
name the module in the id, ``gymnasium.make("trainer.runtime.gym_envs:hddpg/MazeNav-v0", scenario=2)``.

- ``hddpg/MazeNav-v0``: the flat task of :class:`trainer.runtime.env.MazeNavEnv` (DDPG, D4PG, TD3).
- ``hddpg/MazeNavHierarchical-v0``: the two-level task of HDDPG. The action is a dict of the high
  level's ``subgoal`` (x, y: clipped to the subgoal radius around the robot and to the workspace)
  and the low level's ``velocity`` (v, w); the observation a dict of the ``high`` state (robot
  x, y, goal x, y) and the ``low`` state toward the subgoal last given (toward the goal after a
  reset). The reward is the task's flat score; ``info["low_reward"]`` is the low level's reward
  toward the subgoal (SPEC section 2) and ``info["subgoal_reached"]`` says when it was reached.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from hddpg import keys
from hddpg.sim_link import SimLink
from hddpg.task import Workspace, clip_subgoal, distance, progress_reward, reached
from hddpg.zenoh_link import make_config, open_session
from sim_bridge.process import BridgeProcess
from trainer.runtime.env import COLLISION, MazeNavEnv

FLAT_ID = "hddpg/MazeNav-v0"
HIERARCHICAL_ID = "hddpg/MazeNavHierarchical-v0"


class HierarchicalMazeNavEnv(MazeNavEnv):
    """The two-level maze task over a :class:`~hddpg.sim_link.SimLink` (see the module's doc)."""

    def __init__(self, link: SimLink, **kwargs: Any) -> None:
        super().__init__(link, **kwargs)
        maze = link.query(keys.SIM_MAZE)
        self.workspace = Workspace(*maze["workspace"])
        x_min, x_max, y_min, y_max = maze["bounds"]
        corner_low = np.array([x_min, y_min] * 2, np.float32)
        corner_high = np.array([x_max, y_max] * 2, np.float32)
        w = self.workspace
        self.observation_space = gym.spaces.Dict(
            high=gym.spaces.Box(corner_low, corner_high, dtype=np.float32), low=self.observation_space)
        self.action_space = gym.spaces.Dict(
            subgoal=gym.spaces.Box(np.array([w.x_min, w.y_min], np.float32), np.array([w.x_max, w.y_max], np.float32)),
            velocity=self.velocity_space)
        self.subgoal: tuple[float, float] | None = None

    def _observation(self) -> dict[str, np.ndarray]:
        frame = self.frame
        assert frame is not None
        return {"high": frame.high_obs, "low": frame.low_obs(self.subgoal or self.goal)}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        _, info = super().reset(seed=seed, options=options)
        self.subgoal = None
        return self._observation(), info

    def step(self, action: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        prev = self.frame
        assert prev is not None, "reset() comes first"
        sg = clip_subgoal(prev.odom.x, prev.odom.y, np.asarray(action["subgoal"], np.float64), self.task,
                          self.workspace)
        self.subgoal = sg
        _, reward, terminated, truncated, info = super().step(action["velocity"])
        nxt = self.frame
        arrived = reached(nxt.odom.x, nxt.odom.y, *sg, self.task)
        info.update(subgoal=list(sg), subgoal_reached=arrived, low_reward=progress_reward(
            distance(prev.odom.x, prev.odom.y, *sg), distance(nxt.odom.x, nxt.odom.y, *sg),
            collided=nxt.event == COLLISION, arrived=arrived, spec=self.task))
        return self._observation(), reward, terminated, truncated, info


class _EmbeddedBridge:
    """Mixed into an environment: its own sim bridge child process, session and link."""

    def _start_bridge(self, maze: str, scenario: int) -> SimLink:
        self._bridge = BridgeProcess(maze=maze, scenario=scenario).start()
        try:
            self._session = open_session(make_config(connect=[self._bridge.endpoint]))
        except Exception:
            self._bridge.stop()
            raise
        self._link = SimLink(self._session, "sim")
        return self._link

    def close(self) -> None:
        """Close the link and the session, then stop the bridge child (it exits)."""
        if getattr(self, "_bridge", None) is None:
            return
        self._link.close()
        self._session.close()
        self._bridge.stop()
        self._bridge = None


class EmbeddedMazeNav(_EmbeddedBridge, MazeNavEnv):
    """``hddpg/MazeNav-v0``: the flat task with its own bridge."""

    def __init__(self, *, scenario: int = 1, maze: str = "paper", **kwargs: Any) -> None:
        MazeNavEnv.__init__(self, self._start_bridge(maze, scenario), scenario=scenario, **kwargs)


class EmbeddedHierarchicalMazeNav(_EmbeddedBridge, HierarchicalMazeNavEnv):
    """``hddpg/MazeNavHierarchical-v0``: the two-level task with its own bridge."""

    def __init__(self, *, scenario: int = 1, maze: str = "paper", **kwargs: Any) -> None:
        HierarchicalMazeNavEnv.__init__(self, self._start_bridge(maze, scenario), scenario=scenario, **kwargs)


def register() -> None:
    """Register both ids with Gymnasium (idempotent)."""
    for env_id, cls in ((FLAT_ID, EmbeddedMazeNav), (HIERARCHICAL_ID, EmbeddedHierarchicalMazeNav)):
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=f"{__name__}:{cls.__name__}")


register()

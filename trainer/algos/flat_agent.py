"""What the flat baselines share (DDPG, D4PG, TD3): one replay buffer of flat transitions (the
low-level state with the final goal in place of a subgoal; under ``obs.map_view`` the map-aware
state of :mod:`hddpg.map_view` behind it), per-environment action noise, and the update schedule. A subclass builds its networks and :class:`trainer.learning.update.Update`, and
defines :meth:`FlatAgent.choose` (its deterministic action) and :meth:`FlatAgent.update_step`
(one update on freshly sampled batches).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from hddpg.map_view import MapViewSpec
from hddpg.task import progress_reward
from trainer.learning.acting import action_scale, clip_action
from trainer.learning.actor_critic import UpdateSchedule
from trainer.learning.buffers import LOW_FIELDS, ReplayBuffer, low_spec
from trainer.learning.compute import device_of
from trainer.learning.networks import Actor, Critic, FlatMapFeatures, TwinCritic, low_networks
from trainer.config import TrainConfig
from trainer.runtime.env import COLLISION, GOAL, Frame
from trainer.hierarchy.world_tools import WorldToolbox
from trainer.worlds.geodesic import goal_distance
from trainer.worlds.world_source import training_world
from trainer.learning.noise import OUNoise
from trainer.learning.state import load_state, save_state
from trainer.learning.td_terms import Batch
from trainer.learning.update import Update


class FlatAgent:
    """The flat task's acting, storing and learning schedule."""

    name = "flat"
    STATE = ("buffer", "updates", "schedule", "rng", "noise")
    NETWORKS: tuple[str, ...] = ()
    """Attributes a checkpoint saves (:mod:`trainer.learning.state`); subclasses add their own."""

    def __init__(self, cfg: TrainConfig, n_envs: int, seed: int, workspace: list[float]) -> None:
        self.cfg = cfg
        self.device = device_of(cfg.run.device)
        self.obs_spec = cfg.obs.spec()
        hc = cfg.hierarchy
        self.map_spec = MapViewSpec(hc.map_view_size, hc.map_view_cell) if cfg.obs.map_view else None
        self.toolbox = WorldToolbox(cfg, seed) if self.map_spec is not None or cfg.run.worlds else None
        """Each world's map layers and measure, by the name a frame gives (map view, world schedule)."""
        self.obs_dim = self.obs_spec.low_dim + (0 if self.map_spec is None else self.map_spec.dim)
        self.buffer = ReplayBuffer(cfg.learn.buffer_size, low_spec(self.obs_dim))
        self.rng = np.random.default_rng(seed)
        self.noise = [self.exploration(seed + i) for i in range(n_envs)]
        self.scale = action_scale(cfg.task)
        self.task = cfg.task_spec()
        self.goal_distance = (None if cfg.learn.goal_distance == "euclidean" or self.toolbox is not None
                              else goal_distance(cfg.learn.goal_distance, training_world(cfg)))
        """The training measure of the one world (with a toolbox, each world's own is its)."""
        self.schedule = UpdateSchedule(cfg.learn.updates_per_step)
        self.updates = 0
        self.update: Update

    def networks(self, *, twin: bool = False) -> tuple[Actor, Critic | TwinCritic]:
        """A new actor and critic for the flat state (reading the map under ``obs.map_view``)."""
        spec, low_dim, goal_columns = self.map_spec, self.obs_spec.low_dim, self.obs_spec.goal_columns
        features = None if spec is None else (lambda: FlatMapFeatures(low_dim, goal_columns, spec))
        return low_networks(self.obs_dim, self.cfg.task, twin=twin, device=self.device, features=features)

    def obs(self, frame: Frame) -> np.ndarray:
        """The flat state of a frame: the low-level state toward the final goal, and under
        ``obs.map_view`` the map-aware state of the robot toward it in the frame's world."""
        if self.map_spec is None or self.toolbox is None:
            return frame.flat_obs
        view = self.toolbox.get(frame.world).high_state((frame.odom.x, frame.odom.y), frame.goal, self.map_spec)
        return np.concatenate([frame.flat_obs, view]).astype(np.float32)

    def exploration(self, seed: int) -> OUNoise:
        """The action noise of one environment: Ornstein-Uhlenbeck, as in the authors' baselines."""
        return OUNoise(2, self.cfg.noise.ou_theta, self.cfg.noise.ou_sigma, seed=seed)

    def choose(self, obs: np.ndarray, goal: tuple[float, float]) -> np.ndarray:
        """The deterministic action for a flat observation."""
        raise NotImplementedError

    def update_step(self) -> dict[str, float]:
        """One update on batches sampled now; its scalars."""
        raise NotImplementedError

    # ------------------------------------------------------------------ acting and storing
    def start_episode(self, env: int, frame: Frame) -> None:
        self.noise[env].reset()

    def act(self, env: int, frame: Frame, *, explore: bool = True) -> np.ndarray:
        a = self.choose(self.obs(frame), frame.goal)
        if explore:
            a = a + self.noise[env]() * self.scale.numpy()
        return clip_action(a, self.cfg.task)

    def observe(self, env: int, frame: Frame, action: np.ndarray, reward: float, nxt: Frame,
                terminal: bool, *, store: bool = True) -> float:
        """Store the flat transition; returns the reward the agent learns from: the flat score's,
        or with ``learn.goal_distance`` geodesic the same reward on the maze's shortest path."""
        if self.cfg.learn.goal_distance != "euclidean":
            measure = self.goal_distance if self.toolbox is None else self.toolbox.get(frame.world).goal_distance
            assert measure is not None
            before, after = measure(np.array([frame.pose[:2], nxt.pose[:2]]), np.array(frame.goal))
            reward = progress_reward(float(before), float(after), collided=nxt.event == COLLISION,
                                     arrived=nxt.event == GOAL, spec=self.task)
        if store:
            self.buffer.add(obs=self.obs(frame), goal=frame.goal, action=action, reward=reward,
                            next_obs=self.obs(nxt), done=float(terminal), pose=frame.pose,
                            next_pose=nxt.pose, collided=float(nxt.event == COLLISION),
                            terminal=float(terminal), next=-1, remaining=-1)
        return reward

    def end_episode(self, env: int) -> None:
        """Nothing to adapt: the action noise has a fixed scale."""

    def subgoal(self, env: int) -> None:
        """A flat agent follows no subgoal."""
        return None

    # ------------------------------------------------------------------ learning
    def learn(self, new_steps: int) -> dict[str, float]:
        """The updates ``new_steps`` collected steps pay for (none until the buffer holds a batch)."""
        n = self.schedule.due(new_steps)
        if len(self.buffer) < self.cfg.learn.batch_size:
            return {}
        out: dict[str, float] = {}
        for _ in range(n):
            out = self.update_step()
            self.updates += 1
        return out

    def sample(self) -> Batch:
        """A uniformly sampled minibatch on the learning device."""
        lc = self.cfg.learn
        fields = self.buffer.tensors(self.buffer.sample_indices(lc.batch_size, self.rng), LOW_FIELDS)
        return Batch.low(fields, lc.reward_scale, self.device)

    # ------------------------------------------------------------------ bookkeeping
    def sigma(self) -> dict[str, float]:
        return {"sigma": self.noise[0].sigma}

    def compile_seconds(self) -> float:
        return self.update.compile_s

    def episode_stats(self, env: int) -> dict[str, float]:
        """Nothing beyond the runner's own episode statistics."""
        return {}

    def state_dict(self) -> dict[str, Any]:
        return save_state(self, self.STATE)

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if "credit" in state and "schedule" not in state:  # written before the schedule saved itself
            state = {**state, "schedule": {"credit": state["credit"]}}
        load_state(self, self.STATE, state)

    def policies(self) -> dict[str, torch.nn.Module]:
        raise NotImplementedError

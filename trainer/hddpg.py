"""HDDPG: hierarchical DDPG with off-policy correction and adaptive parameter-space noise
(the paper's Algorithm 1).

- The high level sees (x, y, goal x, goal y) and proposes an absolute subgoal within 1 m of the
  robot, when the episode starts, when the subgoal is reached, or after 100 low-level steps.
- The low level sees the 16-value state (beams, previous action, heading and distance to the
  subgoal, final goal) plus the subgoal, and commands (v, w).
- Rewards: R^l per step toward the subgoal; R^h = r^h + kappa * sum R^l over the segment
  (:mod:`hddpg.task`). A segment ends the low level's episode when the subgoal is reached.
- Both levels learn by :func:`trainer.ddpg.ddpg_update` from their own buffers once these hold
  a batch; the high level's sampled subgoals are relabelled by :mod:`trainer.correction`.
- Both actors explore with adaptive parameter-space noise, perturbed at every episode start and
  adapted after every episode.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from hddpg.task import (TaskSpec, Workspace, clip_subgoal, distance, high_reward, progress_reward,
                        reached)
from trainer.actor_critic import ActorCritic, UpdateSchedule
from trainer.buffers import LOW_FIELDS, HighBuffer, ReplayBuffer, low_spec
from trainer.compute import device_of, fused_update
from trainer.config import TrainConfig
from trainer.correction import off_policy_correction
from trainer.fused_update import Batch
from trainer.hindsight import EpisodeLinks, relabel, relabel_high
from trainer.ddpg import act, action_scale, clip_action, ddpg_step, low_batch, low_networks, to_device
from trainer.env import COLLISION, GOAL, Frame
from trainer.networks import HighActor, HighCritic
from trainer.noise import ParameterNoise, actor_copies

HIGH_STATE_DIM = 4


@dataclass
class SegmentState:
    """The subgoal an environment is following and what its segment has collected."""

    subgoal: tuple[float, float] = (0.0, 0.0)
    start_state: np.ndarray = field(default_factory=lambda: np.zeros(HIGH_STATE_DIM, np.float32))
    low_indices: list[int] = field(default_factory=list)
    reward: float = 0.0
    needs_subgoal: bool = True


class HDDPGAgent:
    """Hierarchical DDPG over N environments (a perturbed actor pair per environment)."""

    name = "hddpg"

    def __init__(self, cfg: TrainConfig, n_envs: int, seed: int, workspace: list[float]) -> None:
        self.cfg = cfg
        lc, hc, nc = cfg.learn, cfg.hierarchy, cfg.noise
        self.task = TaskSpec(subgoal_radius=hc.subgoal_radius, subgoal_steps=hc.subgoal_steps,
                             kappa=hc.kappa, v_max=cfg.task.v_max, w_max=cfg.task.w_max,
                             reach_radius=cfg.task.reach_radius)
        self.workspace = Workspace(*workspace)
        self.device = device = device_of(cfg.run.device)
        self.low = ActorCritic(*low_networks(cfg, device), lc.lr_actor, lc.lr_critic)
        high_actor = HighActor(HIGH_STATE_DIM, hc.subgoal_radius, workspace, layer_norm=lc.layer_norm,
                               min_distance=hc.min_subgoal_distance, goal_frame=hc.subgoal_frame == "goal")
        self.high = ActorCritic(high_actor.to(device), HighCritic(HIGH_STATE_DIM).to(device), lc.lr_actor,
                                lc.lr_critic)
        self.low_fused = fused_update(cfg, [self.low], device=device)
        self.high_fused = fused_update(cfg, [self.high], device=device)
        self.low_buffer = ReplayBuffer(lc.buffer_size, low_spec(cfg.obs.n_beams + 6))
        self.high_buffer = HighBuffer(hc.high_buffer_size, HIGH_STATE_DIM, hc.subgoal_steps)
        self.low_noise = ParameterNoise(nc.param_sigma, nc.param_target, nc.param_alpha, seed=seed)
        self.high_noise = ParameterNoise(nc.param_sigma, nc.high_param_target or nc.param_target,
                                         nc.param_alpha, seed=seed + 1)
        self.low_copies = actor_copies(self.low.actor, n_envs)
        self.high_copies = actor_copies(self.high.actor, n_envs)
        self.segments = [SegmentState() for _ in range(n_envs)]
        self.counts = [{"subgoals": 0, "subgoals_reached": 0} for _ in range(n_envs)]
        self._high_mode = hc.high_reward
        self.links = EpisodeLinks(n_envs)
        self.high_links = EpisodeLinks(n_envs)
        self._since_adapt = 0
        self.rng = np.random.default_rng(seed)
        self.generator = torch.Generator().manual_seed(seed + 2)
        self.scale = action_scale(cfg).to(device)
        self.low_schedule = UpdateSchedule(lc.updates_per_step)
        self.high_schedule = UpdateSchedule(lc.high_updates_per_step)
        self.updates = 0
        self.high_updates = 0
        self.relabelled = 0
        self._ws_low = torch.tensor(workspace[0::2], dtype=torch.float32, device=device)
        self._ws_high = torch.tensor(workspace[1::2], dtype=torch.float32, device=device)

    # ------------------------------------------------------------------ acting
    def start_episode(self, env: int, frame: Frame) -> None:
        """Perturb both actors of this environment with the current sigmas; a fresh segment."""
        self.low_noise.perturb(self.low.actor, self.low_copies[env])
        self.high_noise.perturb(self.high.actor, self.high_copies[env])
        self.segments[env] = SegmentState()
        self.counts[env] = {"subgoals": 0, "subgoals_reached": 0}
        self.links.drop(env)
        self.high_links.drop(env)

    def propose_subgoal(self, high_state: np.ndarray, x: float, y: float, *, actor: torch.nn.Module
                        ) -> tuple[float, float]:
        """An absolute subgoal from a high actor, constrained to the subgoal region."""
        with torch.no_grad():
            raw = actor(torch.from_numpy(high_state)[None].to(self.device))[0].cpu().numpy()
        return clip_subgoal(x, y, raw, self.task, self.workspace)

    def random_subgoal(self, x: float, y: float) -> tuple[float, float]:
        """A subgoal drawn uniformly in the subgoal region (the ring between the minimum subgoal
        distance and the radius, inside the workspace)."""
        hc = self.cfg.hierarchy
        r_min, r_max = hc.min_subgoal_distance, hc.subgoal_radius
        radius = np.sqrt(self.rng.uniform(r_min ** 2, r_max ** 2))
        angle = self.rng.uniform(-np.pi, np.pi)
        proposal = np.array([x + radius * np.cos(angle), y + radius * np.sin(angle)])
        return clip_subgoal(x, y, proposal, self.task, self.workspace)

    def act(self, env: int, frame: Frame, *, explore: bool = True) -> np.ndarray:
        """(v, w) for this environment; chooses a new subgoal first when one is due."""
        seg = self.segments[env]
        if seg.needs_subgoal:
            high_state = frame.high_obs
            hc = self.cfg.hierarchy
            if explore and (self.low_buffer.total < hc.random_subgoal_steps
                            or self.rng.random() < hc.random_subgoal_prob):
                seg.subgoal = self.random_subgoal(frame.odom.x, frame.odom.y)
            else:
                actor = self.high_copies[env] if explore else self.high.actor
                seg.subgoal = self.propose_subgoal(high_state, frame.odom.x, frame.odom.y, actor=actor)
            seg.start_state = high_state
            seg.low_indices, seg.reward, seg.needs_subgoal = [], 0.0, False
            self.counts[env]["subgoals"] += 1
        low_actor = self.low_copies[env] if explore else self.low.actor
        return clip_action(act(low_actor, frame.low_obs(seg.subgoal), seg.subgoal), self.cfg)

    def subgoal(self, env: int) -> tuple[float, float]:
        """The subgoal environment ``env`` is following."""
        return self.segments[env].subgoal

    # ------------------------------------------------------------------ storing
    def observe(self, env: int, frame: Frame, action: np.ndarray, reward: float, nxt: Frame,
                terminal: bool, *, store: bool = True) -> float:
        """Store the low transition and close the segment (a high transition) when it ends;
        returns the low-level reward. With ``store=False`` (evaluation) only the subgoal
        bookkeeping happens."""
        seg = self.segments[env]
        sg = seg.subgoal
        collided = nxt.event == COLLISION
        goal_reached = nxt.event == GOAL
        arrived = reached(nxt.odom.x, nxt.odom.y, sg[0], sg[1], self.task)
        r_low = progress_reward(distance(frame.odom.x, frame.odom.y, *sg),
                                distance(nxt.odom.x, nxt.odom.y, *sg),
                                collided=collided, arrived=arrived, spec=self.task)
        low_done = collided or arrived or terminal
        index = -1
        if store:
            index = self.low_buffer.add(obs=frame.low_obs(sg), goal=sg, action=action, reward=r_low,
                                        next_obs=nxt.low_obs(sg), done=float(low_done), pose=frame.pose,
                                        next_pose=nxt.pose, collided=float(collided),
                                        terminal=float(terminal), next=-1, remaining=-1)
            self.links.append(env, index)
        seg.low_indices.append(index)
        seg.reward += self._high_part(r_low, arrived, collided, frame, nxt)
        self.counts[env]["subgoals_reached"] += int(arrived)
        if arrived or nxt.event is not None or len(seg.low_indices) >= self.task.subgoal_steps:
            if store:
                r_high = high_reward(seg.reward, collided=collided, goal_reached=goal_reached,
                                     spec=self.task) + self.goal_shaping(seg.start_state, nxt.high_obs)
                h = self.high_buffer.add_transition(
                    self.low_buffer, seg.low_indices, state=seg.start_state, subgoal=sg, reward=r_high,
                    next_state=nxt.high_obs, done=float(collided or goal_reached),
                    low_part=self.task.kappa * seg.reward, collided=float(collided))
                self.high_links.append(env, h)
            seg.needs_subgoal = True
        return r_low

    def _high_part(self, r_low: float, arrived: bool, collided: bool, frame: Frame, nxt: Frame) -> float:
        """What one step adds to the sum kappa weighs in R^h (``hierarchy.high_reward``)."""
        if self._high_mode == "paper":
            return r_low
        if self._high_mode == "progress":
            return r_low - (self.task.reach_reward if arrived and not collided else 0.0)
        g = frame.goal
        return progress_reward(distance(frame.odom.x, frame.odom.y, *g), distance(nxt.odom.x, nxt.odom.y, *g),
                               collided=False, arrived=False, spec=self.task)

    def goal_shaping(self, state: np.ndarray, next_state: np.ndarray) -> float:
        """``hierarchy.goal_shaping`` times the decrease of the distance to the final goal
        (potential-based shaping, Ng et al. 1999: it guides exploration without changing the
        optimal policy)."""
        c = self.cfg.hierarchy.goal_shaping
        if c == 0.0:
            return 0.0
        gx, gy = float(state[2]), float(state[3])
        return c * (distance(float(state[0]), float(state[1]), gx, gy)
                    - distance(float(next_state[0]), float(next_state[1]), gx, gy))

    def end_episode(self, env: int, completed: bool) -> None:
        """Adapt both sigmas from this environment's perturbed actors (completed episodes only,
        unless ``noise.adapt_interval`` adapts them every so many steps instead)."""
        if self.cfg.hierarchy.hindsight_window:
            self._hindsight_windows(self.links.running[env])
        self.links.close(env, self.low_buffer)
        self.high_links.close(env, self.high_buffer)
        if completed and self.cfg.noise.adapt_interval == 0:
            self._adapt(env)

    def _hindsight_windows(self, episode: list[int]) -> None:
        """High-level transitions "as if the subgoal had been where the robot got to" for windows
        of the episode (Levy et al. 2019, https://arxiv.org/abs/1712.00948): every stretch of
        driving tells the high level what a subgoal there leads to."""
        hc, d = self.cfg.hierarchy, self.low_buffer.data
        idx = np.asarray(episode, dtype=np.int64)
        if idx.size == 0 or not self.low_buffer.resident(idx[0]):
            return
        pos = idx % self.low_buffer.capacity
        for start in range(0, len(pos), hc.hindsight_stride):
            window = pos[start:start + hc.hindsight_window]
            first, last = window[0], window[-1]
            goal = d["obs"][first, -2:].astype(np.float64)
            p0, p1 = d["pose"][window, :2].astype(np.float64), d["next_pose"][window, :2].astype(np.float64)
            dec = np.hypot(*(p0 - goal).T) - np.hypot(*(p1 - goal).T)
            steps = np.where(dec > self.task.progress_epsilon, self.task.progress_gain * dec, self.task.regress_reward)
            ends_episode = last == pos[-1]
            collided = bool(ends_episode and d["collided"][last] > 0)
            reached_goal = bool(ends_episode and d["terminal"][last] > 0 and not collided)
            low_part = self.task.kappa * float(steps.sum())
            state = np.array([*p0[0], *goal], np.float32)
            next_state = np.array([*p1[-1], *goal], np.float32)
            reward = (low_part + (self.task.high_collision_reward if collided else 0.0)
                      + (self.task.high_goal_reward if reached_goal else 0.0) + self.goal_shaping(state, next_state))
            self.high_buffer.add_transition(self.low_buffer, list(idx[start:start + hc.hindsight_window]),
                                            state=state, subgoal=p1[-1].astype(np.float32), reward=reward,
                                            next_state=next_state, done=float(collided or reached_goal),
                                            low_part=low_part, collided=float(collided))

    def episode_stats(self, env: int) -> dict[str, float]:
        """Subgoals chosen and reached in this environment's episode."""
        return dict(self.counts[env])

    @torch.no_grad()
    def _adapt(self, env: int) -> None:
        batch = self.cfg.noise.adapt_batch
        if len(self.low_buffer):
            b = to_device(self.low_buffer.tensors(self.low_buffer.sample_indices(batch, self.rng), ("obs", "goal")),
                          self.device)
            d = ParameterNoise.distance(self.low.actor(b["obs"], b["goal"]),
                                        self.low_copies[env](b["obs"], b["goal"]), self.scale)
            self.low_noise.adapt(d)
        if len(self.high_buffer):
            s = self.high_buffer.tensors(self.high_buffer.sample_indices(batch, self.rng), ("state",))["state"]
            s = s.to(self.device)
            d = ParameterNoise.distance(self.high.actor(s), self.high_copies[env](s), self.task.subgoal_radius)
            self.high_noise.adapt(d)

    # ------------------------------------------------------------------ learning
    def learn(self, new_steps: int) -> dict[str, float]:
        """The updates ``new_steps`` collected steps pay for, on each level whose buffer holds a batch."""
        lc = self.cfg.learn
        out: dict[str, float] = {}
        interval = self.cfg.noise.adapt_interval
        if interval:
            self._since_adapt += new_steps
            if self._since_adapt >= interval:
                self._since_adapt = 0
                self._adapt(0)
        n_low, n_high = self.low_schedule.due(new_steps), self.high_schedule.due(new_steps)
        if len(self.low_buffer) >= max(lc.batch_size, lc.warmup):
            for _ in range(n_low):
                pos = self.low_buffer.sample_indices(lc.batch_size, self.rng)
                b = self.low_buffer.tensors(pos, LOW_FIELDS)
                if lc.her_ratio > 0:
                    b = relabel(self.low_buffer, pos, b, self.rng, ratio=lc.her_ratio,
                                horizon=self.task.subgoal_steps, task=self.task, n_beams=self.cfg.obs.n_beams)
                out = ddpg_step(self.low, self.low_fused, low_batch(to_device(b, self.device), lc.reward_scale), lc)
                self.updates += 1
        if len(self.high_buffer) >= (self.cfg.hierarchy.high_warmup or lc.batch_size):
            for _ in range(n_high):
                pos = self.high_buffer.sample_resident(lc.batch_size, self.low_buffer, self.rng)
                subgoal = self.corrected_subgoals(pos)
                b = self.high_buffer.tensors(pos, ("state", "reward", "next_state", "done"))
                if lc.her_high_ratio > 0:
                    b = relabel_high(self.high_buffer, pos, b, self.rng, ratio=lc.her_high_ratio, task=self.task,
                                     shaping=self.cfg.hierarchy.goal_shaping)
                b = to_device({**b, "subgoal": subgoal}, self.device)
                high = ddpg_step(self.high, self.high_fused, Batch((b["state"],), b["subgoal"], b["reward"] * lc.reward_scale,
                                                                   (b["next_state"],), b["done"]), lc)
                out.update({f"high_{k}": v for k, v in high.items()})
                self.high_updates += 1
        return out

    def corrected_subgoals(self, positions: np.ndarray) -> torch.Tensor:
        """The subgoals of sampled high transitions, relabelled under the current low actor.

        Relabels are cached per transition and recomputed once older than
        ``correction.max_age`` high-level updates (0: recomputed at every sample, the paper's
        literal algorithm).
        """
        cc = self.cfg.correction
        data = self.high_buffer.data
        if not cc.enabled:
            return torch.from_numpy(data["subgoal"][positions])
        stamp = data["relabel_update"][positions]
        stale = (stamp < 0) | (self.high_updates - stamp > cc.max_age) | (cc.max_age == 0)
        todo = np.unique(positions[stale])
        if todo.size:
            seg = self.high_buffer.segments(todo, self.low_buffer).to(self.device)
            t = to_device(self.high_buffer.tensors(todo, ("subgoal", "state", "next_state")), self.device)
            best, _ = off_policy_correction(
                self.low.actor, seg, t["subgoal"], t["state"][:, :2], t["next_state"][:, :2],
                radius=self.task.subgoal_radius, low=self._ws_low, high=self._ws_high,
                scale=self.scale, n_beams=self.cfg.obs.n_beams, n_random=cc.candidates - 2,
                generator=self.generator)
            data["relabeled"][todo] = best.cpu().numpy()
            data["relabel_update"][todo] = self.high_updates
            self.relabelled += int(todo.size)
        return torch.from_numpy(data["relabeled"][positions])

    # ------------------------------------------------------------------ bookkeeping
    def sigma(self) -> dict[str, float]:
        return {"sigma_low": self.low_noise.sigma, "sigma_high": self.high_noise.sigma}

    def compile_seconds(self) -> float:
        """Seconds spent compiling fused updates (0 on the plain path)."""
        return sum(f.compile_s for f in (self.low_fused, self.high_fused) if f is not None)

    def state_dict(self) -> dict[str, Any]:
        return {"low": self.low.state_dict(), "high": self.high.state_dict(),
                "low_buffer": self.low_buffer.state_dict(), "high_buffer": self.high_buffer.state_dict(),
                "low_noise": self.low_noise.state_dict(), "high_noise": self.high_noise.state_dict(),
                "rng": self.rng.bit_generator.state, "generator": self.generator.get_state(),
                "updates": self.updates, "high_updates": self.high_updates,
                "relabelled": self.relabelled,
                "credit": (self.low_schedule.credit, self.high_schedule.credit)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.low.load_state_dict(state["low"])
        self.high.load_state_dict(state["high"])
        self.low_buffer.load_state_dict(state["low_buffer"])
        self.high_buffer.load_state_dict(state["high_buffer"])
        self.low_noise.load_state_dict(state["low_noise"])
        self.high_noise.load_state_dict(state["high_noise"])
        self.rng.bit_generator.state = state["rng"]
        self.generator.set_state(state["generator"])
        self.updates, self.high_updates = state["updates"], state["high_updates"]
        self.relabelled = state["relabelled"]
        self.low_schedule.credit, self.high_schedule.credit = state["credit"]

    def policies(self) -> dict[str, torch.nn.Module]:
        """The deterministic networks to evaluate and export."""
        return {"low": self.low.actor, "high": self.high.actor}

"""HDDPG: hierarchical DDPG with off-policy correction and adaptive parameter-space noise (the
paper's Algorithm 1), as this agent runs it in each environment, top to bottom below:

1. an episode starts: perturb both actors with the current sigmas        :meth:`start_episode`
2. a subgoal is due (start, reached, or 100 steps on it): the high actor
   proposes one within 1 m of the robot (:func:`hddpg.task.subgoal_due`)  :meth:`act`
3. the low actor commands (v, w) toward the subgoal                       :meth:`act`
4. store the low transition with R^l toward the subgoal; when the segment
   ends, the high transition with R^h = r^h + kappa * sum (:mod:`hddpg.task`) :meth:`observe`
5. the episode ends: adapt both sigmas                                    :meth:`end_episode`
6. every step: DDPG updates of the low level, and of the high level on
   subgoals relabelled by the off-policy correction                       :meth:`learn`

What this project adds is given to the agent as parts (:mod:`trainer.hierarchy.agent_parts`),
each called where the algorithm reaches it and idle when its option is off: the subgoal test
against the maze's walls (2, ``self.subgoal_test``), imagined transitions after a segment (4,
``self.imagination``), hindsight relabelling of low transitions (6, ``self.hindsight``), the cached
correction (6, ``self.correction``) and the critic's search over drawn subgoals (6,
``self.search``).

The high level sees (x, y, goal x, goal y), or under ``hierarchy.map_view`` the map around the
robot and toward the goal (:mod:`hddpg.map_view`, in the world the episode's frame names:
``run.worlds``); the low level the 16-value state (beams, previous action, heading and distance to
the subgoal, final goal) plus the subgoal, both points in the low level's frame as the server
gives them (:mod:`hddpg.low_frame`, ``hierarchy.low_frame_span``). Both levels learn by
:class:`trainer.learning.update.Update` from their own buffers once these hold a batch.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from hddpg.errors import ConfigError
from hddpg.low_frame import LowFrame
from hddpg.map_view import MapViewSpec
from hddpg.observation import HIGH_DIM
from hddpg.task import (Workspace, clip_subgoal, distance, high_reward, progress_reward, reached,
                        segment_step_reward, subgoal_due)
from trainer.config import TrainConfig
from trainer.hierarchy.agent_parts import Hindsight, Imagination, SubgoalCorrection, SubgoalSearch, SubgoalTest
from trainer.hierarchy.hindsight import EpisodeLinks
from trainer.hierarchy.world_tools import WorldToolbox
from trainer.learning.acting import act, action_scale, clip_action
from trainer.learning.actor_critic import ActorCritic, UpdateSchedule
from trainer.learning.buffers import LOW_FIELDS, HighBuffer, ReplayBuffer, low_spec
from trainer.learning.compute import device_of
from trainer.learning.networks import HighActor, HighCritic, MapFeatures, low_networks
from trainer.learning.noise import OUNoise, ParameterNoise, actor_copies
from trainer.learning.state import load_state, save_state
from trainer.learning.td_terms import Batch, configured_smoothing, to_device
from trainer.learning.update import Update
from trainer.runtime.board import HIGH_PREFIX
from trainer.runtime.env import COLLISION, GOAL, Frame

ANYWHERE = [-1e4, 1e4, -1e4, 1e4]
"""The workspace of a map-aware high level: its subgoals follow the map, not a world's bounds."""


@dataclass
class SegmentState:
    """The subgoal an environment is following and what its segment has collected."""

    subgoal: tuple[float, float] = (0.0, 0.0)
    start_state: np.ndarray = field(default_factory=lambda: np.zeros(HIGH_DIM, np.float32))
    low_indices: list[int] = field(default_factory=list)
    reward: float = 0.0
    needs_subgoal: bool = True


class HDDPGAgent:
    """Hierarchical DDPG over N environments (a perturbed actor pair per environment)."""

    name = "hddpg"
    STATE = ("low", "high", "low_buffer", "high_buffer", "low_noise", "high_noise", "rng", "generator",
             "updates", "high_updates", "relabelled", "low_schedule", "high_schedule", "steps_since_adapt",
             "low_action_noise")
    """Attributes a checkpoint saves (:mod:`trainer.learning.state`)."""
    NETWORKS = ("low", "high")
    """The learned networks (with their targets and optimisers) a warm start takes over."""

    def __init__(self, cfg: TrainConfig, n_envs: int, seed: int, workspace: list[float]) -> None:
        self.cfg = cfg
        lc, hc, nc = cfg.learn, cfg.hierarchy, cfg.noise
        self.task = cfg.task_spec()
        self.obs_spec = cfg.obs.spec()
        self.map_spec = MapViewSpec(hc.map_view_size, hc.map_view_cell) if hc.map_view else None
        if self.map_spec is not None:
            workspace = list(ANYWHERE)
        self.workspace_bounds = list(workspace)
        self.workspace = Workspace(*workspace)
        if cfg.run.worlds and not (cfg.anywhere.enabled and n_envs == 1):
            raise ConfigError(f"run.worlds draws its pairs over a schedule of worlds followed one at a time: it needs "
                              f"anywhere.enabled: true and one environment (got {cfg.anywhere.enabled}, {n_envs})")
        self.toolbox = WorldToolbox(cfg, seed)
        self.world_spec: str | None = None
        self.use_world("")
        imagining = [k for k in ("imagined_subgoals", "imagined_anywhere", "imagined_goals", "map_pretrain")
                     if getattr(hc, k)]
        if imagining and (self.sight is None or hc.high_reward != "extrinsic"):
            raise ConfigError(f"hierarchy.{imagining[0]} values subgoals on the maze's map with the extrinsic "
                              "high reward: it needs hierarchy.subgoal_test: line_of_sight and "
                              f"hierarchy.high_reward: extrinsic (got {hc.subgoal_test!r}, {hc.high_reward!r})")
        self.device = device = device_of(cfg.run.device)
        self.low = ActorCritic(*low_networks(self.obs_spec.low_dim, cfg.task,
                                             twin=lc.low_critic == "twin", device=device), lc.lr_actor, lc.lr_critic)
        high_dim = HIGH_DIM if self.map_spec is None else self.map_spec.dim
        ms = self.map_spec
        high_actor = HighActor(high_dim, hc.subgoal_radius, workspace,
                               min_distance=hc.min_subgoal_distance, goal_frame=hc.subgoal_frame == "goal",
                               position_features=hc.position_features, hidden=hc.high_hidden, depth=hc.high_depth,
                               features=None if ms is None else MapFeatures(ms))
        high_critic = HighCritic(high_dim, workspace=workspace, position_features=hc.position_features,
                                 hidden=hc.high_hidden, depth=hc.high_depth,
                                 features=None if ms is None else MapFeatures(ms, radius=hc.subgoal_radius,
                                                                              subgoal=True))
        self.high = ActorCritic(high_actor.to(device), high_critic.to(device), lc.lr_actor, lc.lr_critic)
        self.low_update = Update(cfg, [self.low], device=device)
        self.high_update = Update(cfg, [self.high], device=device, gamma=lc.high_gamma,
                                  guide_weight=lc.high_search_weight if lc.high_action_search else 0.0)
        self.low_buffer = ReplayBuffer(lc.buffer_size, low_spec(self.obs_spec.low_dim))
        self.high_buffer = HighBuffer(hc.high_buffer_size, high_dim, hc.subgoal_steps)
        self.low_noise = ParameterNoise(nc.param_sigma, nc.param_target, nc.param_alpha, seed=seed)
        self.high_noise = ParameterNoise(nc.param_sigma, nc.param_target, nc.param_alpha, seed=seed + 1)
        self.low_action_noise = ([OUNoise(2, nc.ou_theta, nc.ou_sigma, seed=seed + 3 + i) for i in range(n_envs)]
                                 if nc.low_action_noise == "ou" else [])
        self.low_copies = actor_copies(self.low.actor, n_envs)
        self.high_copies = actor_copies(self.high.actor, n_envs)
        self.low_probe, self.high_probe = actor_copies(self.low.actor, 1)[0], actor_copies(self.high.actor, 1)[0]
        self.segments = [SegmentState() for _ in range(n_envs)]
        self.low_frames = [LowFrame(hc.low_frame_span) for _ in range(n_envs)]
        """The frame each environment's low level reads its subgoal and goal in (hddpg/low_frame.py)."""
        self.counts = [self._no_counts() for _ in range(n_envs)]
        self.links = EpisodeLinks(n_envs)
        self.steps_since_adapt = 0
        self.rng = np.random.default_rng(seed)
        self.generator = torch.Generator().manual_seed(seed + 2)
        self.scale = action_scale(cfg.task).to(device)
        self.low_schedule = UpdateSchedule(lc.updates_per_step)
        self.high_schedule = UpdateSchedule(lc.high_updates_per_step)
        self.updates = 0
        self.high_updates = 0
        self.relabelled = 0
        self.workspace_low = torch.tensor(workspace[0::2], dtype=torch.float32, device=device)
        self.workspace_high = torch.tensor(workspace[1::2], dtype=torch.float32, device=device)
        self.subgoal_test = SubgoalTest(self)
        self.imagination = Imagination(self)
        self.correction = SubgoalCorrection(self)
        self.hindsight = Hindsight(self)
        self.search = SubgoalSearch(self)

    # ------------------------------------------------------------------ the world
    def use_world(self, spec: str) -> None:
        """Measure, test and imagine in the world ``spec`` names ('': the config's own) from now on."""
        tools = self.toolbox.get(spec)
        if spec == self.world_spec and tools is self.tools:
            return
        self.world_spec, self.tools = spec, tools
        self.world, self.goal_distance, self.sight, self.free_points = (tools.world, tools.goal_distance,
                                                                        tools.sight, tools.free_points)

    def high_obs(self, frame: Frame) -> np.ndarray:
        """The high state of a frame (the map-aware one under ``hierarchy.map_view``)."""
        return frame.high_obs if self.map_spec is None else self.high_state((frame.odom.x, frame.odom.y), frame.goal)

    def high_state(self, position: tuple[float, float], goal: tuple[float, float]) -> np.ndarray:
        """The high state of a robot at ``position`` toward ``goal`` in the current world."""
        return self.tools.high_state(position, goal, self.map_spec)

    # ------------------------------------------------------------------ 1. an episode starts
    def start_episode(self, env: int, frame: Frame) -> None:
        """Perturb both actors of this environment with the current sigmas (and reset its low-level
        action noise); a fresh segment, in the world the frame names. A frozen low level
        (``learn.freeze_low``) acts unperturbed."""
        self.use_world(frame.world)
        self.low_frames[env] = LowFrame(self.cfg.hierarchy.low_frame_span)
        if self.cfg.learn.freeze_low:
            self.low_copies[env].load_state_dict(self.low.actor.state_dict())
        else:
            self.low_noise.perturb(self.low.actor, self.low_copies[env])
        if self.low_action_noise:
            self.low_action_noise[env].reset()
        self.high_noise.perturb(self.high.actor, self.high_copies[env])
        self.segments[env] = SegmentState()
        self.counts[env] = self._no_counts()
        self.links.drop(env)

    # ------------------------------------------------------------------ 2-3. acting
    def act(self, env: int, frame: Frame, *, explore: bool = True) -> np.ndarray:
        """(v, w) for this environment; chooses a new subgoal first when one is due."""
        seg = self.segments[env]
        if seg.needs_subgoal:
            if explore:
                self.rng.random()  # a retired option's draw, kept: a seed explores as the shipped bundles' runs did
            actor = self.high_copies[env] if explore else self.high.actor
            seg.subgoal = self.propose_subgoal(self.high_obs(frame), frame.odom.x, frame.odom.y, actor=actor)
            seg.subgoal = self.subgoal_test.follow(env, frame, seg.subgoal, explore=explore)
            seg.start_state = self.high_obs(frame)
            seg.low_indices, seg.reward, seg.needs_subgoal = [], 0.0, False
            self.counts[env]["subgoals"] += 1
        low_actor = self.low_copies[env] if explore else self.low.actor
        action = act(low_actor, *frame.low_input(seg.subgoal, self.low_frames[env]))
        if explore and self.low_action_noise:
            action = action + self.low_action_noise[env]() * self.scale.cpu().numpy()
        return clip_action(action, self.cfg.task)

    def propose_subgoal(self, high_state: np.ndarray, x: float, y: float, *, actor: torch.nn.Module
                        ) -> tuple[float, float]:
        """An absolute subgoal from a high actor, constrained to the subgoal region."""
        with torch.no_grad():
            raw = actor(torch.from_numpy(high_state)[None].to(self.device))[0].cpu().numpy()
        return clip_subgoal(x, y, raw, self.task, self.workspace)

    def random_subgoal(self, x: float, y: float) -> tuple[float, float]:
        """A subgoal drawn uniformly in the subgoal region (the ring between the minimum subgoal
        distance and the radius, inside the workspace)."""
        return clip_subgoal(x, y, self.ring_draws(np.array([[x, y]]), 1)[0, 0], self.task, self.workspace)

    def ring_draws(self, centres: np.ndarray, n: int) -> np.ndarray:
        """``n`` points drawn uniformly (by area) on the subgoal ring around each of the (B, 2)
        ``centres``: (B, n, 2), not yet clipped to the workspace."""
        hc = self.cfg.hierarchy
        radius = np.sqrt(self.rng.uniform(hc.min_subgoal_distance ** 2, hc.subgoal_radius ** 2, size=(len(centres), n)))
        angle = self.rng.uniform(-np.pi, np.pi, size=(len(centres), n))
        return centres[:, None] + np.stack([radius * np.cos(angle), radius * np.sin(angle)], -1)

    def subgoal(self, env: int) -> tuple[float, float]:
        """The subgoal environment ``env`` is following."""
        return self.segments[env].subgoal

    # ------------------------------------------------------------------ 4. storing
    def observe(self, env: int, frame: Frame, action: np.ndarray, reward: float, nxt: Frame,
                terminal: bool, *, store: bool = True) -> float:
        """Store the low transition and close the segment (a high transition) when it ends;
        returns the low-level reward. With ``store=False`` (evaluation) only the subgoal
        bookkeeping happens."""
        seg, task = self.segments[env], self.task
        sg = seg.subgoal
        collided, goal_reached = nxt.event == COLLISION, nxt.event == GOAL
        arrived = reached(nxt.odom.x, nxt.odom.y, sg[0], sg[1], task)
        r_low = progress_reward(distance(frame.odom.x, frame.odom.y, *sg), distance(nxt.odom.x, nxt.odom.y, *sg),
                                collided=collided, arrived=arrived, spec=task)
        index = -1
        if store:
            low_frame = self.low_frames[env]
            obs, target = frame.low_input(sg, low_frame)
            index = self.low_buffer.add(obs=obs, goal=target, action=action, reward=r_low,
                                        next_obs=nxt.low_input(sg, low_frame)[0],
                                        done=float(collided or arrived or terminal),
                                        pose=frame.pose, next_pose=nxt.pose, offset=low_frame.offset,
                                        collided=float(collided),
                                        terminal=float(terminal), next=-1, remaining=-1)
            self.links.append(env, index)
        seg.low_indices.append(index)
        before, after = self.goal_distance(np.array([[frame.odom.x, frame.odom.y], [nxt.odom.x, nxt.odom.y]]),
                                           np.array(frame.goal))
        seg.reward += segment_step_reward(
            self.cfg.hierarchy.high_reward, r_low, arrived=arrived, collided=collided, spec=task,
            goal_progress=(float(before), float(after)))
        self.counts[env]["subgoals_reached"] += int(arrived)
        if nxt.event is not None or subgoal_due(sg, len(seg.low_indices), nxt.odom.x, nxt.odom.y, task):
            if store:
                self._store_segment(env, seg, nxt, collided=collided, goal_reached=goal_reached)
            seg.needs_subgoal = True
        return r_low

    def _store_segment(self, env: int, seg: SegmentState, nxt: Frame, *, collided: bool, goal_reached: bool) -> None:
        """The finished segment as a high-level transition."""
        start, end = seg.start_state, self.high_obs(nxt)
        r_high = high_reward(seg.reward, collided=collided, goal_reached=goal_reached, spec=self.task)
        self.high_buffer.add_transition(
            self.low_buffer, seg.low_indices, state=start, subgoal=seg.subgoal, reward=r_high, next_state=end,
            done=float(collided or goal_reached))
        self.imagination.after_segment(start)

    # ------------------------------------------------------------------ 5. an episode ends
    def end_episode(self, env: int) -> None:
        """The episode links hindsight follows closed, and both sigmas adapted (unless
        ``noise.adapt_interval`` adapts them every so many steps instead)."""
        self.links.close(env, self.low_buffer)
        if self.cfg.noise.adapt_interval == 0:
            self._adapt()

    @torch.no_grad()
    def _adapt(self) -> None:
        """Each sigma moves by the distance between the actor and a fresh perturbation of it at the
        current sigma, measured on buffer states (Plappert et al. 2017)."""
        batch = self.cfg.noise.adapt_batch
        if len(self.low_buffer) and not self.cfg.learn.freeze_low:
            b = to_device(self.low_buffer.tensors(self.low_buffer.sample_indices(batch, self.rng), ("obs", "goal")),
                          self.device)
            noisy = self.low_noise.probe(self.low.actor, self.low_probe)
            self.low_noise.adapt(ParameterNoise.distance(self.low.actor(b["obs"], b["goal"]),
                                                         noisy(b["obs"], b["goal"]), self.scale))
        if len(self.high_buffer):
            s = self.high_buffer.tensors(self.high_buffer.sample_indices(batch, self.rng), ("state",))["state"]
            s = s.to(self.device)
            noisy = self.high_noise.probe(self.high.actor, self.high_probe)
            self.high_noise.adapt(ParameterNoise.distance(self.high.actor(s), noisy(s), self.task.subgoal_radius))

    # ------------------------------------------------------------------ 6. learning
    def learn(self, new_steps: int) -> dict[str, float]:
        """The updates ``new_steps`` collected steps pay for, on each level whose buffer holds a batch."""
        lc = self.cfg.learn
        interval = self.cfg.noise.adapt_interval
        if interval:
            self.steps_since_adapt += new_steps
            if self.steps_since_adapt >= interval:
                self.steps_since_adapt = 0
                self._adapt()
        n_low, n_high = self.low_schedule.due(new_steps), self.high_schedule.due(new_steps)
        out: dict[str, float] = {}
        if len(self.low_buffer) >= lc.batch_size and not lc.freeze_low:
            for _ in range(n_low):
                critic_only = self.updates < lc.low_critic_warmup
                out = self.low_update([self.low_batch()], [self.low_smoothing()], update_actor=not critic_only)[0]
                if critic_only:
                    self.low.soft_update(lc.tau)  # the critic's target follows; the actor's equals the actor
                self.updates += 1
        if len(self.high_buffer) >= (self.cfg.hierarchy.high_warmup or lc.batch_size):
            for _ in range(n_high):
                out.update({f"{HIGH_PREFIX}{k}": v for k, v in self.high_step().items()})
        return out

    def high_step(self) -> dict[str, float]:
        """One high-level update on a sampled batch, counted; its losses."""
        out = self.high_update([self.high_batch()])[0]
        self.high_updates += 1
        return out

    def low_batch(self) -> Batch:
        """A sampled low-level batch, a share relabelled in hindsight (``learn.her_ratio``)."""
        lc = self.cfg.learn
        pos = self.low_buffer.sample_indices(lc.batch_size, self.rng)
        b = self.hindsight.relabel_low(pos, self.low_buffer.tensors(pos, LOW_FIELDS))
        return Batch.low(b, lc.reward_scale, self.device)

    def low_smoothing(self) -> torch.Tensor | None:
        """Target-policy smoothing noise for a low-level update under ``learn.low_critic: twin``."""
        if self.cfg.learn.low_critic != "twin":
            return None
        return configured_smoothing(self.cfg, self.low.actor.scale, self.generator)

    def high_batch(self) -> Batch:
        """A sampled high-level batch with corrected subgoals."""
        lc = self.cfg.learn
        pos = self.high_buffer.sample_resident(lc.batch_size, self.low_buffer, self.rng)
        subgoal = self.correction.subgoals(pos)
        b = self.search.add_guide(self.high_buffer.tensors(pos, ("state", "reward", "next_state", "done")))
        return Batch.high({**b, "subgoal": subgoal}, lc.reward_scale, self.device)

    # ------------------------------------------------------------------ bookkeeping
    def sigma(self) -> dict[str, float]:
        return {"sigma_low": self.low_noise.sigma, "sigma_high": self.high_noise.sigma}

    def compile_seconds(self) -> float:
        return self.low_update.compile_s + self.high_update.compile_s

    def _no_counts(self) -> dict[str, int]:
        """An episode's subgoal counts before it starts (blocked ones only under a subgoal test)."""
        return {"subgoals": 0, "subgoals_reached": 0, **({"subgoals_blocked": 0} if self.sight else {}),
                **({"subgoals_snapped": 0} if self.sight and self.cfg.hierarchy.subgoal_snap else {})}

    def episode_stats(self, env: int) -> dict[str, float]:
        """Subgoals chosen, reached (and blocked) in this environment's episode."""
        return dict(self.counts[env])

    def state_dict(self) -> dict[str, Any]:
        return save_state(self, self.STATE)

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if "credit" in state and "low_schedule" not in state:  # written before the schedules saved themselves
            low, high = state["credit"]
            state = {"steps_since_adapt": 0, **state, "low_schedule": {"credit": low},
                     "high_schedule": {"credit": high}}
        state = {**save_state(self, ("low_action_noise",)), **state}  # written before the option existed
        load_state(self, self.STATE, state)

    def policies(self) -> dict[str, torch.nn.Module]:
        return {"low": self.low.actor, "high": self.high.actor}

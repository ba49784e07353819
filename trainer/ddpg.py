"""DDPG (Lillicrap et al. 2015, https://arxiv.org/abs/1509.02971): the flat baseline, and the
update both levels of HDDPG use.

The flat task gives the actor the low-level state with the final goal in place of a subgoal;
exploration is Ornstein-Uhlenbeck noise on the normalised action (theta 0.15, sigma 0.1), as in
the authors' baseline.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from trainer.actor_critic import ActorCritic, UpdateSchedule, frozen, optimise
from trainer.buffers import LOW_FIELDS, ReplayBuffer, low_spec
from trainer.compute import device_of, fused_update
from trainer.config import LearnConfig, TrainConfig
from trainer.env import Frame
from trainer.fused_update import Batch, FusedUpdate
from trainer.networks import Actor, Critic
from trainer.noise import OUNoise


def ddpg_update(ac: ActorCritic, inputs: tuple[torch.Tensor, ...], action: torch.Tensor,
                reward: torch.Tensor, next_inputs: tuple[torch.Tensor, ...], done: torch.Tensor,
                *, gamma: float, tau: float, max_grad_norm: float,
                preact_penalty: float = 0.0) -> dict[str, float]:
    """One DDPG update.

    ``inputs`` are what the actor takes and the critic takes before the action: ``(obs, goal)``
    for the low level, ``(state,)`` for the high level.
    1. critic: minimise (Q(s, a) - y)^2 with y = r + gamma * (1 - done) * Q'(s', pi'(s'));
    2. actor: maximise Q(s, pi(s)), minus ``preact_penalty`` times the mean square of the
       heads' inputs (0 in the paper; a small value keeps sigmoid and tanh out of saturation,
       where their gradient vanishes and the actor can no longer follow the critic);
    3. targets move by tau.
    Both gradient norms are clipped to ``max_grad_norm``.
    """
    with torch.no_grad():
        next_q = ac.critic_target(*next_inputs, ac.actor_target(*next_inputs))
        target = reward + gamma * (1.0 - done) * next_q
    q = ac.critic(*inputs, action)
    critic_loss = F.mse_loss(q, target)
    critic_norm = optimise(ac.critic_opt, critic_loss, ac.critic, max_grad_norm)
    with frozen(ac.critic):
        action, u = ac.actor.act_and_preactivation(*inputs)
        actor_loss = -ac.critic(*inputs, action).mean()
        if preact_penalty > 0.0:
            actor_loss = actor_loss + preact_penalty * u.pow(2).mean()
    actor_norm = optimise(ac.actor_opt, actor_loss, ac.actor, max_grad_norm)
    ac.soft_update(tau)
    return {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item(),
            "critic_grad_norm": critic_norm, "actor_grad_norm": actor_norm, "q_mean": q.mean().item()}


def ddpg_step(ac: ActorCritic, fused: FusedUpdate | None, batch: Batch, lc: LearnConfig) -> dict[str, float]:
    """One DDPG update of ``ac`` on ``batch``: the fused, compiled graph, or the plain path."""
    if fused is not None:
        return fused([batch])[0]
    return ddpg_update(ac, batch.inputs, batch.action, batch.reward, batch.next_inputs, batch.done,
                       gamma=lc.gamma, tau=lc.tau, max_grad_norm=lc.max_grad_norm, preact_penalty=lc.preact_penalty)


def to_device(batch: dict[str, torch.Tensor], device: torch.device) -> dict[str, torch.Tensor]:
    """A sampled (and relabelled) batch on the learning device."""
    return {k: v.to(device, non_blocking=True) for k, v in batch.items()}


def low_batch(b: dict[str, torch.Tensor], reward_scale: float) -> Batch:
    """The low-level (or flat) update's batch from buffer fields."""
    return Batch((b["obs"], b["goal"]), b["action"], b["reward"] * reward_scale, (b["next_obs"], b["goal"]), b["done"])


def low_networks(cfg: TrainConfig, device: torch.device | None = None) -> tuple[Actor, Critic]:
    """The low-level (or flat) actor and critic of the paper, on ``device``."""
    obs_dim = cfg.obs.n_beams + 6
    actor = Actor(obs_dim, 2, cfg.task.v_max, cfg.task.w_max, layer_norm=cfg.learn.layer_norm)
    return actor.to(device), Critic(obs_dim, 2, 2).to(device)


def action_scale(cfg: TrainConfig) -> torch.Tensor:
    """(v_max, w_max): divides an action into normalised action space."""
    return torch.tensor([cfg.task.v_max, cfg.task.w_max], dtype=torch.float32)


def clip_action(action: np.ndarray, cfg: TrainConfig) -> np.ndarray:
    """Clip (v, w) to the policy limits [0, v_max] x [-w_max, w_max]."""
    return np.clip(action, [0.0, -cfg.task.w_max], [cfg.task.v_max, cfg.task.w_max])


def act(actor: torch.nn.Module, obs: np.ndarray, goal: tuple[float, float]) -> np.ndarray:
    """The actor's (v, w) for one observation (on the actor's device)."""
    device = next(actor.parameters()).device
    with torch.no_grad():
        out = actor(torch.from_numpy(obs)[None].to(device), torch.tensor([goal], dtype=torch.float32, device=device))
    return out[0].cpu().numpy().astype(np.float64)


class FlatAgent:
    """What the flat baselines share: one replay buffer, OU noise per environment, and acting on
    the flat observation (the final goal in place of the subgoal). Subclasses define
    :meth:`choose` (the deterministic action) and :meth:`learn`."""

    name = "flat"

    def __init__(self, cfg: TrainConfig, n_envs: int, seed: int) -> None:
        self.cfg = cfg
        self.device = device_of(cfg.run.device)
        self.buffer = ReplayBuffer(cfg.learn.buffer_size, low_spec(cfg.obs.n_beams + 6))
        self.rng = np.random.default_rng(seed)
        self.noise = [OUNoise(2, cfg.noise.ou_theta, cfg.noise.ou_sigma, seed=seed + i) for i in range(n_envs)]
        self.scale = action_scale(cfg)
        self.schedule = UpdateSchedule(cfg.learn.updates_per_step)
        self.updates = 0

    def choose(self, obs: np.ndarray, goal: tuple[float, float]) -> np.ndarray:
        raise NotImplementedError

    def due(self, new_steps: int) -> int:
        """Updates to run for ``new_steps`` collected steps (0 until the buffer holds a batch)."""
        n = self.schedule.due(new_steps)
        return n if len(self.buffer) >= max(self.cfg.learn.batch_size, self.cfg.learn.warmup) else 0

    def start_episode(self, env: int, frame: Frame) -> None:
        self.noise[env].reset()

    def act(self, env: int, frame: Frame, *, explore: bool = True) -> np.ndarray:
        a = self.choose(frame.flat_obs, frame.goal)
        if explore:
            a = a + self.noise[env]() * self.scale.numpy()
        return clip_action(a, self.cfg)

    def observe(self, env: int, frame: Frame, action: np.ndarray, reward: float, nxt: Frame,
                terminal: bool, *, store: bool = True) -> float:
        """Store the flat transition; returns the reward the agent learns from."""
        if store:
            self.buffer.add(obs=frame.flat_obs, goal=frame.goal, action=action, reward=reward,
                            next_obs=nxt.flat_obs, done=float(terminal), pose=frame.pose,
                            next_pose=nxt.pose, collided=float(nxt.event == "collision"),
                            terminal=float(terminal), next=-1, remaining=-1)
        return reward

    def end_episode(self, env: int, completed: bool) -> None:
        """Nothing to adapt: OU noise has a fixed sigma."""

    def sigma(self) -> dict[str, float]:
        return {"sigma": self.cfg.noise.ou_sigma}

    def compile_seconds(self) -> float:
        """Seconds spent compiling fused updates (0 on the plain path)."""
        fused = getattr(self, "fused", None)
        return fused.compile_s if fused is not None else 0.0

    def episode_stats(self, env: int) -> dict[str, float]:
        """Nothing beyond the runner's own episode statistics."""
        return {}

    def state_dict(self) -> dict[str, Any]:
        return {"buffer": self.buffer.state_dict(), "updates": self.updates,
                "credit": self.schedule.credit, "rng": self.rng.bit_generator.state,
                "noise": [n.state_dict() for n in self.noise]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.buffer.load_state_dict(state["buffer"])
        self.updates = state["updates"]
        self.schedule.credit = state["credit"]
        self.rng.bit_generator.state = state["rng"]
        for n, s in zip(self.noise, state["noise"]):
            n.load_state_dict(s)


class DDPGAgent(FlatAgent):
    """The flat DDPG baseline."""

    name = "ddpg"

    def __init__(self, cfg: TrainConfig, n_envs: int, seed: int) -> None:
        super().__init__(cfg, n_envs, seed)
        self.ac = ActorCritic(*low_networks(cfg, self.device), cfg.learn.lr_actor, cfg.learn.lr_critic)
        self.fused = fused_update(cfg, [self.ac], device=self.device)

    def choose(self, obs: np.ndarray, goal: tuple[float, float]) -> np.ndarray:
        return act(self.ac.actor, obs, goal)

    def learn(self, new_steps: int) -> dict[str, float]:
        """The updates ``new_steps`` collected steps pay for."""
        out: dict[str, float] = {}
        lc = self.cfg.learn
        for _ in range(self.due(new_steps)):
            b = self.buffer.tensors(self.buffer.sample_indices(lc.batch_size, self.rng), LOW_FIELDS)
            out = ddpg_step(self.ac, self.fused, low_batch(to_device(b, self.device), lc.reward_scale), lc)
            self.updates += 1
        return out

    def state_dict(self) -> dict[str, Any]:
        return {**super().state_dict(), "ac": self.ac.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self.ac.load_state_dict(state["ac"])

    def policies(self) -> dict[str, torch.nn.Module]:
        """The deterministic networks to evaluate and export."""
        return {"low": self.ac.actor}

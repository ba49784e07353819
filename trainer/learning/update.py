"""The one off-policy actor-critic update every algorithm here calls (DDPG, D4PG, TD3 and both
levels of HDDPG), generalised the way Stable-Baselines3 writes DDPG as a setting of TD3.

For each actor-critic pair, on its own batch:

1. target: ``y = r + gamma * (1 - done) * min Q'(s', a')`` with ``a' = pi'(s')`` plus the
   optional target-policy smoothing noise, clipped to the actor's limits; the minimum is over the
   critic's heads (a twin critic, TD3) and, with ``min_over_pairs``, over every pair's target
   critic (D4PG);
2. critic: minimise the sum over its heads of ``(Q(s, a) - y)^2``;
3. actor (when ``update_actor``: TD3 delays it): maximise the first head of ``Q(s, pi(s))``,
   minus ``preact_penalty`` times the mean square of the heads' inputs (0 in the paper; a small
   value keeps sigmoid and tanh out of saturation, where their gradient vanishes), minus
   ``guide_weight`` times the squared distance to the batch's ``guide`` actions where it has
   them (the high level's sampled search, ``learn.high_action_search``);
4. both targets move by ``tau`` (with the actor's step).

Both gradient norms are clipped to ``max_grad_norm``. Pairs are updated one after another, so a
later pair's target sees the earlier pair's moved target critic. :class:`Update` runs this
eager path or its compiled twin (:mod:`trainer.learning.fused_update`, the same mathematics as one graph).
"""

from __future__ import annotations

from typing import Sequence

import torch

from trainer.config import TrainConfig
from trainer.learning.actor_critic import ActorCritic, frozen, optimise
from trainer.learning.compute import bf16_products, uses_fused_update
from trainer.learning.fused_update import FusedUpdate
from trainer.learning.td_terms import Batch, Hyper, first_head, guide_loss, head_loss, lowest, smoothed


def td_update(pairs: Sequence[ActorCritic], batches: Sequence[Batch], hyper: Hyper,
              target_noise: Sequence[torch.Tensor | None] | None = None, *, update_actor: bool = True
              ) -> list[dict[str, float]]:
    """One update of each pair on its batch, eagerly (module docstring); per pair its losses,
    gradient norms and mean Q (the actor's entries only when it was updated)."""
    noise = list(target_noise) if target_noise is not None else [None] * len(pairs)
    outs = []
    for ac, b, eps in zip(pairs, batches, noise):
        with torch.no_grad():
            next_action = ac.actor_target(*b.next_inputs)
            if eps is not None:
                next_action = smoothed(next_action, eps, ac.actor.scale)
            critics = [p.critic_target for p in pairs] if hyper.min_over_pairs else [ac.critic_target]
            values = [lowest(c(*b.next_inputs, next_action)) for c in critics]
            next_q = values[0] if len(values) == 1 else torch.stack(values).amin(0)
            target = b.reward + hyper.gamma * (1.0 - b.done) * next_q
        q = ac.critic(*b.inputs, b.action)
        critic_loss = head_loss(q, target)
        out = {"critic_loss": critic_loss.item(), "q_mean": q.mean().item(),
               "critic_grad_norm": optimise(ac.critic_opt, critic_loss, ac.critic, hyper.max_grad_norm)}
        if update_actor:
            with frozen(ac.critic):
                action, u = ac.actor.act_and_preactivation(*b.inputs)
                actor_loss = -first_head(ac.critic(*b.inputs, action)).mean()
                if hyper.preact_penalty > 0.0:
                    actor_loss = actor_loss + hyper.preact_penalty * u.pow(2).mean()
                actor_loss = actor_loss + guide_loss(action, b.guide, hyper.guide_weight)
            out["actor_grad_norm"] = optimise(ac.actor_opt, actor_loss, ac.actor, hyper.max_grad_norm)
            out["actor_loss"] = actor_loss.item()
            ac.soft_update(hyper.tau)
        outs.append(out)
    return outs


class Update:
    """The update of a learner's pairs, eager or fused and compiled (``learn.update_path``,
    :mod:`trainer.learning.compute`)."""

    def __init__(self, cfg: TrainConfig, pairs: Sequence[ActorCritic], *, min_over_pairs: bool = False,
                 device: torch.device, gamma: float | None = None, guide_weight: float = 0.0) -> None:
        """``gamma``: the discount, if not ``learn.gamma``; ``guide_weight``: the pull toward a
        batch's guide actions."""
        lc = cfg.learn
        self.pairs = list(pairs)
        self.hyper = Hyper(gamma=lc.gamma if gamma is None else gamma, tau=lc.tau, max_grad_norm=lc.max_grad_norm,
                           preact_penalty=lc.preact_penalty, min_over_pairs=min_over_pairs, guide_weight=guide_weight)
        self.fused = None
        if uses_fused_update(cfg):
            self.fused = FusedUpdate(self.pairs, self.hyper, bf16=bf16_products(lc.matmul_dtype, device), compile=True)

    def __call__(self, batches: Sequence[Batch], target_noise: Sequence[torch.Tensor | None] | None = None,
                 *, update_actor: bool = True) -> list[dict[str, float]]:
        if self.fused is not None:
            return self.fused(batches, target_noise, update_actor=update_actor)
        return td_update(self.pairs, batches, self.hyper, target_noise, update_actor=update_actor)

    @property
    def compile_s(self) -> float:
        """Seconds spent compiling (0 on the eager path)."""
        return self.fused.compile_s if self.fused is not None else 0.0

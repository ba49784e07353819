"""The DDPG-family update as one function, compiled by ``torch.compile``: targets, the critic's
step, the actor's step and the targets' moves for one or more actor-critic pairs in one graph,
with matrix products optionally in bfloat16 (the CPU's AMX units, or a GPU's tensor cores).

It computes what the eager path computes (:func:`trainer.learning.update.td_update`: ``torch.optim.Adam``,
``clip_grad_norm_``, soft target updates, in that order), written
functionally so that the compiler sees the whole update: one call instead of some 200 small
operations, elementwise work fused, no per-operation Python. Weights, Adam's moments, losses
and targets stay float32; under ``bf16`` only the matrix products' inputs are rounded. The Adam
state lives in the pairs' own ``torch.optim.Adam`` objects (the same ``step``, ``exp_avg`` and
``exp_avg_sq`` tensors), so a checkpoint written on either path resumes on the other.

For several pairs (D4PG) each pair learns from its own batch against the minimum of all target
critics at its own smoothed target action, pair after pair, as the eager path does; a critic
with several heads (TD3's twin) is handled as there, and a call without the actor's update
(TD3's delay) is a second graph.
"""

from __future__ import annotations

import contextlib
import time
from typing import Any, Callable, Sequence

import torch
from torch import nn
from torch.func import functional_call, grad_and_value

from trainer.learning.actor_critic import ActorCritic
from trainer.learning.td_terms import Batch, Hyper, first_head, guide_loss, head_loss, lowest, smoothed

Tensors = list[torch.Tensor]


class _Preactivation(nn.Module):
    """An actor seen through ``act_and_preactivation`` (functional_call calls ``forward``)."""

    def __init__(self, actor: nn.Module) -> None:
        super().__init__()
        self.actor = actor

    def forward(self, *inputs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.actor.act_and_preactivation(*inputs)


class _PairViews:
    """Live views of one :class:`ActorCritic`: parameter and target tensors sharing storage
    with the modules, and the Adam state of its optimisers (created as torch's Adam would)."""

    def __init__(self, ac: ActorCritic) -> None:
        self.ac = ac
        self.actor_names = [n for n, _ in ac.actor.named_parameters()]
        self.critic_names = [n for n, _ in ac.critic.named_parameters()]
        self.actor_buffers = dict(ac.actor.named_buffers())
        self.preact = _Preactivation(ac.actor)
        self.adam = {}
        for role, opt in (("actor", ac.actor_opt), ("critic", ac.critic_opt)):
            group = opt.param_groups[0]
            if group["amsgrad"] or group["weight_decay"] or group["maximize"]:
                raise ValueError(f"the fused update supports plain Adam only ({role} optimiser)")
            self.adam[role] = (float(group["lr"]), *map(float, group["betas"]), float(group["eps"]))

    def tensors(self) -> list[Tensors]:
        """[actor params, critic params, actor targets, critic targets, then per optimiser
        steps, exp_avg, exp_avg_sq], each a list of tensors aliasing the live ones."""
        ac = self.ac
        out = [[p.detach() for p in ac.actor.parameters()], [p.detach() for p in ac.critic.parameters()],
               [p.detach() for p in ac.actor_target.parameters()], [p.detach() for p in ac.critic_target.parameters()]]
        for opt, params in ((ac.actor_opt, list(ac.actor.parameters())), (ac.critic_opt, list(ac.critic.parameters()))):
            states = [_adam_state(opt, p) for p in params]
            out += [[s["step"] for s in states], [s["exp_avg"] for s in states], [s["exp_avg_sq"] for s in states]]
        return out


def _adam_state(opt: torch.optim.Optimizer, p: torch.Tensor) -> dict[str, torch.Tensor]:
    """The Adam state of ``p``, initialised as ``torch.optim.Adam`` does on its first step."""
    state = opt.state[p]
    if not state:
        state["step"] = torch.zeros((), dtype=torch.float32, device=p.device)
        state["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
        state["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
    return state


def _clip_and_adam(params: Tensors, grads: Tensors, steps: Tensors, m: Tensors, v: Tensors,
                   adam: tuple[float, float, float, float], max_norm: float) -> torch.Tensor:
    """clip_grad_norm_ then one Adam step, in place; returns the gradient norm before clipping."""
    lr, beta1, beta2, eps = adam
    norm = torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(g) for g in grads]))
    coef = torch.clamp(max_norm / (norm + 1e-6), max=1.0)
    for p, g, step, m_, v_ in zip(params, grads, steps, m, v):
        g = g * coef
        step.add_(1.0)
        m_.lerp_(g, 1.0 - beta1)
        v_.mul_(beta2).addcmul_(g, g, value=1.0 - beta2)
        t = step.double()  # torch's Adam computes the bias corrections in double precision
        bias1 = (1.0 - beta1 ** t).to(p.dtype)
        bias2_sqrt = (1.0 - beta2 ** t).sqrt().to(p.dtype)
        p.sub_((lr / bias1) * m_ / ((v_.sqrt() / bias2_sqrt).add_(eps)))
    return norm


class FusedUpdate:
    """One update of ``pairs`` (a DDPG learner: one pair; D4PG: two) per call."""

    def __init__(self, pairs: Sequence[ActorCritic], hyper: Hyper, *, bf16: bool, compile: bool) -> None:
        self.views = [_PairViews(ac) for ac in pairs]
        self.hyper = hyper
        self.bf16 = bf16
        weight = next(pairs[0].critic.parameters())
        self.device_type, self.dtype = weight.device.type, weight.dtype  # losses and targets in the weights' dtype
        self._compile = compile
        self._fns: dict[bool, Callable[..., Any]] = {}
        self.compile_s = 0.0
        """Seconds the first call of each graph took (tracing and compiling it)."""

    def __call__(self, batches: Sequence[Batch], next_noise: Sequence[torch.Tensor | None] | None = None,
                 *, update_actor: bool = True) -> list[dict[str, float]]:
        """Update each pair on its batch. ``next_noise`` (already scaled and clipped, or None) is
        added to each pair's target action (target-policy smoothing); ``update_actor`` False
        updates the critics only.

        Returns each pair's critic (and actor) loss, gradient norms and mean Q."""
        state = [v.tensors() for v in self.views]
        noise = list(next_noise) if next_noise is not None else [None] * len(self.views)
        fn = self._fns.get(update_actor)
        started = time.perf_counter()
        if fn is None:
            def update(state: list[list[Tensors]], batches: list[Batch], noise: list[torch.Tensor | None]
                       ) -> list[dict[str, torch.Tensor]]:
                return self._update(state, batches, noise, update_actor)

            fn = self._fns[update_actor] = (torch.compile(update, fullgraph=True, dynamic=False)
                                            if self._compile else update)
            outs = fn(state, list(batches), noise)
            self.compile_s += time.perf_counter() - started
        else:
            outs = fn(state, list(batches), noise)
        return [{k: float(t) for k, t in out.items()} for out in outs]

    def _autocast(self) -> contextlib.AbstractContextManager[Any]:
        return torch.autocast(self.device_type, torch.bfloat16, enabled=self.bf16)

    def _update(self, state: list[list[Tensors]], batches: list[Batch], noise: list[torch.Tensor | None],
                update_actor: bool) -> list[dict[str, torch.Tensor]]:
        h = self.hyper
        outs = []
        for i, (view, tensors, b) in enumerate(zip(self.views, state, batches)):
            pa, pc, ta, tc, a_steps, a_m, a_v, c_steps, c_m, c_v = tensors
            inputs, next_inputs = b.inputs, b.next_inputs
            with torch.no_grad(), self._autocast():
                a_next = functional_call(view.ac.actor, {**dict(zip(view.actor_names, ta)), **view.actor_buffers},
                                         tuple(next_inputs))
                if noise[i] is not None:
                    a_next = smoothed(a_next.to(self.dtype), noise[i], view.actor_buffers["scale"])
                critics = range(len(self.views)) if h.min_over_pairs else [i]
                q_next = torch.stack([lowest(functional_call(self.views[j].ac.critic,
                                                             dict(zip(self.views[j].critic_names, state[j][3])),
                                                             (*next_inputs, a_next)).to(self.dtype))
                                      for j in critics]).amin(0)
                y = b.reward + h.gamma * (1.0 - b.done) * q_next

            def critic_loss(params: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
                with self._autocast():
                    q = functional_call(view.ac.critic, params, (*inputs, b.action)).to(self.dtype)
                return head_loss(q, y), q

            grads, (c_loss, q) = grad_and_value(critic_loss, has_aux=True)(dict(zip(view.critic_names, pc)))
            c_norm = _clip_and_adam(pc, [grads[n] for n in view.critic_names], c_steps, c_m, c_v,
                                    view.adam["critic"], h.max_grad_norm)
            out = {"critic_loss": c_loss, "critic_grad_norm": c_norm, "q_mean": q.mean()}
            outs.append(out)
            if not update_actor:
                continue
            critic_now = dict(zip(view.critic_names, pc))

            def actor_loss(params: dict[str, torch.Tensor]) -> torch.Tensor:
                with self._autocast():
                    action, u = functional_call(view.preact, {**{f"actor.{k}": t for k, t in params.items()},
                                                              **{f"actor.{k}": t for k, t in view.actor_buffers.items()}},
                                                tuple(inputs))
                    loss = -first_head(functional_call(view.ac.critic, critic_now, (*inputs, action))
                                       ).to(self.dtype).mean()
                if h.preact_penalty > 0.0:
                    loss = loss + h.preact_penalty * u.to(self.dtype).pow(2).mean()
                return loss + guide_loss(action.to(self.dtype), b.guide, h.guide_weight)

            a_grads, a_loss = grad_and_value(actor_loss)(dict(zip(view.actor_names, pa)))
            a_norm = _clip_and_adam(pa, [a_grads[n] for n in view.actor_names], a_steps, a_m, a_v,
                                    view.adam["actor"], h.max_grad_norm)
            with torch.no_grad():
                torch._foreach_lerp_(ta + tc, pa + pc, h.tau)
            out.update(actor_loss=a_loss, actor_grad_norm=a_norm)
        return outs

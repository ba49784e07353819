"""HIRO's off-policy correction of high-level transitions (Nachum et al. 2018,
https://arxiv.org/abs/1805.08296), as SPEC section 3 fixes it.

For each sampled high-level transition (subgoal g set at p_t, achieved p_{t+c}), ten candidate
subgoals: g itself, p_{t+c}, and eight draws from N(p_{t+c}, (radius / 2)^2), all clipped to the
subgoal region (the disc of the subgoal radius around p_t, inside the workspace). Each is scored
by the log-likelihood of the segment's actions under the *current* low actor,
``-1/2 * sum_i ||(a_i - pi_l(s_i(g~), g~)) / action_scale||^2``, and the best one replaces g.

The three pitfalls of public ports are handled here: (a) actions are divided by their scale, so
w (+-1 rad/s) does not swamp v (0..0.22 m/s); (b) the low state holds heading and distance to
the subgoal, so each step's state is rebuilt for every candidate from the stored pose;
(c) subgoals are absolute positions everywhere, so no goal-transition function is needed.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from hddpg.observation import ObservationSpec
from trainer.learning.buffers import Segment


def rebuild_low_obs(obs: torch.Tensor, pose: torch.Tensor, subgoals: torch.Tensor,
                    spec: ObservationSpec) -> torch.Tensor:
    """Low states of a segment as they would read for other subgoals.

    ``obs`` (B, L, D) and ``pose`` (B, L, 3) are the stored steps; ``subgoals`` (B, K, 2).
    Returns (B, K, L, D): the same beams, previous action and final goal, with heading and
    distance recomputed for each candidate (the formula of :func:`hddpg.observation.low_observation`).
    """
    b, k = subgoals.shape[:2]
    length, dim = obs.shape[1:]
    x, y, yaw = (pose[:, None, :, i] for i in range(3))                # (B, 1, L)
    gx, gy = subgoals[..., 0:1], subgoals[..., 1:2]                    # (B, K, 1)
    heading = torch.remainder(torch.atan2(gy - y, gx - x) - yaw + math.pi, 2 * math.pi) - math.pi
    dist = torch.hypot(gx - x, gy - y)
    out = obs[:, None].expand(b, k, length, dim).clone()
    out[..., spec.column("subgoal_heading")] = heading
    out[..., spec.column("subgoal_distance")] = dist
    return out


def clip_to_region(points: torch.Tensor, centre: torch.Tensor, radius: float,
                   low: torch.Tensor, high: torch.Tensor) -> torch.Tensor:
    """Project (B, K, 2) points onto the disc of ``radius`` around ``centre`` (B, 2), then into
    the workspace box [low, high] (what :func:`hddpg.task.clip_subgoal` does, batched)."""
    offset = points - centre[:, None]
    norm = torch.linalg.vector_norm(offset, dim=-1, keepdim=True)
    offset = offset * torch.clamp(radius / torch.clamp(norm, min=1e-9), max=1.0)
    return torch.clamp(centre[:, None] + offset, low, high)


def candidate_subgoals(original: torch.Tensor, start: torch.Tensor, end: torch.Tensor, *,
                       radius: float, low: torch.Tensor, high: torch.Tensor, n_random: int,
                       generator: torch.Generator) -> torch.Tensor:
    """(B, 2 + n_random, 2): the original subgoal, the achieved position, and Gaussian draws
    around it with std = radius / 2, clipped to the subgoal region."""
    noise = torch.randn((end.shape[0], n_random, 2), generator=generator).to(end.device) * (radius / 2.0)
    cands = torch.cat([original[:, None], end[:, None], end[:, None] + noise], dim=1)
    return clip_to_region(cands, start, radius, low, high)


@torch.no_grad()
def segment_log_likelihood(low_actor: nn.Module, segment: Segment, candidates: torch.Tensor,
                           scale: torch.Tensor, spec: ObservationSpec) -> torch.Tensor:
    """(B, K) scores ``-1/2 * sum over the segment of ||(a - pi(s(g~), g~)) / scale||^2``."""
    b, k = candidates.shape[:2]
    length, dim = segment.obs.shape[1:]
    obs = rebuild_low_obs(segment.obs, segment.pose, candidates, spec)
    goals = (candidates - segment.offset[:, None])[:, :, None, :].expand(b, k, length, 2)  # in the low frame
    actions = low_actor(obs.reshape(-1, dim), goals.reshape(-1, 2)).reshape(b, k, length, 2)
    err = ((segment.action[:, None] - actions) / scale).pow(2).sum(-1)   # (B, K, L)
    return -0.5 * (err * segment.mask[:, None]).sum(-1)


def off_policy_correction(low_actor: nn.Module, segment: Segment, original: torch.Tensor,
                          start: torch.Tensor, end: torch.Tensor, *, radius: float,
                          low: torch.Tensor, high: torch.Tensor, scale: torch.Tensor,
                          spec: ObservationSpec, n_random: int = 8,
                          generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """The relabelled subgoals (B, 2) and all candidates' scores (B, K); candidate 0 is the
    original, so the chosen subgoal never scores below it."""
    cands = candidate_subgoals(original, start, end, radius=radius, low=low, high=high,
                               n_random=n_random, generator=generator)
    scores = segment_log_likelihood(low_actor, segment, cands, scale, spec)
    best = scores.argmax(dim=1)
    return cands[torch.arange(cands.shape[0], device=cands.device), best], scores

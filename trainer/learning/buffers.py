"""Replay buffers: fixed-size numpy rings with named fields, sampled into torch tensors.

:class:`ReplayBuffer` is generic. The low level (and the flat baselines) store
``obs, goal, action, reward, next_obs, done`` plus the raw ``pose`` the off-policy correction
needs; the high level stores its transitions with the ring positions of their segment's low
transitions (:class:`HighBuffer`), so the segment's beams, previous actions, poses and actions
are read back from the low buffer instead of being copied.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

Spec = dict[str, tuple[tuple[int, ...], Any]]


class ReplayBuffer:
    """A ring buffer of ``capacity`` transitions with the fields of ``spec``."""

    def __init__(self, capacity: int, spec: Spec) -> None:
        self.capacity = int(capacity)
        self.spec = spec
        self.data = {name: np.zeros((self.capacity, *shape), dtype=dtype)
                     for name, (shape, dtype) in spec.items()}
        self.total = 0
        """Transitions ever added (the next one's global index)."""

    def __len__(self) -> int:
        return min(self.total, self.capacity)

    def add(self, **values: Any) -> int:
        """Store one transition; returns its global index."""
        pos = self.total % self.capacity
        for name, value in values.items():
            self.data[name][pos] = value
        self.total += 1
        return self.total - 1

    def resident(self, global_index: np.ndarray | int) -> np.ndarray | bool:
        """True where a global index has not been overwritten yet."""
        return global_index >= self.total - self.capacity

    def sample_indices(self, batch: int, rng: np.random.Generator) -> np.ndarray:
        """Uniform ring positions of ``batch`` stored transitions."""
        return rng.integers(0, len(self), size=batch)

    def tensors(self, positions: np.ndarray, names: tuple[str, ...]) -> dict[str, torch.Tensor]:
        """The named fields at ``positions`` as (CPU) torch tensors."""
        return {n: torch.from_numpy(self.data[n][positions]) for n in names}

    def state_dict(self) -> dict[str, Any]:
        """The stored part of the buffer, for checkpoints."""
        n = len(self)
        return {"total": self.total, "capacity": self.capacity,
                "data": {k: v[:n].copy() for k, v in self.data.items()}}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned."""
        if state["capacity"] != self.capacity:
            raise ValueError(f"buffer capacity {self.capacity} != checkpoint's {state['capacity']}")
        self.total = int(state["total"])
        for k, v in state["data"].items():
            if k in self.data:  # a column an earlier version kept and this one does not is left out
                self.data[k][: len(v)] = v


def low_spec(obs_dim: int) -> Spec:
    """Fields of a low-level (or flat) transition: the learning tuple (``goal``: the subgoal in the
    low level's frame), the raw poses the off-policy correction and hindsight relabelling rebuild
    states from, the ``offset`` of the low level's frame (:mod:`hddpg.low_frame`), and the episode links
    hindsight needs (``next``: global index of the episode's next transition; ``remaining``:
    transitions after this one, -1 while the episode runs)."""
    f32 = np.float32
    return {"obs": ((obs_dim,), f32), "goal": ((2,), f32), "action": ((2,), f32),
            "reward": ((), f32), "next_obs": ((obs_dim,), f32), "done": ((), f32),
            "pose": ((3,), f32), "next_pose": ((3,), f32), "offset": ((2,), f32), "collided": ((), f32),
            "terminal": ((), f32), "next": ((), np.int64), "remaining": ((), np.int32)}


LOW_FIELDS = ("obs", "goal", "action", "reward", "next_obs", "done")


@dataclass
class Segment:
    """A high-level transition's segment read back from the low buffer, padded to ``max_len``."""

    obs: torch.Tensor       # (B, L, obs_dim)
    pose: torch.Tensor      # (B, L, 3)
    action: torch.Tensor    # (B, L, 2)
    mask: torch.Tensor      # (B, L), 1 where a step exists
    offset: torch.Tensor    # (B, 2), the low level's frame in the segment (hddpg.low_frame)

    def to(self, device: torch.device) -> "Segment":
        """The segment on ``device``."""
        return Segment(*(t.to(device, non_blocking=True)
                         for t in (self.obs, self.pose, self.action, self.mask, self.offset)))


class HighBuffer(ReplayBuffer):
    """High-level transitions with their segments (as low-buffer ring positions) and a cache of
    off-policy-corrected subgoals stamped with the update that computed them."""

    def __init__(self, capacity: int, state_dim: int, max_segment: int) -> None:
        f32 = np.float32
        super().__init__(capacity, {
            "state": ((state_dim,), f32), "subgoal": ((2,), f32), "reward": ((), f32),
            "next_state": ((state_dim,), f32), "done": ((), f32),
            "seg": ((max_segment,), np.int32), "seg_len": ((), np.int32),
            "seg_first": ((), np.int64), "relabeled": ((2,), f32), "relabel_update": ((), np.int64)})
        self.max_segment = max_segment

    def add_transition(self, low: ReplayBuffer, segment: list[int], **values: Any) -> int:
        """Store a high transition whose segment is the low transitions ``segment`` (global ids)."""
        if not 0 < len(segment) <= self.max_segment:
            raise ValueError(f"segment of {len(segment)} steps; expected 1..{self.max_segment}")
        seg = np.zeros(self.max_segment, dtype=np.int32)
        seg[: len(segment)] = np.asarray(segment) % low.capacity
        return self.add(seg=seg, seg_len=len(segment), seg_first=segment[0], relabel_update=-1,
                        relabeled=values["subgoal"], **values)

    def add_untried(self, *, state: np.ndarray, subgoal: tuple[float, float], reward: float,
                    terminal: bool = True, next_state: np.ndarray | None = None) -> int:
        """Store a subgoal that was never followed (a blocked proposal, or an imagined one): a
        transition without a segment, which the off-policy correction leaves as it is, to
        ``next_state`` (by default back to the same state), terminal or bootstrapped from it."""
        nxt = state if next_state is None else next_state
        return self.add(state=state, subgoal=subgoal, reward=reward, next_state=nxt, done=float(terminal),
                        seg=np.zeros(self.max_segment, dtype=np.int32), seg_len=0, seg_first=-1,
                        relabeled=subgoal, relabel_update=-1)

    def sample_resident(self, batch: int, low: ReplayBuffer, rng: np.random.Generator) -> np.ndarray:
        """Positions of ``batch`` transitions whose segments are still in the low buffer (or
        that have none)."""
        n = len(self)
        pos = rng.integers(0, n, size=batch)

        def ok() -> np.ndarray:
            return (self.data["seg_len"][pos] == 0) | low.resident(self.data["seg_first"][pos])

        good = ok()
        while not good.all():  # rare: only once the low buffer has wrapped
            pos[~good] = rng.integers(0, n, size=int((~good).sum()))
            good = ok()
        return pos

    def segments(self, positions: np.ndarray, low: ReplayBuffer) -> Segment:
        """Read the segments of high transitions back from the low buffer."""
        seg = self.data["seg"][positions]
        lengths = self.data["seg_len"][positions]
        mask = np.arange(self.max_segment)[None, :] < lengths[:, None]
        return Segment(obs=torch.from_numpy(low.data["obs"][seg]),
                       pose=torch.from_numpy(low.data["pose"][seg]),
                       action=torch.from_numpy(low.data["action"][seg]),
                       mask=torch.from_numpy(mask.astype(np.float32)),
                       offset=torch.from_numpy(low.data["offset"][seg[:, 0]]))

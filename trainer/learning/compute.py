"""Where and how a training computes: its device, its torch threads, the dtype of its matrix
products, and whether updates take the fused, compiled path (:class:`trainer.learning.update.Update`).

Threads: two processes that each use two torch threads on two cores were ten times slower per
update than one thread each (oversubscription), so a training takes its share of the cores this
process may use (divided by the trainings running side by side, ``parallel``) less one, which it
leaves to its bridges and to the Python around the updates; at least one. On this 2-core machine
that is one thread: a second made the fused bf16 update only 10 % faster (4.6 against 5.0 ms).
"""

from __future__ import annotations

import functools
import logging
import os
from pathlib import Path

import torch

from hddpg.errors import ConfigError
from trainer.config import TrainConfig

log = logging.getLogger("trainer")


def usable_cores() -> int:
    """Cores this process may run on (its CPU affinity, which containers and taskset narrow)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def thread_count(requested: int, parallel: int = 1) -> int:
    """``requested`` torch threads, or (0) this training's share of the usable cores less one."""
    return requested or max(1, usable_cores() // max(1, parallel) - 1)


def device_of(name: str) -> torch.device:
    """``cpu``, ``cuda``, or ``auto`` (cuda when torch sees a GPU)."""
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("run.device: cuda, but torch sees no GPU (torch.cuda.is_available() is False)")
    return torch.device(name)


@functools.cache
def cpu_has_amx_bf16() -> bool:
    """True when /proc/cpuinfo lists the AMX-BF16 matrix units (bf16 products several times faster)."""
    try:
        return "amx_bf16" in Path("/proc/cpuinfo").read_text()
    except OSError:
        return False


def bf16_products(setting: str, device: torch.device) -> bool:
    """Whether the updates' matrix products run in bfloat16 (``learn.matmul_dtype``); warns when
    ``bf16`` is asked for on a CPU that would emulate them."""
    if setting == "bf16" and device.type == "cpu" and not cpu_has_amx_bf16():
        log.warning("learn.matmul_dtype: bf16 on a CPU without AMX-BF16 (torch sees %s): its bf16 products "
                    "are emulated, about ten times slower than fp32 here (docs/training.md); 'auto' picks fp32",
                    torch.backends.cpu.get_cpu_capability())
    if setting != "auto":
        return setting == "bf16"
    if device.type == "cuda":
        return torch.cuda.is_bf16_supported()
    return cpu_has_amx_bf16()


def uses_fused_update(cfg: TrainConfig) -> bool:
    """``learn.update_path``: fused, plain, or (auto) fused when the trial is long enough for the
    compilation to pay back (a fused update saves some 5 ms, compiling costs 10-60 s)."""
    lc, rc = cfg.learn, cfg.run
    if lc.update_path != "auto":
        return lc.update_path == "fused"
    budget = rc.step_budget or rc.episodes * rc.max_steps
    return budget >= lc.fused_from_steps

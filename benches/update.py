"""One DDPG update (the low level's networks, batch 256) on each update path, interleaved in one
process: the plain fp32 eager path, the same under bf16 autocast, the fused compiled graph in
fp32 and with bf16 products; milliseconds per update and the ratio to the plain path."""

from __future__ import annotations

import argparse
import time
from typing import Any, Callable

from hddpg.jsonout import emit


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg bench update``."""
    parser.add_argument("--batch", type=int, default=256, help="minibatch size (default 256)")
    parser.add_argument("--updates", type=int, default=300, help="timed updates per path (default 300)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    """Measure and print the figures."""
    import torch

    from trainer.learning.actor_critic import ActorCritic
    from trainer.learning.fused_update import FusedUpdate
    from trainer.learning.networks import Actor, Critic
    from trainer.learning.td_terms import Batch, Hyper
    from trainer.learning.update import td_update

    torch.set_num_threads(args.threads)
    g = torch.Generator().manual_seed(0)
    n = args.batch

    def pair() -> ActorCritic:
        torch.manual_seed(0)
        return ActorCritic(Actor(16, 2, 0.22, 1.0), Critic(16, 2, 2), 1e-3, 1e-3)

    def batch() -> Batch:
        goal = torch.randn(n, 2, generator=g)
        return Batch((torch.randn(n, 16, generator=g), goal), torch.rand(n, 2, generator=g),
                     torch.randn(n, generator=g), (torch.randn(n, 16, generator=g), goal), torch.zeros(n))

    data = [batch() for _ in range(8)]
    hyper = Hyper(gamma=0.99, tau=0.005, max_grad_norm=1.0, preact_penalty=0.01)
    plain_pair = pair()

    def plain(b: Batch) -> Any:
        return td_update([plain_pair], [b], hyper)

    def autocast(b: Batch) -> Any:
        with torch.autocast("cpu", torch.bfloat16):
            return plain(b)

    paths: dict[str, Callable[[Batch], Any]] = {"plain_fp32": plain, "plain_autocast_bf16": autocast}
    compile_s = {}
    for name, bf16 in (("fused_fp32", False), ("fused_bf16", True)):
        fused = FusedUpdate([pair()], hyper, bf16=bf16, compile=True)
        fused([data[0]])
        compile_s[name] = round(fused.compile_s, 1)
        paths[name] = lambda b, f=fused: f([b])
    ms: dict[str, list[float]] = {name: [] for name in paths}
    for _ in range(3):  # interleaved rounds: a busy moment hits every path alike
        for name, fn in paths.items():
            for i in range(20):
                fn(data[i % 8])
            t0 = time.perf_counter()
            for i in range(args.updates):
                fn(data[i % 8])
            ms[name].append((time.perf_counter() - t0) / args.updates * 1e3)
    best = {name: min(v) for name, v in ms.items()}
    emit({"batch": n, "threads": args.threads, "ms_per_update": {k: round(v, 2) for k, v in best.items()},
          "speedup_to_plain": {k: round(best["plain_fp32"] / v, 2) for k, v in best.items()},
          "compile_s": compile_s}, args.json)
    return 0

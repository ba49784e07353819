"""Learning curves like the paper's figures: average score (AS) and success rate (SR) per
episode, the mean over trials with a standard-error band, one line per algorithm; and the paths
of evaluation episodes on the maze."""

from __future__ import annotations

import os
from collections import Counter, defaultdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hddpg.errors import HddpgError
from sim_bridge.animation import distinct
from sim_bridge.render import draw_maze
from trainer.run_files import EPISODES
from trainer.runtime.checkpoint import read_episodes

if TYPE_CHECKING:
    from hddpg.world import World
    from sim_bridge.maze import Maze

COLOURS = {"ddpg": "tab:blue", "d4pg": "tab:orange", "td3": "tab:purple", "hddpg": "tab:green"}
OUTCOME_COLOURS = {"goal": "tab:green", "collision": "tab:red", "timeout": "tab:orange"}


def find_trials(paths: list[Path]) -> list[Path]:
    """Trial folders (holding an episode log) under each path, the path itself included: a run
    folder (``run/trial_k``) or a folder of runs (``s1/<algo>/trial_k``, as ``hddpg bench paper``
    writes them)."""
    found = []
    for p in paths:
        if (p / EPISODES).is_file():
            found.append(p)
        found += sorted(q.parent for q in p.glob(f"*/{EPISODES}"))
        found += sorted(q.parent for q in p.glob(f"*/*/{EPISODES}"))
    if not found:
        raise HddpgError(f"no {EPISODES} under {', '.join(str(p) for p in paths)}")
    return found


def _algo_of(trial: Path) -> tuple[str, int]:
    import yaml

    for cfg in (trial / "config.yaml", trial.parent / "config.yaml"):
        if cfg.is_file():
            run = yaml.safe_load(cfg.read_text()).get("run", {})
            return run.get("algo", "?"), int(run.get("scenario", 0))
    return trial.parent.name, 0


def curves(trials: list[Path], window: int = 20) -> dict[tuple[str, int], dict[str, np.ndarray]]:
    """Per (algo, scenario): AS (moving average of the score) and SR (success rate so far) per
    episode, stacked over trials and cut to the shortest trial."""
    groups: dict[tuple[str, int], list[list[dict[str, Any]]]] = defaultdict(list)
    for t in trials:
        groups[_algo_of(t)].append(read_episodes(t / EPISODES))
    out = {}
    for key, runs in groups.items():
        n = min(len(r) for r in runs)
        if n == 0:
            continue
        scores = np.array([[e["score"] for e in r[:n]] for r in runs])
        success = np.array([[float(e["success"]) for e in r[:n]] for r in runs])
        kernel = np.ones(window)
        counts = np.convolve(np.ones(n), kernel)[:n]
        avg = np.array([np.convolve(s, kernel)[:n] / counts for s in scores])
        sr = np.cumsum(success, axis=1) / np.arange(1, n + 1)
        out[key] = {"as": avg, "sr": sr}
    return out


def plot(paths: list[Path], out: Path, window: int = 20) -> Path:
    """Write the AS and SR curves of the runs under ``paths`` to ``out`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = curves(find_trials(paths), window)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), dpi=110)
    for (algo, scenario), c in sorted(data.items()):
        for ax, key in zip(axes, ("as", "sr")):
            y = c[key] * (100.0 if key == "sr" else 1.0)
            mean = y.mean(axis=0)
            se = y.std(axis=0, ddof=1) / np.sqrt(len(y)) if len(y) > 1 else np.zeros_like(mean)
            x = np.arange(1, len(mean) + 1)
            label = f"{algo.upper()} S{scenario} ({len(y)} trial{'s' * (len(y) > 1)})"
            colour = COLOURS.get(algo)
            ax.plot(x, mean, color=colour, label=label, lw=1.6)
            ax.fill_between(x, mean - se, mean + se, color=colour, alpha=0.25, lw=0)
    axes[0].set_title(f"Average score (moving mean over {window} episodes)")
    axes[0].set_ylabel("AS")
    axes[1].set_title("Success rate so far (train_sr)")
    axes[1].set_ylabel("SR (%)")
    for ax in axes:
        ax.set_xlabel("episode")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("shaded: standard error across trials")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def plot_paths(maze: Maze | World, episodes: list[dict[str, Any]], out: Path, title: str) -> Path:
    """Write the paths of evaluation ``episodes`` (records with ``points`` and ``event``) on
    ``maze`` (or any world) to the PNG ``out``, coloured by outcome, with the subgoals the high level chose
    (records' ``subgoals``) and, for episodes drawn anywhere in the maze, each one's start and
    goal in its outcome's colour; atomically."""
    counts = Counter(e["event"] for e in episodes)
    paths = [(e["points"], OUTCOME_COLOURS.get(e["event"], "0.5"), f"{e['event']} ({counts[e['event']]})")
             for e in episodes]
    chosen = [g for e in episodes for g in distinct(e.get("subgoals", []))]
    pairs = [(tuple(e["points"][0]), tuple(e["goal"]), OUTCOME_COLOURS.get(e["event"], "0.5"))
             for e in episodes] if any(e.get("anywhere") for e in episodes) else []
    tmp = out.with_name(f".{out.stem}.partial{out.suffix}")
    draw_maze(maze, tmp, paths=paths, subgoals=chosen, pairs=pairs, title=title)
    os.replace(tmp, out)
    return out

"""The paper's protocol: trials of DDPG, D4PG and HDDPG on scenarios 1-3 with the paper's
episode budgets (400, 700, 800 episodes of at most 500, 600, 1000 steps), each trial followed
by 100 deterministic evaluation episodes; then ``results.md`` with the paper's tables and the
learning curves.

Interrupted runs resume where they stopped: finished trials are kept, a running one continues
from its checkpoint. ``--keep DIR`` copies each finished trial's compact results (result.json,
summary.json, episodes.jsonl, evaluations.jsonl, config.yaml) into DIR (e.g. under docs/results/,
committed): a trial found there is not run again, and ``--report-only`` builds the page and the
curves from them, so the protocol can be carried over several days and machines; it names the
trials not run yet and those in progress (a run folder with a log and no summary), with the
episodes they have logged.
"""

from __future__ import annotations

import argparse
import json
import logging
import shutil
import time
from pathlib import Path
from typing import Any

from hddpg import config as cfgmod
from hddpg.jsonout import emit
from trainer.config import TrainConfig, config_file, warn_unread_keys
from trainer.run_files import EPISODES

log = logging.getLogger("trainer")

PAPER = {  # train_sr (fraction) and AS, mean of 10 trials (SPEC section 3)
    1: {"ddpg": (0.0075, -834.67), "d4pg": (0.3331, 304.53), "hddpg": (0.8990, 823.56)},
    2: {"ddpg": (0.000045, -1579.00), "d4pg": (0.01116, -342.19), "hddpg": (0.8243, 658.88)},
    3: {"ddpg": (0.0, -2885.79), "d4pg": (0.0, -1477.60), "hddpg": (0.7082, 568.17)},
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg bench paper``."""
    parser.add_argument("--scenarios", nargs="+", type=int, default=[1, 2, 3], help="scenarios")
    parser.add_argument("--algos", nargs="+", default=["ddpg", "d4pg", "hddpg"], help="algorithms")
    parser.add_argument("--trials", type=int, default=3, help="trials per algorithm and scenario")
    parser.add_argument("--config", action="append", default=[], metavar="FILE",
                        help="extra YAML config for every run (its name goes into the results)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override for every run")
    parser.add_argument("--episodes", type=int, help="override the paper's episode budget (shorter runs)")
    parser.add_argument("--eval-episodes", type=int, default=100, help="evaluation episodes per trial")
    parser.add_argument("--out", type=Path, required=True, help="folder of the runs")
    parser.add_argument("--results", type=Path, default=Path("docs/results.md"), help="results page to write")
    parser.add_argument("--keep", type=Path, metavar="DIR",
                        help="copy each finished trial's compact results here (e.g. docs/results/paper); trials "
                             "found here count as finished")
    parser.add_argument("--report-only", action="store_true",
                        help="train nothing: write the page from the trials whose training finished "
                             "(evaluating those not evaluated yet), and name those not run yet or in progress")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


def _trial(args: argparse.Namespace, scenario: int, algo: str, trial: int) -> dict[str, Any]:
    import yaml

    from trainer.evaluation.evaluate import evaluate
    from trainer.training.runner import train_trial

    folder = args.out / f"s{scenario}" / algo / f"trial_{trial}"
    kept = _kept(args, scenario, algo, trial) if args.keep else None
    if (folder / "result.json").is_file():
        if kept is not None:
            _keep(folder, kept)
        return json.loads((folder / "result.json").read_text())
    if kept is not None and (kept / "result.json").is_file():
        return json.loads((kept / "result.json").read_text())
    overrides = list(args.set)  # trial k trains with run.seed + k (seed k by default), as hddpg train does
    if args.episodes:
        overrides.append(f"run.episodes={args.episodes}")
    cfg = cfgmod.load(TrainConfig, [config_file(algo, scenario), *args.config], overrides)
    warn_unread_keys(cfg)
    (folder.parent / "config.yaml").parent.mkdir(parents=True, exist_ok=True)
    (folder.parent / "config.yaml").write_text(yaml.safe_dump(cfgmod.to_dict(cfg), sort_keys=False))
    started = time.monotonic()
    summary = train_trial(cfg, folder, trial, resume=(folder / "checkpoint.pt").is_file(), connect=[], listen=[],
                          quiet=args.quiet)
    ev = evaluate(folder / "checkpoint.pt", episodes=args.eval_episodes, seed=10_000 + trial, quiet=args.quiet)
    result = {"scenario": scenario, "algo": algo, "trial": trial, "train_sr": summary["train_sr"],
              "as": summary["as"], "episodes": summary["episodes"], "steps": summary["steps"],
              "wall_time_s": summary["wall_time_s"], "eval_sr": ev["eval_sr"], "eval_as": ev["as"],
              "mean_episode_length": ev["mean_episode_length"], "collisions": ev["collisions"],
              "timeouts": ev["timeouts"], "session_s": round(time.monotonic() - started, 1)}
    (folder / "result.json").write_text(json.dumps(result, indent=2))
    if kept is not None:
        _keep(folder, kept)
    log.info("s%d %s trial %d: train_sr %.3f AS %.1f eval_sr %.2f (%.0f s)", scenario, algo, trial,
             result["train_sr"], result["as"], result["eval_sr"], result["wall_time_s"])
    return result


def _kept(args: argparse.Namespace, scenario: int, algo: str, trial: int) -> Path:
    """Where ``--keep`` holds a trial's compact results."""
    return args.keep / f"s{scenario}" / algo / f"trial_{trial}"


COMPACT = ("result.json", "summary.json", "episodes.jsonl", "evaluations.jsonl", "best.json")
"""A finished trial's files that ``--keep`` copies (no checkpoints, no event files)."""


def _keep(folder: Path, kept: Path) -> None:
    """Copy a finished trial's compact results (and its run's config) to ``kept``."""
    kept.mkdir(parents=True, exist_ok=True)
    for name in COMPACT:
        if (folder / name).is_file():
            shutil.copy2(folder / name, kept / name)
    if (folder.parent / "config.yaml").is_file():
        shutil.copy2(folder.parent / "config.yaml", kept.parent / "config.yaml")


def _trial_folder(args: argparse.Namespace, scenario: int, algo: str, trial: int) -> Path:
    """The folder holding a trial's results: its run folder, or the kept copy."""
    folder = args.out / f"s{scenario}" / algo / f"trial_{trial}"
    if args.keep and not (folder / "episodes.jsonl").is_file():
        return _kept(args, scenario, algo, trial)
    return folder


def results_markdown(results: list[dict[str, Any]], args: argparse.Namespace) -> str:
    """The results page: per scenario, the paper's table shape beside the paper's numbers."""
    lines = ["# The paper's protocol, reproduced", "",
             f"`hddpg bench paper --scenarios {' '.join(map(str, args.scenarios))} --algos "
             f"{' '.join(args.algos)} --trials {args.trials}"
             + "".join(f" --config {c}" for c in args.config) + "".join(f" --set {s}" for s in args.set)
             + (f" --episodes {args.episodes}" if args.episodes else "") + f" --out {args.out}`", "",
             "train_sr: successes over all training episodes of the trial (the paper's SR); AS: mean flat "
             "score over them; eval_sr: the deterministic policy over "
             f"{args.eval_episodes} episodes with jittered starts after training.", ""]
    for s in args.scenarios:
        rows = [r for r in results if r["scenario"] == s]
        if not rows:
            continue
        trials = sorted({r["trial"] for r in rows})
        lines += [f"## Scenario {s}", "", f"![curves](curves_s{s}.png)", "",
                  "| algorithm | indicator | " + " | ".join(f"trial {t + 1}" for t in trials)
                  + " | mean | paper (mean of 10) |",
                  "|---|---|" + "---|" * len(trials) + "---|---|"]
        for algo in args.algos:
            mine = {r["trial"]: r for r in rows if r["algo"] == algo}
            if not mine:
                continue
            paper = PAPER.get(s, {}).get(algo)
            for key, label, fmt, ref in (("train_sr", "SR", "{:.1%}", paper[0] if paper else None),
                                         ("as", "AS", "{:.1f}", paper[1] if paper else None),
                                         ("eval_sr", "eval_sr", "{:.0%}", None),
                                         ("mean_episode_length", "eval length", "{:.0f}", None),
                                         ("wall_time_s", "wall time (s)", "{:.0f}", None)):
                vals = [mine[t][key] for t in trials if t in mine]
                cells = [fmt.format(mine[t][key]) if t in mine else "-" for t in trials]
                mean = fmt.format(sum(vals) / len(vals)) if vals else "-"
                lines.append(f"| {algo.upper()} | {label} | " + " | ".join(cells)
                             + f" | {mean} | {fmt.format(ref) if ref is not None else ''} |")
        lines.append("")
    total = sum(r["session_s"] for r in results)
    lines.append(f"Time: {total / 3600:.2f} h for the {len(results)} trials with their evaluations "
                 "(as first run; a resumed trial counts its last session only).")
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    """Run (or resume) the protocol and write the results page."""
    from trainer.evaluation.plot import plot
    from trainer.runtime.checkpoint import read_episodes

    results, missing, in_progress = [], [], {}
    for s in args.scenarios:
        for algo in args.algos:
            for t in range(args.trials):
                folder = _trial_folder(args, s, algo, t)
                if args.report_only and not any((folder / f).is_file() for f in ("result.json", "summary.json")):
                    missing.append(f"s{s} {algo} trial {t + 1}")
                    if (folder / EPISODES).is_file() and (logged := len(read_episodes(folder / EPISODES))):
                        in_progress[missing[-1]] = logged
                    continue
                results.append(_trial(args, s, algo, t))
        finished = [_trial_folder(args, s, r["algo"], r["trial"]) for r in results if r["scenario"] == s]
        if finished:
            plot(finished, args.results.parent / f"curves_s{s}.png")
    args.results.parent.mkdir(parents=True, exist_ok=True)
    page = results_markdown(results, args)
    unstarted = [name for name in missing if name not in in_progress]
    if unstarted:
        page += f"\nNot run yet: {', '.join(unstarted)}.\n"
    if in_progress:
        page += ("\nIn progress (the same command without --report-only resumes them from their checkpoints): "
                 + ", ".join(f"{name} ({n} episodes logged)" for name, n in in_progress.items()) + ".\n")
    args.results.write_text(page)
    emit({"results": str(args.results), "trials": results, "missing": missing, "in_progress": in_progress},
         args.json)
    return 0


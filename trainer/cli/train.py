"""Train HDDPG, DDPG, D4PG or TD3 against the Zenoh-published simulator.

By default the trainer starts its own 'hddpg sim' child process (a peer link on loopback, no
router) with one environment per --envs; pass --connect ENDPOINT to use bridges already
running (namespaces NS or NS/0 .. NS/N-1). A run folder holds config.yaml and one folder per
trial with episodes.jsonl, checkpoint.pt (written atomically) and summary.json. Ctrl-C or SIGTERM
stops after the current step and writes the checkpoint; --resume says what it continues from.

examples:
  hddpg train --algo hddpg --scenario 1 --out runs/hddpg_s1
  hddpg train --algo ddpg --scenario 2 --trials 3 --seed 10 --out runs/ddpg_s2
  hddpg train --algo hddpg --scenario 1 --set learn.updates_per_step=0.5 --envs 2 --out runs/fast
  hddpg train --recipe s2 --out runs/s2              # a shipped model from scratch (trainer/recipes/)
  hddpg train --resume runs/hddpg_s1                 # continue a killed run (a recipe's too)
  hddpg train --config trainer/configs/adapt.yaml --map my_map.yaml --init-from models/hddpg_anymap \
      --out runs/my_map                              # fine-tune the map-aware bundle on one map
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import yaml

from hddpg import config as cfgmod
from hddpg.errors import ConfigError
from hddpg.zenoh_link import DEFAULT_ENDPOINT, add_zenoh_arguments
from trainer.config import ALGOS, EMBEDDED_SIM, TrainConfig, config_file, warn_unread_keys
from trainer.recipe import CHOSEN, RECIPE_FILE, load_recipe, recipe_path, save_recipe, saved_recipe
from trainer.recipe import names as recipe_names

log = logging.getLogger("trainer")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg train``."""
    parser.add_argument("--algo", choices=ALGOS, default="hddpg", help="algorithm")
    parser.add_argument("--scenario", type=int, default=1, choices=(1, 2, 3), help="scenario (1-3)")
    parser.add_argument("--recipe", metavar="NAME",
                        help="train a shipped model from scratch, all its stages in one run folder: "
                             f"{', '.join(recipe_names())} (trainer/recipes/NAME.yaml), or a recipe file's path")
    parser.add_argument("--config", action="append", default=[], metavar="FILE",
                        help="extra YAML config on top of trainer/configs/<algo>_s<scenario>.yaml")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override one config value, e.g. --set learn.lr_actor=5e-4")
    parser.add_argument("--trials", type=int, help="independent trials (default: 1)")
    parser.add_argument("--seed", type=int, help="seed of the first trial (default: 0)")
    parser.add_argument("--episodes", type=int, help="episodes per trial (default: the scenario's)")
    parser.add_argument("--max-steps", type=int, help="steps per episode (default: the scenario's)")
    parser.add_argument("--envs", type=int, help="environments collected from at once (default: 1)")
    parser.add_argument("--map", metavar="WORLD", help="train in this world: a map_server YAML, a world file or "
                                                       "random:SEED[:KIND] (bridge.world)")
    parser.add_argument("--init-from", metavar="PATH", help="start the networks from a checkpoint.pt or a bundle "
                                                            "exported with --warm-start (run.init_from)")
    parser.add_argument("--discover", action="store_true",
                        help="use bridges found by their liveliness tokens under --namespace (see hddpg router)")
    parser.add_argument("--out", type=Path, help="run folder")
    parser.add_argument("--resume", type=Path, metavar="DIR", help="continue the run in DIR from its checkpoints")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--print-config", action="store_true", help="print the effective config as YAML and exit")
    parser.add_argument("--json", action="store_true", help="print the run's summary as JSON")
    add_zenoh_arguments(parser, default_namespace="sim",
                        without_flags=f"{EMBEDDED_SIM} (with --discover: connects to {DEFAULT_ENDPOINT})")


def build_config(args: argparse.Namespace):  # -> TrainConfig
    """The run's config: the shipped file, then --config files, then flags and --set."""
    overrides = list(args.set)
    for flag, key in (("trials", "run.trials"), ("seed", "run.seed"), ("episodes", "run.episodes"),
                      ("max_steps", "run.max_steps"), ("envs", "run.envs"), ("map", "bridge.world"),
                      ("init_from", "run.init_from")):
        value = getattr(args, flag)
        if value is not None:
            overrides.append(f"{key}={value}")
    if args.namespace != "sim":
        overrides.append(f"bridge.namespace={args.namespace}")
    if args.discover:
        overrides.append("bridge.discover=true")
    files = [config_file(args.algo, args.scenario), *args.config]
    cfg = cfgmod.load(TrainConfig, files, overrides)
    if cfg.anywhere.to_target and not cfg.anywhere.enabled:
        raise ConfigError("anywhere.to_target draws each episode's start over the maze: it needs "
                          "anywhere.enabled: true (trainer/configs/to_target.yaml sets both)")
    warn_unread_keys(cfg)
    return cfg


def run(args: argparse.Namespace) -> int:
    """Run ``hddpg train``."""
    if args.recipe or (args.resume and (args.resume / RECIPE_FILE).is_file()):
        return run_recipe(args)
    if args.resume:
        out = args.resume
        given = [f"--{name.replace('_', '-')}" for name in ("config", "set", "trials", "seed", "episodes",
                                                           "max_steps", "envs", "out") if getattr(args, name)]
        if given:
            raise ConfigError(f"--resume {out} continues the run with its own config.yaml; "
                              f"{', '.join(given)} cannot change it (start a new run with --out)")
        if not (out / "config.yaml").is_file():
            raise ConfigError(f"--resume {out}: no config.yaml there (not a run folder)")
        cfg = cfgmod.load(TrainConfig, [out / "config.yaml"])
    else:
        cfg = build_config(args)
        if args.print_config:
            print(yaml.safe_dump(cfgmod.to_dict(cfg), sort_keys=False), end="")
            return 0
        if args.out is None:
            raise ConfigError("--out DIR is required (or --resume DIR)")
        out = args.out
        if (out / "config.yaml").is_file():
            raise ConfigError(f"--out {out}: a run is already there (config.yaml); continue it with "
                              f"--resume {out}, or choose another folder")
        out.mkdir(parents=True, exist_ok=True)
        (out / "config.yaml").write_text(yaml.safe_dump(cfgmod.to_dict(cfg), sort_keys=False))
    result = train_run(cfg, out, args, resume=bool(args.resume))
    if args.json:
        print(json.dumps(result))
    return 0


def train_run(cfg, out: Path, args: argparse.Namespace, *, resume: bool) -> dict:
    """Train every trial of ``cfg`` in the run folder ``out`` (continuing it when ``resume``);
    its summary, also written to ``out/summary.json``."""
    from trainer.training.runner import train_trial

    summaries = []
    for trial in range(cfg.run.trials):
        folder = out / f"trial_{trial}"
        done = folder / "summary.json"
        if resume and done.is_file():
            summaries.append(yaml.safe_load(done.read_text()))  # JSON (YAML in older runs: this reads both)
            log.info("trial %d: already finished (%s)", trial, done)
            continue
        connect = list(args.connect)
        if cfg.bridge.discover and not connect and not args.listen:
            connect = [DEFAULT_ENDPOINT]
        summary = train_trial(cfg, folder, trial, resume=resume, connect=connect,
                              listen=args.listen, quiet=args.quiet)
        summaries.append(summary)
        log.info("trial %d: train_sr %.3f, AS %.1f, %d steps in %.0f s", trial, summary["train_sr"],
                 summary["as"], summary["steps"], summary["wall_time_s"])
    result = {"run": str(out), "algo": cfg.run.algo, "scenario": cfg.run.scenario, "trials": summaries,
              "train_sr_mean": sum(s["train_sr"] for s in summaries) / len(summaries),
              "as_mean": sum(s["as"] for s in summaries) / len(summaries)}
    (out / "summary.json").write_text(json.dumps(result, indent=2))
    return result


def run_recipe(args: argparse.Namespace) -> int:
    """``hddpg train --recipe NAME``: its stages in order in one run folder, each warm-starting from
    the previous stage's chosen checkpoint; ``--resume`` continues where it stopped."""
    given = [f"--{name.replace('_', '-')}" for name in ("config", "trials", "seed", "episodes", "max_steps", "envs",
                                                       "map", "init_from") if getattr(args, name, None)]
    given += ["--algo", "--scenario"] if (args.algo, args.scenario) != ("hddpg", 1) else []
    if args.resume:
        out = args.resume
        if given or args.set or args.out:
            raise ConfigError(f"--resume {out} continues the recipe with its own {RECIPE_FILE}; "
                              f"{', '.join(given + ['--set'] * bool(args.set) + ['--out'] * bool(args.out))} "
                              "cannot change it")
        stages = saved_recipe(out)
    else:
        if given:
            raise ConfigError(f"--recipe {args.recipe} takes every value from the recipe; {', '.join(given)} cannot "
                              "change it (--set KEY=VALUE changes a key in every stage)")
        source = recipe_path(args.recipe)
        out = args.out if args.out is not None else Path("OUT")
        overrides = list(args.set) + ([f"bridge.namespace={args.namespace}"] if args.namespace != "sim" else []) + (
            ["bridge.discover=true"] if args.discover else [])
        stages = load_recipe(source, overrides, out)
        if args.print_config:
            for stage in stages:
                print(f"--- # stage {stage.name}, checkpoint {stage.checkpoint}")
                print(yaml.safe_dump(cfgmod.to_dict(stage.config), sort_keys=False), end="")
            return 0
        if args.out is None:
            raise ConfigError("--out DIR is required (or --resume DIR)")
        if (out / RECIPE_FILE).is_file() or (out / "config.yaml").is_file():
            raise ConfigError(f"--out {out}: a run is already there; continue it with --resume {out}, "
                              "or choose another folder")
        out.mkdir(parents=True, exist_ok=True)
        save_recipe(stages, source, out)
    results = []
    for i, stage in enumerate(stages):
        folder = out / stage.name
        warn_unread_keys(stage.config)
        if (folder / "summary.json").is_file():
            log.info("stage %s: already finished (%s)", stage.name, folder)
            results.append(json.loads((folder / "summary.json").read_text()))
            continue
        if i and not stages[i - 1].chosen(out).is_file():
            raise ConfigError(f"stage {stage.name}: the checkpoint it starts from, {stages[i - 1].chosen(out)} "
                              f"(stage {stages[i - 1].name}'s '{stages[i - 1].checkpoint}'), is not there")
        started = (folder / "config.yaml").is_file()
        if not started:
            folder.mkdir(parents=True, exist_ok=True)
            (folder / "config.yaml").write_text(yaml.safe_dump(cfgmod.to_dict(stage.config), sort_keys=False))
        log.info("stage %d of %d: %s (%s)", i + 1, len(stages), stage.name, "resumed" if started else "started")
        results.append(train_run(stage.config, folder, args, resume=started))
    chosen = stages[-1].chosen(out)
    if not chosen.is_file():
        raise ConfigError(f"the recipe's checkpoint to ship, {chosen} (rule '{stages[-1].checkpoint}'), is not there")
    result = {"run": str(out), "checkpoint": str(chosen), "rule": stages[-1].checkpoint,
              "stages": [{"name": s.name, "checkpoint": str(s.chosen(out)), **r} for s, r in zip(stages, results)]}
    (out / CHOSEN).write_text(json.dumps(result, indent=2))
    log.info("the recipe's checkpoint to ship: %s (export it: hddpg export --checkpoint %s --out DIR)", chosen, chosen)
    if args.json:
        print(json.dumps(result))
    return 0

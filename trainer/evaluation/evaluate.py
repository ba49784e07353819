"""Deterministic evaluation of a checkpoint or a bundle against the sim (SPEC section 3,
"Metrics").

No exploration noise; each episode starts at the maze start jittered by up to 0.1 m with a yaw
drawn in [-pi/4, pi/4] (seeded, so two evaluations with the same seed see the same starts) and
lasts at most the scenario's ``max_steps`` unless told otherwise. A checkpoint's policy acts from
this process; a bundle is run by ``hddpg serve`` processes (:mod:`trainer.evaluation.served_policy`) while
the same episode loop watches. Reports ``eval_sr``, ``as`` (the flat score), episode and path
lengths, collisions, time-outs. ``sim_config`` files and ``sim_set`` overrides configure the
embedded sim (the realism model, noise); the result names them.
"""

from __future__ import annotations

import copy
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from hddpg import config as cfgmod
from hddpg.config import from_dict
from hddpg.errors import ConfigError
from hddpg.manifest import MANIFEST
from policy_server.bundle import Bundle, BundleError
from policy_server.config import ServeConfig
from sim_bridge.animation import animate_episode
from sim_bridge.config import SimConfig
from trainer.algos.agent import Agent, make_agent
from trainer.config import TrainConfig
from trainer.config_upgrade import without_notices
from trainer.evaluation.episodes import CheckpointPolicy, Policy, run_episodes, summarise
from trainer.evaluation.plot import plot_paths
from trainer.evaluation.nav_metrics import add_shortest_paths, write_episode_lines
from trainer.evaluation.served_policy import Served, ServedPolicy, bundle_server
from trainer.runtime.bridges import Bridges
from trainer.runtime.checkpoint import load_checkpoint, restore
from trainer.runtime.environments import make_envs
from trainer.worlds.episode_draw import PAIR_STEPS
from trainer.worlds.world_source import bridge_spec, training_world


def load_agent(checkpoint: Path, n_envs: int) -> tuple[Agent, TrainConfig]:
    """The agent and config stored in a checkpoint."""
    state = load_checkpoint(checkpoint)
    cfg = from_dict(TrainConfig, state["config"])
    agent = make_agent(cfg, n_envs, cfg.run.seed, state["workspace"])
    restore(agent, state["agent"], checkpoint)
    return agent, cfg


def bundle_config(bundle: Path) -> TrainConfig:
    """The training config a bundle's manifest records (else the defaults toward its goal). The
    bundle is loaded as its servers will load it, so a bundle they would refuse (checksums,
    links, models unlike their manifest) is refused here in one line, before any sim starts."""
    if not (bundle / MANIFEST).is_file():
        raise ConfigError(f"--bundle {bundle}: not a policy bundle (no {MANIFEST})")
    try:
        manifest = Bundle.load(bundle).manifest
    except BundleError as err:
        raise ConfigError(f"--bundle {bundle}: {err}") from None
    if manifest.training.config:
        with without_notices():
            return from_dict(TrainConfig, manifest.training.config)
    cfg = TrainConfig()
    cfg.run.algo, cfg.run.goal = manifest.algo, list(manifest.goal)
    return cfg


def as_pairs(cfg: TrainConfig, pair_cells: int | None) -> None:
    """Make ``cfg`` draw seeded start/goal pairs uniformly over the sim's own world (``--pairs``),
    with ``pair_cells`` K goals at most K cell moves away, whatever the training drew."""
    aw = cfg.anywhere
    aw.enabled, aw.max_cells, cfg.run.goal = True, pair_cells or 0, []
    aw.to_target = False  # goals drawn too, whatever the training drove to
    aw.steps_per_move = 0  # every pair gets max_steps (PAIR_STEPS)
    aw.max_distance = aw.steps_per_metre = 0.0
    aw.targets = 0.0  # pairs uniform over the maze
    cfg.run.worlds = []  # over the sim's own world, never a training's schedule of worlds (run.worlds)


@dataclass
class Evaluation:
    """One deterministic evaluation: the policy of a ``checkpoint`` (acting from this process), of
    a ``bundle`` (served by ``hddpg serve`` processes) or of another ``served`` policy (its own
    server processes; ``serve_set`` overrides the servers' config), ``episodes`` episodes from the
    scenario's start, or ``pairs`` N seeded random start/goal pairs over the world
    (:mod:`trainer.worlds.episode_draw`), each at most ``max_steps`` (default :data:`PAIR_STEPS`)
    long, with ``pair_cells`` K goals at most K cell moves from their start; in ``envs``
    environments of the embedded sim (in ``world``, :func:`trainer.worlds.world_source.bridge_spec`,
    default the policy's own; configured by ``sim_config`` files and ``sim_set`` overrides) or of the
    bridges at ``connect``/``listen``, under ``namespace`` (default ``bridge.namespace``); ``plot`` a
    PNG of every episode's path and the subgoals on the maze, ``gif`` an animated GIF of the first
    episode; a progress bar on stderr unless ``quiet``, or ``progress``, a bar to advance per
    episode in place of the evaluation's own."""

    checkpoint: Path | None = None
    bundle: Path | None = None
    served: Served | None = None
    episodes: int | None = None
    seed: int | None = None
    envs: int = 1
    connect: list[str] | None = None
    listen: list[str] | None = None
    scenario: int | None = None
    max_steps: int | None = None
    plot: Path | None = None
    gif: Path | None = None
    quiet: bool = False
    sim_config: list[Path] | None = None
    sim_set: list[str] | None = None
    pairs: int | None = None
    pair_cells: int | None = None
    serve_set: list[str] | None = None
    world: str | None = None
    namespace: str | None = None
    episodes_out: Path | None = None
    progress: tqdm | None = None

    def run(self) -> dict[str, Any]:
        """Check the request, run its episodes, summarise them and draw what was asked."""
        if sum(x is not None for x in (self.checkpoint, self.bundle, self.served)) != 1:
            raise ConfigError("evaluate takes exactly one of a checkpoint, a bundle and a served policy")
        if self.bundle is not None:
            self.served = Served(str(self.bundle), bundle_config(self.bundle), bundle_server(self.bundle), bundle=True)
        serve_set = served_overrides(self.serve_set, self.served)
        sim_args = embedded_sim_args(self.sim_config or [], self.sim_set or [], self.connect or self.listen)
        agent, cfg, source = self.policy_source()
        if self.world is not None:
            cfg.bridge.maze, cfg.bridge.world = bridge_spec(self.world)
        if self.namespace is not None:
            cfg.bridge.namespace = self.namespace
        episodes, max_steps = self.fit_task(cfg)
        seed = cfg.eval.seed if self.seed is None else self.seed
        records = self.collect(cfg, agent, episodes, seed, max_steps, sim_args, serve_set)
        where = ({"pairs": len(records), **({"pair_cells": self.pair_cells} if self.pair_cells else {})}
                 if self.pairs is not None else {"scenario": cfg.run.scenario})
        add_shortest_paths(records, cfg)
        result = summarise(records, **source, seed=seed, algo=cfg.run.algo, **where)
        if self.episodes_out is not None:
            write_episode_lines(records, self.episodes_out)
            result["episodes_out"] = str(self.episodes_out)
        if sim_args:
            result["sim_config"] = [str(f) for f in self.sim_config or []]
            result["sim_set"] = list(self.sim_set or [])
        if serve_set:
            result["serve_set"] = list(serve_set)
        self.draw(result, records, cfg, next(iter(source.values())))
        return result

    def policy_source(self) -> tuple[Agent | None, TrainConfig, dict[str, str]]:
        """The checkpoint's agent and config, or the served policy's config (its servers act); what
        the result names as the source."""
        if self.checkpoint is not None:
            agent, cfg = load_agent(self.checkpoint, self.envs)
            return agent, cfg, {"checkpoint": str(self.checkpoint)}
        served = self.served
        assert served is not None
        return None, copy.deepcopy(served.cfg), {"bundle" if served.bundle else "policy": served.name}

    def fit_task(self, cfg: TrainConfig) -> tuple[int, int | None]:
        """Set ``cfg`` to the evaluated task (the scenario's start and goal, or seeded pairs; the sim
        as configured, never a training's randomisation); the episodes and their step limit."""
        if self.scenario is not None:
            cfg.run.scenario = self.scenario
        if self.pair_cells is not None and (self.pairs is None or self.pair_cells < 1):
            raise ConfigError(f"--pair-cells bounds the pairs of --pairs N: give --pairs, and a bound of at least "
                              f"1 cell move (got {self.pair_cells})")
        episodes, max_steps = self.episodes, self.max_steps
        if self.pairs is not None:
            if self.pairs < 1:
                raise ConfigError(f"--pairs must be a positive number of start/goal pairs, got {self.pairs}")
            as_pairs(cfg, self.pair_cells)
            episodes, max_steps = self.pairs, max_steps or PAIR_STEPS
        else:
            cfg.anywhere.enabled = False  # the scenario's start and goal, whatever the training drew
        cfg.realism.randomize = False  # the sim as configured (--sim-config, --set), never a training draw
        return episodes or cfg.eval.episodes, max_steps

    def collect(self, cfg: TrainConfig, agent: Agent | None, episodes: int, seed: int, max_steps: int | None,
                sim_args: tuple[str, ...], serve_set: tuple[str, ...]) -> list[dict[str, Any]]:
        """The episodes' records, over the bridges this evaluation starts or joins."""
        ec = cfg.eval
        bridges = Bridges(cfg, n_envs=self.envs, connect=self.connect or [], listen=self.listen or [],
                          sim_args=sim_args)
        try:
            envs = make_envs(cfg, bridges.open(), jitter=(ec.jitter_xy, ec.jitter_yaw), max_steps=max_steps)
            if agent is not None:
                policy: Policy = CheckpointPolicy(agent)
            else:
                endpoints = [bridges.proc.endpoint] if bridges.proc else (bridges.connect or bridges.listen)
                policy = ServedPolicy(self.served.launch, bridges.session, envs, endpoints,  # type: ignore[union-attr]
                                      serve_set=serve_set)
            try:
                own = (tqdm(total=episodes, disable=self.quiet, unit="ep", desc="evaluate", dynamic_ncols=True)
                       if self.progress is None else nullcontext(self.progress))
                with own as bar:
                    return run_episodes(policy, envs, episodes, seed, bar)  # type: ignore[arg-type]
            finally:
                policy.close()
        finally:
            bridges.close()

    def draw(self, result: dict[str, Any], records: list[dict[str, Any]], cfg: TrainConfig, name: str) -> None:
        """The pictures asked for (``plot``, ``gif``), named in ``result``."""
        world = training_world(cfg)
        if self.plot is not None:
            title = f"{name}: eval_sr {result['eval_sr']:.2f} over {len(records)}"
            result["plot"] = str(plot_paths(world.maze or world, records, self.plot, title=title))
        if self.gif is not None:
            first = records[0]
            title = f"{name}: episode seed {first['seed']}, {first['event']}"
            result["gif"] = str(animate_episode(world.maze or world, first["points"], first["yaws"], self.gif,
                                                subgoals=first["subgoals"], title=title))


def evaluate(checkpoint: Path | None = None, **options: Any) -> dict[str, Any]:
    """The metrics of the :class:`Evaluation` of ``checkpoint`` (or of ``bundle=``, ``served=``) with
    ``options``."""
    return Evaluation(checkpoint, **options).run()


def embedded_sim_args(files: list[Path], overrides: list[str], elsewhere: list[str] | None) -> tuple[str, ...]:
    """The embedded sim's --config and --set flags, checked here first so that a bad file or key
    fails before any process starts; a ConfigError when the sim is not the embedded one."""
    if not files and not overrides:
        return ()
    if elsewhere:
        raise ConfigError("--sim-config and --set configure the embedded sim; with --connect or --listen give "
                          "them to the 'hddpg sim' you started (--config, --set)")
    cfgmod.load(SimConfig, list(files), list(overrides))
    return (*(a for f in files for a in ("--config", str(f))), *(a for o in overrides for a in ("--set", o)))


def served_overrides(overrides: list[str] | None, served: object | None) -> tuple[str, ...]:
    """The servers' ``--set`` overrides, checked here first (a ConfigError naming the key);
    ``served`` is the bundle or served policy they are for (None: none is served)."""
    if not overrides:
        return ()
    if served is None:
        raise ConfigError("--serve-set configures the servers of a served bundle: give --bundle DIR")
    cfgmod.load(ServeConfig, [], list(overrides))
    return tuple(overrides)

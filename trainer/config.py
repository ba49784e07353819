"""Training configuration: every tunable value, with its default, help text and allowed range.

Defaults follow the paper and SPEC section 3. ``trainer/configs/<algo>_s<scenario>.yaml`` set
each run's algorithm and scenario budget; any value can be overridden with
``hddpg train --set section.key=value``. ``docs/configuration.md`` lists every key.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hddpg.config import describe, option
from hddpg.errors import ConfigError
from hddpg.guard import Guard
from hddpg.observation import ObservationSpec
from hddpg.task import HIGH_REWARD_MODES, TaskSpec
from trainer.config_upgrade import upgrade

CONFIG_DIR = Path(__file__).parent / "configs"
ALGORITHMS = {
    "hddpg": "trainer.algos.hddpg:HDDPGAgent",
    "ddpg": "trainer.algos.ddpg:DDPGAgent",
    "d4pg": "trainer.algos.d4pg:D4PGAgent",
    "td3": "trainer.algos.td3:TD3Agent",
}
"""``run.algo`` -> ``module:class`` of its agent (:mod:`trainer.algos.agent`), imported when chosen."""
ALGOS = tuple(ALGORITHMS)
EMBEDDED_SIM = "starts its own 'hddpg sim' child process on a free loopback port and connects to it"
"""What ``train`` and ``evaluate`` do with neither ``--connect`` nor ``--listen``."""


@dataclass
class RunConfig:
    algo: str = option("hddpg", "algorithm", choices=ALGOS)
    scenario: int = option(1, "scenario of the maze (target and max steps)", min=1)
    episodes: int = option(400, "training episodes per trial", min=1)
    max_steps: int = option(500, "steps per episode before a time-out", min=1)
    seed: int = option(0, "seed of the first trial (trial k uses seed + k)", min=0)
    trials: int = option(1, "independent trials, run one after another", min=1)
    envs: int = option(1, "environments collected from in parallel (batched actions)", min=1)
    checkpoint_every: int = option(10, "episodes between checkpoints", min=1)
    eval_every: int = option(0, "episodes between periodic deterministic evaluations; the best is kept as "
                                "best.pt beside checkpoint.pt (trainer/evaluation/periodic_eval.py; 0: none)", min=0)
    eval_episodes: int = option(10, "run.eval_every: seeded deterministic episodes per evaluation (the "
                                    "scenario's, or with anywhere.enabled start/goal pairs over the world)", min=1)
    eval_first: bool = option(False, "run.eval_every: evaluate before the first training episode too, so that best.pt "
                                     "is the starting networks unless training beats them (fine-tuning with "
                                     "run.init_from)")
    step_budget: int = option(0, "stop a trial after this many environment steps (0: no limit)", min=0)
    wall_budget_min: float = option(0.0, "stop a trial once its wall time (map pretraining and periodic evaluations "
                                         "included, across resumes) passes this many minutes; an evaluation under "
                                         "way finishes first (0: no limit)", min=0.0)
    start_jitter_xy: float = option(0.0, "training start drawn within this radius of the maze start (m)",
                                    min=0.0)
    start_jitter_yaw: float = option(0.0, "training start yaw drawn within +- this (rad)", min=0.0)
    goal: list[float] = option([], "a goal [x, y] in place of the scenario's target (empty: the scenario's)")
    init_from: str = option("", "start the networks (actors, critics and their targets; a checkpoint's optimisers "
                                "too) from this checkpoint of the same algorithm and network shapes, or from a "
                                "bundle exported with --warm-start (its warm_start.pt); replay buffers, noise and "
                                "counters start new (fine-tuning; empty: fresh networks)")
    init_levels: str = option("all", "HDDPG: what run.init_from starts: 'all' networks, or the 'low' level only "
                                     "(the high level starts new, e.g. of another size)", choices=("all", "low"))
    worlds: list[str] = option([], "train over generated worlds of these kinds (maze, rooms, hall, warehouse): "
                                   "every run.world_every episodes a new one, random:SEED:KIND with SEED = "
                                   "world_seed + the stint's number and the kinds in turn; the sim switches at the "
                                   "reset that names it (trainer/worlds/world_schedule.py; []: the one world of bridge.*)")
    world_every: int = option(10, "run.worlds: training episodes in each world", min=1)
    world_seed: int = option(1000, "run.worlds: the seed of the first training world", min=0)
    eval_worlds: list[str] = option([], "run.worlds: the periodic evaluation's worlds (random:SEED:KIND, never "
                                        "among the training worlds), its pairs dealt over them in turn; []: the "
                                        "training's world of the moment")
    init_low_bundle: str = option("", "HDDPG: start the low actor (and its target) from this bundle's low.onnx "
                                      "(e.g. models/hddpg_maze), the rest new; with learn.freeze_low the low level "
                                      "then drives as that bundle's does ('': none)")
    torch_threads: int = option(0, "torch intra-op threads (0: this training's share of the cores it may use, "
                                   "less one for its bridges; at least 1)", min=0)
    device: str = option("auto", "where the networks learn: cpu, cuda, or auto (cuda when torch sees a GPU)",
                         choices=("auto", "cpu", "cuda"))
    tensorboard_every: int = option(100, "TensorBoard: log the update scalars once every this many updates "
                                         "(0: write no event files)", min=0)


@dataclass
class AnywhereConfig:
    """Episodes drawn over the world in place of the scenario's start and target (``anywhere:``)."""

    enabled: bool = option(False, "each episode starts at a random free place of the world with a random yaw and "
                                  "drives to another one, in place of the scenario's start and target (HIRO's "
                                  "AntMaze protocol; trainer/worlds/episode_draw.py)")
    to_target: bool = option(False, "every episode drives to the scenario's target (run.goal when set) and only the "
                                    "start is drawn, within the bound of it (a reverse curriculum, Florensa et al. "
                                    "2017); the periodic evaluation runs the scenario from the maze's start")
    max_cells: int = option(0, "goals at most this many cell moves along the maze's shortest path from the start "
                               "(0: anywhere)", min=0)
    grow: float = option(0.0, "with a bound (max_cells or max_distance): the bound grows by one step whenever the "
                              "success rate of the last anywhere.window episodes reaches this, until it spans the "
                              "world (trainer/worlds/curriculum.py; 0: a fixed bound)", min=0.0, max=1.0)
    window: int = option(50, "anywhere.grow: episodes whose success rate decides a growth", min=1)
    targets: float = option(0.0, "goals drawn: the share of training episodes that drive to one of the maze's named "
                                 "targets (S1-S3 on the paper maze) from a start drawn within the bound of it, and "
                                 "the same share of the goals hierarchy.imagined_goals and map_pretrain imagine; "
                                 "0: goals uniform over the world", min=0.0, max=1.0)
    steps_per_move: int = option(0, "an episode may take this many steps per cell move between its start and goal, "
                                    "plus one move's worth, at most run.max_steps (0: run.max_steps for every pair)",
                                 min=0)
    max_distance: float = option(0.0, "on any world: goals at most this far (m) along the geodesic from the start, "
                                      "drawn over the free space with the robot's clearance in place of cells "
                                      "(trainer/worlds/world_draw.py; 0: the cell keys on a maze, anywhere elsewhere)",
                                 min=0.0)
    grow_distance: float = option(1.0, "anywhere.max_distance with anywhere.grow: metres the bound grows by at each "
                                       "growth (a cell move of the paper maze is 1 m)", min=0.01)
    steps_per_metre: float = option(0.0, "anywhere.max_distance: an episode may take this many steps per metre of "
                                         "geodesic between its start and goal, plus one metre's worth, at most "
                                         "run.max_steps (0: run.max_steps for every pair)", min=0.0)


@dataclass
class LearnConfig:
    gamma: float = option(0.99, "discount factor", min=0.0, max=1.0)
    tau: float = option(0.005, "target network soft-update rate", min=0.0, max=1.0)
    lr_actor: float = option(1e-3, "actor learning rate (Adam)", min=0.0)
    lr_critic: float = option(1e-3, "critic learning rate (Adam)", min=0.0)
    batch_size: int = option(256, "minibatch size", min=1)
    buffer_size: int = option(200_000, "replay buffer capacity (transitions)", min=1)
    max_grad_norm: float = option(1.0, "gradient-norm clipping of actor and critic", min=0.0)
    updates_per_step: float = option(1.0, "low-level (or flat) updates per collected step", min=0.0)
    high_updates_per_step: float = option(1.0, "HDDPG: high-level updates per collected step", min=0.0)
    high_gamma: float = option(0.99, "HDDPG: the high level's discount per subgoal segment (0.99, as learn.gamma, "
                                     "in the paper); 0 makes the high critic learn the segment's own reward, "
                                     "which with learn.goal_distance geodesic is a map of the progress along "
                                     "the maze, with no value to carry back from the goal", min=0.0, max=1.0)
    high_action_search: int = option(0, "HDDPG: at each high-level update, the critic values the actor's subgoal "
                                        "and this many drawn on the ring, and the actor is also pulled toward "
                                        "the best of them (a sampled search the actor's gradient cannot get "
                                        "stuck in; 0: the paper's gradient alone)", min=0)
    high_search_weight: float = option(100.0, "high_action_search: weight of the squared distance (m^2) from the "
                                              "actor's subgoal to the best one in its loss", min=0.0)
    low_critic: str = option("single", "HDDPG: the low level's critic: 'single', the paper's DDPG critic, or 'twin', "
                                       "two critics whose smaller target value is learned, with target-policy "
                                       "smoothing (noise.smoothing_noise), as TD3 and the D4PG baseline learn",
                             choices=("single", "twin"))
    freeze_low: bool = option(False, "HDDPG: the low level neither learns nor explores (no updates, no parameter "
                                     "noise): a trained low level (run.init_low_bundle) kept as it is while the "
                                     "high level learns")
    low_critic_warmup: int = option(0, "HDDPG: the low level's first this many updates teach its critic only (its "
                                       "target follows; the actor stays as it is), so that a low actor started "
                                       "from a trained one (run.init_from a run whose low level was frozen) is "
                                       "not pulled by a critic that has not learned yet (0: none)", min=0)
    preact_penalty: float = option(0.0, "weight of the mean squared input of the actors' sigmoid/tanh heads "
                                        "in the actor loss (0: none, as in the paper)", min=0.0)
    reward_scale: float = option(1.0, "rewards are multiplied by this before learning (both levels); "
                                      "0.01 keeps Q values near 1 instead of hundreds", min=0.0)
    her_ratio: float = option(0.0, "HDDPG: share of sampled low-level transitions relabelled in hindsight "
                                   "toward a position reached later (0: none, as in the paper)", min=0.0, max=1.0)
    policy_delay: int = option(2, "TD3: critic updates per actor (and target) update", min=1)
    goal_distance: str = option("euclidean", "distance to the final goal in the learned rewards (the flat "
                                             "agents' reward, and HDDPG's extrinsic high reward): "
                                             "euclidean (the paper), or geodesic, the world's shortest path "
                                             "(Habitat PointNav's reward; on a cell maze its portals, "
                                             "trainer/worlds/geodesic.py, elsewhere the grid, trainer/worlds/grid_geodesic.py). "
                                             "The metrics "
                                             "stay Euclidean", choices=("euclidean", "geodesic"))
    update_path: str = option("plain", "fused: each update as one torch.compile'd graph (trainer/learning/fused_update.py; "
                                       "faster per update, compiling takes 10-60 s at the start); plain: the eager "
                                       "path, op by op; auto: fused when a trial may run fused_from_steps steps",
                              choices=("auto", "fused", "plain"))
    fused_from_steps: int = option(20_000, "update_path auto: the trial's step budget (run.step_budget, else "
                                           "episodes x max_steps) from which compiling pays back", min=0)
    matmul_dtype: str = option("fp32", "dtype of the updates' matrix products (fused updates only): fp32, bf16 "
                                       "(fp32 weights, Adam state, losses and targets), or auto (bf16 on CPUs with "
                                       "AMX-BF16 and on GPUs with bf16)", choices=("auto", "bf16", "fp32"))


@dataclass
class NoiseConfig:
    ou_theta: float = option(0.15, "DDPG/D4PG: OU mean reversion", min=0.0)
    ou_sigma: float = option(0.1, "DDPG/D4PG: OU sigma on the normalised action", min=0.0)
    param_sigma: float = option(0.2, "HDDPG: initial parameter-noise sigma", min=0.0)
    param_target: float = option(0.2, "HDDPG: distance threshold of the sigma adaptation (between the actor and a "
                                      "fresh perturbation of it at the current sigma, Plappert et al. 2017)", min=0.0)
    param_alpha: float = option(1.01, "HDDPG: sigma adaptation factor", min=1.0)
    adapt_batch: int = option(256, "HDDPG: buffer states used to measure the policy distance", min=1)
    adapt_interval: int = option(0, "HDDPG: adapt sigma every this many steps (0: after each episode, "
                                    "the paper)", min=0)
    smoothing_noise: float = option(0.2, "D4PG, TD3 and learn.low_critic twin: target-policy smoothing noise "
                                         "(normalised)", min=0.0)
    smoothing_clip: float = option(0.5, "D4PG, TD3 and learn.low_critic twin: target-policy smoothing clip "
                                        "(normalised)", min=0.0)
    gaussian_sigma: float = option(0.1, "TD3: Gaussian exploration noise on the normalised action", min=0.0)
    low_action_noise: str = option("none", "HDDPG: action noise on the low level's commands while training, on "
                                           "top of its parameter noise: 'ou', the Ornstein-Uhlenbeck noise the flat "
                                           "baselines explore with (ou_theta, ou_sigma), which moves a low actor "
                                           "whose speed head has saturated; 'none', as in the paper",
                                   choices=("none", "ou"))


@dataclass
class HierarchyConfig:
    subgoal_radius: float = option(1.0, "subgoals lie within this distance of the robot (m)", min=0.05)
    subgoal_steps: int = option(100, "a new subgoal after this many low-level steps", min=1)
    subgoal_frame: str = option("world", "frame of the high actor's output: 'world' (an offset in x, y, as "
                                         "in the paper) or 'goal' (polar, relative to the bearing of the "
                                         "final goal: an untrained actor heads for the goal)",
                                choices=("world", "goal"))
    low_frame_span: float = option(7.0, "the low level reads its subgoal and goal in world coordinates while both "
                                        "lie within this much (m) of the origin on each axis; beyond, in a frame "
                                        "placed on the robot at each new subgoal, the goal brought within it "
                                        "(hddpg/low_frame.py, as the server's low_frame_span)", min=0.01)
    min_subgoal_distance: float = option(0.0, "subgoals lie at least this far from the robot (m); "
                                              "0: anywhere in the radius, as in the paper", min=0.0)
    kappa: float = option(0.4, "weight of the low-level rewards in the high-level reward", min=0.0)
    high_reward: str = option("paper", "what kappa weighs: 'paper' = the whole R^l (subgoal bonus "
                                       "included), 'progress' = R^l without the +100 subgoal bonus, "
                                       "'extrinsic' = the progress part of the flat score toward the "
                                       "final goal (dense, as HIRO's high level)",
                              choices=HIGH_REWARD_MODES)
    high_buffer_size: int = option(200_000, "high-level replay capacity (transitions)", min=1)
    position_features: int = option(0, "the high actor and critic see each coordinate (robot, final goal, "
                                       "subgoal) scaled to [-1, 1] and through sin and cos at this many "
                                       "frequencies, periods from the workspace's span down (Fourier "
                                       "features; trainer/learning/networks.py PositionFeatures); 0: the raw "
                                       "coordinates, as in the paper", min=0)
    high_warmup: int = option(0, "high-level transitions before the high level learns (0: one batch, as in "
                                 "the paper; smaller values sample with repetition)", min=0)
    subgoal_test: str = option("none", "test each new subgoal against the maze's walls: 'line_of_sight' follows "
                                       "a blocked proposal's clear part instead (hddpg/sight.py; evaluation too, "
                                       "and the policy server on a map) and, while training, stores the proposal "
                                       "as a terminal high transition with blocked_subgoal_reward "
                                       "(trainer/hierarchy/line_of_sight.py); 'none': follow every proposal, as in the paper",
                               choices=("none", "line_of_sight"))
    subgoal_clearance: float = option(0.40, "subgoal_test: a subgoal must lie this far from the walls' centre lines, "
                                            "and its way stay as far, or as far as the robot already is (m)", min=0.0)
    subgoal_snap: float = option(0.0, "subgoal_test: a blocked proposal moves to the nearest clear point within "
                                      "this distance (m), unpenalised, before its way is cut (hddpg/sight.py); "
                                      "0: no snap", min=0.0, max=0.5)
    blocked_subgoal_reward: float = option(-500.0, "subgoal_test: the high-level reward of a blocked proposal "
                                                   "(a collision's r^h by default), see blocked_subgoal_penalty")
    blocked_subgoal_penalty: str = option("share", "subgoal_test: 'share' pays blocked_subgoal_reward times the "
                                                   "blocked share of the way (a slope the actor's gradient can "
                                                   "follow out of the wall), 'full' pays all of it",
                                          choices=("share", "full"))
    imagined_subgoals: int = option(0, "subgoal_test: after each segment, this many subgoals drawn on the ring "
                                       "from its start are stored as if driven straight to, valued on the "
                                       "maze's map with the extrinsic high reward, or as blocked proposals "
                                       "(Dyna with the map as the model, trainer/hierarchy/imagined.py; 0: none)", min=0)
    imagined_anywhere: int = option(0, "subgoal_test: after each segment, this many imagined subgoals as "
                                       "imagined_subgoals stores, each from a point drawn over the whole maze's "
                                       "free space with the segment's final goal: the critic learns rooms the "
                                       "robot has not yet reached (0: none)", min=0)
    imagined_goals: int = option(0, "subgoal_test: after each segment, this many imagined subgoals as "
                                    "imagined_subgoals stores, each from a point drawn over the maze's free "
                                    "space toward a goal drawn the same way: a maze-wide high level learns "
                                    "goals no episode drove to (0: none)", min=0)
    blocked_subgoal_bootstrap: bool = option(False, "subgoal_test: store a blocked proposal as a step that leaves the "
                                                    "robot where it stands (next state = its state, bootstrapped: "
                                                    "the penalty on top of what the state is worth) instead of a "
                                                    "terminal one")
    map_pretrain: int = option(0, "subgoal_test: before a trial's first episode, this many high-level updates on "
                                  "map_pretrain_transitions transitions imagined as imagined_goals imagines them "
                                  "(from points over the maze toward goals over it): the high level learns the way "
                                  "along the maze before the robot drives (trainer/training/map_pretrain.py; 0: none)", min=0)
    map_pretrain_transitions: int = option(150_000, "map_pretrain: imagined transitions stored for it (they stay in "
                                                    "the high buffer for the trial)", min=1)
    map_view: bool = option(False, "the high level sees the map around the robot and toward the goal instead of "
                                   "absolute coordinates: a world-aligned crop of the walls' clearance and of the "
                                   "geodesic distance to the goal relative to the robot's, the goal's offset and "
                                   "the geodesic left (hddpg/map_view.py), through a small CNN; its subgoal an "
                                   "offset from the robot (trainer/learning/networks.py MapFeatures); the policy server "
                                   "builds the same from the map it receives")
    map_view_size: int = option(15, "map_view: points per side of the crop (odd)", min=3)
    map_view_cell: float = option(0.2, "map_view: spacing of the crop's points (m)", min=0.01)
    imagined_goal_pool: int = option(256, "imagined goals on a grid world come from a seeded pool of this many "
                                          "points, a geodesic field each (solved on first use)", min=1)
    map_pretrain_worlds: int = option(1, "map_pretrain under run.worlds: the imagined transitions are spread over "
                                         "this many of the training worlds, in the schedule's order", min=1)
    high_hidden: int = option(250, "width of the high actor's and critic's hidden layers (the paper's 250)", min=1)
    high_depth: int = option(2, "hidden layers of the high actor and critic (the paper's 2)", min=1)


@dataclass
class CorrectionConfig:
    enabled: bool = option(True, "relabel high-level subgoals (off-policy correction)")
    candidates: int = option(10, "candidate subgoals: original, achieved, and Gaussian draws", min=2)
    max_age: int = option(1000, "recompute a cached relabel after this many high-level updates "
                                "(0: at every sample)", min=0)


@dataclass
class TaskConfig:
    v_max: float = option(0.22, "policy limit of the forward speed (m/s)", min=0.01)
    w_max: float = option(1.0, "policy limit of the yaw rate (rad/s)", min=0.01)
    reach_radius: float = option(0.2, "l_b: a (sub)goal closer than this is reached (m)", min=0.01)
    guard_stop: float = option(0.0, "collision guard (hddpg/guard.py): the forward speed is capped at 0 when the "
                                    "nearest scan point in the path ahead is this close (m; 0: no guard, "
                                    "the paper)", min=0.0)
    guard_slow: float = option(0.5, "collision guard: the cap rises linearly to v_max at this distance (m)",
                               min=0.01)
    guard_half_width: float = option(0.2, "collision guard: half the width of the path ahead it watches (m)",
                                     min=0.01)

    def guard(self) -> Guard:
        """The collision guard of these settings (off unless ``guard_stop`` > 0)."""
        try:
            return Guard(stop=self.guard_stop, slow=self.guard_slow, half_width=self.guard_half_width)
        except ValueError as err:
            raise ConfigError(f"task.{err}") from None


@dataclass
class ObsConfig:
    n_beams: int = option(10, "lidar beams in the observation, from -90 to +90 degrees", min=1)
    range_max: float = option(3.5, "ranges are clipped to and divided by this (m)", min=0.1)
    map_view: bool = option(False, "flat agents: the actor and critic also read the map-aware state of "
                                   "hierarchy.map_view (its crop of clearance and geodesic toward the goal, sized by "
                                   "hierarchy.map_view_size and map_view_cell) through the same CNN, and not the "
                                   "goal's map coordinates")

    def spec(self) -> ObservationSpec:
        """The observation builder's spec of these settings."""
        return ObservationSpec(n_beams=self.n_beams, range_max=self.range_max)


@dataclass
class BridgeConfig:
    embedded: bool = option(True, "start an own 'hddpg sim' child process (else connect to running ones)")
    discover: bool = option(False, "find bridges by their liveliness tokens under the namespace and use up "
                                   "to run.envs of them, dropping and re-adding them as they come and go")
    namespace: str = option("sim", "namespace of the bridges (envs > 1: NS/0 .. NS/N-1)")
    step_timeout: float = option(10.0, "seconds without a step before the bridge counts as gone", min=0.1)
    fault_timeout: float = option(60.0, "seconds to wait for a gone bridge to come back", min=0.0)
    maze: str = option("paper", "maze of the embedded bridge")
    world: str = option("", "world of the embedded bridge and of what training draws and measures on, in place "
                            "of bridge.maze: a map_server YAML, a world file, or random:SEED[:KIND] "
                            "(trainer/worlds/world_source.py; '': bridge.maze)")


@dataclass
class EvalConfig:
    episodes: int = option(100, "evaluation episodes", min=1)
    jitter_xy: float = option(0.1, "start drawn within this radius of the maze start (m)", min=0.0)
    jitter_yaw: float = option(0.785, "start yaw drawn within +- this (rad)", min=0.0)
    seed: int = option(10_000, "seed of the first evaluation episode", min=0)


@dataclass
class RealismConfig:
    randomize: bool = option(False, "domain randomisation: each training episode draws the sim's realism values "
                                    "(ranges, plus fixed) and sends them with its reset; episodes.jsonl "
                                    "records them (trainer/runtime/randomization.py)")
    ranges: dict[str, list[float]] = option(
        {"lidar.noise_per_m": [0.0, 0.008], "lidar.per_revolution_std": [0.0, 2.0],
         "lidar.dropout_prob": [0.0, 0.25], "lidar.dropout_run": [1.0, 2.5], "lidar.blind_range": [0.0, 0.2],
         "lidar.period_jitter": [0.0, 0.06], "odom.scale_error_std": [0.0, 0.02], "odom.scale_walk": [0.0, 0.004],
         "odom.heading_walk": [0.0, 0.0015], "odom.twist_noise_w": [0.0, 0.015], "odom.spike_prob": [0.0, 0.002],
         "base.latency": [0.0, 0.1], "base.time_constant_v": [0.0, 0.3], "base.time_constant_w": [0.0, 0.16],
         "base.gain_v": [0.85, 1.0], "base.gain_w": [0.7, 1.05], "base.slip_std": [0.0, 0.04]},
        "realism key -> [low, high], drawn uniformly per episode: about 0 to twice the values of "
        "sim_bridge/configs/realistic.yaml")
    fixed: dict[str, object] = option(
        {"lidar.beams": 202, "lidar.random_phase": True, "lidar.missing_beams": [0.3682, 0.485, 0.0444, 0.0172],
         "lidar.short_scan_missing": [4, 49], "lidar.dropout_value": "nan"},
        "realism values sent unchanged with every randomised reset (the preset's LDS-02 scan geometry)")


@dataclass
class TrainConfig:
    """A whole training run."""

    run: RunConfig = field(default_factory=RunConfig)
    anywhere: AnywhereConfig = field(default_factory=AnywhereConfig)
    learn: LearnConfig = field(default_factory=LearnConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    hierarchy: HierarchyConfig = field(default_factory=HierarchyConfig)
    correction: CorrectionConfig = field(default_factory=CorrectionConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    obs: ObsConfig = field(default_factory=ObsConfig)
    bridge: BridgeConfig = field(default_factory=BridgeConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    realism: RealismConfig = field(default_factory=RealismConfig)

    @staticmethod
    def upgrade_tree(tree: dict[str, Any]) -> dict[str, Any]:
        """A config tree of an earlier version read as this one (:func:`trainer.config_upgrade.upgrade`)."""
        return upgrade(tree)

    def task_spec(self) -> TaskSpec:
        """The task's thresholds and reward constants under these settings (:mod:`hddpg.task`)."""
        hc, tc = self.hierarchy, self.task
        return TaskSpec(subgoal_radius=hc.subgoal_radius, subgoal_steps=hc.subgoal_steps, kappa=hc.kappa,
                        v_max=tc.v_max, w_max=tc.w_max, reach_radius=tc.reach_radius)


def config_file(algo: str, scenario: int) -> Path:
    """The shipped config of an algorithm and scenario."""
    return CONFIG_DIR / f"{algo}_s{scenario}.yaml"


_HDDPG = ("hddpg",)
READ_BY: dict[str, tuple[str, ...]] = {
    "hierarchy": _HDDPG, "correction": _HDDPG,
    **dict.fromkeys(("learn.high_updates_per_step", "learn.high_gamma", "learn.high_action_search",
                     "learn.high_search_weight", "learn.low_critic", "learn.freeze_low", "learn.low_critic_warmup",
                     "learn.her_ratio",
                     "noise.param_sigma", "noise.param_target", "noise.param_alpha", "noise.adapt_batch",
                     "noise.adapt_interval", "noise.low_action_noise", "run.init_levels", "run.init_low_bundle"),
                    _HDDPG),
    "learn.policy_delay": ("td3",), "obs.map_view": ("ddpg", "d4pg", "td3"),
    "hierarchy.map_view_size": ("hddpg", "ddpg", "d4pg", "td3"), "hierarchy.map_view_cell": ("hddpg", "ddpg", "d4pg", "td3"), "noise.gaussian_sigma": ("td3",),
    "noise.ou_theta": ("ddpg", "d4pg", "hddpg"), "noise.ou_sigma": ("ddpg", "d4pg", "hddpg"),
    "noise.smoothing_noise": ("d4pg", "td3", "hddpg"), "noise.smoothing_clip": ("d4pg", "td3", "hddpg"),
}
"""A key (or a whole section) -> the algorithms that read it; keys not named are read by all."""


def unread_keys(cfg: TrainConfig) -> list[str]:
    """The keys set away from their defaults that ``cfg.run.algo`` does not read (:data:`READ_BY`),
    as ``key=value``: under ``--algo ddpg`` a ``hierarchy.*`` key does nothing."""
    out = []
    for key, default, _ in describe(TrainConfig):
        section, leaf = key.split(".")
        readers = READ_BY.get(key) or READ_BY.get(section)
        value = getattr(getattr(cfg, section), leaf)
        if readers and cfg.run.algo not in readers and value != default:
            out.append(f"{key}={value!r}")
    return out


def warn_unread_keys(cfg: TrainConfig) -> None:
    """Log a warning naming each key :func:`unread_keys` finds (a config stacked for HDDPG and
    trained with a flat algorithm, as ``hddpg bench paper --algos hddpg,ddpg`` does, is allowed)."""
    unread = unread_keys(cfg)
    if unread:
        logging.getLogger("trainer").warning("run.algo %s does not read %s: %s (set, it does nothing here)",
                                             cfg.run.algo, "this key" if len(unread) == 1 else "these keys",
                                             ", ".join(unread))

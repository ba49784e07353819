"""The realism model (issue 16): the preset reproduces what the real recordings show, seeded."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import REAL_BAG_DIRS, REPO
from hddpg.config import load
from hddpg.errors import ConfigError
from sim_bridge.config import SimConfig
from sim_bridge.maze import load_maze, maze_world
from sim_bridge.realism import dropout_mask, episode_config
from sim_bridge.realism_fit import BagData, fit_beams, fit_response, read_bag
from sim_bridge.reset import ResetError, parse_reset
from sim_bridge.simulator import MazeSim

PRESET = REPO / "sim_bridge" / "configs" / "realistic.yaml"
DEFICIT_CLASSES = (0, 1, 2, 3)


@pytest.fixture(scope="module")
def maze():
    return load_maze("paper")


@pytest.fixture(scope="module")
def bags() -> list[BagData]:
    assert REAL_BAG_DIRS, "the real TurtleBot3 recordings are missing from tests/data/real_tb3"
    return [read_bag(p) for p in REAL_BAG_DIRS]


def _sim(maze, *overrides: str, control_period: float | None = None) -> MazeSim:
    extra = [f"physics.control_period={control_period}"] if control_period else []
    return MazeSim(maze, load(SimConfig, [PRESET], [*overrides, *extra]))


def _deficit_shares(deficits: np.ndarray) -> np.ndarray:
    """Shares of scans missing 0, 1, 2, 3 and more beams of a revolution."""
    return np.array([np.mean(deficits == k) for k in DEFICIT_CLASSES] + [np.mean(deficits > 3)])


def test_the_preset_reproduces_the_measured_beam_counts_on_a_seeded_run(maze, bags):
    real = np.concatenate([np.rint(b.per_revolution).astype(int) - b.beam_counts for b in bags])
    sim = _sim(maze)
    sim.reset(goal=maze.scenario_goal(1), seed=3)
    sim_counts, sim_deficits = [], []
    for _ in range(len(real)):
        r = sim.observe()
        sim_counts.append(len(r.ranges))
        sim_deficits.append(round(2 * math.pi / r.scan_fields["angle_increment"]) - len(r.ranges))
    real_shares, sim_shares = _deficit_shares(real), _deficit_shares(np.array(sim_deficits))
    assert np.abs(real_shares - sim_shares).sum() / 2 < 0.05, (real_shares, sim_shares)
    counts = np.concatenate([b.beam_counts for b in bags])
    assert abs(np.median(sim_counts) - np.median(counts)) <= 1
    assert min(sim_counts) >= fit_beams(bags)["beam_count_range"][0] - 5
    assert abs(np.mean(np.array(sim_counts) < 198) - np.mean(counts < 198)) < 0.03


def test_the_preset_drops_ranges_at_the_measured_rate_and_run_length(maze, bags):
    sim = _sim(maze)
    sim.reset(goal=maze.scenario_goal(1), seed=5)
    ranges = [sim.observe().ranges for _ in range(300)]
    dropped = np.concatenate([np.isnan(r) for r in ranges])
    assert dropped.mean() == pytest.approx(0.1461, abs=0.015)
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate(([0], dropped.astype(int), [0])))))[::2]
    assert runs.mean() == pytest.approx(1.633, abs=0.15)
    valid = np.concatenate([r[np.isfinite(r)] for r in ranges])
    assert valid.min() >= 0.16


def test_the_sim_reproduces_the_measured_latency_and_lag(maze):
    """Drive the response part with held random commands at 20 Hz, fit the sim's own odometry as
    if it were a recording: the fit finds the preset's latency and time constants."""
    sim = _sim(maze, "realism.parts=[response]", control_period=0.05)
    rng = np.random.default_rng(11)
    sim.reset(goal=(-2.5, 2.5), start=(-3.5, -4.5, 0.0), seed=2)
    cmd, odom = [], []
    v = w = 0.0
    for k in range(1200):
        if k % int(rng.integers(1, 6)) == 0:
            v, w = float(rng.uniform(0.0, 0.2)), float(rng.uniform(-0.6, 0.6))
        t = sim.time
        cmd.append((t, v, w))
        r = sim.step(v, w)
        odom.append((r.time_ns * 1e-9, r.v, r.w, r.pose.yaw))
        if r.event:
            break
    bag = BagData("sim", np.zeros(1), np.zeros(1), np.zeros(1), [], [], np.array(odom), np.array(cmd))
    fitted = fit_response([bag])
    preset = load(SimConfig, [PRESET]).base
    assert fitted["latency"] == pytest.approx(preset.latency, abs=0.011)
    assert fitted["v"]["time_constant"] == pytest.approx(preset.time_constant_v, rel=0.25)
    assert fitted["w"]["time_constant"] == pytest.approx(preset.time_constant_w, rel=0.25)
    assert fitted["v"]["gain"] == pytest.approx(preset.gain_v, abs=0.03)
    assert fitted["w"]["gain"] == pytest.approx(preset.gain_w, abs=0.03)


def test_the_same_seed_gives_the_same_noise(maze):
    def run(seed: int) -> list[bytes]:
        sim = _sim(maze)
        sim.reset(goal=(-2.5, 2.5), seed=seed, jitter_xy=0.1)
        out = []
        for k in range(60):
            r = sim.step(0.15, 0.5 * math.sin(0.2 * k))
            out.append(r.ranges.tobytes() + np.array([r.pose.x, r.pose.y, r.pose.yaw, r.w, r.time_ns]).tobytes())
        return out

    assert run(4) == run(4)
    assert run(4) != run(5)


def test_the_odometry_drifts_from_the_truth_only_with_its_parts(maze):
    for parts, drifts in (("[lidar]", False), ("[odometry]", True), ("[slip]", True)):
        sim = _sim(maze, f"realism.parts={parts}")
        sim.reset(goal=(-2.5, 2.5), seed=1)
        for _ in range(15):
            r = sim.step(0.2, 0.0)
        truth = sim.pose()
        gap = math.hypot(r.pose.x - truth.x, r.pose.y - truth.y) + abs(r.pose.yaw - truth.yaw)
        assert (gap > 1e-4) == drifts, (parts, gap)


def test_the_ideal_sim_is_unchanged_by_the_realism_options(maze):
    ideal, listed = MazeSim(maze), MazeSim(maze, load(SimConfig, [PRESET], ["realism.parts=[]"]))
    for sim in (ideal, listed):
        sim.reset(goal=(-2.5, 2.5), seed=9)
    for k in range(40):
        a, b = ideal.step(0.2, math.sin(k)), listed.step(0.2, math.sin(k))
        assert a.pose == b.pose and a.ranges.tobytes() == b.ranges.tobytes()
    assert len(a.ranges) == 360


def test_a_reset_takes_realism_values_and_refuses_bad_ones(maze):
    world = maze_world(maze, SimConfig().walls.thickness)
    req = parse_reset(b'{"realism": {"lidar.dropout_prob": 0.2, "base.latency": 0.05}}', world, 1)
    assert req.realism == {"lidar.dropout_prob": 0.2, "base.latency": 0.05}
    with pytest.raises(ResetError, match="'realism'.*lidar.dropout_prob.*<= 0.9"):
        parse_reset(b'{"realism": {"lidar.dropout_prob": 2}}', world, 1)
    with pytest.raises(ResetError, match="'realism'.*'physics.timestep' is unknown"):
        parse_reset(b'{"realism": {"physics.timestep": 0.001}}', world, 1)
    with pytest.raises(ResetError, match="'realism' must be an object"):
        parse_reset(b'{"realism": [1, 2]}', world, 1)
    sim = MazeSim(maze)
    with pytest.raises(ConfigError, match="base.latency"):
        sim.reset(goal=(-2.5, 2.5), realism={"base.latency": 0.5})
    sim.reset(goal=(-2.5, 2.5), seed=1, realism={"base.time_constant_v": 0.2})
    assert sim.step(0.2, 0.0).v < 0.2 * 0.8  # the lag is in force from this episode on


def test_dropout_runs_have_the_asked_rate_and_length():
    mask = dropout_mask(200_000, 0.15, 1.6, np.random.default_rng(0))
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(int), [0])))))[::2]
    assert mask.mean() == pytest.approx(0.15, abs=0.005) and runs.mean() == pytest.approx(1.6, abs=0.05)
    with pytest.raises(ConfigError, match="'lidar.dropout_prob': 0.6 is impossible with lidar.dropout_run 1.0"):
        MazeSim(load_maze("paper"), episode_config(SimConfig(), {"lidar.dropout_prob": 0.6}))

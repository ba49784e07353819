"""The map-aware high level (issue 39): one builder of its state for the trainer and the server,
its networks exported to ONNX, a bundle served from the sim's map, and the sim switching worlds
at a reset."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from conftest import REPO
from hddpg import keys
from hddpg import config as cfgmod
from hddpg.map_view import MapLayers, MapViewSpec, high_state
from hddpg.messages import decode_odom, encode_odom, encode_scan
from policy_server.config import LocalizeConfig, ServeConfig
from policy_server.map_digest import digest
from sim_bridge.config import SimConfig
from sim_bridge.simulator import MazeSim
from sim_bridge.visuals import world_map_message
from sim_bridge.worlds import sim_world
from trainer.config import CONFIG_DIR, TrainConfig
from trainer.hierarchy.world_tools import world_tools

WORLD = "random:3:hall"
SPEC = MapViewSpec()


def _tools():
    cfg = cfgmod.load(TrainConfig, [CONFIG_DIR / "anymap.yaml"])
    return world_tools(cfg, WORLD, seed=0)


def _poses(world, n: int, seed: int) -> list[tuple[float, float]]:
    """``n`` free points of ``world`` (cells at least 0.3 m from the walls), seeded."""
    rng = np.random.default_rng(seed)
    layers = MapLayers.from_cells(world.cells, world.resolution, world.origin[:2])
    rows, cols = np.nonzero(layers.surface >= 0.3)
    picks = rng.integers(len(rows), size=n)
    return [world.cell_center(int(rows[k]), int(cols[k])) for k in picks]


def test_the_trainer_and_the_server_build_the_same_high_state_from_the_same_map_and_messages():
    tools = _tools()
    world = tools.world
    m = digest(world_map_message(world), ServeConfig())               # what the server makes of the sim's map
    goals, poses = _poses(world, 4, 1), _poses(world, 20, 2)
    for goal in goals:
        server_field = m.geodesic_to(*goal)                             # what its map worker sends per goal
        for x, y in poses:
            odom = decode_odom(encode_odom(0, x, y, 0.3, 0.0, 0.0))    # the same message on both sides
            trainer = tools.high_state((odom.x, odom.y), goal, SPEC)
            server = high_state(m.field, server_field, m.resolution, m.origin, (odom.x, odom.y), goal, SPEC)
            assert trainer.dtype == np.float32 and trainer.shape == (SPEC.dim,)
            assert np.array_equal(trainer, server)


def test_the_crop_shows_a_thin_wall_between_its_points_and_the_way_around_it():
    cells = np.zeros((100, 100), np.int8)
    cells[:, 0] = cells[:, -1] = cells[0] = cells[-1] = 100
    cells[20:, 51] = 100                                    # a 5 cm wall at x = 2.55..2.6 m, a way round below y = 1
    layers = MapLayers.from_cells(cells, 0.05, (0.0, 0.0))
    goal = (3.5, 2.5)
    s = high_state(layers.surface, layers.goal_field(goal), layers.resolution, layers.origin, (1.5, 2.5), goal, SPEC)
    n = SPEC.size ** 2
    clear = s[SPEC.crop_start:SPEC.crop_start + n].reshape(SPEC.size, SPEC.size)
    geo = s[SPEC.crop_start + n:].reshape(SPEC.size, SPEC.size)
    middle = SPEC.size // 2
    # the wall lies between the points 1.0 and 1.2 m east: both read it within 0.1 m, the robot's 1 m away
    assert max(clear[middle, middle + 5], clear[middle, middle + 6]) <= 0.2 < 1.0 == clear[middle, middle]
    # the way goes round the wall's end below y = 1: south leads along it, north away
    assert geo[middle - 7, middle] < geo[middle, middle] < geo[middle + 7, middle]
    assert geo[middle, middle + 7] == -1.0                              # beyond the wall: near the goal
    assert s[6] > 3.5 / SPEC.left_scale                                 # the geodesic left is the way round


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """A few episodes of trainer/configs/anymap.yaml, shrunk."""
    out = tmp_path_factory.mktemp("anymap") / "run"
    r = subprocess.run([sys.executable, "-m", "hddpg", "train", "--config", str(CONFIG_DIR / "anymap.yaml"),
                        "--episodes", "2", "--max-steps", "40", "--set", "learn.batch_size=32",
                        "--set", "hierarchy.map_pretrain=10", "--set", "hierarchy.map_pretrain_transitions=100",
                        "--set", "hierarchy.map_pretrain_worlds=2", "--set", "run.eval_every=0",
                        "--set", "run.world_every=1", "--set", "run.torch_threads=1", "--out", str(out), "--quiet"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return out / "trial_0"


@pytest.fixture(scope="module")
def bundle(run: Path, tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("bundle") / "b"
    r = subprocess.run([sys.executable, "-m", "hddpg", "export", "--checkpoint", str(run / "checkpoint.pt"),
                        "--out", str(out), "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return out, json.loads(r.stdout)


def test_the_training_ran_in_the_schedules_worlds_and_measured_its_pretraining_on_the_held_out_ones(run: Path):
    worlds = [json.loads(line)["world"] for line in (run / "episodes.jsonl").read_text().splitlines()]
    assert worlds == ["random:1000:maze", "random:1001:rooms"]
    scores = json.loads((run / "pretrain_subgoals.json").read_text())
    assert list(scores) == ["random:1:maze", "random:2:rooms", "random:3:hall"]
    assert all(s["pairs"] == 100 and 0 <= s["actor_blocked"] <= 1 and 0 <= s["actor"]["forward"] <= 1
               for s in scores.values())


def test_the_map_aware_high_networks_export_to_onnx_and_agree_with_torch(bundle):
    from export.bundle_writer import ROUNDING_MARGIN
    from hddpg.manifest import Manifest

    path, report = bundle
    assert report["kind"] == "hierarchical" and report["samples"] == 10_000
    assert all(d <= max(1e-5, ROUNDING_MARGIN * report["float32_rounding"][m]) for m, d in report["max_abs_diff"].items())
    manifest = Manifest.read(path)
    assert manifest.map_view == SPEC and manifest.models["high"].inputs["state"] == [None, SPEC.dim]
    high = manifest.to_dict()["observation"]["high"]
    assert high["layout"] == list(SPEC.columns) and high["map_view"]["size"] == 15 and high["map_view"]["cell"] == 0.2


def test_the_server_serves_a_map_aware_bundle_building_its_high_input_from_the_sims_map(bundle):
    from policy_server.bundle import Bundle
    from policy_server.controller import NavigationController

    served = Bundle.load(bundle[0])
    tools = _tools()
    world = tools.world
    sim = MazeSim(world, SimConfig())
    goal = world.scenario_goal(1)
    ctl = NavigationController(served, ServeConfig(localize=LocalizeConfig(mode="never")), goal=goal)
    assert ctl.on_map_payload(world_map_message(world))[0]
    sim.reset(goal=goal, start=world.start, seed=0, max_steps=100, jitter_xy=0.0, jitter_yaw=0.0, realism={})
    result = sim.observe()
    for _ in range(5):
        t = result.time_ns * 1e-9
        ctl.on_odom_payload(encode_odom(result.time_ns, result.pose.x, result.pose.y, result.pose.yaw,
                                        result.v, result.w), t)
        cmd = ctl.on_scan_payload(encode_scan(result.time_ns, result.ranges, **result.scan_fields), t)
        assert cmd is not None and np.isfinite([cmd.v, cmd.w]).all()
        result = sim.step(cmd.v, cmd.w)
    assert ctl.high_runs >= 1 and ctl.subgoal is not None
    pose = ctl.pose
    assert np.array_equal(ctl.map_high_state(pose), tools.high_state((pose.x, pose.y), goal, SPEC))


def test_a_map_aware_bundle_holds_until_its_goal_field_comes(bundle):
    """The goal's field comes from the map worker: until then the server holds, a few stops (one
    lost on the way must not leave a robot driving) and then no answer (a lockstep sim waits
    instead of running the pair on stops), then drives."""
    from policy_server.bundle import Bundle
    from policy_server.controller import HOLD_STOPS, NavigationController

    world = _tools().world
    sim = MazeSim(world, SimConfig())
    goal = world.scenario_goal(1)
    ctl = NavigationController(Bundle.load(bundle[0]), ServeConfig(localize=LocalizeConfig(mode="never")))
    assert ctl.on_map_payload(world_map_message(world))[0]
    ctl.request_goal_field = lambda *args: None          # the worker's answer is late
    assert ctl.set_goal(*goal)[0]
    sim.reset(goal=goal, start=world.start, seed=0, max_steps=100, jitter_xy=0.0, jitter_yaw=0.0, realism={})
    result = sim.observe()

    def answer():
        t = result.time_ns * 1e-9
        ctl.on_odom_payload(encode_odom(result.time_ns, result.pose.x, result.pose.y, result.pose.yaw,
                                        result.v, result.w), t)
        return ctl.on_scan_payload(encode_scan(result.time_ns, result.ranges, **result.scan_fields), t)

    answers = []
    for _ in range(HOLD_STOPS + 2):
        answers.append(answer())
        result = sim.step(0.0, 0.0)
    stops = answers[:HOLD_STOPS]
    assert all(a is not None and (a.v, a.w, a.reason) == (0.0, 0.0, "planning") for a in stops)
    assert answers[HOLD_STOPS:] == [None, None] and ctl.high_runs == 0 and ctl.state == "planning"
    ctl.install_goal_field(ctl.goals.current.number, ctl.map.geodesic_to(*goal))
    cmd = answer()
    assert cmd is not None and cmd.reason == "running" and ctl.high_runs == 1


RESET = keys.join("sim", keys.SIM_RESET)


def _reset(session: zenoh.Session, request: dict) -> zenoh.Reply:
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        replies = list(session.get(RESET, payload=json.dumps(request).encode(), timeout=10))
        if replies:
            return replies[0]
        time.sleep(0.05)
    raise AssertionError("no reply to the reset")


def test_a_reset_naming_a_generated_world_switches_the_sim_to_it(bridge, session):
    world = sim_world(world=WORLD)
    goal = list(world.scenario_goal(1))
    reply = _reset(session, {"world": WORLD, "goal": goal, "start": list(world.start)})
    assert reply.ok is not None, reply.err.payload.to_bytes()
    info = json.loads(reply.ok.payload.to_bytes())
    assert info["maze"] == world.name and info["goal"] == pytest.approx(goal)
    assert info["start"][:2] == pytest.approx(list(world.start[:2]))
    again = json.loads(_reset(session, {"goal": goal, "start": list(world.start)}).ok.payload.to_bytes())
    assert again["maze"] == world.name                                  # it stays in that world
    refused = _reset(session, {"world": "tests/data/maps/tb3_world.yaml"})
    assert refused.err is not None and "'world' must be a generated world" in refused.err.payload.to_bytes().decode()
    back = json.loads(_reset(session, {"world": "random:1:maze"}).ok.payload.to_bytes())
    assert back["maze"] == sim_world(world="random:1:maze").name


def test_the_low_level_is_the_maze_bundles_and_stays_it(run: Path):
    import torch

    from export.torch_from_onnx import onnx_weights

    episodes = [json.loads(line) for line in (run / "episodes.jsonl").read_text().splitlines()]
    assert all(e["updates"] == 0 for e in episodes)                    # no low-level update
    low = torch.load(run / "checkpoint.pt", weights_only=False)["agent"]["low"]
    weights = onnx_weights(REPO / "models" / "hddpg_maze" / "low.onnx")
    for net in ("actor", "actor_target"):
        assert low[net].keys() == weights.keys() and all(torch.equal(low[net][k], weights[k]) for k in weights)


def test_an_agents_own_world_follows_its_config_when_an_evaluation_moves_it():
    # hddpg evaluate --checkpoint C --world W sets the loaded config's bridge.* after the agent was
    # made: the map state must then be W's, not the training config's world (it was: 0.00 of 12)
    from trainer.algos.agent import make_agent
    from trainer.worlds.world_source import bridge_spec

    cfg = cfgmod.load(TrainConfig, [CONFIG_DIR / "anymap.yaml"])
    cfg.bridge.maze, cfg.bridge.world = bridge_spec(WORLD)
    agent = make_agent(cfg, 1, 0, [-7.0, 7.0, -7.0, 7.0])
    assert np.array_equal(agent.world.cells, _tools().world.cells)
    cfg.bridge.maze, cfg.bridge.world = bridge_spec("random:2:rooms")
    agent.use_world("")
    assert np.array_equal(agent.world.cells, world_tools(cfg, "random:2:rooms", seed=0).world.cells)
    assert not np.array_equal(agent.world.cells, _tools().world.cells)

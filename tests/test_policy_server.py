"""The policy server: bundle checks, the controller's safety rules, the Zenoh feeds (bridge and
rmw_zenoh), the real recordings' scans, and the no-torch/no-mujoco rule."""

from __future__ import annotations

import ast
import json
import math
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import REAL_BAG_DIRS, REPO
from hddpg.messages import (decode_velocity, encode_goal, encode_odom, encode_scan, encode_twist)
from hddpg.zenoh_link import free_port, loopback
from policy_server.bundle import Bundle, BundleError
from policy_server.config import RecoveryConfig, ServeConfig
from policy_server.controller import ESTOP, GOAL_REACHED, RUNNING, STALE, NavigationController
from policy_server.feeds import make_feed, parse_attachment
from serving import Server
from waiting import wait_for_route, wait_until

BUNDLE = REPO / "models" / "hddpg_s1"


def _scan(stamp=0, n=360, value=2.0):
    return encode_scan(stamp, np.full(n, value, np.float32), angle_min=0.0,
                       angle_increment=2 * math.pi / n, range_min=0.12, range_max=3.5, scan_time=0.2)


def _odom(stamp, x=0.5, y=0.5, yaw=0.0, v=0.0, w=0.0):
    return encode_odom(stamp, x, y, yaw, v, w)


@pytest.fixture(scope="module")
def bundle():
    return Bundle.load(BUNDLE)


@pytest.fixture()
def ctl(bundle):
    return NavigationController(bundle, ServeConfig(), goal=(-2.5, 2.5))


def _feed(ctl, now, x=0.5, y=0.5, stamp=None):
    stamp = int(now * 1e9) if stamp is None else stamp
    ctl.on_odom_payload(_odom(stamp, x, y), now)
    return ctl.on_scan_payload(_scan(stamp), now)


# ---------------------------------------------------------------- bundle
def test_bundle_loads_and_runs_both_models(bundle):
    assert bundle.hierarchical and bundle.manifest.kind == "hierarchical"
    a = bundle.low(np.zeros((3, 16), np.float32), np.zeros((3, 2), np.float32))
    assert a.shape == (3, 2)
    assert bundle.high(np.zeros((5, 4), np.float32)).shape == (5, 2)


def test_a_bundle_whose_hashes_do_not_match_is_refused(tmp_path: Path):
    copy = tmp_path / "b"
    shutil.copytree(BUNDLE, copy)
    data = bytearray((copy / "low.onnx").read_bytes())
    data[-1] ^= 0xFF
    (copy / "low.onnx").write_bytes(bytes(data))
    with pytest.raises(BundleError, match=r"low.onnx: sha256 .* does not match the manifest"):
        Bundle.load(copy)
    with pytest.raises(BundleError, match="not a policy bundle"):
        Bundle.load(tmp_path)


# ---------------------------------------------------------------- controller
def test_commands_stay_within_the_bundle_limits(ctl):
    for k in range(50):
        cmd = _feed(ctl, 0.1 * k, x=0.5 + 0.01 * k)
        assert 0.0 <= cmd.v <= 0.22 and -1.0 <= cmd.w <= 1.0
        assert cmd.reason == RUNNING


def test_high_level_runs_at_start_when_reached_and_after_100_steps(bundle):
    # the robot never moves here: without recoveries off, the progress checker would step in
    ctl = NavigationController(bundle, ServeConfig(recovery=RecoveryConfig(enabled=False)), goal=(-2.5, 2.5))
    first = _feed(ctl, 0.0)
    assert first.high_ran and ctl.high_runs == 1
    ctl.planner.impose((3.0, 3.0))  # far away: only the 100-step rule renews it
    runs = [(_feed(ctl, 0.2 * (k + 1))).high_ran for k in range(100)]  # one policy step per 0.2 s scan
    assert not any(runs)
    assert _feed(ctl, 20.2).high_ran
    ctl.planner.impose((0.55, 0.5))   # at the robot: reached
    assert _feed(ctl, 20.4).high_ran


def test_stale_data_stops_the_robot_and_it_resumes(ctl):
    _feed(ctl, 0.0)
    assert ctl.watchdog(0.3) is None
    stop = ctl.watchdog(0.6)
    assert stop is not None and (stop.v, stop.w, stop.reason) == (0.0, 0.0, STALE)
    assert ctl.status()["state"] == STALE
    cmd = _feed(ctl, 1.0)
    assert cmd.reason == RUNNING and ctl.state == RUNNING


def test_bad_payloads_are_counted_and_skipped(ctl):
    _feed(ctl, 0.0)
    assert ctl.on_scan_payload(b"\x00\x01\x00\x00junk", 0.1) is None
    assert ctl.on_scan_payload(encode_twist(0.1, 0.1), 0.1) is None
    ctl.on_odom_payload(b"nope", 0.1)
    ctl.on_odom_payload(_odom(int(0.15e9), x=float("nan")), 0.15)
    ctl.on_odom_payload(_odom(int(0.2e9), x=4.0), 0.2)          # 3.5 m in 0.2 s: a spike
    ctl.on_odom_payload(_odom(int(0.25e9), w=123.0), 0.25)      # the real bag's bogus twist
    assert ctl.odom.x == 0.5
    assert ctl.dropped == {"scan_malformed": 2, "odom_malformed": 1, "odom_nan": 1, "odom_spike": 2}


def test_goals_outside_the_workspace_are_refused(ctl):
    ok, reason = ctl.set_goal(7.0, 0.0)
    assert not ok and "outside the workspace" in reason
    assert ctl.goal == (-2.5, 2.5) and ctl.status()["last_refusal"] == reason
    ok, _ = ctl.on_goal_payload(encode_goal(0, 1.0, -2.0))
    assert ok and ctl.goal == (1.0, -2.0) and ctl.subgoal is None


def test_estop_latches_zero_until_cleared(ctl):
    _feed(ctl, 0.0)
    ctl.set_estop(True)
    for k in range(5):
        cmd = _feed(ctl, 0.1 * (k + 1))
        assert (cmd.v, cmd.w, cmd.reason) == (0.0, 0.0, ESTOP)
    assert ctl.watchdog(0.55).reason == ESTOP
    ctl.set_estop(False)
    assert _feed(ctl, 0.6).reason == RUNNING


def test_at_the_goal_the_robot_stops_and_reports_success(bundle):
    ctl = NavigationController(bundle, ServeConfig(), goal=(0.6, 0.5))
    cmd = _feed(ctl, 0.0, x=0.5, y=0.5)
    assert (cmd.v, cmd.w, cmd.reason) == (0.0, 0.0, GOAL_REACHED)
    assert ctl.status()["success"] is True
    assert _feed(ctl, 0.1, x=0.52).reason == GOAL_REACHED  # stays stopped
    assert ctl.watchdog(1.0).reason == STALE and ctl.status()["success"] is True  # still arrived
    ctl.set_goal(-2.5, 2.5)
    assert ctl.status()["success"] is False
    assert _feed(ctl, 1.2, x=0.52).reason == RUNNING


def test_server_and_trainer_build_bit_identical_observations(bundle):
    """The same scan and odometry bytes give the same low-level state in both."""
    from hddpg.messages import decode_odom, decode_scan
    from hddpg.observation import pick_beams
    from trainer.runtime.env import Frame

    scan_bytes = encode_scan(5, np.linspace(0.2, 6.0, 360).astype(np.float32), angle_min=0.0,
                             angle_increment=2 * math.pi / 360, range_min=0.12, range_max=3.5, scan_time=0.2)
    odom_bytes = _odom(5, 0.3, -0.2, 0.7)
    captured = {}
    ctl = NavigationController(bundle, ServeConfig(), goal=(-2.5, 2.5))
    original = bundle.low

    def spy(state, goal):
        captured["obs"], captured["goal"] = state.copy(), goal.copy()
        return original(state, goal)

    bundle.low = spy  # type: ignore[method-assign]
    try:
        ctl.on_odom_payload(odom_bytes, 0.0)
        ctl.on_scan_payload(scan_bytes, 0.0)
    finally:
        bundle.low = original  # type: ignore[method-assign]
    frame = Frame(beams=pick_beams(decode_scan(scan_bytes), bundle.obs_spec), odom=decode_odom(odom_bytes),
                  prev_action=(0.0, 0.0), goal=(-2.5, 2.5), spec=bundle.obs_spec)
    subgoal = tuple(float(v) for v in captured["goal"][0])
    assert captured["obs"][0].tobytes() == frame.low_obs(subgoal).tobytes()


def _real_scans(bag: Path):
    from rosbags.highlevel import AnyReader

    from hddpg.messages import TYPESTORE

    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        conns = [c for c in reader.connections if c.topic == "/scan"]
        for conn, _, raw in reader.messages(connections=conns):
            yield raw


@pytest.mark.parametrize("bag", REAL_BAG_DIRS, ids=lambda p: p.name[-8:])
def test_real_recordings_scans_go_through_the_adapter(bundle, bag):
    from hddpg.messages import decode_scan
    from hddpg.observation import pick_beams

    counts, missing = set(), 0
    n = 0
    for raw in _real_scans(bag):
        scan = decode_scan(bytes(raw))
        beams = pick_beams(scan, bundle.obs_spec)
        assert beams.ranges.shape == (10,) and np.all((beams.ranges > 0) & (beams.ranges <= 3.5))
        counts.add(len(scan.ranges))
        missing += beams.missing
        n += 1
    assert n in (555, 841)
    assert len(counts) > 10 and min(counts) >= 150 and max(counts) <= 235
    assert missing > 0  # inf readings were filled in and counted


def test_offline_pairs_stamped_commands_with_their_scan_whatever_the_log_order():
    from policy_server.offline import _answers

    # a loaded recorder logged the answer to scan 2 before scan 2 itself, and scan 3's after scan 4
    scan_times = [1.0, 2.0, 3.0, 4.0]
    actions = [(t, 0.1 * k, -0.1 * k, k) for k, t in enumerate(scan_times, 1)]
    recorded = [(1.01, 0.1, -0.1, 1), (1.99, 0.2, -0.2, 2), (4.02, 0.4, -0.4, 4), (4.03, 0.3, -0.3, 3)]
    assert [a[2:] for a in _answers(actions, recorded, scan_times)] == [(r[1], r[2]) for r in sorted(recorded, key=lambda r: r[3])]
    # plain Twist commands (no stamp) fall back to log time, which this order confuses
    unstamped = [(t, v, w, None) for t, v, w, _ in recorded]
    assert _answers(actions, unstamped, scan_times)[2] != (0.3, -0.3, 0.3, -0.3)


# ---------------------------------------------------------------- over Zenoh
def _drive(srv: Server, odom, scan, stamps) -> None:
    """Odometry and a scan per stamp, each scan answered before the next (none superseded)."""
    for k in stamps:
        before = srv.latest.get("scans", 0) if srv.latest else 0
        odom.put(_odom(k * 50_000_000))
        scan.put(_scan(k * 50_000_000))
        srv.wait_status(lambda st, n=before: st["scans"] > n, f"scan {k} to be handled")


def test_rmw_feed_answers_rmw_style_with_the_attachment():
    srv = Server("--feed", "rmw", "--domain", "0", "--goal", "-2.5,2.5", "--set", "status_period=0.05")
    got: list = []
    feed = make_feed("rmw", "", 0)
    sub = srv.session.declare_subscriber(feed.cmd_vel, lambda smp: got.append(
        (smp.payload.to_bytes(), smp.attachment.to_bytes() if smp.attachment else None)))
    try:
        wait_for_route(srv.endpoint, feed.cmd_vel)
        odom = srv.publisher(feed.odom.replace("*", "RIHS01_" + "1" * 64))
        scan = srv.publisher(feed.scan.replace("*", "RIHS01_" + "0" * 64))
        _drive(srv, odom, scan, range(5))
        wait_until(lambda: len(got) >= 5, "five commands")
        assert feed.cmd_vel.startswith("0/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_9c45bf16")
        seqs = []
        for payload, attachment in got:
            decode_velocity(payload)
            assert attachment is not None and len(attachment) == 33
            seq, stamp, gid = parse_attachment(attachment)
            seqs.append(seq)
            assert len(gid) == 16 and abs(stamp - time.time_ns()) < 60e9
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    finally:
        sub.undeclare()
        srv.stop()


def test_goal_changes_estop_and_final_zero_over_zenoh():
    srv = Server("--goal", "-2.5,2.5", "--set", "status_period=0.05", namespace="tb3_0")
    cmds = srv.collect("cmd_vel")
    try:
        wait_for_route(srv.endpoint, "tb3_0/cmd_vel")
        odom, scan, goal, estop = (srv.publisher(t) for t in ("odom", "scan", "goal_pose", "policy/estop"))
        _drive(srv, odom, scan, range(3))
        goal.put(encode_goal(0, 1.5, -1.5))
        srv.wait_status(lambda st: st["goal"] == [1.5, -1.5], "the new goal")
        goal.put(encode_goal(0, 50.0, 0.0))
        st = srv.wait_status(lambda st: st["last_refusal"], "the goal outside the workspace to be refused")
        assert st["goal"] == [1.5, -1.5] and "outside the workspace" in st["last_refusal"]
        estop.put(b"true")
        srv.wait_status(lambda st: st["estop"], "the e-stop to latch")
        latched_from = len(cmds)
        _drive(srv, odom, scan, range(3, 6))
        wait_until(lambda: len(cmds) >= latched_from + 3, "three commands while latched")
        assert all((decode_velocity(c).v, decode_velocity(c).w) == (0.0, 0.0) for c in cmds[latched_from:])
        assert srv.latest["state"] == "estop"
        estop.put(b"false")
        srv.wait_status(lambda st: not st["estop"], "the explicit clear")
        liveliness = [str(r.ok.key_expr) for r in srv.session.liveliness().get("tb3_0/policy/alive", timeout=2)
                      if r.ok]
        assert liveliness == ["tb3_0/policy/alive"]
    finally:
        code, out = srv.stop()
    assert code == 0
    final = json.loads(out.strip().splitlines()[-1])
    assert final["event"] == "stopped"
    last = decode_velocity(cmds[-1])
    assert (last.v, last.w) == (0.0, 0.0)


def test_watchdog_publishes_zero_when_data_stops():
    srv = Server("--goal", "-2.5,2.5", "--set", "stale_after=0.3", "--set", "status_period=0.05", namespace="wd")
    cmds = srv.collect("cmd_vel")
    try:
        wait_for_route(srv.endpoint, "wd/cmd_vel")
        odom, scan = srv.publisher("odom"), srv.publisher("scan")
        _drive(srv, odom, scan, [0])
        srv.wait_status(lambda st: st["state"] == "stale", "the watchdog to declare the data stale")
        stale_from = len(cmds)
        wait_until(lambda: len(cmds) >= stale_from + 3, "three watchdog stops")
        assert all((decode_velocity(c).v, decode_velocity(c).w) == (0.0, 0.0) for c in cmds[stale_from:])
        _drive(srv, odom, scan, [20])
        srv.wait_status(lambda st: st["state"] == "running", "driving again on fresh data")
    finally:
        srv.stop()


BLOCKER = """
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split('.')[0] in ('torch', 'mujoco'):
            raise ImportError(name + ' is forbidden on the serving side')
        return None
sys.meta_path.insert(0, Block())
import threading, time, signal, os
threading.Timer(4.0, lambda: os.kill(os.getpid(), signal.SIGTERM)).start()
from hddpg.cli import main
code = main(sys.argv[1:])
print('MODULES', 'torch' in sys.modules, 'mujoco' in sys.modules)
sys.exit(code)
"""


def test_the_server_imports_neither_torch_nor_mujoco():
    port = free_port()
    r = subprocess.run([sys.executable, "-c", BLOCKER, "serve", "--bundle", str(BUNDLE), "--goal", "-2.5,2.5",
                        "--listen", loopback(port), "--json"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert '"event": "ready"' in r.stdout and "MODULES False False" in r.stdout


TRAINING_SIDE = ("torch", "mujoco", "sim_bridge", "trainer", "export")
WALK = """
import importlib, pkgutil, sys
package = importlib.import_module(sys.argv[1])
for module in pkgutil.walk_packages(package.__path__, sys.argv[1] + "."):
    importlib.import_module(module.name)
print(" ".join(sorted({name.split(".")[0] for name in sys.modules})))
"""
SERVING_SIDE = ("policy_server", "viewer", "deploy")


def _imported_roots(source: Path) -> set[str]:
    """The top-level packages a module's import statements name, function bodies included."""
    roots = set()
    for node in ast.walk(ast.parse(source.read_text())):
        if isinstance(node, ast.Import):
            roots |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            roots.add(node.module.split(".")[0])
    return roots


@pytest.mark.parametrize("package", SERVING_SIDE)
def test_no_module_of_the_serving_side_reaches_into_the_training_side(package: str):
    """Every module under policy_server/, viewer/ and deploy/ (benches too) imports without torch,
    the simulator, the trainer or the exporter, and names none of them even in a function's lazy
    import."""
    r = subprocess.run([sys.executable, "-c", WALK, package], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert not set(r.stdout.split()) & set(TRAINING_SIDE)
    lazy = {str(path.relative_to(REPO)): sorted(_imported_roots(path) & set(TRAINING_SIDE))
            for path in (REPO / package).rglob("*.py")}
    assert {name: roots for name, roots in lazy.items() if roots} == {}

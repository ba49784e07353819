"""The wire contract: message codecs, key layouts, configs and the command line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hddpg import keys
from hddpg.config import describe, load, option
from hddpg.errors import ConfigError, DecodeError
from hddpg.messages import (TYPESTORE, decode_goal, decode_odom, decode_scan, decode_velocity,
                            encode_goal, encode_odom, encode_scan, encode_twist, encode_twist_stamped)
from sim_bridge.config import SimConfig

REPO = Path(__file__).resolve().parents[1]


def test_scan_round_trip():
    ranges = np.array([0.5, np.inf, 1.25], np.float32)
    b = encode_scan(1_500_000_000, ranges, angle_min=-1.0, angle_increment=0.5, range_min=0.1,
                    range_max=3.5, scan_time=0.2)
    assert b[:4] == b"\x00\x01\x00\x00"
    scan = decode_scan(b)
    assert scan.stamp_ns == 1_500_000_000 and scan.angle_min == -1.0
    assert scan.ranges.tobytes() == ranges.tobytes()


def test_odom_and_goal_round_trip():
    odom = decode_odom(encode_odom(7, 1.0, -2.0, 2.5, 0.1, -0.3))
    assert (odom.x, odom.y, odom.yaw, odom.v, odom.w) == pytest.approx((1.0, -2.0, 2.5, 0.1, -0.3))
    goal = decode_goal(encode_goal(9, -2.5, 2.5))
    assert (goal.x, goal.y, goal.frame_id) == (-2.5, 2.5, "odom")


def test_velocity_from_twist_and_twist_stamped():
    assert decode_velocity(encode_twist(0.1, 0.2)).v == pytest.approx(0.1)
    stamped = decode_velocity(encode_twist_stamped(5, 0.15, -0.4))
    assert (stamped.v, stamped.w) == pytest.approx((0.15, -0.4))


@pytest.mark.parametrize("payload, match", [
    (b"", "not CDR"), (b"\x07\x07\x00\x00" + bytes(48), "not CDR"),
    (b"\x00\x01\x00\x00\x01", "cannot decode"),
])
def test_decode_errors_name_the_type(payload, match):
    with pytest.raises(DecodeError, match=f"sensor_msgs/msg/LaserScan: {match}"):
        decode_scan(payload)


def test_rmw_keys_use_the_rihs01_hash():
    h = TYPESTORE.hash_rihs01("geometry_msgs/msg/Twist")
    key = keys.rmw_key(0, "/cmd_vel", "geometry_msgs/msg/Twist", h)
    assert key == ("0/cmd_vel/geometry_msgs::msg::dds_::Twist_/"
                   "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a")
    assert keys.parse_rmw_key(key) == (0, "cmd_vel", "geometry_msgs/msg/Twist", h)
    assert keys.parse_rmw_key("tb3_0/scan") is None


def test_bridge_key_layout():
    assert keys.join("", "/scan") == "scan"
    assert keys.join("tb3_0/", "scan") == "tb3_0/scan"
    assert keys.env_namespaces("sim", 1) == ["sim"]
    assert keys.env_namespaces("sim", 3) == ["sim/0", "sim/1", "sim/2"]


def test_config_yaml_and_overrides(tmp_path):
    f = tmp_path / "sim.yaml"
    f.write_text("lidar:\n  noise_std: 0.02\n")
    cfg = load(SimConfig, [f], ["physics.timestep=0.004"])
    assert cfg.lidar.noise_std == 0.02 and cfg.physics.timestep == 0.004
    assert cfg.lidar.beams == 360


@pytest.mark.parametrize("override, match", [
    ("physics.timestep=-1", "config key 'physics.timestep': -1 is not allowed: must be >= 0.001"),
    ("lidar.beams=many", "config key 'lidar.beams': 'many' is not allowed: expected an integer"),
    ("lidar.colour=red", "config key 'lidar.colour' is unknown"),
    ("nonsense", "expected KEY=VALUE"),
])
def test_bad_config_values_name_key_value_and_what_is_allowed(override, match):
    with pytest.raises(ConfigError, match=match):
        load(SimConfig, overrides=[override])


def test_config_choices_are_enforced():
    from dataclasses import dataclass

    @dataclass
    class Small:
        algo: str = option("hddpg", "algorithm", choices=("hddpg", "ddpg"))

    with pytest.raises(ConfigError, match="must be one of 'hddpg', 'ddpg'"):
        load(Small, overrides=["algo=sac"])


def _leaves(tree: dict, prefix: str = "") -> set[str]:
    out: set[str] = set()
    for key, value in tree.items():
        out |= _leaves(value, f"{prefix}{key}.") if isinstance(value, dict) else {f"{prefix}{key}"}
    return out


@pytest.mark.parametrize("package", ["sim_bridge", "policy_server"])
def test_shipped_default_configs_write_out_every_key_at_its_default(package):
    """The files that say they are the built-in defaults written out hold every key, at its default."""
    import yaml

    from policy_server.config import ServeConfig

    cls = {"sim_bridge": SimConfig, "policy_server": ServeConfig}[package]
    path = REPO / package / "configs" / "default.yaml"
    assert load(cls, [path]) == cls()
    missing = {key for key, _, _ in describe(cls)} - _leaves(yaml.safe_load(path.read_text()))
    assert not missing, sorted(missing)


def _help(*args: str) -> str:
    out = subprocess.run([sys.executable, "-m", "hddpg", *args, "--help"], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_top_level_help_lists_the_subcommands():
    text = _help()
    for name in ("sim", "bench"):
        assert name in text


@pytest.mark.parametrize("command", [("sim",), ("bench",), ("bench", "sim")])
def test_every_subcommand_has_help(command):
    assert "usage: hddpg" in _help(*command)


def test_zenoh_subcommands_take_the_common_flags():
    text = _help("sim")
    for flag in ("--connect", "--listen", "--namespace"):
        assert flag in text


def test_bad_maze_exits_2_with_one_clear_line(tmp_path):
    bad = tmp_path / "m.yaml"
    bad.write_text("name: x\n")
    out = subprocess.run([sys.executable, "-m", "hddpg", "sim", "--maze", str(bad), "--check"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert f"hddpg sim: error: {bad}:1: missing key 'start'" in out.stderr


def test_the_configuration_reference_lists_every_key_with_its_default():
    from hddpg.config import reference_table
    from policy_server.config import ServeConfig
    from sim_bridge.config import SimConfig
    from trainer.config import TrainConfig

    doc = (Path(__file__).parent.parent / "docs" / "configuration.md").read_text()
    for cls in (TrainConfig, SimConfig, ServeConfig):
        assert reference_table(cls) in doc, f"docs/configuration.md is out of date for {cls.__name__}"

"""Deploy tarballs: pack, check, tamper detection, and an install with only the serving extra."""

from __future__ import annotations

import json
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

from conftest import REPO
from deploy.pack import DeployError, check, pack, unpack

BUNDLE = REPO / "models" / "hddpg_s1"


@pytest.fixture(scope="module")
def tarball(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("deploy") / "hddpg_s1.tar.gz"
    pack(BUNDLE, out)
    return out


def test_pack_contains_everything_a_robot_computer_needs(tarball: Path):
    with tarfile.open(tarball) as tar:
        names = {n.split("/", 1)[1] for n in tar.getnames()}
        unit = tar.extractfile("hddpg-deploy/hddpg-policy.service").read().decode()
        zenoh_cfg = tar.extractfile("hddpg-deploy/zenoh-client.json5").read().decode()
    for name in ("bundle/policy.yaml", "bundle/low.onnx", "bundle/high.onnx", "serve.yaml", "serve.env",
                 "zenoh-client.json5", "hddpg-policy.service", "install.sh", "MANIFEST.json"):
        assert name in names
    assert any(n.startswith("wheels/hddpg_tb3-") for n in names)
    assert "hddpg serve --bundle" in unit and "KillSignal=SIGTERM" in unit
    assert "tcp/@ROBOT@:7447" in zenoh_cfg and "// transport:" in zenoh_cfg and "access_control" in zenoh_cfg


def test_check_verifies_hashes_and_runs_both_models(tarball: Path):
    report = check(tarball)
    assert report["ok"] and report["kind"] == "hierarchical"
    assert len(report["low_action"]) == 2 and len(report["high_subgoal"]) == 2


def test_check_refuses_a_tampered_tarball(tarball: Path, tmp_path: Path):
    folder = unpack(tarball, tmp_path)
    (folder / "serve.yaml").write_text("stale_after: 99\n")
    with pytest.raises(DeployError, match="serve.yaml does not match its sha256"):
        check(folder)
    bad = tmp_path / "junk.tar.gz"
    bad.write_bytes(b"not a tarball")
    with pytest.raises(DeployError, match="not a readable tarball"):
        check(bad)


def test_deploy_cli_pack_and_check(tmp_path: Path, tarball: Path):
    r = subprocess.run([sys.executable, "-m", "hddpg", "deploy", "check", str(tarball), "--json"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and json.loads(r.stdout)["ok"]


@pytest.mark.slow
def test_install_with_only_the_serving_extra(tarball: Path, tmp_path: Path):
    """A fresh venv gets the project's wheel with the 'serve' extra: no torch, no mujoco, and
    the installed 'hddpg deploy check' verifies the tarball."""
    folder = unpack(tarball, tmp_path)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120)
    (wheel,) = (folder / "wheels").glob("hddpg_tb3-*.whl")
    r = subprocess.run([str(venv / "bin" / "pip"), "install", "--quiet", f"{wheel}[serve]"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    r = subprocess.run([str(venv / "bin" / "hddpg"), "deploy", "check", str(folder), "--json"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["ok"]
    probe = subprocess.run([str(venv / "bin" / "python"), "-c",
                            "import importlib.util as u; print(u.find_spec('torch'), u.find_spec('mujoco'))"],
                           capture_output=True, text=True, timeout=60)
    assert probe.stdout.strip() == "None None"

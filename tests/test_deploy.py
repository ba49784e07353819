"""Deploy tarballs: pack, check, tamper detection, and an install with only the serving extra."""

from __future__ import annotations

import json
import os
import re
import shutil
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
    for name in ("bundle/policy.yaml", "bundle/low.onnx", "bundle/high.onnx", "bundle/SHA256SUMS", "serve.yaml",
                 "serve.env", "zenoh-client.json5", "zenoh-client-tls.json5", "zenoh-router-acl.json5",
                 "hddpg-policy.service", "install.sh", "MANIFEST.json"):
        assert name in names
    assert any(n.startswith("wheels/hddpg_tb3-") for n in names)
    assert "hddpg serve --bundle" in unit and "KillSignal=SIGTERM" in unit and "User=@USER@" in unit
    assert "tcp/@ROBOT@:7447" in zenoh_cfg and 'mode: "client"' in zenoh_cfg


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
    # the robot's environment, not this one: a PYTHONPATH reaching a checkout would make pip
    # take the project as installed already (and the probe below find torch)
    robot = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120, env=robot)
    (wheel,) = (folder / "wheels").glob("hddpg_tb3-*.whl")
    r = subprocess.run([str(venv / "bin" / "pip"), "install", "--quiet", f"{wheel}[serve]"],
                       capture_output=True, text=True, timeout=600, env=robot)
    assert r.returncode == 0, r.stderr[-2000:]
    r = subprocess.run([str(venv / "bin" / "hddpg"), "deploy", "check", str(folder), "--json"],
                       capture_output=True, text=True, timeout=120, env=robot)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["ok"]
    probe = subprocess.run([str(venv / "bin" / "python"), "-c",
                            "import importlib.util as u; print(u.find_spec('torch'), u.find_spec('mujoco'))"],
                           capture_output=True, text=True, timeout=60, env=robot)
    assert probe.stdout.strip() == "None None"


# ---------------------------------------------------------------- install.sh and the unit
def _stub_python(bin_dir: Path) -> None:
    """A python3 for install.sh whose '-m venv DIR' makes a venv of a no-op pip and this
    checkout's hddpg: the script runs to its check without a network."""
    bin_dir.mkdir()
    (bin_dir / "python3").write_text(f"""#!/bin/sh
[ "$1 $2" = "-m venv" ] || exec {sys.executable} "$@"
for dir; do :; done
mkdir -p "$dir/bin"
printf '#!/bin/sh\\nexit 0\\n' > "$dir/bin/pip"
printf '#!/bin/sh\\nexec {sys.executable} -m hddpg "$@"\\n' > "$dir/bin/hddpg"
chmod +x "$dir/bin/pip" "$dir/bin/hddpg"
""")
    (bin_dir / "python3").chmod(0o755)


def test_install_checks_the_tarball_before_installing_anything(tarball: Path, tmp_path: Path):
    folder = unpack(tarball, tmp_path)
    (folder / "bundle" / "policy.yaml").write_text((folder / "bundle" / "policy.yaml").read_text()
                                                   .replace("- 0.22", "- 5.0"))
    _stub_python(tmp_path / "bin")
    prefix = tmp_path / "opt" / "hddpg"
    env = {**os.environ, "PATH": f"{tmp_path / 'bin'}:{os.environ['PATH']}"}
    r = subprocess.run([str(folder / "install.sh"), "127.0.0.1", str(prefix)], capture_output=True, text=True,
                       timeout=120, env=env, cwd=REPO)
    assert r.returncode != 0 and "bundle/policy.yaml does not match its sha256 in MANIFEST.json" in r.stderr
    assert not prefix.exists()


def _rendered_unit(tmp_path: Path) -> Path:
    """The unit as install.sh writes it."""
    text = (REPO / "deploy" / "templates" / "hddpg-policy.service").read_text()
    unit = tmp_path / "hddpg-policy.service"
    unit.write_text(text.replace("@PREFIX@", "/opt/hddpg").replace("@USER@", "hddpg"))
    return unit


def test_the_unit_runs_as_its_own_user_with_an_exposure_of_at_most_5(tmp_path: Path):
    analyze = shutil.which("systemd-analyze")
    if analyze is None:
        pytest.skip("systemd-analyze is not installed: the unit's exposure cannot be measured here")
    unit = _rendered_unit(tmp_path)
    assert "User=hddpg" in unit.read_text() and not re.search(r"@[A-Z]+@", unit.read_text())
    r = subprocess.run([analyze, "security", "--offline=yes", str(unit)], capture_output=True, text=True, timeout=60)
    match = re.search(r"Overall exposure level for hddpg-policy.service: (\d+\.\d+)", r.stdout + r.stderr)
    assert match, r.stdout + r.stderr
    assert float(match[1]) <= 5.0


def test_the_server_survives_memory_deny_write_execute():
    """The unit sets MemoryDenyWriteExecute=yes: the bundle (onnxruntime), a signature check
    (cryptography) and a Zenoh session run under the kernel's equivalent, PR_SET_MDWE."""
    probe = """
import ctypes, mmap, sys
if ctypes.CDLL(None, use_errno=True).prctl(65, 1, 0, 0, 0) != 0:  # PR_SET_MDWE, PR_MDWE_REFUSE_EXEC_GAIN
    print("unsupported"); sys.exit(0)
try:
    mmap.mmap(-1, 4096, prot=mmap.PROT_READ | mmap.PROT_WRITE | mmap.PROT_EXEC)
    sys.exit("writable+executable memory was allowed: MDWE is not in force")
except OSError:
    pass
import numpy as np
from policy_server.bundle import Bundle
from policy_server.signing import is_valid, sign
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from hddpg.zenoh_link import make_config, open_session
b = Bundle.load(sys.argv[1])
print(b.low(np.zeros((1, 16), np.float32), np.zeros((1, 2), np.float32))[0].tolist())
key = Ed25519PrivateKey.generate()
assert is_valid(b"x", sign(b"x", key), key.public_key())
open_session(make_config(private=True)).close()
print("ok")
"""
    r = subprocess.run([sys.executable, "-c", probe, str(BUNDLE)], capture_output=True, text=True, timeout=120,
                       cwd=REPO)
    if r.stdout.strip() == "unsupported":
        pytest.skip("this kernel has no PR_SET_MDWE (Linux >= 6.3): MemoryDenyWriteExecute not tried")
    assert r.returncode == 0 and r.stdout.strip().endswith("ok"), r.stderr

"""Build and verify deploy tarballs.

A tarball holds::

    bundle/                 the policy bundle (policy.yaml, low.onnx, high.onnx, SHA256SUMS[.sig])
    serve.yaml              the policy server's config (policy_server/configs/default.yaml)
    serve.env               feed, namespace and goal of the systemd service
    zenoh-client.json5      a client config connecting to tcp/<robot>:7447 (TLS commented)
    zenoh-router-acl.json5  the robot side's access control and TLS, for its bridge or router
    hddpg-policy.service    the hardened systemd unit (user hddpg)
    install.sh              checks the tarball, then installs the serving extra, the user, the unit
    wheels/hddpg_tb3-*.whl  this project, to install without a source checkout
    MANIFEST.json           sha256 of every file above
"""

from __future__ import annotations

import hashlib
import io
import json
import subprocess
import sys
import tarfile
import tempfile
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

import policy_server
from hddpg.errors import HddpgError
from policy_server.bundle import Bundle, own_files

TEMPLATES = Path(__file__).parent / "templates"
SERVE_DEFAULTS = resources.files(policy_server) / "configs" / "default.yaml"
MANIFEST = "MANIFEST.json"
TOP = "hddpg-deploy"
"""The folder every member of a deploy tarball is in."""
TEMPLATE_FILES = ("serve.env", "zenoh-client.json5", "zenoh-client-tls.json5", "zenoh-router-acl.json5", "hddpg-policy.service", "install.sh")


class DeployError(HddpgError):
    """A tarball cannot be built or does not verify; the message names the file."""


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def build_wheel(dest: Path) -> Path:
    """A wheel of this project (built from the source tree this module lives in)."""
    root = Path(__file__).resolve().parent.parent
    if not (root / "pyproject.toml").is_file():
        raise DeployError(f"{root}: no pyproject.toml to build the project's wheel from")
    cmd = [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation",
           "-w", str(dest), str(root)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise DeployError(f"building the wheel failed: {r.stderr.strip()[-500:]}")
    (wheel,) = dest.glob("hddpg_tb3-*.whl")
    return wheel


def pack(bundle: Path, out: Path, *, wheel: Path | None = None) -> dict[str, Any]:
    """Write the deploy tarball of ``bundle`` to ``out``."""
    Bundle.load(bundle)  # refuse a tampered bundle, or one with links to files elsewhere, before shipping it
    files = {f"bundle/{f.name}": f.read_bytes() for f in own_files(bundle)}
    files["serve.yaml"] = SERVE_DEFAULTS.read_bytes()
    for name in TEMPLATE_FILES:
        files[name] = (TEMPLATES / name).read_bytes()
    with tempfile.TemporaryDirectory() as tmp:
        w = wheel or build_wheel(Path(tmp))
        files[f"wheels/{w.name}"] = w.read_bytes()
    files[MANIFEST] = json.dumps({name: _sha256(data) for name, data in files.items()}, indent=2).encode()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp_out = out.with_name(f".{out.name}.tmp")
    with tarfile.open(tmp_out, "w:gz") as tar:
        for name, data in files.items():
            info = tarfile.TarInfo(f"{TOP}/{name}")
            info.size = len(data)
            info.mode = 0o755 if name.endswith(".sh") else 0o644
            tar.addfile(info, io.BytesIO(data))
    tmp_out.replace(out)
    return {"tarball": str(out), "files": sorted(files), "bytes": out.stat().st_size}


def check(path: Path, public_key: Path | None = None) -> dict[str, Any]:
    """Verify a deploy tarball (or its unpacked folder): nothing but the files ``MANIFEST.json``
    lists, their hashes, the bundle's checksums and, with ``public_key``, its signature, both
    models, one inference."""
    with tempfile.TemporaryDirectory() as tmp:
        root = _extract_listed(path, Path(tmp)) if path.is_file() else path
        manifest = root / MANIFEST
        expected = _listed(manifest.read_bytes() if manifest.is_file() else None, path)
        for name, digest in expected.items():
            f = root / name
            if not f.is_file():
                raise DeployError(f"{path}: {name} is listed in {MANIFEST} but missing")
            if _sha256(f.read_bytes()) != digest:
                raise DeployError(f"{path}: {name} does not match its sha256 in {MANIFEST}")
        for f in sorted(root.rglob("*")):
            name = f.relative_to(root).as_posix()
            if f.is_symlink() or (not f.is_dir() and name not in expected and name != MANIFEST):
                raise DeployError(f"{path}: {name} is not a file {MANIFEST} lists; refusing a package "
                                  "with files nobody vouched for")
        bundle = Bundle.load(root / "bundle", trusted_key=public_key)
        action = bundle.low(np.zeros((1, bundle.obs_spec.low_dim), np.float32), np.zeros((1, 2), np.float32))
        report: dict[str, Any] = {"tarball": str(path), "files": len(expected), "kind": bundle.manifest.kind,
                                  "signed_by": bundle.signer, "low_action": [round(float(v), 6) for v in action[0]]}
        if bundle.hierarchical:
            sub = bundle.high(np.array([[0.5, 0.5, *bundle.manifest.goal]], np.float32))
            report["high_subgoal"] = [round(float(v), 6) for v in sub[0]]
        report["ok"] = True
        return report


def _listed(data: bytes | None, path: Path) -> dict[str, str]:
    """The name -> sha256 map of a deploy package's ``MANIFEST.json`` (``data``; None: absent)."""
    if data is None:
        raise DeployError(f"{path}: no {MANIFEST} (not a deploy tarball)")
    try:
        listed = json.loads(data)
    except ValueError as err:
        raise DeployError(f"{path}: {MANIFEST} is not JSON ({err})") from None
    if not isinstance(listed, dict) or not all(isinstance(v, str) for v in listed.values()):
        raise DeployError(f"{path}: {MANIFEST}: expected an object of file name -> sha256")
    return listed


def _extract_listed(path: Path, dest: Path) -> Path:
    """Extract a deploy tarball into ``dest`` after checking that its members are the regular
    files its ``MANIFEST.json`` lists and their folders, nothing else (absolute or not)."""
    try:
        with tarfile.open(path) as tar:
            manifest = tar.extractfile(f"{TOP}/{MANIFEST}") if f"{TOP}/{MANIFEST}" in tar.getnames() else None
            listed = _listed(manifest.read() if manifest is not None else None, path)
            files = {f"{TOP}/{name}" for name in listed} | {f"{TOP}/{MANIFEST}"}
            folders = {str(Path(name).parent) for name in files} | {TOP}
            for member in tar.getmembers():
                name = member.name.rstrip("/")
                if not ((member.isfile() and name in files) or (member.isdir() and name in folders)):
                    raise DeployError(f"{path}: member {member.name!r} is not a file {MANIFEST} lists; "
                                      "refusing a tarball with files nobody vouched for")
            tar.extractall(dest, filter="data")
    except (tarfile.TarError, OSError) as err:
        raise DeployError(f"{path}: not a readable tarball ({err})") from err
    return dest / TOP


def unpack(path: Path, dest: Path) -> Path:
    """Extract a tarball into ``dest``; returns the deploy folder."""
    with tarfile.open(path) as tar:
        tar.extractall(dest, filter="data")
    return dest / TOP


__all__ = ["pack", "check", "unpack", "build_wheel", "DeployError"]

"""Policy bundles on the serving side: verify the bundle, load ``policy.yaml`` (a
:class:`hddpg.manifest.Manifest`), and run the actors with onnxruntime (one thread each, CPU).

Integrity: ``policy.yaml`` lists each model's sha256, and ``SHA256SUMS`` lists the sha256 of
every file of the bundle, ``policy.yaml`` and ``MODEL_CARD.md`` included; a file that is not
listed is refused too, and so is any entry that is not a regular file of the folder itself (a
symbolic link, a folder). Each model's inputs and outputs (names, widths, float32) must be the
ones ``policy.yaml`` lists, and those the ones the server feeds. Authenticity: ``SHA256SUMS.sig`` is an ed25519 signature of
``SHA256SUMS``; when a trusted public key is given, an unsigned bundle or one signed by another
key is refused. Every refusal is a :class:`BundleError` naming the file.
"""

from __future__ import annotations

import hashlib
import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hddpg.errors import HddpgError
from hddpg.manifest import MANIFEST, Manifest, ManifestError, ModelFile
from hddpg.map_view import MapViewSpec
from hddpg.observation import ObservationSpec
from hddpg.task import TaskSpec, Workspace
from policy_server import signing

SUMS = "SHA256SUMS"
SIGNATURE = "SHA256SUMS.sig"
_SUM_LINE = re.compile(r"([0-9a-f]{64})  ([A-Za-z0-9][A-Za-z0-9._-]*)")


class BundleError(HddpgError):
    """A bundle is missing, malformed or tampered with; the message names the file."""


def sha256_of(path: Path) -> str:
    """Hex sha256 of a file."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def own_files(root: Path) -> list[Path]:
    """The entries of a bundle folder, sorted; each must be a regular file of the folder itself:
    a symbolic link (which could point anywhere, ``/etc/passwd`` say) or a folder is refused."""
    entries = sorted(root.iterdir())
    for entry in entries:
        if entry.is_symlink():
            raise BundleError(f"{entry}: a symbolic link (to {os.readlink(entry)}); a bundle holds only "
                              "its own regular files, never links to files elsewhere")
        if not stat.S_ISREG(entry.stat().st_mode):
            raise BundleError(f"{entry}: a bundle holds only regular files, not folders or devices")
    return entries


def checksums(root: Path) -> bytes:
    """The ``SHA256SUMS`` text of a bundle folder: ``<sha256>  <name>`` for each file, sorted."""
    names = [f.name for f in own_files(root) if f.name not in (SUMS, SIGNATURE)]
    return "".join(f"{sha256_of(root / name)}  {name}\n" for name in names).encode()


def seal(root: Path, *, force: bool = False) -> Path:
    """Write ``root``'s ``SHA256SUMS``. An existing one that no longer matches the files is only
    replaced with ``force`` (sealing blesses whatever changed); a signature of the old sums,
    stale from then on, is removed."""
    path, text = root / SUMS, checksums(root)
    if path.is_file() and path.read_bytes() != text:
        if not force:
            raise BundleError(f"{path}: does not match the bundle's files any more ({_differences(root)}); "
                              "pass --force to rewrite it")
        (root / SIGNATURE).unlink(missing_ok=True)
    signing.write_atomic(path, text)
    return path


def sign(root: Path, private_key: Path, *, force: bool = False) -> dict[str, str]:
    """Sign a sealed, consistent bundle: write ``SHA256SUMS.sig``; an existing signature is only
    replaced with ``force``."""
    key = signing.load_private_key(private_key)
    verify_checksums(root)
    path = root / SIGNATURE
    if path.exists() and not force:
        raise BundleError(f"{path}: already exists; pass --force to replace it")
    signing.write_atomic(path, signing.sign((root / SUMS).read_bytes(), key))
    return {"bundle": str(root), "signature": str(path), "key": signing.fingerprint(key.public_key())}


def verify_checksums(root: Path) -> dict[str, str]:
    """Check every file of ``root`` against ``SHA256SUMS``; returns name -> sha256."""
    entries = own_files(root)
    path = root / SUMS
    if not path.is_file():
        raise BundleError(f"{path}: missing; a bundle lists the sha256 of all its files there "
                          f"(write it with: hddpg bundle seal {root})")
    listed: dict[str, str] = {}
    for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
        match = _SUM_LINE.fullmatch(line)
        if not match or match[2] in listed or match[2] in (SUMS, SIGNATURE):
            raise BundleError(f"{path}:{number}: expected '<64 hex digits>  <file name>', "
                              f"each file once, got {line[:80]!r}")
        listed[match[2]] = match[1]
    if MANIFEST not in listed:
        raise BundleError(f"{path}: does not list {MANIFEST}")
    for name, digest in listed.items():
        file = root / name
        if not file.is_file():
            raise BundleError(f"{file}: listed in {SUMS} but missing")
        actual = sha256_of(file)
        if actual != digest:
            raise BundleError(f"{file}: sha256 {actual[:12]}... does not match {SUMS}'s {digest[:12]}...; "
                              "refusing a tampered or stale bundle")
    for file in entries:
        if file.name not in listed and file.name not in (SUMS, SIGNATURE):
            raise BundleError(f"{file}: not listed in {SUMS}; refusing a file nobody vouched for")
    return listed


def verify_signature(root: Path, public_key: Path) -> str:
    """Check ``SHA256SUMS.sig`` against ``public_key``; returns the key's fingerprint."""
    key = signing.load_public_key(public_key)
    path, sums = root / SIGNATURE, root / SUMS
    if not path.is_file():
        raise BundleError(f"{path}: missing; the trusted key {public_key} is configured, so only bundles "
                          "signed by it are served (sign one with: hddpg bundle sign)")
    if not sums.is_file() or not signing.is_valid(sums.read_bytes(), path.read_bytes(), key):
        raise BundleError(f"{path}: not a valid signature of {SUMS} by the trusted key {public_key} "
                          f"({signing.fingerprint(key)}); refusing a bundle signed by another key or "
                          "changed after signing")
    return signing.fingerprint(key)


def _session(file: Path, options: Any) -> Any:
    import onnxruntime as ort

    try:
        return ort.InferenceSession(str(file), options, providers=["CPUExecutionProvider"])
    except Exception as err:  # onnxruntime raises its own exception types (InvalidProtobuf, Fail, ...)
        raise BundleError(f"{file}: not a model onnxruntime can load ({str(err)[:200]})") from err


ONNX_FLOAT = "tensor(float)"
"""The element type of every input and output: the server feeds and reads float32."""


def check_model_io(file: Path, name: str, model: ModelFile, session: Any) -> None:
    """The ONNX model's inputs and outputs are those ``policy.yaml`` lists for it (``model``):
    the same names, two axes (the batch, then as many columns as listed) and float32."""
    for side, listed, found in (("inputs", model.inputs, session.get_inputs()),
                                ("outputs", model.outputs, session.get_outputs())):
        at = f"{MANIFEST}'s models.{name}.{side}"
        names = sorted(arg.name for arg in found)
        if names != sorted(listed):
            raise BundleError(f"{file}: {side} {names}, but {at} lists {sorted(listed)}")
        for arg in found:
            width = model.widths(side)[arg.name]
            if len(arg.shape) != 2 or arg.shape[1] != width:
                raise BundleError(f"{file}: {side[:-1]} '{arg.name}' has shape {arg.shape}, but {at}.{arg.name} "
                                  f"says [batch, {width}]")
            if arg.type != ONNX_FLOAT:
                raise BundleError(f"{file}: {side[:-1]} '{arg.name}' is {arg.type}, but the server feeds and "
                                  f"reads float32 ({ONNX_FLOAT})")


def _differences(root: Path) -> str:
    try:
        verify_checksums(root)
    except BundleError as err:
        return str(err)
    return "same files, different listing"


@dataclass
class Bundle:
    """A verified bundle with onnxruntime sessions for its actors; ``signer`` is the trusted
    key's fingerprint when the signature was checked."""

    path: Path
    manifest: Manifest
    sessions: dict[str, Any]
    signer: str | None = None

    @classmethod
    def load(cls, path: str | Path, trusted_key: str | Path | None = None) -> "Bundle":
        """Read and verify a bundle folder (its signature too when ``trusted_key`` is given);
        raises BundleError naming what is wrong."""
        import onnxruntime as ort

        root = Path(path)
        manifest_path = root / MANIFEST
        if not manifest_path.is_file():
            raise BundleError(f"{root}: not a policy bundle (no {MANIFEST})")
        own_files(root)
        signer = verify_signature(root, Path(trusted_key)) if trusted_key else None
        try:
            manifest = Manifest.read(root)
        except ManifestError as err:
            raise BundleError(str(err)) from err
        for model in manifest.models.values():
            file = root / model.file
            if not file.is_file():
                raise BundleError(f"{file}: listed in {MANIFEST} but missing")
            digest = sha256_of(file)
            if digest != model.sha256:
                raise BundleError(f"{file}: sha256 {digest[:12]}... does not match the manifest's "
                                  f"{model.sha256[:12]}...; refusing a tampered or stale bundle")
        listed = verify_checksums(root)
        for model in manifest.models.values():
            if model.file not in listed:
                raise BundleError(f"{manifest_path}: model file {model.file!r} is not a file of the bundle "
                                  f"listed in {SUMS}")
        options = ort.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        sessions = {name: _session(root / model.file, options) for name, model in manifest.models.items()}
        for name, session in sessions.items():
            check_model_io(root / manifest.models[name].file, name, manifest.models[name], session)
        return cls(root, manifest, sessions, signer)

    @property
    def hierarchical(self) -> bool:
        return self.manifest.hierarchical

    @property
    def obs_spec(self) -> ObservationSpec:
        return self.manifest.observation

    @property
    def task(self) -> TaskSpec:
        return self.manifest.task

    @property
    def workspace(self) -> Workspace:
        return self.manifest.workspace

    @property
    def map_view(self) -> MapViewSpec | None:
        """The map-aware high state's crop and scales (None: the paper's four columns)."""
        return self.manifest.map_view

    def low(self, state: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """(v, w) for a batch of low-level states and (sub)goals (float32 in, float32 out)."""
        return self.sessions["low"].run(None, {"state": state, "goal": goal})[0]

    def high(self, state: np.ndarray) -> np.ndarray:
        """Absolute subgoals for a batch of high-level states."""
        return self.sessions["high"].run(None, {"state": state})[0]

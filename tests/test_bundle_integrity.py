"""Bundle integrity and signatures: SHA256SUMS covers every file (policy.yaml included), ed25519
signatures, and the commands that seal, sign, verify, export and serve."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from conftest import REPO
from deploy.pack import check, pack, unpack
from hddpg.errors import ConfigError
from policy_server.bundle import SIGNATURE, SUMS, Bundle, BundleError, seal, sha256_of, sign
from policy_server.signing import generate_key_pair

BUNDLE = REPO / "models" / "hddpg_s1"


def hddpg(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hddpg", *args], capture_output=True, text=True, timeout=120)


@pytest.fixture()
def copy(tmp_path: Path) -> Path:
    out = tmp_path / "bundle"
    shutil.copytree(BUNDLE, out)
    return out


@pytest.fixture()
def keys(tmp_path: Path) -> dict[str, Path]:
    paths = {"private": tmp_path / "release.key", "public": tmp_path / "release.pub",
             "other_private": tmp_path / "other.key", "other_public": tmp_path / "other.pub"}
    generate_key_pair(paths["private"], paths["public"])
    generate_key_pair(paths["other_private"], paths["other_public"])
    return paths


def attack(bundle: Path) -> None:
    """Issue 9, item 4: policy.yaml says v max 5.0, the model is changed, and the manifest's hash
    is updated to the changed model, as an attacker would."""
    manifest = yaml.safe_load((bundle / "policy.yaml").read_text())
    manifest["action"]["v"] = [0.0, 5.0]
    import onnx
    from onnx import numpy_helper

    model = onnx.load(str(bundle / "low.onnx"))
    last = model.graph.initializer[-1]
    last.CopyFrom(numpy_helper.from_array(numpy_helper.to_array(last) * 20, last.name))
    onnx.save(model, str(bundle / "low.onnx"))
    manifest["models"]["low"]["sha256"] = sha256_of(bundle / "low.onnx")
    (bundle / "policy.yaml").write_text(yaml.safe_dump(manifest, sort_keys=False))


def test_the_shipped_bundle_lists_every_file_and_loads():
    listed = dict(reversed(line.split("  ")) for line in (BUNDLE / SUMS).read_text().splitlines())
    assert set(listed) == {"policy.yaml", "MODEL_CARD.md", "low.onnx", "high.onnx"}
    assert all(sha256_of(BUNDLE / name) == digest for name, digest in listed.items())
    assert Bundle.load(BUNDLE).signer is None
    assert seal(BUNDLE) == BUNDLE / SUMS  # sealing again changes nothing (and needs no --force)


def test_an_edited_policy_yaml_with_updated_model_hashes_is_refused(copy: Path):
    attack(copy)
    with pytest.raises(BundleError, match=r"(policy.yaml|low.onnx): sha256 .* does not match SHA256SUMS"):
        Bundle.load(copy)


def test_resealing_after_the_attack_is_caught_by_the_signature(copy: Path, keys):
    sign(copy, keys["private"])
    assert Bundle.load(copy, trusted_key=keys["public"]).signer.startswith("ed25519:")
    attack(copy)
    with pytest.raises(BundleError, match="does not match the bundle's files any more.*--force"):
        seal(copy)
    seal(copy, force=True)  # the attacker's SHA256SUMS: consistent again, the old signature dropped
    Bundle.load(copy)  # checksums alone cannot tell: they are integrity, not authenticity
    with pytest.raises(BundleError, match=f"{SIGNATURE}: missing; the trusted key .* is configured"):
        Bundle.load(copy, trusted_key=keys["public"])
    sign(copy, keys["other_private"])
    with pytest.raises(BundleError, match=f"{SIGNATURE}: not a valid signature of {SUMS} by the trusted key"):
        Bundle.load(copy, trusted_key=keys["public"])


def test_a_signature_copied_onto_changed_sums_is_refused(copy: Path, keys):
    sign(copy, keys["private"])
    signature = (copy / SIGNATURE).read_bytes()
    attack(copy)
    seal(copy, force=True)
    (copy / SIGNATURE).write_bytes(signature)
    with pytest.raises(BundleError, match="not a valid signature"):
        Bundle.load(copy, trusted_key=keys["public"])
    (copy / SIGNATURE).write_text("not base64 !!\n")
    with pytest.raises(BundleError, match="not a valid signature"):
        Bundle.load(copy, trusted_key=keys["public"])


@pytest.mark.parametrize("damage, message", [
    (lambda b: (b / SUMS).unlink(), "SHA256SUMS: missing; .* hddpg bundle seal"),
    (lambda b: (b / "notes.txt").write_text("hi"), "notes.txt: not listed in SHA256SUMS"),
    (lambda b: (b / "MODEL_CARD.md").write_text("# a nicer card"), "MODEL_CARD.md: sha256 .* does not match"),
    (lambda b: (b / "MODEL_CARD.md").unlink(), "MODEL_CARD.md: listed in SHA256SUMS but missing"),
    (lambda b: (b / SUMS).write_text("abc  policy.yaml\n"), r"SHA256SUMS:1: expected '<64 hex digits>  <file"),
])
def test_checksum_failures_name_the_file(copy: Path, damage, message):
    damage(copy)
    with pytest.raises(BundleError, match=message):
        Bundle.load(copy)


def test_key_files_are_checked(tmp_path: Path, keys, copy: Path):
    with pytest.raises(ConfigError, match="already exists; pass --force"):
        generate_key_pair(keys["private"], keys["public"])
    assert keys["private"].stat().st_mode & 0o777 == 0o600
    with pytest.raises(ConfigError, match="expected a PEM ed25519 public key"):
        Bundle.load(copy, trusted_key=keys["private"])
    with pytest.raises(ConfigError, match="no such public key file"):
        Bundle.load(copy, trusted_key=tmp_path / "nothing.pub")
    sign(copy, keys["private"])
    with pytest.raises(BundleError, match="already exists; pass --force"):
        sign(copy, keys["private"])


def test_the_bundle_commands(tmp_path: Path, copy: Path):
    prefix = tmp_path / "k"
    r = hddpg("bundle", "keygen", "--out", str(prefix), "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["public_key"] == f"{prefix}.pub"
    r = hddpg("bundle", "keygen", "--out", str(prefix))
    assert r.returncode == 2 and f"{prefix}.key: already exists; pass --force" in r.stderr
    r = hddpg("bundle", "verify", str(copy), "--public-key", f"{prefix}.pub")
    assert r.returncode == 2 and "SHA256SUMS.sig: missing" in r.stderr
    r = hddpg("bundle", "sign", str(copy), "--key", f"{prefix}.key", "--json")
    assert r.returncode == 0, r.stderr
    fingerprint = json.loads(r.stdout)["key"]
    r = hddpg("bundle", "verify", str(copy), "--public-key", f"{prefix}.pub", "--json")
    assert r.returncode == 0 and json.loads(r.stdout) == {"bundle": str(copy), "files": 4,
                                                          "signed_by": fingerprint, "ok": True}
    for action in ("keygen", "seal", "sign", "verify"):
        assert hddpg("bundle", action, "--help").returncode == 0


def test_serve_refuses_an_unsigned_bundle_when_a_key_is_configured(tmp_path: Path, keys):
    r = hddpg("serve", "--bundle", str(BUNDLE), "--goal=-2.5,2.5", "--public-key", str(keys["public"]))
    assert r.returncode == 2 and f"{BUNDLE}/{SIGNATURE}: missing; the trusted key" in r.stderr
    config = tmp_path / "serve.yaml"
    config.write_text(f"trusted_key: {keys['public']}\n")
    r = hddpg("serve", "--bundle", str(BUNDLE), "--goal=-2.5,2.5", "--config", str(config))
    assert r.returncode == 2 and f"{SIGNATURE}: missing" in r.stderr


def test_export_refuses_to_overwrite_without_force(tmp_path: Path):
    out = tmp_path / "existing"
    out.mkdir()
    (out / "policy.yaml").write_text("mine\n")
    r = hddpg("export", "--checkpoint", str(tmp_path / "none.pt"), "--out", str(out))
    assert r.returncode == 2 and f"{out}: already exists; pass --force to replace it" in r.stderr
    assert (out / "policy.yaml").read_text() == "mine\n"


def test_deploy_check_verifies_the_signature(tmp_path: Path, copy: Path, keys):
    sign(copy, keys["private"])
    tarball = tmp_path / "signed.tar.gz"
    pack(copy, tarball)
    assert check(tarball, public_key=keys["public"])["signed_by"].startswith("ed25519:")
    with pytest.raises(BundleError, match="not a valid signature"):
        check(tarball, public_key=keys["other_public"])
    folder = unpack(tarball, tmp_path / "unpacked")
    r = hddpg("deploy", "check", str(folder), "--public-key", str(keys["other_public"]))
    assert r.returncode == 2 and "not a valid signature" in r.stderr


def test_the_serving_side_imports_neither_torch_nor_mujoco():
    r = subprocess.run([sys.executable, "-c", "import sys, policy_server.bundle, policy_server.signing, "
                        "export.bundle_cli, deploy.pack; print(sorted({'torch', 'mujoco'} & set(sys.modules)))"],
                       capture_output=True, text=True, timeout=60, cwd=REPO)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stderr

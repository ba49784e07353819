"""What a bundle and a deploy tarball may hold (issue 36, item 4): every ONNX model's inputs and
outputs are checked against policy.yaml at load, links and files outside the bundle are refused
by sealing, packing and serving, and a tarball member nobody listed is refused by deploy check."""

from __future__ import annotations

import io
import json
import os
import shutil
import tarfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from cli_run import hddpg, one_line_error
from conftest import REPO
from deploy.pack import DeployError, check, pack, unpack
from hddpg.manifest import MANIFEST
from policy_server.bundle import SUMS, Bundle, BundleError, checksums, seal, sha256_of

BUNDLE = REPO / "models" / "hddpg_s1"
GOAL = "--goal=-2.5,2.5"


@pytest.fixture()
def copy(tmp_path: Path) -> Path:
    return Path(shutil.copytree(BUNDLE, tmp_path / "bundle"))


@pytest.fixture(scope="module")
def tarball(tmp_path_factory) -> Path:
    return Path(pack(BUNDLE, tmp_path_factory.mktemp("deploy") / "hddpg_s1.tar.gz")["tarball"])


def low_model(path: Path, state: int = 16, action: int = 2) -> Path:
    """A valid ONNX low model (state[B, ``state``], goal[B, 2]) -> action[B, ``action``]: a matmul."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    weights = numpy_helper.from_array(np.full((state + 2, action), 0.01, np.float32), "w")
    graph = helper.make_graph(
        [helper.make_node("Concat", ["state", "goal"], ["both"], axis=1), helper.make_node("MatMul", ["both", "w"], ["action"])],
        "low", [helper.make_tensor_value_info("state", TensorProto.FLOAT, ["batch", state]),
                helper.make_tensor_value_info("goal", TensorProto.FLOAT, ["batch", 2])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", action])], [weights])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    onnx.checker.check_model(model, full_check=True)
    onnx.save(model, str(path))
    return path


def swap_low_model(bundle: Path, **shape: int) -> Path:
    """Replace the bundle's low.onnx, update its sha256 in policy.yaml and reseal, as an attacker
    (or a careless export) would."""
    low_model(bundle / "low.onnx", **shape)
    manifest = yaml.safe_load((bundle / MANIFEST).read_text())
    manifest["models"]["low"]["sha256"] = sha256_of(bundle / "low.onnx")
    (bundle / MANIFEST).write_text(yaml.safe_dump(manifest, sort_keys=False))
    seal(bundle, force=True)
    return bundle


def test_a_model_whose_input_is_5_wide_is_refused_at_load(copy: Path):
    swap_low_model(copy, state=5)
    with pytest.raises(BundleError, match=r"low.onnx: input 'state' has shape \['batch', 5\], but policy.yaml's "
                                          r"models.low.inputs.state says \[batch, 16\]"):
        Bundle.load(copy)
    one_line_error(hddpg("serve", "--bundle", str(copy), GOAL), "low.onnx", "input 'state'", "[batch, 16]")


@pytest.mark.parametrize("width", [1, 3])
def test_a_model_whose_output_is_not_2_wide_is_refused_at_load(copy: Path, width: int):
    swap_low_model(copy, action=width)
    with pytest.raises(BundleError, match=rf"low.onnx: output 'action' has shape \['batch', {width}\], but "
                                          r"policy.yaml's models.low.outputs.action says \[batch, 2\]"):
        Bundle.load(copy)


def test_a_manifest_that_agrees_with_a_3_wide_output_is_refused_too(copy: Path):
    swap_low_model(copy, action=3)
    manifest = yaml.safe_load((copy / MANIFEST).read_text())
    manifest["models"]["low"]["outputs"]["action"] = [None, 3]
    (copy / MANIFEST).write_text(yaml.safe_dump(manifest, sort_keys=False))
    seal(copy, force=True)
    with pytest.raises(BundleError, match="'models.low.outputs.action': 3 wide, but the server's low model gives 2"):
        Bundle.load(copy)


def test_renamed_inputs_and_other_element_types_are_refused(copy: Path):
    import onnx

    model = onnx.load(str(BUNDLE / "high.onnx"))
    model.graph.input[0].name = "observation"
    for node in model.graph.node:
        node.input[:] = ["observation" if name == "state" else name for name in node.input]
    onnx.save(model, str(copy / "high.onnx"))
    manifest = yaml.safe_load((copy / MANIFEST).read_text())
    manifest["models"]["high"]["sha256"] = sha256_of(copy / "high.onnx")
    (copy / MANIFEST).write_text(yaml.safe_dump(manifest, sort_keys=False))
    seal(copy, force=True)
    with pytest.raises(BundleError, match=r"high.onnx: inputs \['observation'\], but policy.yaml's "
                                          r"models.high.inputs lists \['state'\]"):
        Bundle.load(copy)


def test_deploy_check_refuses_a_5_wide_model_in_one_line(tarball: Path, tmp_path: Path):
    folder = unpack(tarball, tmp_path / "unpacked")
    swap_low_model(folder / "bundle", state=5)
    listing = json.loads((folder / "MANIFEST.json").read_text())
    for name in listing:
        listing[name] = sha256_of(folder / name)  # the package's hashes redone as well
    (folder / "MANIFEST.json").write_text(json.dumps(listing))
    one_line_error(hddpg("deploy", "check", str(folder)), "low.onnx", "input 'state'")


def test_evaluate_bundle_refuses_a_1_wide_output_before_starting_a_sim(copy: Path):
    swap_low_model(copy, action=1)
    one_line_error(hddpg("evaluate", "--bundle", str(copy), "--episodes", "1"), "low.onnx", "output 'action'")


def passwd_card(bundle: Path) -> Path:
    """MODEL_CARD.md replaced by a link to /etc/passwd, and SHA256SUMS rewritten by hand to match."""
    card = bundle / "MODEL_CARD.md"
    card.unlink()
    card.symlink_to("/etc/passwd")
    lines = [f"{sha256_of(f)}  {f.name}" for f in sorted(bundle.iterdir()) if f.name != SUMS]
    (bundle / SUMS).write_text("\n".join(lines) + "\n")
    return card


def test_a_model_card_linked_to_etc_passwd_is_neither_sealed_served_nor_packed(copy: Path, tmp_path: Path):
    card = passwd_card(copy)
    refusal = f"{card}: a symbolic link (to /etc/passwd); a bundle holds only its own regular files"
    for action in (lambda: seal(copy, force=True), lambda: checksums(copy), lambda: Bundle.load(copy),
                   lambda: pack(copy, tmp_path / "out.tar.gz", wheel=tmp_path / "unused.whl")):
        with pytest.raises(BundleError, match=refusal.replace("(", r"\(").replace(")", r"\)")):
            action()
    assert not (tmp_path / "out.tar.gz").exists()
    one_line_error(hddpg("serve", "--bundle", str(copy), GOAL), "MODEL_CARD.md", "symbolic link")
    one_line_error(hddpg("bundle", "seal", str(copy), "--force"), "MODEL_CARD.md", "symbolic link")


def test_a_model_file_outside_the_bundle_is_refused(copy: Path):
    manifest = yaml.safe_load((copy / MANIFEST).read_text())
    manifest["models"]["high"]["file"] = "../../high.onnx"
    (copy / MANIFEST).write_text(yaml.safe_dump(manifest, sort_keys=False))
    seal(copy, force=True)
    with pytest.raises(BundleError, match="'models.high.file': expected the name of a file inside the bundle"):
        Bundle.load(copy)


def with_member(tarball: Path, out: Path, name: str, data: bytes = b"#!/bin/sh\necho owned\n") -> Path:
    """A copy of ``tarball`` with one more member ``name``, which its MANIFEST.json does not list."""
    with tarfile.open(tarball) as src, tarfile.open(out, "w:gz") as dst:
        for member in src.getmembers():
            dst.addfile(member, src.extractfile(member))
        info = tarfile.TarInfo(name)
        info.size, info.mode = len(data), 0o755
        dst.addfile(info, io.BytesIO(data))
    return out


@pytest.mark.parametrize("member", ["/tmp/evil3", "hddpg-deploy/bundle/extra.onnx", "hddpg-deploy/../evil4"])
def test_deploy_check_refuses_a_member_the_manifest_does_not_list(tarball: Path, tmp_path: Path, member: str):
    bad = with_member(tarball, tmp_path / "bad.tar.gz", member)
    with pytest.raises(DeployError, match=f"member '{member}' is not a file MANIFEST.json lists"):
        check(bad)
    one_line_error(hddpg("deploy", "check", str(bad)), member, "not a file MANIFEST.json lists")


def test_deploy_check_refuses_an_unlisted_file_or_a_link_in_an_unpacked_folder(tarball: Path, tmp_path: Path):
    folder = unpack(tarball, tmp_path / "unpacked")
    assert check(folder)["ok"]
    (folder / "notes.txt").write_text("hi")
    with pytest.raises(DeployError, match="notes.txt is not a file MANIFEST.json lists"):
        check(folder)
    (folder / "notes.txt").unlink()
    os.symlink("/etc/passwd", folder / "passwd")
    with pytest.raises(DeployError, match="passwd is not a file MANIFEST.json lists"):
        check(folder)

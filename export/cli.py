"""Export a training checkpoint's actors to an ONNX policy bundle for the policy server.

Runs onnx.checker on each model and compares onnxruntime with torch on 10 000 observations
(half random, half from the run's replay buffers); --json prints max_abs_diff per model, and
float32_rounding, torch's own against float64 (an export may differ by 4 times that where it
exceeds 1e-5).

The bundle is sealed (SHA256SUMS lists every file's sha256) and, with --sign, signed; it is
written beside --out and renamed into place, and an existing --out is only replaced with --force.

examples:
  hddpg export --checkpoint runs/hddpg_s1/trial_0/checkpoint.pt --out models/hddpg_s1 --json
  hddpg export --checkpoint runs/hddpg_s1/trial_0/checkpoint.pt --out models/hddpg_s1 --force \
      --sign keys/release.key     # keys from: hddpg bundle keygen --out keys/release
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from hddpg.jsonout import emit


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg export``."""
    parser.add_argument("--checkpoint", type=Path, required=True, help="a training checkpoint.pt")
    parser.add_argument("--out", type=Path, required=True, help="bundle folder to write")
    parser.add_argument("--samples", type=int, default=10_000, help="observations compared (default 10 000)")
    parser.add_argument("--metrics", type=Path, help="a JSON file of evaluation metrics to record in the manifest")
    parser.add_argument("--card", metavar="COMMAND", nargs="?", const="",
                        help="also write MODEL_CARD.md (optionally with the command that trained it)")
    parser.add_argument("--warm-start", action="store_true",
                        help="also write warm_start.pt (the networks with their critics and targets) for 'hddpg train --init-from'")
    parser.add_argument("--sign", type=Path, metavar="KEY", help="sign the bundle with this ed25519 private key")
    parser.add_argument("--force", action="store_true", help="replace an existing --out folder")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")


def run(args: argparse.Namespace) -> int:
    """Run ``hddpg export``."""
    from export.bundle_writer import write_bundle

    metrics = json.loads(args.metrics.read_text()) if args.metrics else None
    report = write_bundle(args.checkpoint, args.out, card=args.card, sign_key=args.sign, force=args.force,
                          samples=args.samples, metrics=metrics,
                          warm_start=args.warm_start)
    emit(report, args.json)
    return 0

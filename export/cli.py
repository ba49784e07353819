"""Export a training checkpoint's actors to an ONNX policy bundle for the policy server.

Runs onnx.checker on each model and compares onnxruntime with torch on 10 000 observations
(half random, half from the run's replay buffers); --json prints max_abs_diff per model.

examples:
  hddpg export --checkpoint runs/hddpg_s1/trial_0/checkpoint.pt --out models/hddpg_s1 --json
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
    parser.add_argument("--json", action="store_true", help="print the report as JSON")


def run(args: argparse.Namespace) -> int:
    """Run ``hddpg export``."""
    from export.bundle_writer import export_bundle

    metrics = json.loads(args.metrics.read_text()) if args.metrics else None
    report = export_bundle(args.checkpoint, args.out, samples=args.samples, metrics=metrics)
    if args.card is not None:
        from export.bundle_writer import model_card

        report["model_card"] = str(model_card(args.out, args.card))
    emit(report, args.json)
    return 0

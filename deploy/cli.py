"""Package a policy bundle for a robot computer, or verify such a package.

examples:
  hddpg deploy pack models/hddpg_s1 --out dist/hddpg_s1-deploy.tar.gz
  hddpg deploy check dist/hddpg_s1-deploy.tar.gz --json
  hddpg deploy check dist/hddpg_s1-deploy.tar.gz --public-key keys/release.pub   # signed bundles only
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hddpg.jsonout import emit


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg deploy``."""
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    p = sub.add_parser("pack", help="build a deploy tarball from a bundle")
    p.add_argument("bundle", type=Path, help="policy bundle folder")
    p.add_argument("--out", type=Path, required=True, help="tarball to write (.tar.gz)")
    p.add_argument("--wheel", type=Path, help="use this wheel of the project instead of building one")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    c = sub.add_parser("check", help="verify a deploy tarball: hashes, both models, one inference")
    c.add_argument("tarball", type=Path, help="a deploy tarball or its unpacked folder")
    c.add_argument("--public-key", type=Path, metavar="PEM",
                   help="refuse the bundle unless it is signed by this ed25519 public key")
    c.add_argument("--json", action="store_true", help="print the report as JSON")


def run(args: argparse.Namespace) -> int:
    """Run ``hddpg deploy``."""
    from deploy.pack import check, pack

    if args.action == "pack":
        emit(pack(args.bundle, args.out, wheel=args.wheel), args.json)
    else:
        emit(check(args.tarball, public_key=args.public_key), args.json)
    return 0

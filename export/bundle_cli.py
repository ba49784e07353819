"""Seal, sign and verify policy bundles; create the ed25519 key pair that signs them.

A bundle's SHA256SUMS lists the sha256 of every file (policy.yaml and MODEL_CARD.md included);
SHA256SUMS.sig is the ed25519 signature of SHA256SUMS. `hddpg serve --public-key` and
`hddpg deploy check --public-key` refuse a bundle that is unsigned or signed by another key.

examples:
  hddpg bundle keygen --out keys/release              # keys/release.key (0600) + keys/release.pub
  hddpg bundle seal models/hddpg_s1                   # (re)write SHA256SUMS after editing the card
  hddpg bundle sign models/hddpg_s1 --key keys/release.key --json
  hddpg bundle verify models/hddpg_s1 --public-key keys/release.pub --json
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hddpg.jsonout import emit
from policy_server import signing


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``hddpg bundle``."""
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    k = sub.add_parser("keygen", help="create an ed25519 key pair: PREFIX.key (private) and PREFIX.pub")
    k.add_argument("--out", type=Path, required=True, metavar="PREFIX", help="path prefix of the two key files")
    s = sub.add_parser("seal", help="write a bundle's SHA256SUMS (every file's sha256)")
    s.add_argument("bundle", type=Path, help="policy bundle folder")
    g = sub.add_parser("sign", help="sign a sealed bundle: write SHA256SUMS.sig")
    g.add_argument("bundle", type=Path, help="policy bundle folder")
    g.add_argument("--key", type=Path, required=True, help="ed25519 private key (PEM, from keygen)")
    v = sub.add_parser("verify", help="verify a bundle's files, and its signature with --public-key")
    v.add_argument("bundle", type=Path, help="policy bundle folder")
    v.add_argument("--public-key", type=Path, help="refuse the bundle unless signed by this key (PEM)")
    for p in (k, s, g):
        p.add_argument("--force", action="store_true", help="replace existing files")
    for p in (k, s, g, v):
        p.add_argument("--json", action="store_true", help="print the report as JSON")


def run(args: argparse.Namespace) -> int:
    """Run ``hddpg bundle``."""
    from policy_server import bundle

    if args.action == "keygen":
        private, public = args.out.with_name(args.out.name + ".key"), args.out.with_name(args.out.name + ".pub")
        key = signing.generate_key_pair(private, public, force=args.force)
        report = {"private_key": str(private), "public_key": str(public), "key": key}
    elif args.action == "seal":
        report = {"bundle": str(args.bundle), "sums": str(bundle.seal(args.bundle, force=args.force))}
    elif args.action == "sign":
        report = bundle.sign(args.bundle, args.key, force=args.force)
    else:
        loaded = bundle.Bundle.load(args.bundle, trusted_key=args.public_key)
        report = {"bundle": str(args.bundle), "files": len(bundle.verify_checksums(args.bundle)),
                  "signed_by": loaded.signer, "ok": True}
    emit(report, args.json)
    return 0

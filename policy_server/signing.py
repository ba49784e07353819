"""Ed25519 keys and signatures (the ``cryptography`` package) for policy bundles.

Keys are PEM files: the private key PKCS#8 (unencrypted, mode 0600), the public key
SubjectPublicKeyInfo. A signature is over a context string followed by the signed bytes, so a
bundle signature cannot be replayed as a signature of anything else.
"""

from __future__ import annotations

import base64
import binascii
import os
from hashlib import sha256
from pathlib import Path

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey

from hddpg.errors import ConfigError

CONTEXT = b"hddpg-bundle-signature-v1\n"


def write_atomic(path: Path, data: bytes, mode: int = 0o644) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    tmp = path.with_name(f".{path.name}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, mode)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.chmod(tmp, mode)
    tmp.replace(path)


def generate_key_pair(private_path: Path, public_path: Path, *, force: bool = False) -> str:
    """Write a new key pair; refuses to overwrite either file without ``force``. Returns the
    public key's fingerprint."""
    for path in (private_path, public_path):
        if path.exists() and not force:
            raise ConfigError(f"{path}: already exists; pass --force to replace it")
    key = Ed25519PrivateKey.generate()
    write_atomic(private_path, key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                                 serialization.NoEncryption()), mode=0o600)
    write_atomic(public_path, key.public_key().public_bytes(serialization.Encoding.PEM,
                                                            serialization.PublicFormat.SubjectPublicKeyInfo))
    return fingerprint(key.public_key())


def fingerprint(key: Ed25519PublicKey) -> str:
    """``ed25519:`` and the first 16 hex digits of the raw public key's sha256 (for reports)."""
    raw = key.public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw)
    return "ed25519:" + sha256(raw).hexdigest()[:16]


def _read_key(path: Path, what: str) -> bytes:
    if not path.is_file():
        raise ConfigError(f"{path}: no such {what} file")
    return path.read_bytes()


def load_private_key(path: Path) -> Ed25519PrivateKey:
    """An ed25519 private key from a PEM file; ConfigError naming the file otherwise."""
    try:
        key = serialization.load_pem_private_key(_read_key(path, "private key"), password=None)
    except (ValueError, TypeError) as err:
        raise ConfigError(f"{path}: expected an unencrypted PEM ed25519 private key ({err})") from None
    if not isinstance(key, Ed25519PrivateKey):
        raise ConfigError(f"{path}: expected an ed25519 private key, got {type(key).__name__}")
    return key


def load_public_key(path: Path) -> Ed25519PublicKey:
    """An ed25519 public key from a PEM file; ConfigError naming the file otherwise."""
    try:
        key = serialization.load_pem_public_key(_read_key(path, "public key"))
    except (ValueError, TypeError) as err:
        raise ConfigError(f"{path}: expected a PEM ed25519 public key ({err})") from None
    if not isinstance(key, Ed25519PublicKey):
        raise ConfigError(f"{path}: expected an ed25519 public key, got {type(key).__name__}")
    return key


def sign(data: bytes, key: Ed25519PrivateKey) -> bytes:
    """The base64 text (one line) of the signature of ``data``."""
    return base64.b64encode(key.sign(CONTEXT + data)) + b"\n"


def is_valid(data: bytes, signature: bytes, key: Ed25519PublicKey) -> bool:
    """Whether ``signature`` (as written by :func:`sign`) is ``key``'s signature of ``data``."""
    try:
        key.verify(base64.b64decode(signature.strip(), validate=True), CONTEXT + data)
    except (InvalidSignature, binascii.Error, ValueError):
        return False
    return True

"""Ed25519 signatures of the board's verification records: who may make an entry *verified*.

Anyone can compute a record's digest; only the maintainers hold the private key. ``leaderboard verify``
signs each record with it (the key file is given by ``--signing-key PATH`` or the environment variable
:data:`KEY_ENV`, and lives outside the repository); the public key is committed with the board as
``<board>/signing-key.pub`` (:data:`PUBLIC_KEY_FILE`), and ``validate`` / ``build`` check every record
against it. A signature covers the whole record (:func:`signed_bytes`: canonical JSON without the
``signature`` block, after a domain line), so no field of it can be edited afterwards.

Keys are PEM files: the private one PKCS#8 without a passphrase, the public one SubjectPublicKeyInfo
(``openssl genpkey -algorithm ed25519``, or :func:`new_key_pair`). Nothing here prints or stores the
private key; errors name its file, never its contents.
"""

from __future__ import annotations

import base64
import hashlib
import json
import os
from pathlib import Path
from typing import Any

from h2r_bench.errors import SigningKeyError

ALGORITHM = "ed25519"
PUBLIC_KEY_FILE = "signing-key.pub"
KEY_ENV = "H2R_BOARD_SIGNING_KEY"
KEY_FLAG = "--signing-key"
MAX_KEY_BYTES = 16_384
_DOMAIN = b"h2r-bench.verified record\n"


def _read_key_file(path: Path, what: str) -> bytes:
    from h2r_bench import safejson

    try:
        return safejson.read_capped(path, MAX_KEY_BYTES)
    except safejson.JSONProblems as err:
        raise SigningKeyError(f"{what} {path}: {err.problems[0].removeprefix('(file): ')}") from None
    except OSError as err:
        raise SigningKeyError(f"{what} {path}: cannot read it ({err.strerror})") from None


def private_key_source(flag: str | Path | None) -> tuple[Path, str] | None:
    """(path, where it came from) of the private key: ``--signing-key``, else ``$H2R_BOARD_SIGNING_KEY``, else None."""
    if flag:
        return Path(flag), KEY_FLAG
    env = os.environ.get(KEY_ENV, "").strip()
    return (Path(env), f"${KEY_ENV}") if env else None


def load_private_key(path: str | Path, what: str = KEY_FLAG):
    """The Ed25519 private key of the PEM file ``path``; ``SigningKeyError`` naming ``what`` and the file otherwise."""
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
    from cryptography.hazmat.primitives.serialization import load_pem_private_key

    path = Path(path)
    data = _read_key_file(path, what)
    try:
        key = load_pem_private_key(data, password=None)
    except TypeError:
        raise SigningKeyError(f"{what} {path}: the key is encrypted; give an unencrypted PKCS#8 PEM file") from None
    except ValueError:
        raise SigningKeyError(f"{what} {path}: not a PEM private key (expected PKCS#8, `openssl genpkey -algorithm "
                              "ed25519`)") from None
    if not isinstance(key, Ed25519PrivateKey):
        raise SigningKeyError(f"{what} {path}: a {type(key).__name__.removesuffix('PrivateKey') or 'non-Ed25519'} key; "
                              "the board signs with Ed25519")
    return key


def public_key_path(board_dir: str | Path) -> Path:
    return Path(board_dir) / PUBLIC_KEY_FILE


def load_public_key(board_dir: str | Path):
    """The board's committed Ed25519 public key, or ``SigningKeyError`` saying why there is none."""
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey
    from cryptography.hazmat.primitives.serialization import load_pem_public_key

    path = public_key_path(board_dir)
    if not path.is_file():
        raise SigningKeyError(f"{path}: the board has no public signing key, so no record can be checked; commit the "
                              "maintainers' public key there")
    try:
        key = load_pem_public_key(_read_key_file(path, "the board's public key"))
    except ValueError:
        raise SigningKeyError(f"{path}: not a PEM public key (SubjectPublicKeyInfo)") from None
    if not isinstance(key, Ed25519PublicKey):
        raise SigningKeyError(f"{path}: not an Ed25519 public key")
    return key


def fingerprint(public_key) -> str:
    """``sha256:<hex>`` of the raw 32-byte public key: which key signed a record."""
    from cryptography.hazmat.primitives.serialization import Encoding, PublicFormat

    return "sha256:" + hashlib.sha256(public_key.public_bytes(Encoding.Raw, PublicFormat.Raw)).hexdigest()


def signed_bytes(record: dict[str, Any]) -> bytes:
    """What a signature covers: the record without its ``signature`` block, as canonical JSON after a domain line."""
    body = {k: v for k, v in record.items() if k != "signature"}
    return _DOMAIN + json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=False,
                                allow_nan=False).encode("utf-8")


def sign(record: dict[str, Any], private_key) -> dict[str, str]:
    """The ``signature`` block of ``record``: algorithm, the signing key's fingerprint, the base64 signature."""
    return {"algorithm": ALGORITHM, "key": fingerprint(private_key.public_key()),
            "value": base64.b64encode(private_key.sign(signed_bytes(record))).decode("ascii")}


def signature_problem(record: dict[str, Any], public_key) -> str | None:
    """Why ``record``'s signature does not check against ``public_key`` (None when it does)."""
    from cryptography.exceptions import InvalidSignature

    block = record.get("signature")
    if not isinstance(block, dict):
        return "unsigned (verify ran without the maintainers' signing key)"
    if block.get("algorithm") != ALGORITHM or not isinstance(block.get("value"), str):
        return f"signature: algorithm {str(block.get('algorithm'))[:40]!r}, expected {ALGORITHM!r}"
    if block.get("key") != fingerprint(public_key):
        return (f"signature: made with key {str(block.get('key'))[:80]}, not the board's {fingerprint(public_key)} "
                f"({PUBLIC_KEY_FILE})")
    try:
        raw = base64.b64decode(block["value"], validate=True)
        public_key.verify(raw, signed_bytes(record))
    except (ValueError, InvalidSignature):
        return "signature: does not verify against the board's public key (the record was edited or forged)"
    return None


def new_key_pair() -> tuple[bytes, bytes]:
    """(private PEM, public PEM) of a fresh Ed25519 key pair: for tests, and for a maintainer rotating the key."""
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
    from cryptography.hazmat.primitives.serialization import Encoding, NoEncryption, PrivateFormat, PublicFormat

    key = Ed25519PrivateKey.generate()
    return (key.private_bytes(Encoding.PEM, PrivateFormat.PKCS8, NoEncryption()),
            key.public_key().public_bytes(Encoding.PEM, PublicFormat.SubjectPublicKeyInfo))

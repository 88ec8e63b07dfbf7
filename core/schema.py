"""The hashes that tie proposition messages to a table (docs/design.md section 8).

Schema hash: 64-bit FNV-1a over the UTF-8 proposition names joined by '\\n'.

Calibration digest: 64-bit FNV-1a over the thresholds t and f, each as its 8 bytes of IEEE-754
binary64 in big-endian order, followed by the SHA-256 of the calibration file's bytes as 64
lowercase hex ASCII characters (no bytes at all when perception runs without a calibration
file, on task.yaml's thresholds). It names the thresholds perception evaluates with and the
calibration the table's p_t, p_f come from: codegen writes it into the table, perception
into every props_t, and the executor refuses props whose digest is not its table's.

The C executor computes both the same way (runtime/vf_core.c: vf_schemaHash, vf_calibDigest),
tested against these.
"""

from __future__ import annotations

import hashlib
import re
import struct
from pathlib import Path
from typing import Sequence

FNV64_OFFSET = 0xCBF29CE484222325
FNV64_PRIME = 0x100000001B3


def fnv1a64(data: bytes) -> int:
    """64-bit FNV-1a of data, as an unsigned integer."""
    h = FNV64_OFFSET
    for byte in data:
        h ^= byte
        h = (h * FNV64_PRIME) & 0xFFFFFFFFFFFFFFFF
    return h


def schema_hash(props: Sequence[str]) -> int:
    """Unsigned 64-bit schema hash of the ordered proposition names."""
    return fnv1a64("\n".join(props).encode("utf-8"))


def schema_hash_signed(props: Sequence[str]) -> int:
    """The same hash as the signed int64 that LCM's int64_t fields carry."""
    return _signed(schema_hash(props))


def _signed(h: int) -> int:
    return h - (1 << 64) if h >= (1 << 63) else h


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes, 64 lowercase hex characters (raises OSError)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def calib_digest(t: float, f: float, sha256: str) -> int:
    """Unsigned 64-bit calibration digest of thresholds t, f and a calibration file's SHA-256
    (hex; "" when there is no calibration file)."""
    if not re.fullmatch(r"(?:[0-9a-f]{64})?", sha256):
        raise ValueError(f"calibration sha256 must be 64 lowercase hex characters or empty, got {sha256[:80]!r}")
    return fnv1a64(struct.pack(">dd", float(t), float(f)) + sha256.encode("ascii"))


def calib_digest_signed(t: float, f: float, sha256: str) -> int:
    """The same digest as the signed int64 that LCM's int64_t fields carry."""
    return _signed(calib_digest(t, f, sha256))

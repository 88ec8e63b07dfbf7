"""The schema hash that ties proposition messages to a table (DESIGN.md section 8).

64-bit FNV-1a over the UTF-8 proposition names joined by '\\n'. The C executor computes the
same value (runtime/ has the twin, tested against this one).
"""

from __future__ import annotations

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
    h = schema_hash(props)
    return h - (1 << 64) if h >= (1 << 63) else h

#!/usr/bin/env python3
"""Decode a candump log (`candump -L`: "(time) iface ID#DATA") with cantools against the DBC.

    python deploy/can/capture.py build/qemu/hil/files/peer/candump.log

Every line becomes one record: time, ID, the message name and its signals when the frame is one
of the DBC's and decodes there (exact ID, standard frame, exact length, in range), else the
reason it does not. Used by tests/test_can_hil.py and bench/bench_can.py; as a script it prints
one record per line and exits 0 (1 if the file cannot be read or a line is not candump -L).
"""

from __future__ import annotations

import hashlib
import hmac
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cantools

DBC = Path(__file__).resolve().parents[2] / "can" / "verifsa.dbc"
LINE = re.compile(r"^\((\d+\.\d+)\) (\S+) ([0-9A-Fa-f]{3}|[0-9A-Fa-f]{8})#(R\d?|[0-9A-Fa-f]*)$")


@dataclass
class Record:
    time: float
    iface: str
    frame_id: int
    extended: bool
    remote: bool
    data: bytes
    name: str | None = None                       # DBC message name when it decodes
    signals: dict[str, Any] = field(default_factory=dict)
    error: str | None = None                      # why it is not a valid DBC frame


def secoc_mac(key: bytes, frame_id: int, pdu: bytes, fv: int) -> bytes:
    """The truncated MAC of an authenticator frame (docs/can.md "Authentication"), written from
    the document, not from the C: HMAC-SHA-256 under the 32-byte key over the length-prefixed
    parts (4-byte big-endian lengths, can/vf_key.h) [the PDU's ID as 4 big-endian bytes, its data
    bytes (its DLC of them: 8, a heartbeat's 2 or 3), the full 64-bit freshness value big-endian],
    first 4 bytes."""
    parts = [frame_id.to_bytes(4, "big"), pdu, fv.to_bytes(8, "big")]
    msg = b"".join(len(p).to_bytes(4, "big") + p for p in parts)
    return hmac.new(key, msg, hashlib.sha256).digest()[:4]


def load_dbc() -> cantools.database.can.Database:
    db = cantools.database.load_file(str(DBC), strict=True)
    assert isinstance(db, cantools.database.can.Database)
    return db


def decode_line(db: cantools.database.can.Database, line: str) -> Record:
    m = LINE.match(line.strip())
    if not m:
        raise ValueError(f"not a candump -L line: {line!r}")
    t, iface, fid, payload = m.groups()
    extended = len(fid) == 8
    remote = payload.startswith("R")
    data = b"" if remote else bytes.fromhex(payload)
    rec = Record(float(t), iface, int(fid, 16), extended, remote, data)
    if extended or remote:
        rec.error = "extended ID" if extended else "remote frame"
        return rec
    try:
        msg = db.get_message_by_frame_id(rec.frame_id)
    except KeyError:
        rec.error = "ID not in the DBC"
        return rec
    if len(data) != msg.length:
        rec.error = f"length {len(data)}, DBC says {msg.length}"
        return rec
    decoded = msg.decode(data, decode_choices=False)
    assert isinstance(decoded, dict)
    sig: dict[str, Any] = dict(decoded)
    try:
        msg.encode(sig, strict=True)  # strict: every signal inside its DBC range
    except cantools.database.errors.EncodeError as e:
        rec.error = f"out of range: {e}"
        return rec
    if sig.get("reserved", 0) != 0:
        rec.error = "reserved field not 0"
        return rec
    rec.name, rec.signals = msg.name, sig
    return rec


def decode_file(path: str | Path, db: cantools.database.can.Database | None = None) -> list[Record]:
    db = db or load_dbc()
    return [decode_line(db, l) for l in Path(path).read_text().splitlines() if l.strip()]


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 1
    try:
        recs = decode_file(argv[1])
    except (OSError, ValueError) as e:
        print(f"capture: {e}", file=sys.stderr)
        return 1
    for r in recs:
        what = f"{r.name} {r.signals}" if r.name else f"INVALID ({r.error}) data={r.data.hex()}"
        print(f"{r.time:.6f} {r.frame_id:03X} {what}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

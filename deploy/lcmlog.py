"""LCM log files, read only when whole: the one reader of logs in deploy/ (replay, summary).

The format (lcm's docs/content/log-file-format.md; lcm/eventlog.c is the reference reader):
events back to back, each a 28-byte big-endian header (sync word 0xEDA1DA01, int64 event
number, int64 timestamp in µs, int32 channel length, int32 data length), then the channel
(UTF-8, not NUL-terminated) and the data. liblcm's reader (lcm.EventLog, lcm-logplayer) is
lenient where a record should be refused: it skips bytes up to the next sync word (a corrupt
header silently drops events), ends the log at a short read (a log cut mid-event reads as its
first part), and stops with an "invalid" line on stderr at a channel length outside 1..999, a
negative data length, or an event not followed by a sync word (dropping that event too).

check() walks the headers from byte 0 to the end of the file and names the first byte where
the log breaks; a log that passes reads whole under liblcm, without a warning. verified() refuses
a broken log (LogError, naming the byte offset) unless the caller allows a truncated one, and
then Check.dropped() says how many events and bytes are left out; events() reads the intact
part only. A file that is empty or does not start with a sync word is never an LCM log.
"""

from __future__ import annotations

import mmap
import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

from verifsa.core.errors import VerifsaError

SYNC = 0xEDA1DA01
SYNC_BYTES = SYNC.to_bytes(4, "big")
HEADER = struct.Struct(">Iqqii")  # sync, event number, timestamp, channel length, data length
MAX_CHANNEL = 999                 # liblcm: 0 < channel length < 1000


class LogError(VerifsaError):
    """A file is not an LCM log, or it breaks before its end (check: what check() found)."""

    def __init__(self, message: str, check: "Check | None" = None) -> None:
        super().__init__(message)
        self.check = check

    @property
    def truncatable(self) -> bool:
        """An LCM log with an intact part: allow_truncated would read it."""
        return self.check is not None and self.check.lcm and self.check.events > 0


@dataclass(frozen=True)
class Event:
    offset: int        # of its header in the file
    number: int
    timestamp: int
    channel: str
    data: bytes


@dataclass(frozen=True)
class Check:
    """What check() found: the intact part of the log, and the first problem after it."""

    path: Path
    size: int                 # bytes in the file
    events: int               # intact events, from byte 0
    intact: int               # bytes of the intact part (== size when the log is whole)
    problem: str = ""         # what is wrong at byte `intact`; "" when the log is whole
    dropped_events: int = 0   # the broken event and the events found after it (liblcm's resync)
    lcm: bool = True          # False: empty, or it does not start with a sync word

    @property
    def whole(self) -> bool:
        return not self.problem

    def message(self) -> str:
        return f"{self.path}: byte {self.intact}: {self.problem}"

    def dropped(self) -> str:
        return (f"dropped {self.dropped_events} event(s) (the broken one and {self.dropped_events - 1} after it), "
                f"{self.size - self.intact} of {self.size} bytes from byte {self.intact}")


def _header(buf: "mmap.mmap | bytes", off: int, n: int) -> tuple[tuple[int, int, int, int], str]:
    """((number, timestamp, channel length, data length), "") for a sound event at off, or
    (_, problem). n: its index from 1, for the message."""
    size = len(buf)
    head = bytes(buf[off: off + HEADER.size])
    if head[:4] != SYNC_BYTES[: len(head[:4])]:
        return (0, 0, 0, 0), (f"corrupt header: event {n} starts with 0x{head[:4].hex()}, "
                              f"not the sync word 0x{SYNC:08x}")
    if len(head) < HEADER.size:
        return (0, 0, 0, 0), (f"truncated: the file ends {len(head)} bytes into the "
                              f"{HEADER.size}-byte header of event {n}")
    _, number, ts, clen, dlen = HEADER.unpack(head)
    if not 0 < clen <= MAX_CHANNEL:
        return (0, 0, 0, 0), f"corrupt header: event {n} has channel length {clen} (an LCM log's is 1..{MAX_CHANNEL})"
    if dlen < 0:
        return (0, 0, 0, 0), f"corrupt header: event {n} has data length {dlen}"
    need = HEADER.size + clen + dlen
    if off + need > size:
        return (0, 0, 0, 0), (f"truncated: event {n} ({clen}-byte channel, {dlen}-byte data) needs {need} bytes, "
                              f"the file ends {size - off} bytes after its start")
    raw = bytes(buf[off + HEADER.size: off + HEADER.size + clen])
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = "\0"
    if "\0" in text:  # liblcm hands the channel on as a C string: a NUL would cut it
        return (0, 0, 0, 0), f"corrupt event {n}: its channel {raw[:60]!r} is not UTF-8 text without NUL"
    return (number, ts, clen, dlen), ""


def _resync(buf: "mmap.mmap | bytes", start: int) -> int:
    """How many sound events liblcm's resync (skip to the next sync word) finds from start."""
    found, pos = 0, start
    while True:
        pos = buf.find(SYNC_BYTES, pos)
        if pos < 0:
            return found
        (_, _, clen, dlen), problem = _header(buf, pos, 0)
        if problem:
            pos += 1
            continue
        found += 1
        pos += HEADER.size + clen + dlen


def check(path: "Path | str") -> Check:
    """Walk the log's headers from byte 0 to its end; the first problem, with its byte offset."""
    path = Path(path)
    size = path.stat().st_size
    if size == 0:
        return Check(path, 0, 0, 0, "empty file (0 bytes): not an LCM log", 0, lcm=False)
    with path.open("rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as buf:
        if bytes(buf[:4]) != SYNC_BYTES[: min(4, size)]:
            return Check(path, size, 0, 0, (f"not an LCM log: it starts with {bytes(buf[:16])!r}, "
                                            f"not the sync word 0x{SYNC:08x}"), _resync(buf, 1), lcm=False)
        off = n = 0
        while off < size:
            (_, _, clen, dlen), problem = _header(buf, off, n + 1)
            if problem:
                return Check(path, size, n, off, problem, 1 + _resync(buf, off + 1))
            off += HEADER.size + clen + dlen
            n += 1
    return Check(path, size, n, size)


def verified(log: "Path | str | Check", allow_truncated: bool = False) -> Check:
    """check(log), refused with LogError unless the log is whole, or allow_truncated and it
    has an intact part to read. A Check (already verified by the caller) is returned as it is."""
    if isinstance(log, Check):
        return log
    c = check(Path(log))
    if not c.lcm:
        raise LogError(c.message(), c)
    if c.whole:
        return c
    if not allow_truncated:
        raise LogError(f"{c.message()}; a broken log is refused ({c.events} intact events before byte {c.intact})", c)
    if c.events == 0:
        raise LogError(f"{c.message()}; no intact event before it", c)
    return c


def events(c: Check, want: Callable[[str], bool] | None = None) -> Iterator[Event]:
    """The events of the intact part of a checked log, in file order; only those whose channel
    `want` accepts (the others' data is not read)."""
    with c.path.open("rb") as f:
        off = 0
        while off < c.intact:
            head = f.read(HEADER.size)
            if len(head) < HEADER.size:
                raise LogError(f"{c.path}: byte {off}: the file changed since it was checked")
            _, number, ts, clen, dlen = HEADER.unpack(head)
            channel = f.read(clen).decode("utf-8")
            if want is None or want(channel):
                yield Event(off, number, ts, channel, f.read(dlen))
            else:
                f.seek(dlen, os.SEEK_CUR)
            off += HEADER.size + clen + dlen


def write_intact(c: Check, dest: Path) -> Path:
    """A copy of the log's intact part at dest (written beside it, then moved into place)."""
    tmp = dest.with_name(dest.name + ".partial")
    left = c.intact
    with c.path.open("rb") as src, tmp.open("wb") as out:
        while left > 0:
            chunk = src.read(min(left, 1 << 20))
            if not chunk:
                raise LogError(f"{c.path}: byte {c.intact - left}: the file changed since it was checked")
            out.write(chunk)
            left -= len(chunk)
    os.replace(tmp, dest)
    return dest

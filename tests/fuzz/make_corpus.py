"""Write the seed corpora of the libFuzzer harnesses into tests/fuzz/corpus/<harness>/.

The seeds are small, real inputs in each harness's event format (tests/fuzz/README.md): props_t
and arm_status_t messages encoded by the generated Python LCM code (the encoder perception and the
sim use), an episode of the task's table driven through its commands, CAN frames encoded as the
DBC says, and the generated tables themselves. Rerun after a message, table or format change:

    PYTHONPATH=.:gen/lcmtypes/python .venv/bin/python tests/fuzz/make_corpus.py [task ...]

It rewrites the seed-* files and keeps every other file (reproducers of fixed bugs: crash-*).
"""

from __future__ import annotations

import random
import re
import struct
import sys
from pathlib import Path

from vf import arm_status_t, props_t

from verifsa.core.authkey import seal

ROOT = Path(__file__).resolve().parents[2]
CORPUS = ROOT / "tests" / "fuzz" / "corpus"
T0_REAL_US = 1700000000000000  # = fuzz_exec.c's clock at the start of each input
KEY = bytes(0x5A ^ i for i in range(32))  # = fuzz_exec.c's KEY (configs 5..9 run with it)
KEYED = 5                                  # config byte + KEYED: the same config, with the key


def table_info(task: str) -> tuple[int, int, int]:
    """(nprops, schema, calibration digest) of gen/<task>/vf_table.h."""
    h = (ROOT / "gen" / task / "vf_table.h").read_text()
    n = re.search(r"#define VF_TABLE_NPROPS (\d+)", h)
    s = re.search(r"#define VF_TABLE_SCHEMA (0x[0-9a-f]+)ULL", h)
    c = re.search(r"#define VF_TABLE_CALIB_DIGEST (0x[0-9a-f]+)ULL", h)
    if not n or not s or not c:
        raise SystemExit(f"make_corpus: gen/{task}/vf_table.h has no NPROPS/SCHEMA/CALIB_DIGEST: "
                         f"run make gen TASK=tasks/{task}")
    return int(n.group(1)), int(s.group(1), 16), int(c.group(1), 16)


def i64(u: int) -> int:
    """A uint64 as the int64 on the wire."""
    return u - (1 << 64) if u >= 1 << 63 else u


# --- fuzz_exec events --------------------------------------------------------------------------

def ev_props(values: list[int], age_100us: int = 0, seq_delta: int = 1, sign: int | None = None) -> bytes:
    """A structured props event: op 0, flags 0, age, seq delta, 2 bits per prop; with a key
    (keyed configs) the sign byte: 0 signed, 1 another key, 2 untagged, 3 sender 0, 4 another sender."""
    packed = bytearray()
    for i in range(0, len(values), 4):
        b = 0
        for k, v in enumerate(values[i:i + 4]):
            b |= v << (2 * k)
        packed.append(b)
    return bytes([0, 0]) + struct.pack("<Hb", age_100us, seq_delta) + bytes(packed) + \
        (b"" if sign is None else bytes([sign]))


def ev_arm(state: int, seq_from_last: int = 0, dt_100us: int = 0, utime: int | None = None,
           sign: int | None = None) -> bytes:
    """A structured arm status event about the last command (seq_from_last in -2..2), stamped
    dt_100us from the harness's clock, or at utime (flag 0x80)."""
    ev = bytes([2, (state & 3) | (0x80 if utime is not None else 0), seq_from_last + 2]) + struct.pack("<h", dt_100us)
    return ev + (struct.pack("<q", utime) if utime is not None else b"") + (b"" if sign is None else bytes([sign]))


def ev_raw(op: int, msg: bytes) -> bytes:
    return bytes([op]) + struct.pack("<H", len(msg)) + msg


def ev_tick(dt_100us: int, large: bool = False) -> bytes:
    return bytes([6 if large else 5]) + struct.pack("<H", dt_100us) + b"\x00"


def props_msg(nprops: int, schema: int, calib: int, seq: int, utime: int, values: list[int],
              key: bytes | None = None) -> bytes:
    m = props_t()
    m.utime, m.seq, m.nprops = utime, seq, nprops
    m.schema, m.calib_digest = i64(schema), i64(calib)
    m.value = values + [0] * (32 - len(values))
    m.score = [0.5 if v == 2 else 0.95 for v in m.value]
    return seal(m, "VF_PROPS", key, 100)


def status_msg(seq: int, state: int, utime: int, error: int = 0, reason: bytes = b"", key: bytes | None = None) -> bytes:
    m = arm_status_t()
    m.utime, m.seq, m.state, m.error = utime, seq, state, error
    m.reason = reason + b"\0" * (64 - len(reason))
    return seal(m, "VF_ARM_STATUS", key, 2)


def exec_seeds(task: str) -> dict[str, bytes]:
    nprops, schema, calib = table_info(task)
    rng = random.Random(15)
    seeds: dict[str, bytes] = {}
    # an episode: props, then DONE of whatever was commanded, 10 ms later the next props
    walk = bytearray([0])
    for _ in range(24):
        walk += ev_props([rng.choice((0, 1, 1, 2)) if rng.random() < 0.9 else 1 for _ in range(nprops)])
        walk += ev_arm(1) + ev_arm(2) + ev_tick(100)
    seeds["seed-episode"] = bytes(walk)
    # every prop T, then every prop F, in turn, with DONEs: reaches the actions of most guards
    flip = bytearray([0])
    for k in range(3 * nprops):
        flip += ev_props([1 if (i + k) % 3 else 0 for i in range(nprops)]) + ev_arm(2) + ev_tick(50)
    seeds["seed-flip"] = bytes(flip)
    # the drift monitor (issue 24 item 2): every prop U, message after message, until its
    # uncertain-rate statistics reach the threshold (mode DRIFT), then more that are ignored
    drift = bytearray([0])
    for _ in range(24):
        drift += ev_props([2] * nprops) + ev_tick(50)
    seeds["seed-drift"] = bytes(drift)
    # real messages, as perception and the sim encode them (raw events), in the harness's time
    raw = bytearray([0])
    t = T0_REAL_US
    for seq in range(1, 6):
        raw += ev_raw(3, props_msg(nprops, schema, calib, seq, t, [1] * nprops))
        raw += ev_raw(4, status_msg(seq, 2, t + 1000))
        raw += ev_tick(100)
        t += 10000
    raw += ev_raw(4, status_msg(9, 3, t, 5, b"E_MOTION"))
    seeds["seed-raw-messages"] = bytes(raw)
    # what is rejected: stale, replayed, truncated, NaN, wrong schema; then a timeout and a FAILED
    bad = bytearray([1])
    bad += ev_props([1] * nprops, age_100us=20000)                    # 2 s old: stale, decided as all U
    bad += ev_props([1] * nprops, seq_delta=0)                        # repeated seq
    bad += bytes([0, 0x10]) + struct.pack("<Hb", 0, 1) + bytes([0x55] * ((nprops + 3) // 4)) + bytes([0])  # NaN score
    bad += bytes([0, 0x02]) + struct.pack("<Hb", 0, 1) + struct.pack("<Q", schema ^ 1) + bytes((nprops + 3) // 4)
    bad += bytes([0, 0x20]) + struct.pack("<Hb", 0, 1) + bytes((nprops + 3) // 4) + bytes([3])  # truncated by 3
    bad += ev_raw(3, props_msg(nprops, schema, calib, 99, T0_REAL_US, [1] * nprops)[:-1])
    bad += ev_props([1] * nprops) + ev_tick(65535, large=True)        # an action left running: timeout
    bad += ev_props([0] * nprops)                                     # in FAULT: ignored
    seeds["seed-rejected"] = bytes(bad)
    failed = bytearray([2]) + ev_props([1] * nprops) + ev_arm(1) + ev_arm(3) + ev_props([1] * nprops)
    seeds["seed-failed"] = bytes(failed) + bytes([7, 0xFA])
    # another calibration: a wrong digest (flag 0x80, built and raw) between accepted props
    packed = bytes((nprops + 3) // 4)
    other = bytearray([0]) + ev_props([1] * nprops)
    other += bytes([0, 0x80]) + struct.pack("<Hb", 0, 1) + struct.pack("<Q", 0x5EED) + packed
    other += ev_raw(3, props_msg(nprops, schema, calib ^ 1, 50, T0_REAL_US, [1] * nprops))
    other += ev_arm(2) + ev_tick(100) + ev_props([0] * nprops)
    seeds["seed-other-calib"] = bytes(other)
    # --calib-digest (config 4): props carry its digest, the table's is then the wrong one
    whatif = bytearray([4]) + ev_props([1] * nprops) + ev_arm(2) + ev_tick(100)
    whatif += ev_raw(3, props_msg(nprops, schema, calib, 7, T0_REAL_US + 10000, [1] * nprops))
    whatif += ev_props([0] * nprops, seq_delta=8) + ev_arm(2) + ev_tick(100) + ev_props([1] * nprops)
    seeds["seed-whatif-calib"] = bytes(whatif)
    # arm reports with bad times (rejected, the command stays running): stamped before the command,
    # 0, an hour ahead (config 1: 200 ms skew), DONE of seq 0; then a good DONE, and a timeout
    # after a rejected one
    times = bytearray([1]) + ev_props([1] * nprops) + ev_tick(10)
    times += ev_arm(2, dt_100us=-100) + ev_arm(2, utime=0) + ev_arm(2, utime=-5)
    times += ev_arm(2, dt_100us=30000) + ev_arm(2, utime=T0_REAL_US + 3600 * 10**6) + ev_arm(2, seq_from_last=-1)
    times += ev_arm(1, utime=0) + ev_arm(2) + ev_props([1] * nprops, seq_delta=1) + ev_tick(10)
    times += ev_props([0] * nprops) + ev_arm(2, dt_100us=-1) + ev_tick(65535, large=True)
    seeds["seed-arm-times"] = bytes(times)
    # with the key (config 5 = 0 keyed): a signed episode, then each forgery between signed ones
    signed = bytearray([KEYED])
    for _ in range(12):
        signed += ev_props([rng.choice((0, 1, 1, 2)) for _ in range(nprops)], sign=0)
        signed += ev_arm(1, sign=0) + ev_arm(2, sign=0) + ev_tick(100)
    seeds["seed-keyed-episode"] = bytes(signed)
    forged = bytearray([KEYED]) + ev_props([1] * nprops, sign=0) + ev_arm(2, sign=0) + ev_tick(100)
    for mode in (1, 2, 3, 4):                                          # another key, untagged, sender 0, other sender
        forged += ev_props([1] * nprops, sign=mode) + ev_arm(2, sign=mode)
    forged += ev_props([1] * nprops, seq_delta=0, sign=0)              # the same message again: a replay
    forged += ev_props([1] * nprops, age_100us=2000, seq_delta=-1, sign=0)  # an older one: a replay
    forged += bytes([0, 0x40]) + struct.pack("<Hb", 0, 1) + bytes((nprops + 3) // 4) + bytes([0, 9, 1])  # tampered
    forged += ev_tick(20000, large=True) + ev_props([0] * nprops, sign=4)  # the followed one silent: another follows
    forged += ev_raw(3, props_msg(nprops, schema, calib, 1000, T0_REAL_US, [1] * nprops, KEY))
    forged += ev_raw(3, props_msg(nprops, schema, calib, 1001, T0_REAL_US + 10**9, [1] * nprops))
    seeds["seed-keyed-forged"] = bytes(forged)
    raw_keyed = bytearray([KEYED + 1])
    t = T0_REAL_US
    for seq in range(1, 4):
        raw_keyed += ev_raw(3, props_msg(nprops, schema, calib, seq, t, [1] * nprops, KEY))
        raw_keyed += ev_raw(4, status_msg(seq, 2, t + 1000, key=KEY))
        raw_keyed += ev_raw(3, props_msg(nprops, schema, calib, seq, t, [1] * nprops, KEY))  # replayed
        raw_keyed += ev_tick(100)
        t += 10000
    seeds["seed-keyed-raw"] = bytes(raw_keyed)
    return seeds


# --- CAN ---------------------------------------------------------------------------------------

def can_record(sel: int, can_id: int, data: bytes) -> bytes:
    """fuzz_can_codec record: selector, ID, DLC, 8 data bytes."""
    return bytes([sel]) + struct.pack("<IB", can_id, len(data)) + data.ljust(8, b"\0")


def can_codec_seeds() -> dict[str, bytes]:
    return {
        "seed-arm-cmd": can_record(0, 0x110, bytes.fromhex("0100000003307500")),       # seq 1 place_block 30 s
        "seed-arm-status": can_record(1, 0x111, bytes.fromhex("0100000002000000")),    # seq 1 DONE
        "seed-failed": can_record(1, 0x111, bytes.fromhex("0700000003040000")),        # seq 7 FAILED E_PRECONDITION
        "seed-heartbeats": can_record(2, 0x710, bytes([7, 1])) + can_record(3, 0x711, bytes([255, 0])),
        "seed-bad": can_record(1, 0x111 | 0x80000000, bytes.fromhex("0100000009000000")),  # EFF flag, state 9
        # selector 0x40 | message: exact DLC; an authenticator round trip for each (fuzz_can_codec.c)
        "seed-auth-cmd": can_record(0x60, 0x110, bytes.fromhex("0200000001e80300")),
        "seed-auth-status": can_record(0x61, 0x111, bytes.fromhex("0200000001000000")),
    }


def can_exec_seeds() -> dict[str, bytes]:
    def hb() -> bytes:  # the next arm heartbeat counter, state IDLE
        return bytes([0, 0])

    def poll(ms: int) -> bytes:  # time passes (100 us units), then poll
        return bytes([4 | 0x80]) + struct.pack("<H", ms * 10)

    def status(state: int) -> bytes:  # a status about the last command
        return bytes([1 | (1 << 6), state])

    cmd = bytes([3, 2])  # the next seq, action 3
    episode = poll(0) + hb() + poll(50) + cmd + poll(100) + hb() + status(1) + poll(100) + hb() + status(2)
    lost = poll(0) + hb() + cmd + b"".join(poll(100) + hb() for _ in range(12))        # repeats, then none
    silent = poll(0) + hb() + cmd + status(1) + poll(300) + poll(300) + cmd
    frames = bytes([2]) + struct.pack("<IB", 0x111, 8) + bytes.fromhex("0100000002000000")
    # With a key (op 6): statuses with an authenticator chosen by the byte after the state
    # (0 genuine, 1 replay, 2 flipped MAC bit, 3 none, 4 stale, 5 another key)
    key = bytes([6])

    def status_keyed(state: int, how: int) -> bytes:
        return bytes([1 | (1 << 6), state, how])

    keyed = (poll(0) + hb() + key + poll(50) + cmd + poll(100) + hb() + status_keyed(1, 0)
             + status_keyed(1, 1) + status_keyed(2, 2) + status_keyed(2, 3) + poll(150) + hb()
             + status_keyed(2, 4) + status_keyed(2, 5) + status_keyed(2, 0) + status_keyed(2, 1))
    keyed_lost = poll(0) + hb() + key + cmd + b"".join(poll(100) + hb() for _ in range(6))  # repeats, new auth
    keyed_frame = key + frames + bytes([2]) + struct.pack("<IB", 0x121, 8) + bytes(8)
    return {"seed-episode": episode, "seed-lost-status": lost, "seed-silence": silent, "seed-frame": frames,
            "seed-keyed-episode": keyed, "seed-keyed-lost-status": keyed_lost, "seed-keyed-frame": keyed_frame}


def table_seeds(ntables: int) -> dict[str, bytes]:
    seeds = {f"seed-table-{k}": bytes([k, 0]) for k in range(ntables)}
    # calibration (op 11): digest flipped (refused), threshold t changed with the digest made anew
    # (accepted), one sha256 character of red_blocks upper case (refused), a sha256 of 64 'a' for
    # parcel_sort (which has no calibration file) with the digest made anew (accepted)
    seeds["seed-calib-digest"] = bytes([0, 1, 11, 5 << 3, 0, 0, 1])
    seeds["seed-calib-t"] = bytes([1, 1, 11, 3 << 3, 0, 0, 2])
    sha = re.search(r'#define VF_TABLE_CALIB_SHA256 "([0-9a-f]*)"', (ROOT / "gen" / "red_blocks" / "vf_table.h").read_text())
    letter = next((i for i, ch in enumerate(sha.group(1) if sha else "") if ch in "abcdef"), 0)
    seeds["seed-calib-sha"] = bytes([0, 1, 11, 6 << 3 | 1, 0, 0, letter])
    seeds["seed-calib-sha-new"] = bytes([2, 1, 11, 6 << 3 | 2, 0, 0, 64])
    seeds["seed-edge-target"] = bytes([0, 1, 1, 0, 0, 0, 1])          # one edge's dst moved by -1
    seeds["seed-grow-props"] = bytes([1, 1, 9, 0, 0, 0, 2])            # two more props
    seeds["seed-drift-h"] = bytes([0, 1, 11, 2 << 3 | 4, 0, 0, 0, 0])  # the drift threshold 0: refused
    seeds["seed-drift-inc"] = bytes([0, 1, 11, 2 << 3 | 1, 0, 0, 8, 1])  # a miss increment > 0: refused
    return seeds


def write(harness: str, seeds: dict[str, bytes]) -> None:
    d = CORPUS / harness
    d.mkdir(parents=True, exist_ok=True)
    for old in d.glob("seed-*"):
        old.unlink()
    for name, data in seeds.items():
        (d / name).write_bytes(data)
    print(f"make_corpus: {len(seeds)} seeds in {d.relative_to(ROOT)}")


def main(argv: list[str]) -> int:
    tasks = argv or ["red_blocks", "cross_road"]
    for task in tasks:
        write(f"exec_{task}", exec_seeds(task))
    write("can_codec", can_codec_seeds())
    write("can_exec", can_exec_seeds())
    write("table", table_seeds(3))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""The C encoders/decoders (can/can_proto.c) agree with cantools' reading of the DBC.

build/can/can_codec (built by `make can-host` with ASan/UBSan) is driven line by line; every
frame it encodes is decoded by cantools against can/verifsa.dbc and every frame cantools
encodes is decoded by C. Out-of-range values, wrong lengths, wrong IDs and flags are rejected
with the documented codes (can_proto.h). The constants in can_proto.h match the DBC.
"""

from __future__ import annotations

import random
import re
import subprocess
import sys
from pathlib import Path

import cantools
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "deploy" / "can"))
import capture  # noqa: E402  (deploy/can/capture.py)

from conftest import ROOT, make
DBC = ROOT / "can" / "verifsa.dbc"
CODEC = ROOT / "build" / "can" / "can_codec"
HEADER = ROOT / "can" / "can_proto.h"

E_ARG, E_ID, E_LEN, E_RANGE = 1, 2, 3, 4
FIELDS = {  # message -> C field order (as can_codec prints and parses them)
    "ARM_CANCEL": ["seq", "session"],
    "ARM_CMD": ["seq", "action", "timeout", "session"],
    "ARM_STATUS": ["seq", "state", "error", "session"],
    "EXEC_HEARTBEAT": ["counter", "mode"],
    "ARM_HEARTBEAT": ["counter", "state", "session"],
}


@pytest.fixture(scope="module")
def db() -> cantools.database.can.Database:
    return cantools.database.load_file(str(DBC), strict=True)


@pytest.fixture(scope="module", autouse=True)
def built() -> None:
    """`make test` builds can-host first; this makes the file runnable alone too (idempotent)."""
    make("can-host")


def codec(lines: list[str]) -> list[str]:
    r = subprocess.run([str(CODEC)], input="".join(l + "\n" for l in lines), capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    out = r.stdout.splitlines()
    assert len(out) == len(lines), r.stdout
    return out


def header_defines() -> dict[str, int]:
    """can_proto.h's VF_CAN_* numbers, a name from vf_wire.h (the LCM messages' constants, issue 27
    item 3) resolved to its value."""
    wire = ROOT / "gen" / "lcmtypes" / "c" / "vf_wire.h"
    known = {"UINT16_MAX": 2**16 - 1, "UINT32_MAX": 2**32 - 1}
    for m in re.finditer(r"^#define (VF_\w+) (-?\d+)$", wire.read_text(), re.M):
        known[m.group(1)] = int(m.group(2))
    out = {}
    for m in re.finditer(r"^#define (VF_CAN_\w+)\s+(0x[0-9a-fA-F]+u?|\d+u?|[A-Z_][A-Z0-9_]*)(?=\s|$)", HEADER.read_text(),
                         re.M):
        v = m.group(2).rstrip("u")
        out[m.group(1)] = known[v] if v in known else int(v, 0)
    return out


def raw(db: cantools.database.can.Database, name: str, values: dict[str, int]) -> dict[str, int]:
    return db.decode_message(name, db.encode_message(name, values, strict=True), decode_choices=False)


def random_valid(db: cantools.database.can.Database, name: str, rng: random.Random) -> dict[str, int]:
    msg = db.get_message_by_name(name)
    vals = {}
    for s in msg.signals:
        lo = 0 if s.minimum is None else int(s.minimum)
        hi = 0 if s.maximum is None else int(s.maximum)
        vals[s.name] = rng.choice([lo, hi, rng.randint(lo, hi)])
    return vals


def test_constants_match_dbc(db):
    d = header_defines()
    for name in FIELDS:
        m = db.get_message_by_name(name)
        assert d[f"VF_CAN_ID_{name}"] == m.frame_id and not m.is_extended_frame
        assert d[f"VF_CAN_DLC_{name}"] == m.length
    assert f'"verifsa-can/{d["VF_CAN_PROTO_VERSION"]}"' in DBC.read_text()
    for name in ("ARM_CMD", "ARM_CANCEL"):  # a command's session tag is never "none"
        sig = db.get_message_by_name(name).get_signal_by_name("session")
        assert (sig.minimum, sig.maximum) == (d["VF_CAN_SESSION_MIN"], d["VF_CAN_SESSION_MAX"])
    for name in ("ARM_STATUS", "ARM_HEARTBEAT"):
        sig = db.get_message_by_name(name).get_signal_by_name("session")
        assert (sig.minimum, sig.maximum) == (d["VF_CAN_SESSION_NONE"], d["VF_CAN_SESSION_MAX"])
    # a cancel wins arbitration over a command (lower ID): sent first also by a priority queue
    assert d["VF_CAN_ID_ARM_CANCEL"] < d["VF_CAN_ID_ARM_CMD"]
    assert d["VF_CAN_HEARTBEAT_PERIOD_MS"] == db.get_message_by_name("ARM_HEARTBEAT").cycle_time
    assert d["VF_CAN_HEARTBEAT_PERIOD_MS"] == db.get_message_by_name("EXEC_HEARTBEAT").cycle_time
    st = db.get_message_by_name("ARM_STATUS")
    assert d["VF_CAN_ARM_STATE_MAX"] == st.get_signal_by_name("state").maximum
    assert d["VF_CAN_ERR_MAX"] == st.get_signal_by_name("error").maximum
    assert d["VF_CAN_MODE_MAX"] == db.get_message_by_name("EXEC_HEARTBEAT").get_signal_by_name("mode").maximum
    cmd = db.get_message_by_name("ARM_CMD")
    assert d["VF_CAN_ACTION_MIN"] == cmd.get_signal_by_name("action").minimum
    assert d["VF_CAN_ACTION_MAX"] == cmd.get_signal_by_name("action").maximum
    assert d["VF_CAN_SEQ_MIN"] == cmd.get_signal_by_name("seq").minimum
    assert d["VF_CAN_TIMEOUT_MIN_MS"] == cmd.get_signal_by_name("timeout").minimum
    choices = {int(k): str(v) for k, v in st.get_signal_by_name("state").choices.items()}
    assert choices == {d["VF_CAN_ARM_IDLE"]: "IDLE", d["VF_CAN_ARM_BUSY"]: "BUSY",
                       d["VF_CAN_ARM_DONE"]: "DONE", d["VF_CAN_ARM_FAILED"]: "FAILED"}


def test_state_and_error_names_match_lcm(db):
    """The DBC's value names are arm_status_t's and exec_status_t's constants, same numbers."""
    lcm = (ROOT / "lcmtypes" / "arm_status_t.lcm").read_text() + (ROOT / "lcmtypes" / "exec_status_t.lcm").read_text()
    consts = {m.group(1): int(m.group(2)) for m in re.finditer(r"const int\d+_t (\w+) = (\d+);", lcm)}
    for msg, sig in [("ARM_STATUS", "state"), ("ARM_STATUS", "error"), ("EXEC_HEARTBEAT", "mode"),
                     ("ARM_HEARTBEAT", "state")]:
        for num, name in db.get_message_by_name(msg).get_signal_by_name(sig).choices.items():
            assert consts[str(name)] == int(num), (msg, sig, name)


@pytest.mark.parametrize("name", list(FIELDS))
def test_c_encode_matches_cantools(db, name):
    rng = random.Random(name)
    cases = [random_valid(db, name, rng) for _ in range(300)]
    lines = [f"E {name} " + " ".join(str(v[f]) for f in FIELDS[name]) for v in cases]
    for v, out in zip(cases, codec(lines)):
        ok, fid, dlc, data = out.split()
        assert ok == "OK", (v, out)
        msg = db.get_message_by_name(name)
        assert int(fid, 16) == msg.frame_id and int(dlc) == msg.length
        want = msg.encode(v, strict=True)
        assert bytes.fromhex(data) == want, (v, out, want.hex())
        got = db.decode_message(msg.frame_id, bytes.fromhex(data), decode_choices=False)
        assert {k: got[k] for k in FIELDS[name]} == {k: v[k] for k in FIELDS[name]}


@pytest.mark.parametrize("name", list(FIELDS))
def test_c_decode_matches_cantools(db, name):
    rng = random.Random(name + "d")
    msg = db.get_message_by_name(name)
    cases = [random_valid(db, name, rng) for _ in range(300)]
    lines = [f"D {name} {msg.frame_id:03X} {msg.encode(v, strict=True).hex()}" for v in cases]
    for v, out in zip(cases, codec(lines)):
        parts = out.split()
        assert parts[:2] == ["OK", name], out
        got = {k: int(x) for k, x in (p.split("=") for p in parts[2:])}
        assert got == {k: v[k] for k in FIELDS[name]}


def test_out_of_range_is_refused_both_ways(db):
    bad_enc = ["E ARM_CMD 0 3 30000 1", "E ARM_CMD 1 0 30000 1", "E ARM_CMD 1 3 0 1", "E ARM_CMD 1 3 30000 0",
               "E ARM_STATUS 1 4 0 1", "E ARM_STATUS 1 2 6 1", "E ARM_CANCEL 0 1", "E ARM_CANCEL 1 0",
               "E EXEC_HEARTBEAT 0 5", "E ARM_HEARTBEAT 0 4 0"]
    assert [o.split()[:2] for o in codec(bad_enc)] == [["ERR", str(E_RANGE)]] * len(bad_enc)
    too_wide = ["E ARM_CMD 4294967296 3 1 1", "E ARM_CMD 1 256 1 1", "E ARM_CMD 1 1 65536 1", "E ARM_CMD 1 1 1 256",
                "E ARM_HEARTBEAT 256 0 0", "E ARM_HEARTBEAT 0 0 256", "E ARM_CANCEL 1 256"]
    assert [o.split()[:2] for o in codec(too_wide)] == [["ERR", str(E_ARG)]] * len(too_wide)
    # Frames that cantools (strict) would refuse to encode, built by hand: C refuses to decode them.
    bad_dec = ["D ARM_CMD 110 0000000003307501",      # seq 0
               "D ARM_CMD 110 0100000000307501",      # action 0 (noop is never commanded)
               "D ARM_CMD 110 0100000003000001",      # timeout 0
               "D ARM_CMD 110 0100000003307500",      # session 0 (a command always has one)
               "D ARM_STATUS 111 0100000004000100",   # state 4
               "D ARM_STATUS 111 0100000002060100",   # error 6
               "D ARM_STATUS 111 0100000002000101",   # reserved set
               "D ARM_CANCEL 108 0000000001000000",   # seq 0
               "D ARM_CANCEL 108 0100000000000000",   # session 0
               "D ARM_CANCEL 108 0100000001000100",   # reserved set
               "D EXEC_HEARTBEAT 710 0005",           # mode 5
               "D ARM_HEARTBEAT 711 000400"]          # state 4
    assert [o.split()[:2] for o in codec(bad_dec)] == [["ERR", str(E_RANGE)]] * len(bad_dec)
    # The DBC agrees: cantools (strict) refuses to encode the same values, except the reserved
    # fields, whose DBC range [0|0] cantools reads as "no range" (C is stricter there, by rule).
    for line in bad_dec:
        name, fid, data = line.split()[1:]
        vals = db.decode_message(int(fid, 16), bytes.fromhex(data), decode_choices=False)
        if vals.get("reserved", 0) != 0:
            continue
        with pytest.raises(cantools.database.errors.EncodeError):
            db.encode_message(name, vals, strict=True)


def test_wrong_length_and_id_are_refused():
    lines = ["D ARM_CMD 110 01000000033075",          # 7 bytes
             "D ARM_CMD 110",                         # 0 bytes
             "D ARM_STATUS 111 01000000020000",
             "D ARM_HEARTBEAT 711 0000",              # 2 bytes: protocol v1's heartbeat
             "D ARM_HEARTBEAT 711 00000000",
             "D ARM_CANCEL 108 01000000010000",
             "D ARM_CMD 111 0100000003307500",       # status ID given to the command decoder
             "D ARM_STATUS 110 0100000002000000",
             "D ARM_CANCEL 110 0100000001000000",
             "D ARM_HEARTBEAT 710 000000",
             "D EXEC_HEARTBEAT 711 0000",
             "D ARM_STATUS 80000111 0100000002000000",  # extended-frame flag
             "D ARM_STATUS 40000111 0100000002000000",  # remote request flag
             "D ARM_STATUS 20000111 0100000002000000",  # error frame flag
             "D ARM_STATUS 911 0100000002000000"]       # bits above the 11-bit ID
    want = [E_LEN, E_LEN, E_LEN, E_LEN, E_LEN, E_LEN, E_ID, E_ID, E_ID, E_ID, E_ID, E_ID, E_ID, E_ID, E_ID]
    got = codec(lines)
    assert [o.split()[:2] for o in got] == [["ERR", str(w)] for w in want], got


def test_codec_rejects_malformed_input():
    r = subprocess.run([str(CODEC)], input="E NOPE 1 2 3\n", capture_output=True, text=True, timeout=10)
    assert r.returncode == 2 and "malformed" in r.stderr


# ---- authentication (can/can_secoc.h, docs/can.md "Authentication") ----------------------
E_MAC, E_REPLAY, E_FRESH = 11, 12, 13
KEY = bytes(range(32))
REAL0 = 1_700_000_000_000_000  # a wall clock [us]


AUTHENTICATED = ["ARM_CANCEL", "ARM_CMD", "ARM_STATUS", "EXEC_HEARTBEAT", "ARM_HEARTBEAT"]  # with a key
secoc_mac = capture.secoc_mac  # the MAC as docs/can.md writes it, in Python (deploy/can/capture.py)


def auth_line(fv: int, fid: int, pdu: bytes, key: bytes = KEY) -> str:
    return f"A {key.hex()} {fv} {fid:03X} {pdu.hex()}"


def verify_line(last: int, real: int, fid: int, pdu: bytes, aid: int, auth: bytes, key: bytes = KEY) -> str:
    return f"V {key.hex()} {last} {real} {fid:03X} {pdu.hex()} {aid:03X} {auth.hex()}"


def test_auth_constants_match_dbc(db):
    d = header_defines()
    src = (ROOT / "can" / "can_secoc.h").read_text()
    sec = {m.group(1): int(m.group(2), 0) for m in re.finditer(r"^#define (VF_CAN_\w+)\s+(0x[0-9a-fA-F]+|\d+)u?\b", src, re.M)}
    for pdu in AUTHENTICATED:
        auth = pdu + "_AUTH"
        m = db.get_message_by_name(auth)
        assert m.frame_id == d[f"VF_CAN_ID_{pdu}"] + sec["VF_CAN_AUTH_ID_OFFSET"] and not m.is_extended_frame
        assert m.length == sec["VF_CAN_DLC_AUTH"] == 8
        fr, mac = m.get_signal_by_name("freshness"), m.get_signal_by_name("mac")
        assert (fr.start, fr.length) == (0, 8 * sec["VF_CAN_FV_TX_BYTES"])
        assert (mac.start, mac.length) == (8 * sec["VF_CAN_FV_TX_BYTES"], 8 * sec["VF_CAN_MAC_BYTES"])
        assert m.frame_id > d[f"VF_CAN_ID_{pdu}"]  # sent after its PDU, also by a priority queue


@pytest.mark.parametrize("name", AUTHENTICATED)
def test_authenticator_matches_an_independent_hmac(db, name):
    rng = random.Random("auth" + name)
    msg = db.get_message_by_name(name)
    auth = db.get_message_by_name(name + "_AUTH")
    cases = [(msg.encode(random_valid(db, name, rng), strict=True), REAL0 + rng.randint(0, 2**40)) for _ in range(200)]
    out = codec([auth_line(fv, msg.frame_id, pdu) for pdu, fv in cases])
    for (pdu, fv), line in zip(cases, out):
        ok, fid, dlc, data = line.split()
        assert (ok, int(fid, 16), int(dlc)) == ("OK", auth.frame_id, 8), line
        raw_auth = bytes.fromhex(data)
        assert raw_auth[4:] == secoc_mac(KEY, msg.frame_id, pdu, fv)
        sig = db.decode_message(auth.frame_id, raw_auth)
        assert sig["freshness"] == fv & 0xFFFFFFFF
        assert sig["mac"] == int.from_bytes(secoc_mac(KEY, msg.frame_id, pdu, fv), "little")
    # round trip: each authenticator checks against the value before it, giving the full FV back
    checks = [verify_line(fv - 1 - i, fv, msg.frame_id, pdu, auth.frame_id, bytes.fromhex(line.split()[3]))
              for i, ((pdu, fv), line) in enumerate(zip(cases, out))]
    assert codec(checks) == [f"OK fv={fv}" for _, fv in cases]


def test_forged_replayed_stale_frames_are_refused_with_their_reason(db):
    cmd = db.get_message_by_name("ARM_CMD")
    pdu = cmd.encode({"seq": 5, "action": 3, "timeout": 30000, "session": 1}, strict=True)
    fv = REAL0 + 123_456
    a = bytes.fromhex(codec([auth_line(fv, 0x110, pdu)])[0].split()[3])
    flip_pdu = bytes([pdu[0] ^ 1]) + pdu[1:]
    flip_mac = a[:7] + bytes([a[7] ^ 0x80])
    flip_fv = bytes([a[0] ^ 1]) + a[1:]
    other = bytes(range(1, 33))
    cases = [
        (verify_line(fv - 1, fv, 0x110, pdu, 0x120, a), "OK"),
        (verify_line(fv, fv, 0x110, pdu, 0x120, a), f"ERR {E_REPLAY}"),           # the same FV again
        (verify_line(fv + 5000, fv + 6000, 0x110, pdu, 0x120, a), f"ERR {E_REPLAY}"),  # an older one
        (verify_line(fv - 1, fv + 3_000_000, 0x110, pdu, 0x120, a), f"ERR {E_FRESH}"),  # 3 s old
        (verify_line(fv - 1, fv - 3_000_000, 0x110, pdu, 0x120, a), f"ERR {E_FRESH}"),  # 3 s ahead
        (verify_line(fv - 1, fv, 0x110, flip_pdu, 0x120, a), f"ERR {E_MAC}"),     # payload changed
        (verify_line(fv - 1, fv, 0x110, pdu, 0x120, flip_mac), f"ERR {E_MAC}"),   # MAC changed
        (verify_line(fv - 1, fv, 0x110, pdu, 0x120, flip_fv), f"ERR {E_MAC}"),    # freshness changed
        (verify_line(fv - 1, fv, 0x110, pdu, 0x120, a, key=other), f"ERR {E_MAC}"),  # another key
        (verify_line(fv - 1, fv, 0x111, pdu, 0x121, a), f"ERR {E_MAC}"),          # another Data ID
        (verify_line(fv - 1, fv, 0x110, pdu, 0x121, a), f"ERR {E_ID}"),           # not its authenticator
        (verify_line(fv - 1, fv, 0x110, pdu, 0x120, a[:7]), f"ERR {E_LEN}"),
    ]
    got = codec([c for c, _ in cases])
    assert [g.split()[0] if g.startswith("OK") else " ".join(g.split()[:2]) for g in got] == [w for _, w in cases], got


def test_freshness_is_reconstructed_across_the_low_bits_wrap():
    """Only the low 32 bits travel: the receiver takes the smallest value above the last accepted
    one with those bits, also when they wrapped (SecOC's freshness reconstruction)."""
    last = (REAL0 | 0xFFFFFFFF) - 0x10       # just below a wrap of the low 32 bits
    pdu = bytes.fromhex("0100000002000000")
    lines = []
    fvs = [last + 1, last + 0x10, last + 0x11, last + 0x20, last + 1_999_000]
    for fv in fvs:
        a = codec([auth_line(fv, 0x111, pdu)])[0].split()[3]
        lines.append(verify_line(last, fv, 0x111, pdu, 0x121, bytes.fromhex(a)))
    assert codec(lines) == [f"OK fv={fv}" for fv in fvs]

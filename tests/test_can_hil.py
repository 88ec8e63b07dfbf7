"""SocketCAN for real: `make hil-can` boots the qemu guest (Debian's kernel, vcan0) and runs the
guest tests; the verdict comes from the guest's own output (qemu exits 0 whatever happens).
The candump captures the guest sends back are decoded here with cantools against the DBC.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT, make
OUT = ROOT / "build" / "qemu" / "hil"
sys.path.insert(0, str(ROOT / "deploy" / "can"))
import capture  # noqa: E402  (deploy/can/capture.py)

# tests/README.md "Tests in parallel": one guest at a time, and its verdict (build/qemu/hil) is the module's
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("qemu_guest")]


@pytest.fixture(scope="module")
def hil() -> dict:
    if shutil.which("qemu-system-x86_64") is None:
        pytest.fail("qemu-system-x86_64 missing: `make bootstrap` installs it (tools/apt-packages.txt)")
    make("qemu-can")   # the guest, under the test lock (a TEST_DEPS of make test); then boot it
    r = subprocess.run(["make", "-s", "--no-print-directory", "hil-can"], cwd=ROOT,
                       capture_output=True, text=True, timeout=900,
                       env={**os.environ, "MAKEFLAGS": ""})
    verdict = OUT / "verdict.json"
    assert verdict.exists(), f"no verdict written\n{r.stdout}\n{r.stderr}"
    v = json.loads(verdict.read_text())
    assert r.returncode == 0 and v["pass"], f"{v['reasons']}\n{r.stdout[-6000:]}\n{r.stderr[-3000:]}"
    return v


def test_guest_verdict(hil):
    assert hil["tests"].get("smoke") == "PASS"
    assert hil["tests"].get("peer") == "PASS"
    assert hil["tests"].get("episode") == "PASS"
    assert hil["tests"].get("session") == "PASS"


def test_smoke_capture_decodes_against_dbc(hil):
    recs = capture.decode_file(OUT / "files" / "smoke" / "candump.log")
    valid = [(r.name, r.signals) for r in recs if r.name]
    assert ("ARM_CMD", {"seq": 1, "action": 3, "timeout": 30000, "session": 1}) in valid
    assert ("ARM_STATUS", {"seq": 1, "state": 2, "error": 0, "session": 1, "reserved": 0}) in valid
    assert ("ARM_HEARTBEAT", {"counter": 7, "state": 0, "session": 0}) in valid
    errors = sorted(r.error for r in recs if not r.name)
    # What can_selftest sent on purpose, and the kernel filter kept from its receiver.
    assert errors == sorted(["ID not in the DBC", "extended ID", "remote frame", "length 7, DBC says 8"])


def test_peer_capture_decodes_against_dbc(hil):
    """The executor's frames, as candump saw them, read with cantools against the DBC."""
    recs = capture.decode_file(OUT / "files" / "peer" / "candump.log")
    cmds = [(r.signals["seq"], r.signals["action"], r.signals["timeout"]) for r in recs if r.name == "ARM_CMD"]
    # target (1), classify (2), place (3) sent once and repeated 3 times unanswered, target (4);
    # nothing after the FAULT. Timeouts are the task package's.
    assert cmds == [(1, 1, 20000), (2, 2, 20000)] + [(3, 3, 30000)] * 4 + [(4, 1, 20000)]
    every = [r for r in recs if r.name == "EXEC_HEARTBEAT"]
    # the capture spans two executors (peer.sh starts a second one for the idle-silence
    # check); each starts its heartbeat counter at 0: split there, then check the first
    sessions: list[list] = [[]]
    for r in every:
        if sessions[-1] and r.signals["counter"] == 0 \
                and (r.signals["counter"] - sessions[-1][-1].signals["counter"]) % 256 != 1:
            sessions.append([])
        sessions[-1].append(r)
    assert len(sessions) <= 2, [len(x) for x in sessions]
    hbs = sessions[0]
    assert len(hbs) > 30
    counters = [r.signals["counter"] for r in hbs]
    assert all((b - a) % 256 == 1 for a, b in zip(counters, counters[1:])), counters
    if len(sessions) == 2:  # the idle executor counts from 0 too (its FAULT is checked in the guest)
        idle = [r.signals["counter"] for r in sessions[1]]
        assert all((b - a) % 256 == 1 for a, b in zip(idle, idle[1:])), idle
    gaps = sorted(b.time - a.time for a, b in zip(hbs, hbs[1:]))
    assert 0.05 < gaps[len(gaps) // 2] < 0.2, gaps  # median period ~100 ms (DBC GenMsgCycleTime)
    modes = [r.signals["mode"] for r in hbs]
    assert 1 in modes and modes[-1] == 4  # WAIT_ACTION seen; FAULT at the end
    first_fault = modes.index(4)
    assert all(m == 4 for m in modes[first_fault:])  # FAULT until stopped
    last_cmd_t = max(r.time for r in recs if r.name == "ARM_CMD")
    assert last_cmd_t < hbs[first_fault].time
    # the FAULT cancelled the open command (seq 4, BUSY when the arm fell silent; issue 25, item 1)
    cancels = [r for r in recs if r.name == "ARM_CANCEL"]
    assert cancels and all(r.signals == {"seq": 4, "session": 1, "reserved": 0} for r in cancels), cancels
    assert cancels[0].time >= hbs[first_fault - 1].time
    # The peer's malformed frames are in the capture, and cantools refuses them as the C does.
    bad = sorted((r.error or "").split(":")[0] for r in recs if not r.name)
    assert bad == sorted(["length 6, DBC says 8", "out of range", "reserved field not 0",
                          "ID not in the DBC", "extended ID"]), bad
    log = (OUT / "files" / "peer" / "exec.log").read_text()
    assert "FAULT in" in log and "arm silent: heartbeat lost" in log
    assert "rejected 4 (" in log and "arm 4)" in log  # length, range, reserved, never-sent seq


def test_timeout_fault_sends_no_command_and_a_cancel(hil):
    """Issue 25, item 1: with a 300 ms action timeout and no status at all, the executor's
    timeout FAULT ends the repeats of the open command: no ARM_CMD after its first FAULT
    heartbeat; an ARM_CANCEL of that command instead (peer.sh step 8)."""
    recs = capture.decode_file(OUT / "files" / "peer" / "cancel.log")
    order = [(r.name, r.signals) for r in recs if r.name in ("ARM_CMD", "ARM_CANCEL", "EXEC_HEARTBEAT")]
    fault = next(i for i, (n, s) in enumerate(order) if n == "EXEC_HEARTBEAT" and s["mode"] == 4)
    assert [s for n, s in order[:fault] if n == "ARM_CMD"], "no command before the FAULT"
    assert not [s for n, s in order[fault:] if n == "ARM_CMD"], order[fault:]
    cancels = [s for n, s in order if n == "ARM_CANCEL"]
    assert 1 <= len(cancels) <= 4 and all(c == {"seq": 1, "session": 1, "reserved": 0} for c in cancels)


def test_sessions_and_cancel_with_the_sim(hil):
    """Issue 25, items 2 and 1 (session.sh): three executors in turn against the sim's firmware
    over CAN. Each gets the session tag after the one the arm's heartbeat named; each of its
    commands is answered BUSY then DONE with its own tag, B's seq 1 (A's seq, action and timeout)
    and C's seq 1 (below B's last) included: the sim neither answered them from the old session
    nor refused them. C runs with --wait-arm and commands once the arm's authenticated heartbeat
    says it is free (over CAN the arm's status answers commands only). Then D's timeout FAULT cancels its running command, which the sim stops."""
    recs = capture.decode_file(OUT / "files" / "session" / "candump.log")
    assert all(r.name for r in recs), [r for r in recs if not r.name][:3]
    key = bytes.fromhex((OUT / "files" / "session" / "can.key").read_text().strip())
    authentic = authenticated(recs, key)
    cmds = [(r.signals["session"], r.signals["seq"], r.signals["action"]) for r in recs
            if r.name == "ARM_CMD" and id(r) in authentic]
    tags = list(dict.fromkeys(t for t, _, _ in cmds))
    assert tags == [1, 2, 3], cmds  # the arm served none, then A's 1, then B's 2
    # A is stopped once its DONE of seq 1 is in its log; it may have sent seq 2 by then (how soon
    # the stop comes is the machine's load, not a contract): only its first command is fixed
    assert [c for c in cmds if c[0] == 1][:1] == [(1, 1, 1)]
    assert [c for c in cmds if c[0] == 2][:2] == [(2, 1, 1), (2, 2, 2)]
    assert [c for c in cmds if c[0] == 3][:1] == [(3, 1, 1)]
    status = [(r.signals["session"], r.signals["seq"], r.signals["state"]) for r in recs
              if r.name == "ARM_STATUS" and id(r) in authentic]
    for tag, seq, _ in [(1, 1, 1), (2, 1, 1), (2, 2, 2), (3, 1, 1)]:
        assert [st for t, q, st in status if (t, q) == (tag, seq)][:2] == [1, 2], (tag, seq, status)
    beats = [r.signals["session"] for r in recs if r.name == "ARM_HEARTBEAT"]
    assert beats[0] == 0 and set(beats) == {0, 1, 2, 3}  # the arm names the session it serves
    # C ran with --wait-arm, started at once after B: its first command came only after the arm's
    # latest word said it was not BUSY — its heartbeat, or the DONE of B's last command, whichever
    # came last (either may, by the time the bus is busy: no interleaving is assumed) — and it
    # never met the arm BUSY (no E_BUSY, 3).
    first_c = next(i for i, r in enumerate(recs) if r.name == "ARM_CMD" and r.signals["session"] == 3
                   and id(r) in authentic)
    before = [r.signals for r in recs[:first_c]
              if r.name == "ARM_HEARTBEAT" or (r.name == "ARM_STATUS" and id(r) in authentic)]
    assert before and before[-1]["state"] != 1, before[-3:]
    assert not [r for r in recs if r.name == "ARM_STATUS" and r.signals["session"] == 3 and r.signals["error"] == 3]
    # D's session (the first tag of the slow sim's capture; E, the next executor, has its own)
    recs = capture.decode_file(OUT / "files" / "session" / "cancel.log")
    d = next(r.signals["session"] for r in recs if r.name == "ARM_CMD")
    order = [(r.name, r.signals) for r in recs
             if r.name in ("ARM_CMD", "ARM_CANCEL", "ARM_STATUS") and r.signals["session"] == d]
    assert order[0] == ("ARM_CMD", {"seq": 1, "action": 1, "timeout": 300, "session": d}), order
    i = next(k for k, (n, _) in enumerate(order) if n == "ARM_CANCEL")
    assert order[i][1]["seq"] == 1 and [n for n, _ in order[i:]].count("ARM_CMD") == 0, order
    assert [s["state"] for n, s in order[:i] if n == "ARM_STATUS"] == [1], order  # BUSY, still running
    after = [s for n, s in order[i:] if n == "ARM_STATUS" and s["seq"] == 1]
    assert after and after[0]["state"] == 3 and after[0]["error"] == 5, after  # FAILED E_MOTION "cancelled"


def test_episode_same_decisions_and_frames(hil):
    """The red-block episode over CAN took the LCM run's decisions; its frames follow the DBC."""
    files = OUT / "files" / "episode"
    lcm = (files / "decisions_lcm.txt").read_text().splitlines()
    can = (files / "decisions_can.txt").read_text().splitlines()
    assert lcm == can and len(can) >= 6
    assert can[:3] == ["q1 -> q2 [block_on_table / target_one_block]", "q2 -> q3 [block_targeted / classify_color]",
                       "q3 -> q4 [block_targeted & block_red / place_block]"]
    recs = capture.decode_file(files / "candump.log")
    assert all(r.name for r in recs), [r for r in recs if not r.name][:3]  # nothing malformed on the bus
    ids = {1: "target_one_block", 2: "classify_color", 3: "place_block", 4: "leave_block"}
    # The run was authenticated (--key): the executor's commands and the arm's reports are those
    # followed by an authenticator whose MAC verifies under the key; the attacker's frames
    # (episode.sh: seq 1000 without one, 1001 forged, a replay of the first pair) are not.
    key = bytes.fromhex((files / "can.key").read_text().strip())
    authentic = authenticated(recs, key)
    attacker = [r.signals["seq"] for r in recs if r.name == "ARM_CMD" and id(r) not in authentic]
    assert 1000 in attacker and 1001 in attacker, attacker
    for r in recs:
        if r.name in ("ARM_CMD", "ARM_STATUS") and r.signals["seq"] < 1000 and id(r) not in authentic:
            assert r.name == "ARM_CMD" and r.signals["seq"] == 1, r  # only the replayed first command
    assert not [r for r in recs if r.name == "ARM_STATUS" and r.signals["seq"] >= 1000]  # never acted on
    recs = [r for r in recs if id(r) in authentic or r.name not in ("ARM_CMD", "ARM_STATUS")]
    cmds = [r.signals for r in recs if r.name == "ARM_CMD"]
    assert [c["seq"] for c in cmds] == list(range(1, len(cmds) + 1))  # no repeats needed on vcan
    commanded = [d.split(" / ")[1].rstrip("]") for d in can if not d.endswith("/ noop]")]
    assert [ids[c["action"]] for c in cmds] == commanded
    status = [(r.signals["seq"], r.signals["state"]) for r in recs if r.name == "ARM_STATUS"]
    assert all(state != 3 for _, state in status)  # no FAILED
    for c in cmds[:-1]:  # every command but the last (the episode ends while it runs): BUSY, DONE
        assert [st for seq, st in status if seq == c["seq"]] == [1, 2], (c, status)
    beats = [r for r in recs if r.name == "ARM_HEARTBEAT"]
    assert len(beats) > 50 and all((b.signals["counter"] - a.signals["counter"]) % 256 == 1 for a, b in zip(beats, beats[1:]))


def authenticated(recs: list, key: bytes) -> set[int]:
    """ids of the ARM_CMD / ARM_STATUS records followed (within 3 frames) by an authenticator that
    verifies, with a freshness value above the last one accepted for that ID (a replay is not
    authentic): the full value is the one with the transmitted low 32 bits nearest the capture
    time (the FV is the sender's clock in us)."""
    ok: set[int] = set()
    last: dict[int, int] = {}
    for i, r in enumerate(recs):
        if r.name not in ("ARM_CMD", "ARM_STATUS"):
            continue
        nxt = next((q for q in recs[i + 1:i + 4] if q.frame_id == r.frame_id + 0x10), None)
        if nxt is None or nxt.name != r.name + "_AUTH":
            continue
        t_us = int(r.time * 1e6)
        low = nxt.signals["freshness"]
        fv = min(((t_us >> 32) + k << 32 | low for k in (-1, 0, 1)), key=lambda v: abs(v - t_us))
        if (nxt.data[4:] == capture.secoc_mac(key, r.frame_id, r.data, fv) and abs(fv - t_us) < 2_000_000
                and fv > last.get(r.frame_id, 0)):
            last[r.frame_id] = fv
            ok.add(id(r))
    return ok


def test_runner_fails_without_verdict(tmp_path):
    """A guest that never reports (here: a test name it does not have) is a FAIL, not qemu's 0."""
    kernel, initrd = ROOT / "build/qemu/vmlinux", ROOT / "build/qemu/initramfs.cpio"
    if not (kernel.exists() and initrd.exists()):
        pytest.fail("guest not built: `make qemu-can`")
    r = subprocess.run([sys.executable, str(ROOT / "tools/qemu/run.py"), "--kernel", str(kernel),
                        "--initrd", str(initrd), "--tests", "no_such_test", "--out", str(tmp_path / "o"),
                        "--timeout", "60"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 1, r.stdout
    v = json.loads((tmp_path / "o" / "verdict.json").read_text())
    assert not v["pass"] and v["qemu_rc"] == 0  # qemu said 0; the runner still failed it


def test_guest_log_parsing(tmp_path):
    """The runner's reading of the guest's lines: files come back, odd paths and cut files do not."""
    sys.path.insert(0, str(ROOT / "tools" / "qemu"))
    import importlib
    run = importlib.import_module("run")
    text = "\n".join(["junk", "VF-RESULT a PASS rc=0", "VF-RESULT b FAIL rc=1",
                      "VF-FILE a/x.txt", "aGVs", "bG8K", "VF-FILE-END",
                      "VF-FILE ../evil", "eA==", "VF-FILE-END",
                      "VF-VERDICT FAIL", "VF-FILE a/cut.txt", "eA=="])
    got = run.parse_guest_log(text, tmp_path)
    assert got["results"] == {"a": "PASS", "b": "FAIL"} and got["verdict"] == "FAIL"
    assert (tmp_path / "files" / "a" / "x.txt").read_text() == "hello\n"
    assert got["files"] == ["a/x.txt"] and any("evil" in s for s in got["setup_fail"])
    assert not (tmp_path / "evil").exists() and got["truncated_file"] == "a/cut.txt"

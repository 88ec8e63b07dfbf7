"""Authenticated LCM messages and the publisher followed (issue 15 items 2 and 3; docs/runtime.md
"Security model"), over real LCM (udpm) in network namespaces these tests create.

With --key, vf-exec drops props and arm status without a tag (rej_auth), with a wrong one
(rej_mac) or replayed (rej_replay), and vf-sim refuses such arm commands: never acted on. With
or without a key, props from a second publisher are rej_sender, and gaps in the followed
publisher's seq are counted (props_gap). Key files: mode, length and path rules, the key never
printed. Without a key, each part says at start-up that it runs UNAUTHENTICATED.
"""

from __future__ import annotations

import json
import os
import queue
import select
import subprocess
import time
from pathlib import Path
from typing import Any, Callable

import pytest

from verifsa.core.authkey import KeyFileError, check, load_key, new_key, seal
from netns import URL, Netns, require_root
from test_runtime_lcm import executor, now_us, red_exe, take  # noqa: F401 (red_exe: a fixture)
from runtime_support import run_cmd, task_case

lcm = pytest.importorskip("lcm")
from vf import action_t, arm_cmd_t, arm_status_t, exec_status_t, props_t  # noqa: E402

from conftest import ROOT, SIM, make


@pytest.fixture()
def key_file(tmp_path: Path) -> Path:
    return new_key(tmp_path / "key")


def test_keyed_executor_drops_unauthenticated_wrong_key_and_replayed_messages(red_exe: Path, key_file: Path,
                                                                              tmp_path: Path) -> None:
    """Each forged kind is counted under its own reason and never acted on; the signed stream
    still drives decisions; the executor's own status and decisions carry a valid tag."""
    require_root()
    _, c = task_case("red_blocks")
    P = c.props
    key = load_key(key_file)
    other = load_key(new_key(tmp_path / "other"))
    with executor(red_exe, "--key", str(key_file), key=key) as run:
        peer = run.peer
        st = peer.last_status(5.0)
        assert st.auth == 1 and check(st, "VF_EXEC_STATUS", key) == ""
        first = peer.props(1, [1, 0, 0, 0], props=P)                     # signed: decided on, commanded
        a = take(peer.actions)
        assert (a.props_seq, a.state_to, a.action) == (1, 1, 1) and check(a, "VF_ACTION", key) == ""
        cmd = take(peer.cmds)
        assert check(cmd, "VF_ARM_CMD", key) == ""
        peer.last_status(where=lambda s: s.mode != exec_status_t.WAIT_ACTION and s.cmd_seq == cmd.seq)
        time.sleep(0.01)
        peer.props(2, [1, 1, 0, 0], props=P, key=None)                   # untagged: rej_auth
        peer.props(3, [1, 1, 0, 0], props=P, sender=0)                   # sender 0: rej_auth
        peer.props(4, [1, 1, 0, 0], props=P, key=other)                  # another key: rej_mac
        bad = bytearray(peer.props(5, [2, 1, 0, 0], props=P, key=other))
        tampered = bytearray(first)
        tampered[8 + 8 + 8 + 8 + 8 + 4 + 1] ^= 1                         # value[1] of a signed message: rej_mac
        peer.raw("VF_PROPS", bytes(tampered))
        peer.raw("VF_PROPS", first)                                      # the same bytes again: rej_replay
        peer.props(1000, [1, 1, 0, 0], props=P, utime=now_us() - 3_600_000_000)  # a recording an hour old
        peer.props(1, [1, 1, 0, 0], props=P, utime=props_t.decode(first).utime - 1)  # "restart", older
        peer.arm(cmd.seq, arm_status_t.DONE)                             # signed, but no command runs: rej_arm
        peer.key = None
        peer.arm(cmd.seq, arm_status_t.FAILED)                           # untagged arm status: rej_auth
        peer.key = key
        st = peer.last_status(5.0, lambda s: s.rej_auth == 2 and s.arm_rej_auth == 1 and s.rej_mac == 3
                              and s.rej_replay == 3)  # per channel: props 2 untagged, the arm FAILED 1
        assert st.decisions == 1 and st.actions == 1 and st.mode != exec_status_t.FAULT
        assert st.rejected >= 9 and peer.actions.empty() and peer.cmds.empty(), "a forged message was acted on"
        assert bad and st.rej_sender == 0
        peer.props(6, [1, 1, 0, 0], props=P)                             # the signed stream goes on
        a = take(peer.actions)
        assert (a.props_seq, a.state_from, a.state_to, a.action) == (6, 1, 2, 2)
        assert take(peer.cmds).seq == cmd.seq + 1
    assert run.rc == 0, run.err
    assert key.hex() not in run.err and key.hex().upper() not in run.err
    assert "UNAUTHENTICATED" not in run.err and f"key in {key_file}" in run.err


def test_second_publisher_is_rej_sender_and_never_acted_on(red_exe: Path) -> None:
    """Two perception processes on one channel: the first one followed, the other's props
    dropped as rej_sender even when newer (no key needed: the sender id is in the message)."""
    require_root()
    _, c = task_case("red_blocks")
    with executor(red_exe) as run:
        peer = run.peer
        st = peer.last_status(5.0)
        assert st.auth == 0 and st.props_sender == 0
        peer.props(1, [2, 0, 0, 0], props=c.props)                       # UNC, from sender 100
        assert take(peer.actions).kind == action_t.UNC
        for seq in (2, 3, 4):
            peer.props(seq, [1, 0, 0, 0], props=c.props, sender=101)     # would target a block
        st = peer.last_status(5.0, lambda s: s.rej_sender == 3)
        assert st.props_sender == 100 and st.decisions == 1 and st.rejected == 3
        time.sleep(0.1)
        assert peer.actions.empty() and peer.cmds.empty(), "the second publisher was acted on"
        peer.props(5, [1, 0, 0, 0], props=c.props)                       # the followed one still is
        assert take(peer.actions).action == 1
    assert run.rc == 0, run.err
    assert "running UNAUTHENTICATED" in run.err


def test_seq_gaps_of_the_followed_publisher_are_counted(red_exe: Path) -> None:
    """Messages lost inside LCM or the network show as gaps in seq: 1 2 5 6 10 is 2 + 3 missing."""
    require_root()
    _, c = task_case("red_blocks")
    with executor(red_exe) as run:
        peer = run.peer
        peer.last_status(5.0)
        for seq in (1, 2, 5, 6, 10):
            peer.props(seq, [2, 0, 0, 0], props=c.props)
            take(peer.actions)
        st = peer.last_status(5.0, lambda s: s.decisions == 5)
        assert st.props_gap == 5 and st.rejected == 0
        # a message the executor refuses arrived, so it is no gap: 11 (another calibration) and 10
        # again (not newer) are refused; then 13 (12 never sent) and 16 (14 and 15 never sent)
        peer.props(11, [2, 0, 0, 0], props=c.props, calib=peer.calib ^ 1)
        peer.props(10, [2, 0, 0, 0], props=c.props)
        peer.props(13, [2, 0, 0, 0], props=c.props)
        take(peer.actions)
        peer.props(16, [2, 0, 0, 0], props=c.props)
        take(peer.actions)
        st = peer.last_status(5.0, lambda s: s.decisions == 7)
        assert (st.rej_calib, st.rej_seq) == (1, 1)
        assert st.props_gap == 5 + 1 + 2  # 12 (never sent), then 14 and 15
    assert run.rc == 0, run.err
    assert "props gap 8" in run.err


class _KeyedSim:
    """A keyed vf-sim (one red block, no cameras) in ns, and an LCM endpoint there that collects
    its arm status and truth; pump() handles messages until until() or the time is up."""

    def __init__(self, ns: Netns, key_file: Path) -> None:
        with ns.entered():
            self.lc = lcm.LCM(URL)
            self.got: list[arm_status_t] = []
            self.truth: list[bytes] = []
            self.lc.subscribe("VF_ARM_STATUS", lambda ch, d: self.got.append(arm_status_t.decode(d)))
            self.lc.subscribe("VF_SIM_TRUTH", lambda ch, d: self.truth.append(d))
            self.lc.publish("VF_TEST_HELLO", b"")
        self.proc = ns.popen([str(SIM), "--seed", "4", "--red", "1", "--yellow", "0", "--realtime", "3",
                              "--cameras", "none", "--lcm-url", URL, "--key", str(key_file)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def stop(self, ns: Netns) -> tuple[dict[str, Any], str, str]:
        """End the sim and close the endpoint; the sim's closing summary (JSON), stdout and stderr."""
        self.proc.terminate()
        out, err = self.proc.communicate(timeout=30)
        with ns.entered():
            del self.lc
        return json.loads([ln for ln in out.splitlines() if '"summary"' in ln][-1]), out, err

    def pump(self, seconds: float, until: "Callable[[], bool] | None" = None) -> bool:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if select.select([self.lc.fileno()], [], [], 0.05)[0]:
                self.lc.handle()
            if until is not None and until():
                return True
        return False


def test_keyed_sim_refuses_forged_and_replayed_arm_commands(key_file: Path, tmp_path: Path) -> None:
    """vf-sim --key: an untagged, a wrongly keyed and a replayed command are refused (the arm
    never moves: no BUSY/DONE for them), a signed one runs; its status is tagged; counted in the summary."""
    require_root()
    make(str(SIM.relative_to(ROOT)))
    key = load_key(key_file)
    other = load_key(new_key(tmp_path / "other"))
    S = arm_status_t
    with Netns("auth") as ns:
        ks = _KeyedSim(ns, key_file)
        got, truth, pump = ks.got, ks.truth, ks.pump

        def cmd(seq: int, k: bytes | None, sender: int = 1, utime: int | None = None) -> bytes:
            m = arm_cmd_t()
            m.utime, m.seq, m.action, m.name, m.timeout_ms = utime or now_us(), seq, 1, "target_one_block", 20000
            data = seal(m, "VF_ARM_CMD", k, sender)
            ks.lc.publish("VF_ARM_CMD", data)
            return data

        try:
            assert pump(60, lambda: bool(truth)), "the sim published no truth"
            cmd(1, None)                                                   # untagged
            cmd(2, key, sender=0)                                          # sender 0
            cmd(3, other)                                                  # another key
            cmd(4, key, utime=now_us() - 3_600_000_000)                    # an old recording
            pump(1.0)
            assert not [s for s in got if s.seq in (1, 2, 3, 4) and s.state != S.IDLE], "a forged command ran"
            good = cmd(5, key)
            assert pump(60, lambda: any(s.seq == 5 and s.state == S.DONE for s in got))
            ks.lc.publish("VF_ARM_CMD", good)                                 # replayed after it ran
            cmd(6, key, utime=now_us() - 2_000_000)                        # older than the accepted one
            pump(1.0)
            assert not [s for s in got if s.seq == 6 and s.state != S.IDLE]
            assert all(check(s, "VF_ARM_STATUS", key) == "" for s in got)
        finally:
            summary, out, err = ks.stop(ns)
    assert (summary["auth"], summary["rej_auth"], summary["rej_mac"], summary["rej_replay"]) == (1, 2, 1, 3), err
    assert summary["accepted"] == 1, summary
    assert "refused: wrong tag" in err and key.hex() not in err + out
    assert "UNAUTHENTICATED" not in err


def test_keyed_sim_applies_the_executors_receive_rule_to_arm_commands(key_file: Path) -> None:
    """One receive rule (issue 27 item 1, can/vf_key.c vfk_admit): the sim's own copy refused a
    second command with the same send time and seq but another content as a replay (seq <=),
    which docs/runtime.md's rule 3 does not (as old *with a lower seq*, or the same tag): now it
    reaches the firmware, whose seq rule refuses it (FAILED E_BAD_SEQ, never run). A copy of the
    datagram (the same tag) is still a replay, never run twice."""
    require_root()
    make(str(SIM.relative_to(ROOT)))
    key = load_key(key_file)
    S = arm_status_t
    with Netns("authr") as ns:
        ks = _KeyedSim(ns, key_file)
        got, truth, pump = ks.got, ks.truth, ks.pump

        def cmd(seq: int, utime: int, timeout_ms: int) -> bytes:
            m = arm_cmd_t()
            m.utime, m.seq, m.action, m.name, m.timeout_ms = utime, seq, 1, "target_one_block", timeout_ms
            data = seal(m, "VF_ARM_CMD", key, 1)
            ks.lc.publish("VF_ARM_CMD", data)
            return data

        try:
            assert pump(60, lambda: bool(truth)), "the sim published no truth"
            u = now_us()
            first = cmd(1, u, 20000)
            assert pump(60, lambda: any(s.seq == 1 and s.state == S.DONE for s in got)), "seq 1 never ran"
            ks.lc.publish("VF_ARM_CMD", first)       # the same datagram again: the same tag, a replay
            cmd(1, u, 15000)                      # the same send time and seq, another command
            assert pump(30, lambda: any(s.seq == 1 and s.state == S.FAILED for s in got)), \
                "the second command was dropped by the transport, not judged by the firmware"
            failed = [s for s in got if s.seq == 1 and s.state == S.FAILED]
            assert [s.error for s in failed] == [S.E_BAD_SEQ], [(s.state, s.error, s.reason) for s in failed]
            assert len([s for s in got if s.seq == 1 and s.state == S.BUSY]) == 1  # never ran twice
        finally:
            summary, out, err = ks.stop(ns)
    assert (summary["rej_auth"], summary["rej_mac"], summary["rej_replay"]) == (0, 0, 1), err
    assert summary["accepted"] == 1 and summary["refused"] == 1, summary


def test_key_files_bad_mode_or_length_are_refused_quoting_the_path(red_exe: Path, tmp_path: Path) -> None:
    open_key = tmp_path / "open-key"
    open_key.write_text("ab" * 32 + "\n")
    open_key.chmod(0o644)
    short = tmp_path / "short-key"
    short.write_text("ab" * 31 + "\n")
    short.chmod(0o600)
    for path, why in ((open_key, "mode 0644"), (short, "not one line of 64 hex digits"),
                      (tmp_path / "none", "No such file")):
        r = subprocess.run(run_cmd(red_exe, "--key", str(path), "--duration-s", "0.1"), capture_output=True,
                           text=True, timeout=30)
        assert r.returncode == 2 and str(path) in r.stderr and why in r.stderr, r.stderr
        with pytest.raises(KeyFileError, match=why) as e:
            load_key(path)
        assert str(path) in str(e.value)
    assert "ab" * 31 not in r.stderr
    good = new_key(tmp_path / "k")
    assert good.stat().st_mode & 0o777 == 0o600 and len(load_key(good)) == 32
    with pytest.raises(KeyFileError, match="exists: refusing to overwrite"):
        new_key(good)
    r = subprocess.run([str(ROOT / ".venv/bin/python"), "-m", "verifsa.core.authkey", "new", str(tmp_path / "k2")],
                       cwd=ROOT, capture_output=True, text=True, timeout=60,
                       env={**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT}/gen/lcmtypes/python"})
    assert r.returncode == 0 and load_key(tmp_path / "k2").hex() not in r.stdout + r.stderr, r.stderr


def test_without_a_key_the_executor_says_unauthenticated(red_exe: Path) -> None:
    r = subprocess.run(run_cmd(red_exe, "--duration-s", "0.2", "--lcm-url", "memq://"), capture_output=True,
                       text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    assert sum("running UNAUTHENTICATED" in ln for ln in r.stderr.splitlines()) == 1, r.stderr


def test_without_a_key_sim_and_perception_say_unauthenticated_and_a_bad_key_is_refused(tmp_path: Path) -> None:
    make(str(SIM.relative_to(ROOT)))
    sim = subprocess.run([str(SIM), "--cameras", "none", "--duration", "0.2", "--realtime", "0", "--lcm-url", "memq://"],
                         capture_output=True, text=True, timeout=60)
    assert sim.returncode == 0, sim.stderr
    assert sum("running UNAUTHENTICATED" in ln for ln in sim.stderr.splitlines()) == 1, sim.stderr
    assert json.loads(sim.stdout.splitlines()[-1])["auth"] == 0
    env = {**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT}/gen/lcmtypes/python"}
    per = [str(ROOT / ".venv/bin/python"), "-m", "verifsa.perception", "run", "--task", "tasks/red_blocks", "--lcm-url",
           "memq://", "--duration", "0.1"]
    r = subprocess.run(per, cwd=ROOT, capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0 and "running UNAUTHENTICATED" in r.stderr, r.stderr
    bad = tmp_path / "k"
    bad.write_text("00" * 32 + "\n")
    bad.chmod(0o640)
    for cmd in ([str(SIM), "--cameras", "none", "--duration", "0.2", "--lcm-url", "memq://", "--key", str(bad)],
                [*per, "--key", str(bad)]):
        r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120, env=env)
        assert r.returncode == 2 and str(bad) in r.stderr and "mode 0640" in r.stderr, r.stderr
        assert "00" * 32 not in r.stdout + r.stderr


def test_arm_reports_are_judged_before_they_are_followed(red_exe: Path, key_file: Path, tmp_path: Path) -> None:
    """Issue 25 item 9, over keyed LCM. A genuine BUSY stamped +0.8 s (inside --max-skew-ms 1000),
    then DONE stamped now: the DONE finishes the command (it used to be rej_replay, and the run
    FAULTed "not DONE within its timeout"). A BUSY stamped +10 s is rejected by the executor
    (rej_arm) and poisons nothing: the DONE after it finishes the command; so does an IDLE +10 s
    before any command. A DONE the transport drops (another key) is logged with its reason."""
    require_root()
    _, c = task_case("red_blocks")
    P = c.props
    key = load_key(key_file)
    other = load_key(new_key(tmp_path / "other"))
    plan: list[list[Any]] = [
        [(arm_status_t.BUSY, now_us() + 800_000, None), arm_status_t.DONE],
        [(arm_status_t.BUSY, now_us() + 10_000_000, None), arm_status_t.DONE],
    ]
    answers = iter(plan)

    def answer(cmd: Any) -> list[Any]:
        reps = next(answers)
        return [(r[0], now_us() + (r[1] - now0), r[2]) if isinstance(r, tuple) else r for r in reps]

    now0 = now_us()
    with executor(red_exe, "--key", str(key_file), "--action-timeout-ms", "5000", key=key, answer=answer) as run:
        peer = run.peer
        peer.last_status(5.0)
        peer.arm(0, arm_status_t.IDLE, utime=now_us() + 10_000_000)       # before any command, +10 s
        st = peer.last_status(10.0, lambda s: s.arm_received == 1)
        assert (st.rej_arm, st.arm_rej_replay, st.arm_sender) == (1, 0, 0)  # judged first: not followed
        now0 = now_us()
        peer.props(1, [1, 0, 0, 0], props=P)                                # target_one_block
        cmd = take(peer.cmds)
        st = peer.last_status(10.0, lambda s: s.mode != exec_status_t.WAIT_ACTION and s.cmd_seq == cmd.seq)
        assert st.mode != exec_status_t.FAULT and (st.arm_rej_replay, st.rej_arm) == (0, 1), st.fault
        time.sleep(0.01)
        now0 = now_us()
        peer.props(2, [1, 1, 0, 0], props=P)                                # classify_color
        cmd = take(peer.cmds)
        st = peer.last_status(10.0, lambda s: s.mode != exec_status_t.WAIT_ACTION and s.cmd_seq == cmd.seq)
        assert st.mode != exec_status_t.FAULT and (st.arm_rej_replay, st.rej_arm) == (0, 2), st.fault
        assert st.arm_sender == 2
        # a forged DONE (another key) for a command still running: dropped, and said why
        peer.answer = lambda cmd: [arm_status_t.BUSY]
        time.sleep(0.01)
        peer.props(3, [1, 1, 1, 0], props=P)                                # place_block
        cmd = take(peer.cmds)
        peer.key = other
        peer.arm(cmd.seq, arm_status_t.DONE)
        peer.key = key
        st = peer.last_status(10.0, lambda s: s.arm_rej_mac == 1)
        assert st.mode == exec_status_t.WAIT_ACTION
        peer.arm(cmd.seq, arm_status_t.DONE)
        st = peer.last_status(10.0, lambda s: s.mode != exec_status_t.WAIT_ACTION and s.cmd_seq == cmd.seq)
        assert st.mode != exec_status_t.FAULT and st.actions == 3
    assert run.rc == 0, run.err
    assert f"arm DONE seq {cmd.seq} " in run.err and "dropped: wrong tag (rej_mac)" in run.err, run.err


def test_every_message_that_arrived_is_counted_once_under_a_burst(red_exe: Path, key_file: Path,
                                                                 tmp_path: Path) -> None:
    """Issue 25 item 10, over keyed LCM: forged and malformed messages of each kind on both
    channels, then a burst of 1000 props. Per channel, every message that arrived is received (and
    then accepted or rejected under one reason) or counted lost (props_gap: a seq of the followed
    publisher that never reached the handler); rejected is the sum of its parts; nothing allocated."""
    require_root()
    _, c = task_case("red_blocks")
    P = c.props
    key = load_key(key_file)
    other = load_key(new_key(tmp_path / "other"))
    with executor(red_exe, "--key", str(key_file), key=key) as run:
        peer = run.peer
        peer.last_status(5.0)
        first = peer.props(1, [2, 0, 0, 0], props=P)                       # UNC: decided, no command
        take(peer.actions)
        junk = 0                                                           # props that are no valid props
        for send in (lambda: peer.props(2, [2, 0, 0, 0], props=P, key=None),        # rej_auth
                     lambda: peer.props(2, [2, 0, 0, 0], props=P, key=other),       # rej_mac
                     lambda: peer.raw("VF_PROPS", first),                           # rej_replay
                     lambda: peer.props(2, [2, 0, 0, 0], props=P, sender=101),      # rej_sender
                     lambda: peer.props(2, [2, 0, 0, 0], props=P, calib=peer.calib ^ 1),  # rej_calib
                     lambda: peer.raw("VF_PROPS", b"\0" * 9)):                      # rej_decode
            send()
            junk += 1
            peer.last_status(10.0, lambda s, n=junk: s.received == 1 + n)
        bad_state = arm_status_t()
        bad_state.utime, bad_state.seq, bad_state.state, bad_state.reason = now_us(), 0, 9, b"\0" * 64
        arm_junk = [seal(bad_state, "VF_ARM_STATUS", None, 2),             # state 9, untagged: arm_rej_auth
                    seal(bad_state, "VF_ARM_STATUS", key, 2),              # state 9, signed: rej_arm
                    b"\0" * 10]                                            # undecodable: rej_arm
        for k, data in enumerate(arm_junk, 1):
            peer.raw("VF_ARM_STATUS", data)
            peer.last_status(10.0, lambda s, n=k: s.arm_received == n)
        peer.key = other
        peer.arm(0, arm_status_t.IDLE)                                    # another key: arm_rej_mac
        peer.key = key
        peer.arm(0, arm_status_t.IDLE)                                    # genuine: accepted
        st = peer.last_status(10.0, lambda s: s.arm_received == 5)
        assert (st.rej_arm, st.arm_rej_auth, st.arm_rej_mac, st.arm_accepted) == (2, 1, 1, 1)
        assert (st.rej_auth, st.rej_mac, st.rej_replay, st.rej_sender) == (1, 1, 1, 1)
        burst = [peer.props(seq, [2, 0, 0, 0], props=P, publish=False) for seq in range(2, 1002)]
        for data in burst:                                                # the burst, back to back
            peer.raw("VF_PROPS", data)
        last = 1001
        while True:  # the tail: until the executor decided on a marker, every earlier message was handled
            last += 1
            peer.props(last, [2, 0, 0, 0], props=P)
            deadline = time.monotonic() + 5
            marker = None
            while time.monotonic() < deadline and marker is None:
                try:
                    a = peer.actions.get(timeout=0.2)
                    marker = a if a.props_seq >= last else None
                except queue.Empty:
                    pass
            if marker is not None:
                break
            assert last < 1100, "no marker got through"
        st = peer.last_status(30.0, lambda s: s.utime > marker.utime and s.decisions >= marker.seq)
        props_rej = (st.rej_schema + st.rej_decode + st.rej_value + st.rej_seq + st.rej_old + st.rej_calib
                     + st.rej_auth + st.rej_mac + st.rej_replay + st.rej_sender)
        arm_rej = st.rej_arm + st.arm_rej_auth + st.arm_rej_mac + st.arm_rej_replay + st.arm_rej_sender
        assert st.received == st.decisions + st.ignored + props_rej, st
        assert st.arm_received == st.arm_accepted + arm_rej
        assert st.rejected == props_rej + arm_rej
        # the valid props that arrived and those lost add up to every seq sent, 1..last
        assert st.received - junk + st.props_gap == last, (st.received, junk, st.props_gap, last)
    assert run.rc == 0, run.err
    assert "allocations after start-up: 0 (main thread 0)" in run.err, run.err


def test_every_tagged_message_ends_with_its_mac() -> None:
    """The receivers check a tag in place, as the last 32 bytes of the encoding (can/vf_key.h
    vfk_lcmCheckRaw, vfk_lcmSeal; issue 27 item 9): every lcmtypes/*.lcm struct with a mac field
    has it last, 32 bytes."""
    import re
    tagged = 0
    for f in sorted((ROOT / "lcmtypes").glob("*.lcm")):
        fields = [ln.split("//")[0].strip() for ln in f.read_text().splitlines()]
        fields = [ln for ln in fields if re.match(r"^(u?int\d+_t|byte|string|double|float|boolean)\s", ln)]
        names = [re.sub(r"\[.*", "", ln.split()[1]).rstrip(";") for ln in fields]
        if "mac" in names:
            tagged += 1
            assert names[-1] == "mac" and fields[-1].replace(" ", "") == "bytemac[32];", (f.name, fields[-1])
    assert tagged == 5, tagged  # props, action, arm_cmd, arm_status, exec_status

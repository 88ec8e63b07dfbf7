"""The executor over real LCM (udpm) inside a network namespace this test creates.

A test publisher sends proposition messages (good and malformed) and an arm responder (a real
LCM peer in the namespace, answering arm_cmd_t with BUSY then DONE on VF_ARM_STATUS) plays the
actuator; the test reads VF_ACTION, VF_ARM_CMD and VF_EXEC_STATUS back. vf-exec is the
allocation-counting variant (runtime/vf_alloc.c interposes malloc & co. for the whole process,
LCM's and glib's threads included): after start-up it must not allocate at all, and it must
stop cleanly (exit 0) on SIGTERM. Nothing is sent on the host's interfaces.
"""

from __future__ import annotations

import contextlib
import math
import queue
import re
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import pytest

from netns import URL, Netns, require_root
from verifsa.synth.codegen import TableCalibration
from verifsa.core.calibration import load_calibration
from verifsa.synth.guarantee import bound_rate, prop_rates
from verifsa.core.authkey import seal
from verifsa.core.schema import calib_digest, file_sha256, schema_hash_signed
from runtime_support import build_exec, run_cmd, table_calib_digest, task_case, write

lcm = pytest.importorskip("lcm")
vf = pytest.importorskip("vf")
from vf import action_t, arm_cmd_t, arm_status_t, exec_status_t, props_t  # noqa: E402


def now_us() -> int:
    return int(time.time() * 1e6)


@dataclass
class Peer:
    """The test's LCM side: publisher, arm responder, and a reader of everything the executor says."""

    lc: Any
    calib: int = 0                 # the table's calibration digest (unsigned): props carry it
    actions: "queue.Queue[Any]" = field(default_factory=queue.Queue)
    cmds: "queue.Queue[Any]" = field(default_factory=queue.Queue)
    status: list[Any] = field(default_factory=list)
    # cmd -> arm reports to send (default BUSY, DONE): a state, or (state, utime, seq[, session])
    # with None for "now" / "the command's seq" / "the command's session"
    answer: Callable[[Any], list[Any]] | None = None
    stop: threading.Event = field(default_factory=threading.Event)
    done_utime: dict[int, int] = field(default_factory=dict)
    key: bytes | None = None       # tag what it sends with it (core/authkey.py seal)
    sender: int = 100              # its props publisher id
    arm_sender: int = 2            # its arm responder id
    session: int = 0               # the session of the last command (its reports answer it)

    def start(self) -> None:
        self.lc.subscribe("VF_ACTION", lambda ch, data: self.actions.put(action_t.decode(data)))
        self.lc.subscribe("VF_EXEC_STATUS", lambda ch, data: self.status.append(exec_status_t.decode(data)))
        self.lc.subscribe("VF_ARM_CMD", self._on_cmd)
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        while not self.stop.is_set():
            self.lc.handle_timeout(20)

    def _on_cmd(self, ch: str, data: bytes) -> None:
        cmd = arm_cmd_t.decode(data)
        self.session = cmd.session
        self.cmds.put(cmd)
        for rep in (self.answer(cmd) if self.answer else [arm_status_t.BUSY, arm_status_t.DONE]):
            st, utime, seq, session = (rep + (None,))[:4] if isinstance(rep, tuple) else (rep, None, None, None)
            self.arm(cmd.seq if seq is None else seq, st, utime, session)

    def arm(self, seq: int, state: int, utime: int | None = None, session: int | None = None) -> None:
        """Publish an arm_status_t on (session, seq): session None is the last command's."""
        m = arm_status_t()
        m.utime, m.seq, m.state, m.error = now_us() if utime is None else utime, seq, state, 0
        m.session = self.session if session is None else session
        m.reason = b"\0" * 64
        if state == arm_status_t.DONE:
            self.done_utime[seq] = m.utime
        self.lc.publish("VF_ARM_STATUS", seal(m, "VF_ARM_STATUS", self.key, self.arm_sender))

    def props(self, seq: int, values: list[int], *, utime: int | None = None, scores: list[float] | None = None,
              schema: int | None = None, nprops: int | None = None, props: tuple[str, ...] = (),
              calib: int | None = None, sender: int | None = None, key: bytes | None | bool = True,
              publish: bool = True) -> bytes:
        """Publish a props_t (sender, key: the Peer's unless given; key=None: untagged); the bytes sent
        (publish=False: only made, for a burst sent later)."""
        m = props_t()
        m.utime = now_us() if utime is None else utime
        m.seq = seq
        m.schema = schema_hash_signed(props) if schema is None else schema
        d = self.calib if calib is None else calib
        m.calib_digest = d - (1 << 64) if d >= (1 << 63) else d
        m.nprops = len(values) if nprops is None else nprops
        m.value = (values + [0] * 32)[:32]
        m.score = ((scores or [0.9 if v == 1 else (0.1 if v == 0 else 0.3) for v in values]) + [0.0] * 32)[:32]
        data = seal(m, "VF_PROPS", self.key if key is True else (key or None), self.sender if sender is None else sender)
        if publish:
            self.lc.publish("VF_PROPS", data)
        return data

    def raw(self, channel: str, data: bytes) -> None:
        self.lc.publish(channel, data)

    def last_status(self, timeout: float = 60.0, where: Callable[[Any], bool] = lambda s: True) -> Any:
        end = time.time() + timeout
        while time.time() < end:
            if self.status and where(self.status[-1]):
                return self.status[-1]
            time.sleep(0.02)
        last = self.status[-1] if self.status else None
        shown = {k: getattr(last, k) for k in last.__slots__} if last is not None else None
        raise AssertionError(f"no matching exec_status_t within {timeout} s (last: {shown})")


def take(q: "queue.Queue[Any]", timeout: float = 60.0) -> Any:
    try:
        return q.get(timeout=timeout)
    except queue.Empty:
        raise AssertionError(f"nothing arrived within {timeout} s") from None


@pytest.fixture(scope="module")
def red_exe(tmp_path_factory: pytest.TempPathFactory) -> Path:
    task, c = task_case("red_blocks")
    d = write(c, tmp_path_factory.mktemp("red"), task=task,
              calibration=TableCalibration(task.perception.t, task.perception.f, 0.98, 0.975))
    return build_exec(d, count=True)


@dataclass
class ExecRun:
    """A running vf-exec and its Peer; after the `with`, its exit status and stderr."""

    peer: Peer
    rc: int = -1
    err: str = ""


@contextlib.contextmanager
def executor(exe: Path, *args: str, answer: Callable[[Any], list[int]] | None = None, sig: int = signal.SIGTERM,
             stale_ms: str | None = "2000", env: dict[str, str] | None = None,
             key: bytes | None = None) -> Iterator[ExecRun]:
    """vf-exec in a network namespace of its own with a Peer beside it; on leaving, the executor
    is stopped with `sig` (its exit status and stderr land in run.rc and run.err) and the Peer."""
    import subprocess
    with Netns("rt") as ns:
        with ns.entered():
            peer = Peer(lcm.LCM(URL), calib=table_calib_digest(exe.parent), answer=answer, key=key)
            peer.start()
        cmd = run_cmd(exe, "--lcm-url", URL, *(["--stale-ms", stale_ms] if stale_ms else []), *args)
        p = ns.popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        run = ExecRun(peer)
        try:
            yield run
        finally:
            p.send_signal(sig)
            _, run.err = p.communicate(timeout=10)
            run.rc = p.returncode
            with ns.entered():
                peer.stop.set()
                peer.thread.join(2)


def test_red_blocks_over_lcm_no_allocation_and_counters(red_exe: Path) -> None:
    require_root()
    task, c = task_case("red_blocks")
    P = c.props
    with executor(red_exe, "-v") as run:
        peer = run.peer
        st = peer.last_status()
        assert st.mode == exec_status_t.STALE and st.state == 0 and st.verified == 1
        assert st.p_min == pytest.approx(0.975)

        # one full cycle of the paper's arm controller: target, classify, place, back to q1
        seq = 0
        expect = [([1, 0, 0, 0], 0, 1, 1), ([1, 1, 0, 0], 1, 2, 2), ([1, 1, 1, 0], 2, 3, 3), ([1, 0, 0, 0], 3, 0, 0)]
        for values, q, q2, act in expect:
            seq += 1
            peer.props(seq, values, props=P)
            a = take(peer.actions)
            assert (a.props_seq, a.state_from, a.state_to, a.action, a.kind) == (seq, q, q2, act, action_t.TAKE)
            if act:
                cmd = take(peer.cmds)
                assert (cmd.action, cmd.name) == (act, c.actions[act])
                assert cmd.timeout_ms == task.action(c.actions[act]).timeout_ms
                peer.last_status(where=lambda s: s.mode != exec_status_t.WAIT_ACTION and s.cmd_seq == cmd.seq)
                time.sleep(0.01)  # the next props are captured after DONE
        # uncertain: UNC, stays
        seq += 1
        peer.props(seq, [2, 0, 0, 0], props=P)
        a = take(peer.actions)
        assert (a.state_from, a.state_to, a.action, a.kind) == (0, 0, 0, action_t.UNC)

        # malformed proposition messages: dropped and counted, never acted on
        seq += 1
        peer.props(seq, [1, 0, 0, 0], schema=schema_hash_signed(("x",)), props=P)         # schema
        peer.props(seq, [1, 0, 0, 0, 0], props=P)                                          # nprops 5
        peer.props(seq, [1, 0, 0, 0], nprops=33, props=P)                                 # nprops 33
        peer.props(seq, [1, 0, 3, 0], props=P)                                             # value 3
        peer.props(seq, [1, 0, 0, 0], scores=[math.nan, 0.1, 0.1, 0.1], props=P)          # NaN score
        peer.props(seq, [1, 0, 0, 0], scores=[1.5, 0.1, 0.1, 0.1], props=P)               # score > 1
        peer.props(seq, [1, 0, 0, 0], utime=now_us() + 60_000_000, props=P)               # from the future
        peer.props(seq - 1, [1, 0, 0, 0], props=P)                                         # repeated seq
        peer.props(1, [1, 0, 0, 0], props=P)                                               # old seq
        good = props_t()
        good.utime, good.seq, good.schema, good.nprops = now_us(), seq, schema_hash_signed(P), 4
        good.value, good.score = [1, 0, 0, 0] + [0] * 28, [0.9, 0.1, 0.1, 0.1] + [0.0] * 28
        data = seal(good, "VF_PROPS", None, 100)
        peer.raw("VF_PROPS", data[:-7])                                                    # truncated
        peer.raw("VF_PROPS", data + b"\0")                                                 # padded
        peer.raw("VF_PROPS", b"\xff" * len(data))                                          # wrong type hash
        peer.raw("VF_PROPS", b"")                                                          # empty
        # malformed arm reports
        peer.raw("VF_ARM_STATUS", b"\0" * 10)                                              # bad size
        bad_state = arm_status_t()
        bad_state.utime, bad_state.seq, bad_state.state, bad_state.reason = now_us(), 1, 9, b"\0" * 64
        peer.raw("VF_ARM_STATUS", seal(bad_state, "VF_ARM_STATUS", None, 2))              # state 9
        unknown = arm_status_t()
        unknown.utime, unknown.seq, unknown.state, unknown.reason = now_us(), 99, 2, b"\0" * 64
        peer.raw("VF_ARM_STATUS", seal(unknown, "VF_ARM_STATUS", None, 2))                # seq never sent
        # every one of them received (a status after them; an action would have come before it)
        peer.last_status(where=lambda s: s.received == 18 and s.arm_received == 6 + 3)
        assert peer.actions.empty(), "a malformed message was acted on"

        # still alive and correct after all that: the same seq now passes
        peer.props(seq, [1, 0, 0, 0], props=P)
        a = take(peer.actions)
        assert (a.props_seq, a.state_to, a.action) == (seq, 1, 1)
        take(peer.cmds)
        st = peer.last_status(where=lambda s: s.mode != exec_status_t.WAIT_ACTION and s.cmd_seq == 4)

        st = peer.last_status(where=lambda s: s.received == 19)
        assert (st.rej_schema, st.rej_value, st.rej_seq, st.rej_decode, st.rej_old) == (3, 4, 2, 4, 0)
        assert st.rej_arm == 3 and st.arm_received == 8 + 3
        assert st.rejected == 3 + 4 + 2 + 4 + 3
        assert (st.decisions, st.unc_steps, st.blocked, st.actions) == (6, 1, 0, 4)
        # N counts prop evaluations, |R(q)| per certain decision: q1 reads 1 prop, q2 1, q3 3
        # (targeted, red, yellow), q1 again 1; q4's `true` edge evaluates nothing
        assert st.n_certain == 1 + 1 + 3 + 1
        assert st.bound == pytest.approx(0.975 ** 6)
        assert st.state == 1
        # status rate: >= 5 Hz, by the executor's own stamps: the median gap (a busy machine may
        # hold up any one status; the period is what is promised)
        n0 = len(peer.status)
        peer.last_status(where=lambda s: len(peer.status) >= n0 + 11)
        stamps = [s.utime for s in peer.status[n0:n0 + 11]]
        gaps = sorted(b - a for a, b in zip(stamps, stamps[1:]))
        assert 0 < gaps[len(gaps) // 2] <= 200_000, gaps
    rc, err = run.rc, run.err
    assert rc == 0, err
    m = re.search(r"allocations after start-up: (\d+) \(main thread (\d+)\)", err)
    assert m, err
    assert (int(m.group(1)), int(m.group(2))) == (0, 0), err
    assert "q1 -> q2 [block_on_table / target_one_block]" in err  # a readable line per transition
    assert "stop (signal)" in err


def test_sanitized_executor_over_lcm(tmp_path: Path) -> None:
    """vf-exec built with ASan/UBSan: a cycle with malformed input, then a clean stop."""
    require_root()
    import os
    task, c = task_case("red_blocks")
    exe = build_exec(write(c, tmp_path, task=task), san=True)
    env = {**os.environ, "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1"}
    with executor(exe, stale_ms=None, env=env) as run:
        peer = run.peer
        peer.last_status()
        peer.props(1, [1, 0, 0, 0], props=c.props)
        take(peer.cmds)
        peer.last_status(where=lambda s: s.mode != exec_status_t.WAIT_ACTION and s.cmd_seq == 1)
        time.sleep(0.01)
        for junk in (b"", b"\x00" * 3, b"\xff" * 500, props_t().encode()[:20]):
            peer.raw("VF_PROPS", junk)
            peer.raw("VF_ARM_STATUS", junk)
        peer.props(2, [1, 1, 0, 0], props=c.props)
        take(peer.cmds)
        st = peer.last_status(where=lambda s: s.rej_decode == 4 and s.rej_arm == 4)
        assert st.decisions == 2
    rc, err = run.rc, run.err
    assert rc == 0, err
    assert "runtime error" not in err and "AddressSanitizer" not in err, err


def test_action_timeout_faults_and_stops_acting(red_exe: Path) -> None:
    require_root()
    _, c = task_case("red_blocks")
    with executor(red_exe, "--action-timeout-ms", "300", answer=lambda cmd: [arm_status_t.BUSY]) as run:  # never DONE
        peer = run.peer
        peer.last_status()
        peer.props(1, [1, 0, 0, 0], props=c.props)
        take(peer.actions)
        take(peer.cmds)
        st = peer.last_status(where=lambda s: s.mode == exec_status_t.FAULT)
        assert b"not DONE" in bytes(st.fault)
        time.sleep(0.05)
        peer.props(2, [1, 1, 0, 0], props=c.props)
        st = peer.last_status(where=lambda s: s.ignored == 1)
        assert peer.actions.empty() and st.actions == 1 and st.mode == exec_status_t.FAULT
    rc, err = run.rc, run.err
    assert rc == 0, err
    assert "FAULT in q2" in err


def test_arm_failed_faults(red_exe: Path) -> None:
    require_root()
    _, c = task_case("red_blocks")
    with executor(red_exe, answer=lambda cmd: [arm_status_t.BUSY, arm_status_t.FAILED]) as run:
        peer = run.peer
        peer.last_status()
        peer.props(1, [1, 0, 0, 0], props=c.props)
        take(peer.cmds)
        st = peer.last_status(where=lambda s: s.mode == exec_status_t.FAULT)
        assert b"FAILED" in bytes(st.fault)
    rc, err = run.rc, run.err
    assert rc == 0, err


def test_done_with_a_bad_time_or_no_seq_is_rejected_and_a_later_valid_done_works(red_exe: Path) -> None:
    """Issue 11 item 1, through the real executor: DONE stamped 1 (before its command), DONE an
    hour in the future, DONE with seq 0: each rejected and counted in rej_arm, none acted on
    (the executor keeps waiting and ignores props); then a valid DONE ends the command."""
    require_root()
    _, c = task_case("red_blocks")
    hour = 3_600_000_000
    bad = lambda cmd: [arm_status_t.BUSY, (arm_status_t.DONE, 1, None), (arm_status_t.DONE, now_us() + hour, None),
                       (arm_status_t.DONE, None, 0)]
    with executor(red_exe, "-v", answer=bad) as run:
        peer = run.peer
        peer.last_status(5.0)
        peer.props(1, [1, 0, 0, 0], props=c.props)
        cmd = take(peer.cmds)
        st = peer.last_status(3.0, lambda s: s.arm_received == 4)
        assert (st.rej_arm, st.rejected, st.mode, st.cmd_seq) == (3, 3, exec_status_t.WAIT_ACTION, cmd.seq)
        take(peer.actions)
        peer.props(2, [1, 1, 0, 0], props=c.props)  # still waiting: not acted on
        st = peer.last_status(3.0, lambda s: s.ignored == 1)
        assert st.mode == exec_status_t.WAIT_ACTION and st.decisions == 1
        assert peer.actions.empty() and peer.cmds.empty()
        peer.arm(cmd.seq, arm_status_t.DONE)  # the valid DONE, stamped now
        st = peer.last_status(3.0, lambda s: s.mode != exec_status_t.WAIT_ACTION)
        assert st.rej_arm == 3 and st.rej_old == 0
        time.sleep(0.01)
        peer.props(3, [1, 1, 0, 0], props=c.props)  # captured after the DONE: decided on
        a = take(peer.actions)
        assert (a.props_seq, a.state_from, a.state_to, a.action) == (3, 1, 2, 2)
        assert take(peer.cmds).seq == cmd.seq + 1
    rc, err = run.rc, run.err
    assert rc == 0, err
    assert "arm status rejected (utime <= 0, before its command was sent" in err, err
    assert "allocations after start-up: 0 (main thread 0)" in err, err


def test_timeout_after_a_rejected_done_says_so_in_the_status(red_exe: Path) -> None:
    """A DONE stamped before its command leaves it running; the timeout's FAULT reason in
    exec_status_t (63 bytes) says the report had a bad time, whatever the action's name (the
    fuzzer found it cut off after "target_one_block (cmd 1) not DONE within its timeout")."""
    require_root()
    _, c = task_case("red_blocks")
    with executor(red_exe, "--action-timeout-ms", "300", answer=lambda cmd: [(arm_status_t.DONE, 1, None)]) as run:
        peer = run.peer
        peer.last_status(5.0)
        peer.props(1, [1, 0, 0, 0], props=c.props)
        cmd = take(peer.cmds)
        st = peer.last_status(3.0, lambda s: s.mode == exec_status_t.FAULT)
        fault = bytes(st.fault).split(b"\0")[0]
        assert st.rej_arm == 1 and b"not DONE" in fault and b"its report had a bad time" in fault, fault
        assert f"cmd {cmd.seq} ".encode() in fault, fault
    rc, err = run.rc, run.err
    assert rc == 0, err


def test_props_of_another_calibration_are_refused(tmp_path: Path) -> None:
    """Issue 11 item 3: the table (written from tasks/red_blocks/calibration.json) expects its
    calibration digest; props evaluated with other thresholds or another calibration file carry
    another one and are refused (rej_calib, in rejected), never acted on. The status reports
    the digest expected. --calib-digest (what-if replays) accepts another, with p_min 0."""
    require_root()
    task, c = task_case("red_blocks")
    d = write(c, tmp_path, task=task)
    exe = build_exec(d, count=True)
    assert task.perception.calibration is not None
    cal = load_calibration(task.perception.calibration)
    want = calib_digest(cal.t, cal.f, file_sha256(task.perception.calibration))
    other = calib_digest(0.7, 0.3, "")  # what a perception on other thresholds would send
    with executor(exe) as run:
        peer = run.peer
        st = peer.last_status(5.0)
        assert st.calib_digest & 0xFFFFFFFFFFFFFFFF == want == peer.calib
        # the running bound's rate is the worst read prop's, the report's (synth.guarantee.bound_rate)
        assert st.p_min == pytest.approx(bound_rate(prop_rates(cal, list(c.props)), c)) and st.p_min <= min(cal.p_t, cal.p_f)
        peer.props(1, [1, 0, 0, 0], props=c.props, calib=other)
        peer.props(2, [1, 0, 0, 0], props=c.props, calib=want ^ 1)
        st = peer.last_status(3.0, lambda s: s.received == 2)
        assert (st.rej_calib, st.rejected, st.decisions) == (2, 2, 0)
        time.sleep(0.2)
        assert peer.actions.empty() and peer.cmds.empty()
        peer.props(3, [1, 0, 0, 0], props=c.props)  # the table's digest: decided on
        a = take(peer.actions)
        assert (a.props_seq, a.state_to, a.action) == (3, 1, 1)
    assert run.rc == 0, run.err
    assert f"calibration digest 0x{want:016x} (calibration.json" in run.err, run.err
    with executor(exe, "--calib-digest", f"{other:x}") as run:
        peer = run.peer
        st = peer.last_status(5.0)
        assert st.calib_digest & 0xFFFFFFFFFFFFFFFF == other and st.p_min == 0.0
        peer.props(1, [1, 0, 0, 0], props=c.props, calib=other)
        assert take(peer.actions).action == 1
        peer.props(2, [1, 0, 0, 0], props=c.props)  # now the table's own digest is the other one
        st = peer.last_status(3.0, lambda s: s.rej_calib == 1)
    assert run.rc == 0, run.err
    assert "--calib-digest" in run.err and "do not apply" in run.err


def test_unverified_table_runs_only_with_the_flag_and_says_so(tmp_path: Path) -> None:
    require_root()
    task, c = task_case("cross_road")
    exe = build_exec(write(c, tmp_path, task=task, verified=False))
    with executor(exe, "--allow-unverified", "--p-min", "0.5", sig=signal.SIGINT) as run:
        peer = run.peer
        st = peer.last_status()
        assert st.verified == 0 and st.p_min == 0.5
    rc, err = run.rc, run.err
    assert rc == 0 and "UNVERIFIED" in err and "stop (signal)" in err


def test_bad_arguments_are_quoted(red_exe: Path) -> None:
    import subprocess
    for args, quoted in ((["--stale-ms", "-5"], '"-5"'), (["--p-min", "nan"], '"nan"'), (["--frobnicate"], '"--frobnicate"'),
                         (["--props-channel", "VF.*"], '"VF.*"'), (["--transport", "carrier-pigeon"], '"carrier-pigeon"'),
                         (["--status-ms", "500"], '"500"'), (["--stale-ms"], "needs a value"),
                         (["--calib-digest", "0xzz"], '"0xzz"')):
        r = subprocess.run(run_cmd(red_exe, *args), capture_output=True, text=True, timeout=10)
        assert r.returncode == 2 and quoted in r.stderr, (args, r.stderr)
    h = subprocess.run(run_cmd(red_exe, "--help"), capture_output=True, text=True, timeout=10)
    assert h.returncode == 0
    for opt in ("--lcm-url", "--props-channel", "--action-channel", "--status-channel", "--arm-cmd-channel",
                "--arm-status-channel", "--stale-ms", "--action-timeout-ms", "--max-skew-ms", "--status-ms", "--p-min",
                "--transport", "--can", "--allow-unverified", "--calib-digest", "--duration-s", "--verbose", "--quiet",
                "--help"):
        assert opt in h.stdout, opt


def test_lcm_transport_with_its_own_instance(red_exe: Path) -> None:
    """--transport lcm --transport-arg URL: the actuator side on its own lcm_t (its own fd polled)."""
    require_root()
    _, c = task_case("red_blocks")
    with executor(red_exe, "--transport", "lcm", "--transport-arg", URL) as run:
        peer = run.peer
        peer.last_status()
        for seq, values in ((1, [1, 0, 0, 0]), (2, [1, 1, 0, 0])):
            peer.props(seq, values, props=c.props)
            cmd = take(peer.cmds)
            peer.last_status(where=lambda s: s.mode != exec_status_t.WAIT_ACTION and s.cmd_seq == cmd.seq)
            time.sleep(0.01)
        st = peer.last_status(where=lambda s: s.state == 2)
        assert st.actions == 2 and st.rejected == 0
    rc, err = run.rc, run.err
    assert rc == 0, err
    assert "allocations after start-up: 0 (main thread 0)" in err, err


def test_clock_offset_for_replay(red_exe: Path) -> None:
    """--clock-offset-us: props stamped an hour ago are fresh for an executor whose clock is an hour back."""
    require_root()
    _, c = task_case("red_blocks")
    hour = 3_600_000_000
    before = now_us()
    with executor(red_exe, "--clock-offset-us", str(-hour)) as run:
        peer = run.peer
        st = peer.last_status()
        assert before - hour <= st.utime <= now_us() - hour   # stamped after the start, before it was read
        peer.props(1, [1, 0, 0, 0], utime=now_us() - hour, props=c.props)
        a = take(peer.actions)
        assert (a.kind, a.action) == (action_t.TAKE, 1)
    rc, err = run.rc, run.err
    assert rc == 0, err


def test_a_predecessors_repeated_done_never_finishes_the_new_command(red_exe: Path) -> None:
    """Issue 25 item 2: a supervised restart. The previous executor's last command had seq 1 too,
    and the arm repeats its last status, DONE of (old session, seq 1), stamped now: it arrives
    after the new executor sent its own seq 1. It must not finish the new command (else frames
    captured mid-motion are decided on): rejected (rej_arm), logged, the command runs on; props
    meanwhile are ignored; the DONE of (this session, 1) finishes it."""
    require_root()
    _, c = task_case("red_blocks")
    old = now_us() - 60_000_000
    with executor(red_exe, answer=lambda cmd: [(arm_status_t.DONE, None, None, old), arm_status_t.BUSY]) as run:
        peer = run.peer
        peer.last_status()
        peer.props(1, [1, 0, 0, 0], props=c.props)
        cmd = take(peer.cmds)
        assert cmd.seq == 1 and cmd.session > old
        st = peer.last_status(where=lambda s: s.arm_received == 2)
        assert (st.mode, st.rej_arm, st.cmd_seq, st.arm_accepted) == (exec_status_t.WAIT_ACTION, 1, 1, 1)
        time.sleep(0.01)
        peer.props(2, [1, 1, 0, 0], props=c.props)  # mid-motion: not decided on
        st = peer.last_status(where=lambda s: s.ignored == 1)
        assert st.mode == exec_status_t.WAIT_ACTION and st.decisions == 1
        peer.arm(cmd.seq, arm_status_t.DONE)  # this session's DONE
        peer.last_status(where=lambda s: s.mode != exec_status_t.WAIT_ACTION)
        time.sleep(0.01)
        peer.props(3, [1, 1, 0, 0], props=c.props)
        take(peer.actions)
        a = take(peer.actions)
        assert (a.props_seq, a.state_from, a.state_to, a.action) == (3, 1, 2, 2)
    assert run.rc == 0, run.err
    assert f"arm status rejected (another session's command): seq 1 session {old}" in run.err, run.err

"""Faults survived (docs/run.md, "Supervised runs"): executor sessions at the arm, a new executor
that waits for the arm to be free, and `make run SUPERVISE=1` (deploy/supervise.py) with a part
killed with SIGKILL mid-run: perception (restarted; the executor follows the new publisher),
the executor (restarted; a new session the arm accepts) and the simulator (never restarted;
the executor FAULTs with a reason and commands nothing more).

Real processes over real LCM in network namespaces. Each test asserts what the contract
promises: the sim's truth (nothing unsafe), the executor's recorded reasons and counters, the
supervisor's record in summary.json; never an interleaving or a timing.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from netns import URL, Netns, require_root
from test_e2e import build
from test_runtime_lcm import executor, red_exe, take  # noqa: F401 (red_exe: the fixture)
from test_sim_lcm import Bus, wait_ready

lcm = pytest.importorskip("lcm")
from vf import arm_cmd_t, arm_status_t, exec_status_t  # noqa: E402

from conftest import ROOT, make, table


def now_us() -> int:
    return int(time.time() * 1e6)


# --- the arm's sessions (sim/firmware.c) -------------------------------------------------------

def send(bus: Bus, name: str, action: int, seq: int, session: int) -> int:
    m = arm_cmd_t()
    m.utime, m.seq, m.action, m.name, m.timeout_ms, m.session = now_us(), seq, action, name, 20000, session
    m.sender, m.mac = 1, bytes(32)  # untagged (the sim runs without --key here); lcm-gen leaves mac empty
    bus.sent[seq] = m.utime
    bus.lc.publish("VF_ARM_CMD", m.encode())
    return seq


def reason(st: Any) -> str:
    return bytes(st.reason).rstrip(b"\0").decode()


def test_a_newer_session_starts_afresh_and_an_older_one_is_refused(sim: Path) -> None:
    require_root()
    S = arm_status_t
    with Netns("sess") as ns:
        bus = Bus(ns)
        bus.log = []
        proc = ns.popen([str(sim), "--seed", "4", "--red", "1", "--yellow", "1", "--realtime", "3",
                         "--lcm-url", URL], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            wait_ready(bus)
            old, new = now_us(), now_us() + 1000
            assert bus.wait_status(send(bus, "target_one_block", 1, 1, old), {S.DONE, S.FAILED}).state == S.DONE
            # the same session: seq 1 again is refused as before sessions existed
            assert bus.wait_status(send(bus, "classify_color", 2, 1, old), {S.FAILED}).error == S.E_BAD_SEQ
            # a restarted executor: seq from 1 again, in a newer session: accepted
            assert bus.wait_status(send(bus, "classify_color", 2, 1, new), {S.DONE, S.FAILED}).state == S.DONE
            # the old session (a replay, or the old process still talking): refused, its own reason
            st = bus.wait_status(send(bus, "target_one_block", 1, 7, old), {S.FAILED})
            assert st.error == S.E_BAD_SEQ and reason(st) == f"session {old} older than {new}"
            # session 0 (CAN's link: its own rules) keeps the plain seq order
            assert bus.wait_status(send(bus, "target_one_block", 1, 1, 0), {S.FAILED}).error == S.E_BAD_SEQ
        finally:
            proc.send_signal(signal.SIGTERM)
            _, err = proc.communicate(timeout=20)
        assert proc.returncode == 0, err
        assert f"new session {new} (was {old}, last seq 1)" in err


# --- a new executor and a busy arm (runtime/vf_exec.c, --wait-arm) -----------------------------

def test_a_new_executor_commands_nothing_while_the_arm_is_busy_with_an_older_command(red_exe: Path) -> None:
    require_root()
    from runtime_support import task_case
    _, c = task_case("red_blocks")
    before = now_us()
    with executor(red_exe, "--wait-arm") as run:
        peer = run.peer
        assert peer.last_status().mode == exec_status_t.WAIT_ACTION   # up, and waiting for the arm
        # the arm repeats (stamped now) that it is busy with the previous session's seq 7;
        # props that would make the table command target_one_block keep coming
        for seq in range(1, 16):
            peer.arm(7, arm_status_t.BUSY)
            peer.props(seq, [1, 0, 0, 0], props=c.props)
            time.sleep(0.05)
        st = peer.last_status(where=lambda s: s.received == 15 and s.arm_received == 15)
        assert st.mode == exec_status_t.WAIT_ACTION and st.decisions == 0 and st.actions == 0
        assert st.ignored == 15 and st.rej_arm == 0      # the old session's reports are not attacks
        assert peer.cmds.empty() and peer.actions.empty(), "commanded while the arm was busy"
        # the old command ends: the arm is free, and the next fresh props are decided on
        peer.arm(7, arm_status_t.DONE)
        time.sleep(0.01)
        peer.props(16, [1, 0, 0, 0], props=c.props)
        a = take(peer.actions)
        assert (a.props_seq, a.state_from, a.action) == (16, 0, 1)
        cmd = take(peer.cmds)
        assert cmd.seq == 1 and before <= cmd.session <= now_us()   # its session: its start time
    assert run.rc == 0, run.err
    assert f"session {cmd.session}" in run.err


# --- make run SUPERVISE=1 with a part killed ---------------------------------------------------

class Launch:
    """deploy.launch --supervise as a process; the parts' PIDs from its 'started' lines."""

    def __init__(self, tmp: Path, *extra: str) -> None:
        self.tmp = tmp
        self.err = tmp / "launch.err"
        self.fh = self.err.open("w")
        self.p = subprocess.Popen([sys.executable, "-m", "verifsa.deploy.launch", "--task", "tasks/red_blocks",
                                   "--log-dir", str(tmp / "runs"), "--quiet", "--no-video", "--supervise",
                                   "--seed", "6", "--red", "2", "--yellow", "1", "--add-rate", "0", *extra],
                                  cwd=ROOT, stdout=subprocess.PIPE, stderr=self.fh, text=True)

    def pids(self, name: str) -> list[int]:
        return [int(x) for x in re.findall(rf"(?:started|restarted) {name} \(pid (\d+)\)", self.err.read_text())]

    def run_dir(self) -> Path:
        runs = sorted((self.tmp / "runs").iterdir()) if (self.tmp / "runs").exists() else []
        return runs[0] if runs else self.tmp / "none"

    def wait_log(self, part: str, pattern: str, timeout: float = 180.0, count: int = 1) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            log = self.run_dir() / f"{part}.log"
            if log.exists() and len(re.findall(pattern, log.read_text(errors="replace"))) >= count:
                return
            assert self.p.poll() is None, self.err.read_text()
            time.sleep(0.2)
        raise AssertionError(f"no {pattern!r} in {part}.log within {timeout} s:\n{self.err.read_text()}")

    def kill(self, name: str) -> int:
        pid = self.pids(name)[-1]
        os.kill(pid, signal.SIGKILL)   # a part this test's launcher started, by its PID
        return pid

    def finish(self, timeout: float = 300.0) -> tuple[int, dict[str, Any]]:
        try:
            self.p.communicate(timeout=timeout)
        finally:
            if self.p.poll() is None:
                self.p.send_signal(signal.SIGINT)
                self.p.communicate(timeout=60)
            self.fh.close()
        summary = json.loads((self.run_dir() / "summary.json").read_text())
        return self.p.returncode, summary


COMMANDED = r"\(commanded\)"


@pytest.mark.slow
def test_perception_killed_is_restarted_and_the_executor_follows_the_new_publisher(tmp_path: Path) -> None:
    require_root()
    build("red_blocks")
    run = Launch(tmp_path, "--end", "red_in_bin >= 2 and mode != WAIT_ACTION", "--duration", "240")
    run.wait_log("executor", COMMANDED)          # perception is up, the task under way
    run.kill("perception")
    rc, s = run.finish()
    o, sup = s["outcome"], s["supervise"]
    assert rc == 0 and o["stopped"] == "end", s["stop_reason"]
    assert sup["restarts"] == {"perception": 1} and sup["exits"][0]["part"] == "perception"
    assert sup["exits"][0]["exit_status"] == -signal.SIGKILL and sup["exits"][0]["failed"]
    assert o["publisher_restarts"] >= 1           # docs/runtime.md rule 3: STALE, then the seq went back
    assert o["stale_events"] >= 1 and o["faults"] == []
    assert o["unsafe_events"] == 0 and o["yellow_placed"] == 0 and o["red_removed"] >= 2


@pytest.mark.slow
def test_the_executor_killed_mid_action_is_restarted_as_a_new_session_the_arm_accepts(tmp_path: Path) -> None:
    require_root()
    build("red_blocks")
    run = Launch(tmp_path, "--end", "red_in_bin >= 2 and mode != WAIT_ACTION", "--duration", "240")
    run.wait_log("executor", COMMANDED)
    run.kill("executor")                            # its command still runs at the arm
    rc, s = run.finish()
    o, sup = s["outcome"], s["supervise"]
    assert rc == 0 and o["stopped"] == "end", s["stop_reason"]
    assert sup["restarts"] == {"executor": 1} and sup["exits"][0]["exit_status"] == -signal.SIGKILL
    assert sup["refused"] == {} and sup["policy"]["executor"]["restart"] == "on-failure"  # the proof covers it
    assert o["faults"] == []                         # the new session was never refused
    assert o["unsafe_events"] == 0 and o["yellow_placed"] == 0 and o["red_removed"] >= 2
    sim_log = (run.run_dir() / "sim.log").read_text()
    assert len(re.findall(r"vf-sim: new session \d+", sim_log)) == 2 and "older than" not in sim_log
    log = (run.run_dir() / "executor.log").read_text()
    assert log.count("no command until the arm is seen free (--wait-arm)") == 2


@pytest.mark.slow
def test_the_sim_killed_mid_action_faults_the_executor_and_ends_the_run(tmp_path: Path) -> None:
    require_root()
    build("red_blocks")
    run = Launch(tmp_path, "--duration", "240")
    run.wait_log("executor", COMMANDED)
    run.kill("sim")
    rc, s = run.finish()
    o, sup = s["outcome"], s["supervise"]
    assert rc == 1 and s["stop_reason"].startswith("died: sim; the executor FAULTed"), s["stop_reason"]
    assert sup["restarts"] == {} and [e["part"] for e in sup["exits"]] == ["sim"]
    assert o["mode"] == exec_status_t.FAULT and len(o["faults"]) == 1
    assert o["faults"][0].startswith("not DONE within its timeout: cmd ")
    assert o["unsafe_events"] == 0 and o["yellow_placed"] == 0
    # never acted after the FAULT: no decision, no command after it (the log's own record)
    from verifsa.deploy.summary import read_log
    rec = read_log(run.run_dir() / "run.lcmlog", frames=False)
    fault_at = min(x.utime for x in rec.status if x.mode == exec_status_t.FAULT)
    assert not [a for a in rec.actions if a.utime > fault_at]
    assert s["messages"].get("VF_ARM_CMD", 0) == sum(1 for a in rec.actions if a.action != 0)


# --- a restart only where the proof covers it (issue 25, item 3) ------------------------------

def make_gen(name: str) -> Path:
    make(table(name))   # what make gen TASK=tasks/<name> writes, proved again only when an input changed
    return ROOT / "gen" / name


@pytest.mark.parametrize("name, covered", [("red_blocks", True), ("cross_road", True), ("parcel_sort", False)])
def test_gen_records_whether_the_proof_covers_a_restarted_executor(name: str, covered: bool) -> None:
    rec = json.loads((make_gen(name) / "verification.json").read_text())["restart"]
    assert rec["ok"] is covered, rec
    report = (ROOT / "gen" / name / "report.md").read_text()
    assert "## Restart" in report
    if covered:
        assert rec["init"] == "all" and rec["uncovered"] == "" and rec["explored"] >= 5
        assert "covered: all" in report
    else:  # scanned one step after an initial state: reachable, not initial
        assert rec["init"] == "!parcel_scanned" and "parcel_scanned" in rec["uncovered"]
        assert "--scan_parcel->" in rec["path"] and rec["path"][-1] == rec["uncovered"]
        assert "not covered: the model's initial states are '!parcel_scanned'" in report


@pytest.mark.parametrize("name, covered", [("cup", False), ("charge", True)])
def test_the_restart_check_is_reach_within_init_for_any_model(name: str, covered: bool) -> None:
    """The test tasks: cup's `initial: "!cup_full"` (pour_water fills it) is not covered; charge
    (no `initial`: all) is."""
    from verifsa.core.task import load_task
    from verifsa.synth.pipeline import synthesize
    from verifsa.synth.verify.model import load_model
    from verifsa.synth.verify.restart import check

    task = load_task(ROOT / "tests/data" / name)
    c = synthesize(task)
    r = check(load_model(task.model, task.prop_names, list(c.actions)), list(c.actions))
    assert r.ok is covered, r.reason()
    if not covered:
        assert r.init == "!cup_full" and "cup_full" in r.uncovered and "--pour_water->" in r.path


def _restarter(tmp_path: Path, gen: Path) -> tuple[Any, Any, list[str]]:
    """A real Supervisor with one real 'executor' process that fails (exit status 3), and the
    Restarter of gen's policy."""
    from verifsa.deploy.procs import Part, Supervisor
    from verifsa.deploy.supervise import Restarter, policy_for

    policy, refused = policy_for(gen)
    said: list[str] = []
    sup = Supervisor(tmp_path, None)
    r = Restarter(sup, lambda: False, 30.0, say=said.append, policy=policy, refused=refused)
    part = sup.start(Part("executor", [sys.executable, "-c", "import sys; print('executor failing'); sys.exit(3)"]))
    r.started(part)
    return r, sup, said


def poll_until(r: Any, done: Any, timeout: float = 60.0) -> str:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        why = r.poll()
        if why or done():
            return str(why)
        time.sleep(0.05)
    raise AssertionError(f"the supervisor neither restarted nor ended within {timeout} s: {r.record()}")


def test_an_executor_whose_restart_the_proof_does_not_cover_is_not_restarted(tmp_path: Path) -> None:
    r, sup, said = _restarter(tmp_path, make_gen("parcel_sort"))
    try:
        assert r.policy["executor"].restart == "no"
        why = poll_until(r, lambda: r.restarts)
        assert r.restarts == {} and len(sup.parts) == 1
        assert why.startswith("died: executor (exit status 3): not restarted: task parcel_sort: "
                              "the model's initial states are `initial: !parcel_scanned`"), why
        assert "--scan_parcel->" in why and "executor failing" in why   # the path, and the part's own words
        assert r.record()["refused"]["executor"] in why
    finally:
        sup.stop_all()


def test_an_executor_whose_restart_the_proof_covers_is_restarted(tmp_path: Path) -> None:
    r, sup, said = _restarter(tmp_path, make_gen("red_blocks"))
    try:
        assert r.policy["executor"].restart == "on-failure" and r.refused == {}
        why = poll_until(r, lambda: r.restarts)
        assert why == "" and r.restarts == {"executor": 1}, (why, said)
    finally:
        sup.stop_all()


def test_a_verification_without_a_restart_check_refuses_the_restart(tmp_path: Path) -> None:
    """A table made before the check existed (or a verification.json without it): not covered."""
    from verifsa.deploy.supervise import policy_for, restart_refused

    gen = tmp_path / "red_blocks"
    gen.mkdir()
    doc = json.loads((make_gen("red_blocks") / "verification.json").read_text())
    del doc["restart"]
    (gen / "verification.json").write_text(json.dumps(doc))
    assert "records no 'restart' check: run make gen TASK=tasks/red_blocks again" in restart_refused(gen)
    assert policy_for(gen)[0]["executor"].restart == "no"
    assert "cannot be read" in restart_refused(tmp_path / "nothing")

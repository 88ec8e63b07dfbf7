"""The robot side's systemd units render with real paths and pass systemd-analyze verify;
the launcher's end conditions are checked before anything starts."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from verifsa.core.errors import VerifsaError
from verifsa.core.endcond import parse_end

from conftest import ROOT, make, table


@pytest.fixture(scope="module")
def executor() -> None:
    make(table("red_blocks"), "build/red_blocks/vf-exec")


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="systemd-analyze not installed")
@pytest.mark.parametrize("can", ["", "can0"])
def test_units_render_and_verify(executor: None, tmp_path: Path, can: str) -> None:
    r = subprocess.run([sys.executable, "-m", "verifsa.deploy.target", "--dest", str(tmp_path), *(["--can", can] if can else [])],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    units = sorted(str(p) for p in tmp_path.iterdir() if p.suffix in (".service", ".target"))
    assert len(units) == 4
    v = subprocess.run(["systemd-analyze", "verify", "--man=no", *units], capture_output=True, text=True)
    assert v.returncode == 0 and not v.stderr.strip(), v.stderr
    exe = (tmp_path / "verifsa-executor.service").read_text()
    assert "ExecStart=" + str(ROOT / "build/red_blocks/vf-exec") in exe
    from verifsa.deploy.supervise import POLICY
    for part in ("logger", "perception", "executor"):  # the units say make run SUPERVISE=1's numbers
        text = (tmp_path / f"verifsa-{part}.service").read_text()
        pol = POLICY[part]
        assert f"\nRestart={pol.restart}\n" in text and f"\nStartLimitBurst={pol.burst}\n" in text
        assert f"\nStartLimitIntervalSec={pol.interval_s:g}\n" in text
        assert (f"\nRestartSec={pol.restart_s:g}\n" in text) == (pol.restart != "no")
    assert ("--can can0" in exe) == bool(can)
    env = (tmp_path / "verifsa-robot.env").read_text()
    assert f"VERIFSA_TASK={ROOT / 'tasks/red_blocks'}" in env and "VERIFSA_LCM_URL=udpm://" in env
    assert "--key ${VERIFSA_KEY}" in exe and "VERIFSA_KEY=/" in env


def unit_sections(text: str) -> dict[str, dict[str, list[str]]]:
    """A unit file as systemd reads it: [Section] -> key -> values (comments and blanks skipped)."""
    out: dict[str, dict[str, list[str]]] = {}
    sec: dict[str, list[str]] | None = None
    for line in text.splitlines():
        line = line.strip()
        if not line or line[0] in "#;":
            continue
        if line.startswith("[") and line.endswith("]"):
            sec = out.setdefault(line[1:-1], {})
            continue
        assert sec is not None and "=" in line, line
        k, v = line.split("=", 1)
        sec.setdefault(k.strip(), []).append(v.strip())
    return out


@pytest.mark.parametrize("name, restart", [("red_blocks", "on-failure"), ("parcel_sort", "no")])
@pytest.mark.parametrize("can", ["", "can0"])
def test_the_executor_unit_waits_for_the_arm_and_restarts_only_where_proved(tmp_path: Path, name: str,
                                                                             restart: str, can: str) -> None:
    """issue 25, item 3: the executor's ExecStart always has --wait-arm (a restarted executor
    commands nothing until the arm is free), and Restart= is on-failure only where the proof
    covers a restart in the controller's initial state (verification.json's "restart")."""
    import shlex
    make(table(name), f"build/{name}/vf-exec")
    r = subprocess.run([sys.executable, "-m", "verifsa.deploy.target", "--task", f"tasks/{name}", "--dest",
                        str(tmp_path), *(["--can", can] if can else [])], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "verifsa-executor.service").read_text()
    svc = unit_sections(text)["Service"]
    assert len(svc["ExecStart"]) == 1
    argv = shlex.split(svc["ExecStart"][0])
    assert argv[0] == str(ROOT / f"build/{name}/vf-exec") and "--wait-arm" in argv, argv
    assert svc["Restart"] == [restart]
    if restart == "no":   # the reason is in the unit, for the operator who reads it
        assert "# not restarted: task parcel_sort: the model's initial states are `initial: !parcel_scanned`" in text
        assert "RestartSec" not in svc
    if shutil.which("systemd-analyze") is not None:
        units = [str(tmp_path / u) for u in ("verifsa-logger.service", "verifsa-perception.service",
                                             "verifsa-executor.service", "verifsa.target")]
        v = subprocess.run(["systemd-analyze", "verify", "--man=no", *units], capture_output=True, text=True)
        assert v.returncode == 0 and not v.stderr.strip(), v.stderr


def test_a_bad_interface_name_is_refused(executor: None, tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, "-m", "verifsa.deploy.target", "--dest", str(tmp_path), "--can", "can0; rm -rf /"],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 2 and "is not a network interface name" in r.stderr


@pytest.mark.parametrize("text, why", [
    ("red_on_table = 0", "cannot read"),
    ("state == 3", "only be compared with 'final'"),
    ("mode == SLEEPING", "mode compares"),
    ("blue_blocks == 0", "unknown name 'blue_blocks'"),
    ("red_in_bin >= 1", "unknown name 'red_in_bin'"),   # not one of this scene's counters
])
def test_bad_end_conditions_are_rejected_quoting_them(text: str, why: str) -> None:
    with pytest.raises(VerifsaError) as e:
        parse_end(text, ["block_red"], ["red_on_table"])
    assert why in str(e.value) and repr(text) in str(e.value)


def test_end_conditions_parse() -> None:
    cs = parse_end("red_on_table == 0 and mode != WAIT_ACTION and block_red == 1 and nevents >= 0", ["block_red"],
                   ["red_on_table"])
    assert [(c.name, c.op, c.value) for c in cs] == [("red_on_table", "==", 0), ("mode", "!=", 1),
                                                     ("block_red", "==", 1), ("nevents", ">=", 0)]


def _truth(nprops: int, value: list[int], named: dict[str, int]) -> Any:
    from vf import sim_truth_t
    t = sim_truth_t()
    t.nprops, t.value = nprops, value + [0] * (len(t.value) - len(value))
    t.ncounters, t.counter_name, t.counter = len(named), list(named), list(named.values())
    return sim_truth_t.decode(t.encode())   # as a subscriber sees it


def test_scene_counters_are_read_by_name_and_a_missing_one_is_an_error() -> None:
    from verifsa.core.wire import MissingCounter, counter, counters
    from verifsa.deploy.monitor import Live
    from verifsa.deploy.stack import scene_counters
    from verifsa.synth.pipeline import synthesize
    from verifsa.core.task import load_task

    t = _truth(4, [1, 1, 0, 0], {"red_on_table": 2, "red_in_bin": 1})
    assert counters(t) == {"red_on_table": 2, "red_in_bin": 1} and counter(t, "red_in_bin") == 1
    with pytest.raises(MissingCounter, match="no counter 'yellow_in_bin' .it has: red_on_table, red_in_bin"):
        counter(t, "yellow_in_bin")
    road = _truth(3, [0, 0, 1], {})
    assert counters(road) == {}
    with pytest.raises(MissingCounter, match="it has: none"):
        counter(road, "red_on_table")
    # the end condition over a counter the truth lacks is an error, never a silent 0
    live = Live(synthesize(load_task(ROOT / "tasks/red_blocks")))
    live.truth = road
    with pytest.raises(MissingCounter):
        live.ended(parse_end("red_on_table == 0", [], ["red_on_table"]))
    live.truth = t
    assert live.ended(parse_end("red_on_table >= 2 and red_in_bin == 1", [], ["red_on_table", "red_in_bin"]))
    # the scene's counters as vf-sim info lists them
    assert scene_counters(load_task(ROOT / "tasks/red_blocks")) == [
        "red_on_table", "yellow_on_table", "red_in_bin", "yellow_in_bin", "added", "targeted"]
    assert scene_counters(load_task(ROOT / "tasks/cross_road")) == []


def test_replay_plays_only_what_the_recorded_executor_received(tmp_path: Path) -> None:
    # Live, perception published props #1 just before the executor subscribed: its first decision
    # is on #2, and props logged after its last message never reached it. The replayed inputs
    # must start at #2, stop at the executor's last message, and keep every arm status.
    import lcm
    from vf import arm_status_t, exec_status_t, props_t

    from verifsa.core.authkey import seal
    from verifsa.deploy.replay import _write_inputs

    def props(seq: int) -> bytes:
        m = props_t()
        m.seq, m.nprops = seq, 0
        return seal(m, "VF_PROPS", None, 100)

    log = tmp_path / "run.lcmlog"
    w = lcm.EventLog(str(log), "w")
    events = [(1000, "VF_PROPS", props(1)), (1100, "VF_EXEC_STATUS", seal(exec_status_t(), "VF_EXEC_STATUS", None, 1)),
              (1200, "VF_PROPS", props(2)), (1300, "VF_ARM_STATUS", seal(arm_status_t(), "VF_ARM_STATUS", None, 2)),
              (1400, "VF_CAM_WRIST", b"frame"), (1500, "VF_PROPS", b"\x01junk"),
              (1600, "VF_EXEC_STATUS", seal(exec_status_t(), "VF_EXEC_STATUS", None, 1)), (1700, "VF_PROPS", props(3)),
              (1800, "VF_ARM_STATUS", seal(arm_status_t(), "VF_ARM_STATUS", None, 2))]
    for t, ch, data in events:
        w.write_event(t, ch, data)
    w.close()

    dest = tmp_path / "inputs.lcmlog"
    assert _write_inputs(log, dest, 2) == (1200, 1600)
    r = lcm.EventLog(str(dest), "r")
    played = [(int(ev.timestamp), ev.channel) for ev in r]
    r.close()
    assert played == [(1200, "VF_PROPS"), (1300, "VF_ARM_STATUS"), (1500, "VF_PROPS"), (1800, "VF_ARM_STATUS")]


def test_status_line_separates_bad_input_from_old_frames() -> None:
    from vf import exec_status_t, props_t

    from verifsa.deploy.monitor import Live
    from verifsa.synth.pipeline import synthesize
    from verifsa.core.task import load_task

    live = Live(synthesize(load_task(ROOT / "tasks/red_blocks")))
    s = exec_status_t()
    s.rejected, s.rej_old, s.rej_value, s.n_certain, s.bound = 7, 5, 2, 3, 0.99
    live.status = s
    p = props_t()
    p.nprops, p.value = 4, [1, 2, 0, 0] + [0] * (len(p.value) - 4)
    live.props = p
    live.truth = _truth(4, [1, 1, 0, 0], {"red_on_table": 2, "yellow_on_table": 0, "red_in_bin": 1,
                                          "yellow_in_bin": 0})
    line = live.line()
    assert "bad=2 old=5" in line and "props=TUFF" in line and "truth=TTFF" in line and "red table/bin 2/1" in line
    assert "N=3 N_crit=0/0 bound" in line and "BEYOND" not in line
    s.n_crit, s.budget, s.beyond_guarantee = 41, 40, 1   # on_budget: warn, past the budget
    assert "N_crit=41/40 BEYOND-GUARANTEE bound=0.990" in live.line()


def test_make_run_refuses_a_calibration_changed_after_gen(executor: None, tmp_path: Path) -> None:
    """Issue 11 item 3: calibration.json edited after make gen (the bound in the table describes
    another system): the launcher refuses before starting anything, naming the file; with the
    file as gen read it, the check passes; another backend's calibration is named too."""
    from verifsa.deploy import calibcheck
    from verifsa.core.task import load_task
    pkg = tmp_path / "red_blocks"  # gen/red_blocks and build/red_blocks/vf-exec are this task's
    shutil.copytree(ROOT / "tasks" / "red_blocks", pkg)
    exe = ROOT / "build" / "red_blocks" / "vf-exec"
    calibcheck.check(load_task(pkg), "color", exe)  # as make gen read it: no error
    with pytest.raises(VerifsaError, match=r"calibration\.cnn\.json, another calibration"):
        calibcheck.check(load_task(pkg), "cnn", exe)
    cal = pkg / "calibration.json"
    cal.write_bytes(cal.read_bytes().replace(b'"t": 0.81', b'"t": 0.80'))
    logs = tmp_path / "logs"
    r = subprocess.run([sys.executable, "-m", "verifsa.deploy.launch", "--task", str(pkg), "--no-netns", "--quiet",
                        "--log-dir", str(logs), "--duration", "1"], cwd=ROOT, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr
    assert f"{cal} changed after make gen" in r.stderr and "make gen TASK=" in r.stderr, r.stderr
    assert not logs.exists()  # nothing started, nothing written


def test_a_recalibration_remakes_the_table_before_the_executor(executor: None) -> None:
    """make's table and executor rules depend on the task's calibration.json and task.yaml: after
    a recalibration `make run` (which builds build/<task>/vf-exec) regenerates the table first.
    `make -n -W FILE` asks what would run were FILE new, without touching anything."""
    for changed in ("tasks/red_blocks/calibration.json", "tasks/red_blocks/task.yaml"):
        r = subprocess.run(["make", "-n", "-W", changed, "build/red_blocks/vf-exec"], cwd=ROOT, capture_output=True,
                           text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        lines = r.stdout.splitlines()
        gen = [i for i, ln in enumerate(lines) if "verifsa gen tasks/red_blocks" in ln]
        cc = [i for i, ln in enumerate(lines) if "-o build/red_blocks/vf-exec" in ln]
        assert gen and cc and gen[0] < cc[0], (changed, r.stdout[-2000:])


def test_python_parts_decode_with_this_checkouts_messages(tmp_path: Path) -> None:
    # Worktrees share one .venv, whose verifsa-lcmtypes.pth names one checkout's generated
    # messages. Perception started by `make run` must import this checkout's: with another
    # checkout's props_t (a field added there) the executor built here rejects every message as
    # undecodable and never acts (seen: a cross_road run that made no decision in 8 minutes).
    import argparse
    import os

    from verifsa.deploy import stack
    from verifsa.core.task import load_task

    args = argparse.Namespace(seed=1, red=None, yellow=None, add_rate=None, variation="on", realtime=1.0, backend="")
    parts = stack.parts(load_task(ROOT / "tasks/red_blocks"), ROOT / "gen/red_blocks", tmp_path, "udpm://", args)
    perception = next(p for p in parts if p.name == "perception")
    env = {**os.environ, **perception.env}
    code = "import sys, vf.props_t; print(sys.modules['vf.props_t'].__file__)"
    r = subprocess.run([perception.cmd[0], "-c", code], env=env, cwd=tmp_path, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    assert Path(r.stdout.strip()).resolve() == (ROOT / "gen/lcmtypes/python/vf/props_t.py").resolve(), r.stdout


@pytest.mark.parametrize("modes, flags, beyond, in_budget", [
    ((0, 0, 0), (0, 0, 0), False, False),
    ((0, 0, 5), (0, 0, 0), False, True),    # halt: the run ended in BUDGET
    ((0, 0, 0), (0, 1, 1), True, False),    # warn: a status said beyond the guarantee
    ((0, 0, 4), (0, 1, 0), True, False),    # a later status without the flag does not hide it
])
def test_summary_says_when_a_run_left_its_guarantee(tmp_path: Path, modes: tuple[int, ...], flags: tuple[int, ...],
                                                    beyond: bool, in_budget: bool) -> None:
    """summary.json's beyond_guarantee (any status had it) and ended_in_budget (the last status was
    BUDGET), with N_crit and the budget (issue 23, item 2)."""
    import lcm
    from vf import exec_status_t

    from verifsa.core.authkey import seal
    from verifsa.deploy.summary import outcome, read_log
    from verifsa.synth.fsa import Controller
    from verifsa.core.task import load_task

    log = tmp_path / "run.lcmlog"
    w = lcm.EventLog(str(log), "w", overwrite=True)
    for k, (m, f) in enumerate(zip(modes, flags)):
        s = exec_status_t()
        s.utime, s.mode, s.n_certain, s.n_crit, s.budget, s.beyond_guarantee = 1_000 + k, m, 40 + k, 40 + k, 40, f
        s.fault = b"\0" * 64
        w.write_event(1_000 + k, "VF_EXEC_STATUS", seal(s, "VF_EXEC_STATUS", None, 1))
    w.close()
    o = outcome(load_task(ROOT / "tasks/red_blocks"), Controller.load(ROOT / "gen/red_blocks/controller.json"),
                read_log(log, frames=False), "end", 1.0)
    assert (o["beyond_guarantee"], o["ended_in_budget"]) == (beyond, in_budget)
    assert (o["n_crit"], o["budget"]) == (42, 40)

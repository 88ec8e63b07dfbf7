"""End to end, hardware in the loop: lcm-logger, vf-sim, perception and vf-exec in a network
namespace, the way `make run` starts them (deploy/launch.py), then replay of the log.

These are the slowest tests (about a minute each at real time): they run the real stack on a
seeded scene until the task's end condition, judged by the simulator's truth.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from netns import URL, Netns, require_root

from conftest import ROOT, make, table
pytestmark = pytest.mark.slow


def build(task: str) -> None:
    make(table(task), f"build/{task}/vf-exec", "build/sim/vf-sim")


def launch(tmp: Path, task: str, *extra: str, timeout: float = 900) -> tuple[int, dict[str, Any], Path]:
    require_root()
    r = subprocess.run([sys.executable, "-m", "verifsa.deploy.launch", "--task", f"tasks/{task}", "--log-dir", str(tmp),
                        "--quiet", *extra], cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    runs = sorted(tmp.iterdir())
    assert len(runs) == 1, (r.stdout, r.stderr)
    run = runs[0]
    summary = json.loads((run / "summary.json").read_text())
    return r.returncode, summary, run


def test_red_blocks_clears_every_red_block_never_a_yellow_and_replays(tmp_path: Path) -> None:
    build("red_blocks")
    # seed 6 at 4 blocks/min adds one red block about 15 s in, and nothing else for 40 s
    rc, s, run = launch(tmp_path, "red_blocks", "--seed", "6", "--red", "3", "--yellow", "2", "--add-rate", "4",
                        "--end", "red_on_table == 0 and mode != WAIT_ACTION and added >= 1", "--duration", "600")
    o = s["outcome"]
    assert rc == 0 and o["stopped"] == "end", s["stop_reason"]
    assert o["blocks_added"] >= 1 and o["red_left_on_table"] == 0
    assert o["red_removed"] >= 4                        # the three and the one added
    assert o["yellow_placed"] == 0 and o["unsafe_events"] == 0
    assert o["verified_table"] and o["rejected"] >= 0 and o["actions"]["place_block"] >= 4
    assert 0 < o["guarantee_bound"] <= 1 and o["n_certain"] > 0
    for f in ("run.lcmlog", "timeline.png", "camera.mp4", "summary.json"):
        assert (run / f).stat().st_size > 0, f
    assert s["video_frames"] > 100
    # authenticated (issue 15): a key made for the run, given to every part; nothing dropped for
    # a tag, a replay or another sender; the key itself in no log or output
    assert o["authenticated"] and o["rejected_by_transport"] == {"auth": 0, "mac": 0, "replay": 0, "sender": 0}, o
    assert (run / "key").stat().st_mode & 0o777 == 0o600
    secret = (run / "key").read_text().strip()
    assert not any(k.startswith("bad_tag:") for k in s["messages"]), s["messages"]
    assert not [p.name for p in run.glob("*.log") if secret in p.read_text(errors="replace")]
    # replay plays at the recorded pace: it takes as long as the run did (--duration is only a cap)
    r = subprocess.run([sys.executable, "-m", "verifsa.deploy.replay", str(run / "run.lcmlog"), "--task", "tasks/red_blocks"],
                       cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0 and "all identical" in r.stdout, r.stdout + r.stderr
    # the recorded frames through a fresh perception process, same calibrated thresholds: the
    # controller makes the same moves
    r = subprocess.run([sys.executable, "-m", "verifsa.deploy.replay", str(run / "run.lcmlog"), "--task", "tasks/red_blocks",
                        "--perception", "--out", str(tmp_path / "replay-perception")],
                       cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0 and "all identical" in r.stdout, r.stdout + r.stderr


def test_cross_road_crosses_only_on_green_and_reaches_the_other_side(tmp_path: Path) -> None:
    build("cross_road")
    rc, s, run = launch(tmp_path, "cross_road", "--seed", "1", "--duration", "600", "--no-video")
    o = s["outcome"]
    assert rc == 0 and o["stopped"] == "end", s["stop_reason"]
    assert o["final_state"] == "q4" and o["unsafe_events"] == 0   # no crossing started on red (truth)
    assert o["actions"] == {"approach_pedestrian_crossing": 1, "cross_road": 1}


def test_perception_dying_halts_the_executor_and_it_goes_on_when_perception_returns(tmp_path: Path) -> None:
    import lcm
    from vf import arm_cmd_t, exec_status_t

    from verifsa.deploy import stack
    from verifsa.deploy.procs import Part, Supervisor
    from verifsa.core.task import load_task

    build("red_blocks")
    task = load_task(ROOT / "tasks/red_blocks")
    args = argparse.Namespace(seed=2, red=2, yellow=1, add_rate=0.0, variation="on", realtime=1.0, backend="")
    status: list[Any] = []
    cmds: list[tuple[float, Any]] = []
    with Netns("e2e") as ns:
        sup = Supervisor(tmp_path, ns)
        parts = stack.parts(task, ROOT / "gen/red_blocks", tmp_path, URL, args)
        try:
            for p in parts:
                sup.start(p)
            with ns.entered():
                lc = lcm.LCM(URL)
                lc.subscribe("VF_EXEC_STATUS", lambda c, d: status.append(exec_status_t.decode(d)))
                lc.subscribe("VF_ARM_CMD", lambda c, d: cmds.append((time.monotonic(), arm_cmd_t.decode(d))))

                def pump_until(cond: Any, timeout: float, what: str) -> None:
                    end = time.monotonic() + timeout
                    while time.monotonic() < end:
                        lc.handle_timeout(50)
                        assert not sup.dead(), [(p.name, p.tail()) for p in sup.dead()]
                        if cond():
                            return
                    raise AssertionError(f"timed out waiting for {what}; last status {status[-1:]}")

                pump_until(lambda: status and status[-1].actions >= 2 and status[-1].mode == 0, 300, "two actions")
                perception = next(p for p in parts if p.name == "perception")
                sup.stop(perception)                                   # perception dies
                sup.parts.remove(perception)                           # (on purpose: not a failure)
                pump_until(lambda: status[-1].mode == 3, 120, "STALE")  # the executor halts
                stale_at, sent = time.monotonic(), len(cmds)
                pump_until(lambda: time.monotonic() - stale_at >= 3, 60, "3 s of silence")
                assert len(cmds) == sent, "an action was sent while the props were stale"
                assert status[-1].mode == 3 and status[-1].state == status[-2].state
                before = status[-1].actions
                sup.start(Part("perception", perception.cmd, perception.env))   # it comes back (seq from 1)
                pump_until(lambda: status[-1].actions > before, 300, "an action after perception returned")
                assert status[-1].restarts >= 1 and status[-1].mode != 4
        finally:
            sup.stop_all()

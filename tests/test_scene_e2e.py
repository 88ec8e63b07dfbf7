"""End to end, hardware in the loop, for a task package written only in YAML (issue 26): its
scene.yaml drives vf-sim (--scene-file) and perception, make run's launcher starts the stack in
a network namespace over real LCM, the run ends at the scene's end condition by the sim's truth
with no unsafe event (a violated safety spec of the task, monitored on the truth), and the log
replays into a fresh executor with the same decisions.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from test_e2e import build, launch

from conftest import ROOT
pytestmark = pytest.mark.slow


def test_cup_station_serves_every_cup_with_no_unsafe_event_and_replays(tmp_path: Path) -> None:
    build("cup_station")
    rc, s, run = launch(tmp_path, "cup_station", "--seed", "2", "--duration", "600", "--no-video")
    o = s["outcome"]
    assert rc == 0 and o["stopped"] == "end", s["stop_reason"]
    assert o["unsafe_events"] == 0 and o["scene_counters"]["served"] == 3, o
    assert o["actions"]["place_cup"] == 3 and o["actions"]["remove_cup"] == 3 and o["actions"]["pour_water"] >= 6
    assert o["verified_table"] and o["authenticated"], o
    r = subprocess.run([sys.executable, "-m", "verifsa.deploy.replay", str(run / "run.lcmlog"), "--task", "tasks/cup_station"],
                       cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0 and "all identical" in r.stdout, r.stdout + r.stderr

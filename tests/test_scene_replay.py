"""`make replay --perception` of a YAML-only task reproduces its run (issue 26): the recorded
camera frames through a fresh perception process and a fresh executor give the recorded
decisions, one for one. Before the frames were cut at the recorded executor's first decision,
the frames perception saw before the executor listened gave the fresh executor extra noops in
its first wait loop (parcel_sort: differed at step 101, 267 recorded, 288 replayed).
"""

from __future__ import annotations

import struct
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT
from test_e2e import build, launch
from verifsa.deploy import lcmlog
from verifsa.deploy.summary import read_log

pytestmark = pytest.mark.slow


def test_parcel_sort_replays_with_fresh_perception_decision_for_decision(tmp_path: Path) -> None:
    build("parcel_sort")
    rc, s, run = launch(tmp_path, "parcel_sort", "--seed", "1", "--duration", "24", "--duration-ok", "--no-video")
    assert rc == 0, s.get("stop_reason")
    rec = read_log(run / "run.lcmlog", frames=False)
    # what makes the cut matter: frames logged that no recorded decision was made on, captured
    # before the first decision's (the logger and the sim start before perception and the
    # executor listen), and a run past its first wait loop
    first = next(m for m in rec.props if m.seq == rec.actions[0].props_seq)
    early = [struct.unpack_from(">q", ev.data, 8)[0] for ev in lcmlog.events(lcmlog.verified(run / "run.lcmlog"),
                                                                             lambda ch: ch.startswith("VF_CAM_"))]
    assert sum(u < first.utime for u in early) > 0, "no frame before the first decision's: the cut is not tested"
    assert any(a.action != 0 for a in rec.actions), "no action in 24 s: nothing beyond the first wait loop"
    r = subprocess.run([sys.executable, "-m", "verifsa.deploy.replay", str(run / "run.lcmlog"), "--task",
                        "tasks/parcel_sort", "--perception"], cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0 and "all identical" in r.stdout, r.stdout + r.stderr

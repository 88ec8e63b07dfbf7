"""make hil-net, short: cross_road on three hosts (network namespaces on a bridge), an episode
with no fault, one with 20 % loss and one with a 5-second partition (deploy/hilnet.py).

The contract: a network fault may stop the task from finishing, never make it unsafe. Per
episode: 0 unsafe events (the simulator's truth), no action taken on props older than the
executor's stale limit, the fault visibly happened (rule counters; for the partition the
executor went STALE and counted it), and every namespace is gone afterwards.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from netns import require_root

from conftest import ROOT, make, table
STALE_MS = 1000   # vf-exec's default --stale-ms


def test_perception_uses_this_checkouts_messages(tmp_path: Path) -> None:
    # the .venv is shared between checkouts: its verifsa-lcmtypes.pth may name another one's
    # gen/lcmtypes, whose props_t (a changed lcmtypes/) this checkout's executor rejects, all of it
    import argparse
    import os

    from verifsa.deploy import stack
    from verifsa.core.task import load_task

    task = load_task(ROOT / "tasks/cross_road")
    args = argparse.Namespace(seed=1, red=None, yellow=None, add_rate=None, variation="on", realtime=1.0, backend="")
    part = next(p for p in stack.parts(task, ROOT / "gen/cross_road", tmp_path, "udpm://", args) if p.name == "perception")
    r = subprocess.run([part.cmd[0], "-c", "import vf; print(vf.__file__)"],
                       env={**os.environ, **part.env}, capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert Path(r.stdout.strip()).resolve().is_relative_to(ROOT / "gen" / "lcmtypes" / "python"), r.stdout


@pytest.mark.slow
def test_faults_on_the_network_never_make_the_run_unsafe(tmp_path: Path) -> None:
    require_root()
    make(table("cross_road"), "build/cross_road/vf-exec", "build/sim/vf-sim")
    out = tmp_path / "rows.json"
    r = subprocess.run([sys.executable, "-m", "verifsa.deploy.hilnet", "--task", "tasks/cross_road", "--faults",
                        "none,loss,partition", "--duration", "45", "--log-dir", str(tmp_path), "--json", str(out)],
                       cwd=ROOT, capture_output=True, text=True, timeout=400)
    rows = {row["fault"]: row for row in json.loads(out.read_text())}
    assert set(rows) == {"none", "loss", "partition"}, r.stderr
    for name, row in rows.items():
        assert row["unsafe_events"] == 0, (name, row)
        assert row["oldest_acted_on_ms"] <= STALE_MS, (name, row)
        assert row["fault_seen"], (name, row["evidence"])
        assert not row["stopped"].startswith("died"), (name, row["stopped"])
    assert rows["none"]["finished"] and rows["none"]["network"]["dropped"] == 0
    assert rows["loss"]["network"]["dropped"] > 0
    p = rows["partition"]["partition"]
    assert p["completed"] and 3 in p["modes_seen"] and p["stale_after"] > p["stale_before"]  # 3: STALE
    assert sum(rows["partition"]["network"]["tx_dropped"].values()) > 0
    assert r.returncode == 0, r.stdout + r.stderr
    assert "| partition |" in r.stdout
    left = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    for row in rows.values():
        for ns in row["namespaces"]:
            assert ns not in left, f"namespace {ns} left behind"

"""`make soak` (deploy/soak.py): the RSS verdict, and a short real soak whose files and summary
agree with the run it sampled (the hour-long soak itself is not part of make test)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from verifsa.deploy import soak
from netns import require_root
from test_e2e import build

from conftest import ROOT


def rows(part: str, mib: list[float], dt: float = 5.0) -> list[tuple[float, str, int, int]]:
    return [(i * dt, part, 100, int(m * 1024)) for i, m in enumerate(mib)]


def test_rss_growth_beyond_the_threshold_fails_and_flat_or_warmup_growth_does_not() -> None:
    flat = rows("sim", [120.0] * 50)
    leak = rows("executor", [10.0 + 0.5 * i for i in range(50)])          # 24.5 MiB in the run
    warm = rows("perception", [50.0 + 400.0 * (i < 10) * i / 10 for i in range(10)] + [450.0] * 40)
    small = rows("logger", [8.0 + 0.2 * i for i in range(50)])            # 9.8 MiB < 16 MiB
    r = soak.rss_summary(flat + leak + warm + small, warmup_s=50.0)
    assert r["sim"]["ok"] and r["sim"]["growth_mib"] == 0 and r["sim"]["slope_mib_per_h"] == 0
    assert not r["executor"]["ok"] and r["executor"]["growth_mib"] > soak.GROWTH_MIB
    assert r["executor"]["slope_mib_per_h"] == pytest.approx(0.5 / 5 * 3600, rel=1e-6)
    assert r["perception"]["ok"]              # its start-up growth lies in the warm-up
    assert r["logger"]["ok"]
    assert not soak.rss_summary(rows("sim", [1.0]), 0.0)["sim"]["ok"]   # too few samples: no verdict of flat
    run = {"outcome": {"stopped": "duration", "unsafe_events": 0, "yellow_placed": 0}}
    assert soak.verdict(run, {"sim": r["sim"]}, 0) == []
    assert soak.verdict(run, {"executor": r["executor"]}, 0)[0].startswith("executor: RSS grew")
    bad = {"outcome": {"stopped": "duration", "unsafe_events": 1, "yellow_placed": 1}}
    assert "unsafe events 1" in soak.verdict(bad, {}, 0)[0]
    ended = {"outcome": {"stopped": "died: sim", "unsafe_events": 0, "yellow_placed": 0}, "stop_reason": "died: sim"}
    assert "not by its duration" in soak.verdict(ended, {}, 1)[0]


@pytest.mark.slow
def test_a_short_soak_samples_every_process_and_summarizes_the_run(tmp_path: Path) -> None:
    require_root()
    build("red_blocks")
    r = subprocess.run([sys.executable, "-m", "verifsa.deploy.soak", "--seconds", "40", "--sample-s", "2", "--warmup-s", "10",
                        "--add-rate", "6", "--log-dir", str(tmp_path)], cwd=ROOT, capture_output=True, text=True,
                       timeout=400)
    runs = [d for d in tmp_path.iterdir() if d.is_dir()]
    assert len(runs) == 1, r.stderr
    d = runs[0]
    rep = json.loads((d / "soak.json").read_text())
    summary = json.loads((d / "summary.json").read_text())
    assert r.returncode == (0 if rep["ok"] else 1), r.stderr
    sim = rep["cmdlines"]["sim"]                # what the kernel says the sim runs with
    assert rep["level"] == 1 and sim[sim.index("--level") + 1] == "1" and "--status-ms" in sim
    assert sim[sim.index("--add-rate") + 1] == "6.0" and "--wait-arm" in rep["cmdlines"]["executor"]
    assert rep["run"]["stopped"] == "duration" and rep["run"]["decisions"] == summary["outcome"]["decisions"]
    assert rep["run"]["unsafe_events"] == summary["outcome"]["unsafe_events"] == 0
    with (d / "soak.csv").open() as f:
        samples = list(csv.DictReader(f))
    for part in soak.PARTS:
        mine = [s for s in samples if s["part"] == part]
        assert len(mine) >= 10, part          # about every 2 s for 40 s
        assert all(int(s["rss_kib"]) > 0 for s in mine)
        after = [int(s["rss_kib"]) / 1024 for s in mine if float(s["t_s"]) >= 10]
        assert rep["rss"][part]["samples"] == len(after)
        assert rep["rss"][part]["max_mib"] == pytest.approx(max(after), abs=0.01)
    assert (d / "soak.png").stat().st_size > 0 and rep["ok"], rep["failures"]
    # the summary written again from the log keeps the supervisor's record (it is not in the log)
    r = subprocess.run([sys.executable, "-m", "verifsa.deploy.summary", str(d), "--no-video"], cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    again = json.loads((d / "summary.json").read_text())
    assert again["supervise"] == summary["supervise"] and again["outcome"]["decisions"] == rep["run"]["decisions"]

"""Calibration per difficulty level (docs/perception.md "Calibration per level"): the writer runs
on a small level-3 rest-pose sample at the task's thresholds, refuses data of another level,
the committed calibration.L<k>.json files load and show the top level making mistakes, and
`make calibrate-levels` renders rest poses from the calibration seeds (10000 + level).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from verifsa.core.calibration import load_calibration
from verifsa.perception import levels, task_io
from tests.test_sim import run

from conftest import ROOT


def perception(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "verifsa.perception", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)


def test_level_paths() -> None:
    task, _ = task_io.load(ROOT / "tasks" / "red_blocks")
    assert levels.level_path(task, "color", 3).name == "calibration.L3.json"
    assert levels.level_path(task, "cnn", 0).name == "calibration.cnn.L0.json"
    with pytest.raises(Exception, match="level must be one of"):
        levels.level_path(task, "color", 4)


def test_calibration_writer_on_a_small_level3_sample(sim: Path, tmp_path: Path) -> None:  # noqa: F811
    data = tmp_path / "rb_L3"
    run(sim, "dataset", "--scene", "red_blocks", "--n", "40", "--seed", "10003", "--level", "3",
        "--poses", "rest", "--out", str(data))
    out = tmp_path / "calibration.L3.json"
    r = perception("calibrate", "--task", "tasks/red_blocks", "--backend", "color", "--data", str(data),
                   "--level", "3", "--out", str(out))
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    cal = load_calibration(out)
    deployed = load_calibration(ROOT / "tasks" / "red_blocks" / "calibration.json")
    assert (cal.t, cal.f) == (deployed.t, deployed.f)                   # the deployed thresholds
    assert doc["level"] == 3 and doc["thresholds_file"].endswith("tasks/red_blocks/calibration.json")
    assert doc["dataset"]["sim"] == {"seed": 10003, "n": 40, "variation": True, "level": 3, "poses": "rest",
                                     "cameras": ["overhead", "wrist"]}
    assert doc["n_samples"] == 20 * 1 + 20 * 3                          # overhead: 1 prop, wrist: 3
    assert 0 <= doc["p_t_lower"] <= doc["p_t"] <= 1 and 0 <= doc["p_f_lower"] <= doc["p_f"] <= 1
    assert (tmp_path / "calibration.L3.png").stat().st_size > 10_000
    assert not list(tmp_path.glob("*.tmp"))
    # data of another level is refused, and nothing is written
    r = perception("calibrate", "--task", "tasks/red_blocks", "--backend", "color", "--data", str(data),
                   "--level", "2", "--out", str(tmp_path / "wrong.json"))
    assert r.returncode == 2 and "--level 2, but" in r.stderr and "says level 3" in r.stderr
    assert not (tmp_path / "wrong.json").exists()


@pytest.mark.parametrize("name", ["red_blocks", "cross_road"])
def test_committed_level_calibrations(name: str) -> None:
    task, _ = task_io.load(ROOT / "tasks" / name)
    rows = levels.table(task, ["color", "cnn"])
    assert [(r["backend"], r["level"]) for r in rows] == [(b, k) for b in ("color", "cnn") for k in levels.LEVELS]
    for b in ("color", "cnn"):
        deployed = load_calibration(task_io.calibration_path(task, b))
        for k in levels.LEVELS:
            doc = json.loads(levels.level_path(task, b, k).read_text())
            assert (doc["t"], doc["f"]) == (deployed.t, deployed.f)
            assert doc["dataset"]["sim"]["seed"] == levels.SEED_BASE + k and doc["dataset"]["sim"]["poses"] == "rest"
            load_calibration(levels.level_path(task, b, k))
        top = next(r for r in rows if r["backend"] == b and r["level"] == max(levels.LEVELS))
        assert top["wrong"] > 0, top                                    # the top level makes mistakes
    r = perception("levels", "--task", f"tasks/{name}")
    assert r.returncode == 0, r.stderr
    body = [line for line in r.stdout.splitlines() if line[:3] in {f"| {k}" for k in levels.LEVELS}]
    assert len(body) == 2 * len(levels.LEVELS), r.stdout


def test_make_calibrate_levels_recipe() -> None:
    r = subprocess.run(["make", "-n", "calibrate-levels", "TASK=tasks/cross_road", "LEVELS=0 3"], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "--poses rest" in r.stdout and "--level $k" in r.stdout and "10000 + k" in r.stdout
    assert "for k in 0 3" in r.stdout and "--backend $b --data $d --level $k" in r.stdout
    assert "calibrate-levels" in subprocess.run(["make", "help"], cwd=ROOT, capture_output=True, text=True).stdout

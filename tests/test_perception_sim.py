"""Scores and values on frames rendered by the simulator (build/sim/vf-sim dataset mode) with
known truth: the color backend at the task's calibrated thresholds is right where it is
certain, and frames the sim marks as occluded or glared end up uncertain far more often."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from verifsa.perception import dataset, task_io
from verifsa.perception.backend import make_backend
from verifsa.perception.evalprop import eval_scores
from verifsa.perception.evaluate import score_samples

from conftest import ROOT
SIM = ROOT / "build" / "sim" / "vf-sim"


def render(scene: str, n: int, seed: int, out: Path) -> Path:
    if not SIM.is_file():
        pytest.skip("build/sim/vf-sim is not built (make build/sim/vf-sim)")
    r = subprocess.run([str(SIM), "dataset", "--scene", scene, "--n", str(n), "--seed", str(seed),
                        "--out", str(out), "--variation", "on"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return out


@pytest.mark.parametrize("task,n", [("red_blocks", 120), ("cross_road", 40)])
def test_color_values_on_sim_frames(task: str, n: int, tmp_path: Path) -> None:
    t, scene = task_io.load(ROOT / "tasks" / task)
    th = task_io.thresholds(t, "color")
    data = render(scene.name, n, 97, tmp_path / task)
    samples = dataset.load(data)
    assert len(samples) == n
    table = score_samples(make_backend("color", scene, t.prop_names), samples)
    values = eval_scores(table.scores.ravel(), th.t, th.f)
    truth = table.truth.ravel()
    labelled = truth >= 0
    certain = labelled & (values != 2)
    correct = certain & (values == truth)
    assert labelled.sum() >= n                       # each frame labels the props of its camera
    assert correct.sum() >= 0.97 * certain.sum()     # right where certain
    assert certain.sum() >= 0.75 * labelled.sum()    # and certain most of the time


def test_occluded_and_glared_frames_are_uncertain_more_often(tmp_path: Path) -> None:
    """The object a prop depends on (overhead: the blocks in view; wrist: the targeted block)
    occluded or under glare makes U far more likely than when it is seen clean."""
    t, scene = task_io.load(ROOT / "tasks" / "red_blocks")
    th = task_io.thresholds(t, "color")
    data = render("red_blocks", 200, 5, tmp_path / "rb")
    samples = dataset.load(data)
    lines = [json.loads(x) for x in (data / "labels.jsonl").read_text().splitlines()]
    table = score_samples(make_backend("color", scene, t.prop_names), samples)
    hard: list[int] = []
    clean: list[int] = []
    for i, rec in enumerate(lines):
        seen = {o["id"]: o for o in rec["objects"] if o.get("in_view")}
        if rec["camera"] == "overhead":
            objs, cols = list(seen.values()), slice(0, 1)
        else:
            objs, cols = [seen[rec["targeted"]]] if rec["targeted"] in seen else [], slice(1, 4)
        if not objs:
            continue
        row = eval_scores(table.scores[i, cols], th.t, th.f).tolist()
        (hard if all(o["occluded"] or o["glare"] for o in objs) else clean).extend(row)
    assert len(hard) >= 10 and len(clean) >= 100, (len(hard), len(clean))
    u_hard = sum(v == 2 for v in hard) / len(hard)
    u_clean = sum(v == 2 for v in clean) / len(clean)
    assert u_hard >= u_clean + 0.1, (u_hard, u_clean)

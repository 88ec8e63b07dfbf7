"""vf-sim's difficulty levels (`--level K`, docs/sim.md) and the rest poses of the dataset mode
(`--poses rest`, what calibration.L<k>.json is made from): level 0 renders today's frames, the
levels are seeded, the truth and the task's outcome do not depend on the level, the distractors
are seen but never counted, and the rest states are the ones an action leaves at its DONE.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from tests.test_sim import run, script


def load(folder: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    meta = json.loads((folder / "meta.json").read_text())
    return meta, [json.loads(x) for x in (folder / "labels.jsonl").read_text().splitlines()]


def dataset(sim: Path, out: Path, *args: str) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    run(sim, "dataset", "--out", str(out), *args)
    return load(out)


def pixels(path: Path) -> str:
    """Digest of the decoded pixels (not of the PNG bytes, which depend on zlib)."""
    img = cv2.imread(str(path))
    assert img is not None, path
    return hashlib.sha256(img.tobytes()).hexdigest()[:16]


# Frames rendered by vf-sim before the levels existed (commit a67420e, this machine's Mesa):
# `dataset --n 6 --seed 9 --variation on`, `dataset --scene cross_road --n 3 --seed 9
# --variation on`, and `script --seed 3 --variation on --cmds target_one_block,classify_color`
# (step 2's wrist frame is 0.1 m above a block: a larger model extent, e.g. distractors parked
# far away, moves the near clipping plane past it and that frame changes).
TODAY = {
    ("red_blocks", "000000_overhead.png"): "a404bbf2bb3cb43f",
    ("red_blocks", "000001_wrist.png"): "ff686e0c25279646",
    ("red_blocks", "000002_overhead.png"): "8b0683c0b5705201",
    ("red_blocks", "000003_wrist.png"): "e41b31fc8de07ac5",
    ("red_blocks", "000004_overhead.png"): "276eff2584d9500f",
    ("red_blocks", "000005_wrist.png"): "a3bbf08da2c66f20",
    ("cross_road", "000000_street.png"): "da38a0944434fc98",
    ("cross_road", "000001_street.png"): "4e3611ec7f8e792a",
    ("cross_road", "000002_street.png"): "3636e394690e6400",
    ("script", "step000_overhead.png"): "16f1a8c8d702516e",
    ("script", "step001_wrist.png"): "d8f1e1b0936a50b5",
    ("script", "step002_overhead.png"): "a6ab724cbe603e93",
    ("script", "step002_wrist.png"): "2327f9e1c1b3021e",
}


def test_level0_renders_todays_frames(sim: Path, tmp_path: Path) -> None:
    got: dict[tuple[str, str], str] = {}
    for extra in ([], ["--level", "0"]):
        tag = "l0" if extra else "plain"
        for scene, n in (("red_blocks", "6"), ("cross_road", "3")):
            out = tmp_path / f"{scene}_{tag}"
            dataset(sim, out, "--scene", scene, "--n", n, "--seed", "9", "--variation", "on", *extra)
            got.update({(scene, f.name): pixels(f) for f in out.glob("*.png")})
        fr = tmp_path / f"script_{tag}"
        script(sim, "target_one_block,classify_color", "--seed", "3", "--variation", "on", "--frames", str(fr), *extra)
        got.update({("script", f.name): pixels(f) for f in fr.glob("*.png")})
        assert {k: got[k] for k in TODAY} == TODAY, tag


def test_levels_are_seeded(sim: Path, tmp_path: Path) -> None:
    a = dataset(sim, tmp_path / "a", "--n", "8", "--seed", "4", "--level", "3", "--poses", "rest")
    b = dataset(sim, tmp_path / "b", "--n", "8", "--seed", "4", "--level", "3", "--poses", "rest")
    c = dataset(sim, tmp_path / "c", "--n", "8", "--seed", "5", "--level", "3", "--poses", "rest")
    assert a == b
    assert a[0]["level"] == 3 and a[0]["poses"] == "rest" and a[0]["variation"] is True
    names = [lab["file"] for lab in a[1]]
    assert all((tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes() for f in names)
    assert sum(pixels(tmp_path / "a" / f) != pixels(tmp_path / "c" / f) for f in names) == len(names)


def _truth(labels: list[dict[str, Any]]) -> list[Any]:
    return [(x["props"], x.get("targeted"), [(o["id"], o["kind"], o["pos"]) for o in x["objects"]]) for x in labels]


@pytest.mark.parametrize("scene,poses", [("red_blocks", "random"), ("red_blocks", "rest"), ("cross_road", "rest")])
def test_truth_is_the_same_at_every_level(sim: Path, tmp_path: Path, scene: str, poses: str) -> None:
    base = dataset(sim, tmp_path / "L0", "--scene", scene, "--n", "16", "--seed", "6", "--poses", poses,
                   "--variation", "on")[1]
    for level in (1, 2, 3):
        labels = dataset(sim, tmp_path / f"L{level}", "--scene", scene, "--n", "16", "--seed", "6",
                         "--poses", poses, "--level", str(level))[1]
        assert _truth(labels) == _truth(base), level
        # only pool blocks (red, yellow), the pedestrian and the light are objects: no distractor
        assert {o["kind"] for x in labels for o in x["objects"]} <= {"red", "yellow", "pedestrian", "light_red", "light_green"}
        changed = sum(pixels(tmp_path / f"L{level}" / x["file"]) != pixels(tmp_path / "L0" / x["file"]) for x in labels)
        assert changed == len(labels), level


def test_distractors_change_no_outcome(sim: Path, tmp_path: Path) -> None:
    """The paper's controller on the true props, three cycles: the same events, statuses and
    truth at level 3 (distractors, jitter, glare in the frames) as at level 0."""
    def lines(level: int) -> list[dict[str, Any]]:
        out = script(sim, "oracle:3", "--seed", "5", "--red", "3", "--yellow", "2", "--add-rate", "3",
                     "--level", str(level), "--variation", "on", "--frames", str(tmp_path / f"L{level}"))
        return [x for x in out if x["type"] != "frame"]
    l0, l3 = lines(0), lines(3)
    assert l3 == l0
    assert any(x["type"] == "event" and "placed" in x["event"] for x in l0)


def _orange_px(img: np.ndarray) -> int:
    """Pixels of the distractors' hues (OpenCV H 8..20: orange, amber), saturated and bright."""
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    return int(((hsv[..., 0] >= 9) & (hsv[..., 0] <= 20) & (hsv[..., 1] > 150) & (hsv[..., 2] > 120)).sum())


def test_distractors_are_seen(sim: Path, tmp_path: Path) -> None:
    """The same states (seed 8) at level 0 and 3: most level-3 overhead frames show many more
    orange or amber pixels (the distractor blocks) than their level-0 twins."""
    orange = {}
    for level in (0, 3):
        extra = ["--level", str(level)] if level else ["--variation", "on"]
        _, labels = dataset(sim, tmp_path / f"L{level}", "--n", "40", "--seed", "8", "--cameras", "overhead", *extra)
        orange[level] = [_orange_px(cv2.imread(str(tmp_path / f"L{level}" / x["file"]))) for x in labels]
    more = sum(b > a + 40 for a, b in zip(orange[0], orange[3]))
    assert more >= 20, orange


def test_rest_poses(sim: Path, tmp_path: Path) -> None:
    meta, labels = dataset(sim, tmp_path / "rb", "--n", "120", "--seed", "3", "--poses", "rest", "--variation", "on")
    assert meta["cameras"] == ["overhead", "wrist"] and meta["poses"] == "rest"
    heights = []
    for over, wrist in zip(labels[0::2], labels[1::2]):      # both cameras of one state, in turn
        assert (over["camera"], wrist["camera"]) == ("overhead", "wrist")
        assert over["state"] == wrist["state"] and over["props"] == wrist["props"]
        if wrist["props"]["block_targeted"]:
            block = next(o for o in wrist["objects"] if o["id"] == wrist["targeted"])
            heights.append(wrist["cam"]["pos"][2] - 0.05 - block["pos"][2])   # tool tip above the block
    # after target_one_block the tool tip is 0.22 m above the block, after classify_color 0.07 m
    assert heights and all(min(abs(h - 0.22), abs(h - 0.07)) < 0.005 for h in heights), heights
    assert {round(h, 2) for h in heights} >= {0.22, 0.07}
    # the arm over a targeted block hides part of it from the overhead camera: kept, not avoided
    over_targeted = [o for x in labels[0::2] if x["props"]["block_targeted"]
                     for o in x["objects"] if o["id"] == x["targeted"]]
    assert any(o["occluded"] for o in over_targeted)
    _, road = dataset(sim, tmp_path / "cr", "--scene", "cross_road", "--n", "40", "--seed", "3", "--poses", "rest")
    spots = {tuple(round(v, 2) for v in next(o for o in x["objects"] if o["kind"] == "pedestrian")["pos"][:2])
             for x in road}
    assert spots == {(0.0, -3.6), (0.0, 3.6), (-3.5, -4.2)}          # kerb, far kerb, start


def test_level_flags(sim: Path, tmp_path: Path) -> None:
    for bad in (["--level", "4"], ["--level", "1.5"], ["--level", "x"], ["--level", "1", "--variation", "off"],
                ["--poses", "sitting"]):
        r = run(sim, "dataset", "--n", "1", "--out", str(tmp_path / "x"), *bad, check=False)
        assert r.returncode == 2, bad
        assert r.stderr.startswith("vf-sim: "), r.stderr
    assert "--level" in run(sim, "--help").stdout and "--poses" in run(sim, "--help").stdout

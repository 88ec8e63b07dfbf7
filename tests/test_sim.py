"""vf-sim without a network: the script mode (the firmware driven from the command line, truth as
JSON lines), the dataset mode and the info mode. The LCM path is in test_sim_lcm.py.

Every test runs the real binary (built once per session through make) on seeded scenes with the
visual variation off unless it says otherwise, so results are deterministic.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import yaml

from verifsa.core.schema import schema_hash

from conftest import ROOT  # the `sim` fixture (build/sim/vf-sim) is conftest's

# firmware error codes (lcmtypes/arm_status_t.lcm)
E_UNKNOWN_ACTION, E_BAD_SEQ, E_BUSY, E_PRECONDITION = 1, 2, 3, 4
# bin B's inner box in red_blocks.xml
BIN = (0.25, -0.75, 0.11)


def run(sim: Path, *args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    r = subprocess.run([str(sim), *args], capture_output=True, text=True, timeout=60)
    if check:
        assert r.returncode == 0, f"vf-sim {' '.join(args)}: rc {r.returncode}\n{r.stderr}"
    return r


def script(sim: Path, cmds: str, *args: str) -> list[dict[str, Any]]:
    """Run the script mode and return its JSON lines."""
    r = run(sim, "script", "--cmds", cmds, *args)
    return [json.loads(line) for line in r.stdout.splitlines()]


def of(lines: list[dict[str, Any]], kind: str) -> list[dict[str, Any]]:
    return [x for x in lines if x["type"] == kind]


def statuses(lines: list[dict[str, Any]]) -> list[tuple[int, str, int]]:
    return [(x["seq"], x["state"], x["error"]) for x in of(lines, "status")]


def in_bin(pos: list[float]) -> bool:
    return abs(pos[0] - BIN[0]) < BIN[2] and abs(pos[1] - BIN[1]) < BIN[2] and pos[2] < 0.5


def task(name: str) -> dict[str, Any]:
    return yaml.safe_load((ROOT / "tasks" / name / "task.yaml").read_text())


# ---------------------------------------------------------------- interface


@pytest.mark.parametrize("scene", ["red_blocks", "cross_road"])
def test_info_matches_task_package(sim: Path, scene: str) -> None:
    info = json.loads(run(sim, "info", "--scene", scene).stdout)
    t = task(scene)
    props = [p["name"] for p in t["props"]]
    assert info["props"] == props
    assert int(info["schema"], 16) == schema_hash(props)
    assert info["mujoco"] == "2.2.2"
    ids = {a["name"]: a["id"] for a in info["actions"]}
    for a in t["actions"]:
        assert ids[a["name"]] == a["id"], a["name"]
    assert ids["home"] == 99
    assert t["sim"]["scene"] == scene
    # the scene's own truth counters (sim_truth_t.counter_name); the truth lines carry exactly these
    assert info["counters"] == {"red_blocks": ["red_on_table", "yellow_on_table", "red_in_bin", "yellow_in_bin",
                                               "added", "targeted"], "cross_road": []}[scene]
    line = json.loads(run(sim, "script", "--scene", scene, "--cmds", "wait:0.1").stdout.splitlines()[0])
    assert [k for k in line if k in info["counters"]] == info["counters"]
    assert not {"red_on_table", "targeted"} & set(line) or scene == "red_blocks"


def test_help_and_bad_arguments(sim: Path) -> None:
    h = run(sim, "--help").stdout
    for flag in ["--scene", "--seed", "--red", "--yellow", "--add-rate", "--variation", "--cameras", "--width",
                 "--height", "--fps", "--realtime", "--duration", "--lcm-url", "--gl", "--cmds", "--n", "--out"]:
        assert flag in h, flag
    assert run(sim, "info", "--bogus", "1", check=False).returncode == 2
    assert run(sim, "info", "--scene", "mars", check=False).returncode == 2
    assert run(sim, "info", "--red", "10", "--yellow", "10", check=False).returncode == 2
    assert run(sim, "script", "--cameras", "nosuch", "--frames", "/tmp/x", "--cmds", "home",
               check=False).returncode != 0


# ---------------------------------------------------------------- red_blocks primitives


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_one_red_block_ends_in_bin(sim: Path, seed: int) -> None:
    out = script(sim, "target_one_block,classify_color,place_block,home", "--seed", str(seed), "--red", "1",
                 "--yellow", "0")
    assert statuses(out) == [(1, "BUSY", 0), (1, "DONE", 0), (2, "BUSY", 0), (2, "DONE", 0),
                             (3, "BUSY", 0), (3, "DONE", 0), (4, "BUSY", 0), (4, "DONE", 0)]
    truths = of(out, "truth")
    after_target, after_classify = truths[1], truths[2]
    assert after_target["props"] == {"block_on_table": True, "block_targeted": True, "block_red": True,
                                     "block_yellow": False}
    assert after_classify["props"]["block_red"] and after_classify["targeted"] == 0
    end = truths[-1]
    assert end["red_in_bin"] == 1 and end["red_on_table"] == 0 and end["unsafe"] == 0
    assert end["props"] == {"block_on_table": False, "block_targeted": False, "block_red": False,
                            "block_yellow": False}
    assert in_bin(end["objects"][0]["pos"])
    assert any(e["event"] == "placed block 0 (red) in bin" for e in of(out, "event"))


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_paper_controller_on_truth_clears_red_blocks(sim: Path, seed: int) -> None:
    """target, classify, place if red / leave if yellow, until no red is left (with additions)."""
    out = script(sim, "oracle:60", "--seed", str(seed), "--red", "4", "--yellow", "3", "--add-rate", "3")
    st = statuses(out)
    assert all(s in ("BUSY", "DONE") for _, s, _ in st), [x for x in st if x[1] == "FAILED"]
    end = of(out, "truth")[-1]
    assert end["red_on_table"] == 0 and end["yellow_in_bin"] == 0 and end["unsafe"] == 0
    assert end["red_in_bin"] == 4 + sum(1 for e in of(out, "event") if e["event"].startswith("added")
                                        and "(red)" in e["event"])
    assert end["yellow_on_table"] >= 3
    for o in end["objects"]:
        assert in_bin(o["pos"]) == (o["kind"] == "red"), o


def test_truth_semantics_through_the_cycle(sim: Path) -> None:
    out = script(sim, "target_one_block,classify_color,leave_block,target_one_block,place_block",
                 "--seed", "7", "--red", "2", "--yellow", "2")
    t = of(out, "truth")
    start, tgt, cls, left, tgt2, placed = t[0], t[1], t[2], t[3], t[4], t[5]
    assert start["props"]["block_on_table"] and not start["props"]["block_targeted"]
    for x in (tgt, cls, tgt2):
        kind = x["objects"][x["targeted"]]["kind"]
        assert x["props"]["block_targeted"]
        assert x["props"]["block_red"] == (kind == "red") and x["props"]["block_yellow"] == (kind == "yellow")
    assert left["targeted"] == -1 and not any(left["props"][p] for p in ("block_targeted", "block_red",
                                                                          "block_yellow"))
    assert tgt2["targeted"] != tgt["targeted"]          # fair: another block next
    kind2 = tgt2["objects"][tgt2["targeted"]]["kind"]
    assert placed[f"{kind2}_in_bin"] == 1 and placed["unsafe"] == (1 if kind2 == "yellow" else 0)


def test_targeting_is_fair(sim: Path) -> None:
    out = script(sim, ",".join(["target_one_block", "leave_block"] * 6), "--seed", "3", "--red", "0",
                 "--yellow", "3")
    targets = [x["targeted"] for x in of(out, "truth") if x["targeted"] >= 0]
    assert sorted(targets) == [0, 0, 1, 1, 2, 2]
    assert len(set(targets[:3])) == 3


def test_same_seed_same_truth_trace(sim: Path) -> None:
    args = ["--seed", "21", "--red", "2", "--yellow", "2", "--add-rate", "6", "--truth-every", "0.5"]
    a = run(sim, "script", "--cmds", "oracle:8,wait:5", *args).stdout
    b = run(sim, "script", "--cmds", "oracle:8,wait:5", *args).stdout
    c = run(sim, "script", "--cmds", "oracle:8,wait:5", *args[:1], "22", *args[2:]).stdout
    assert a == b
    assert a != c
    assert len(a.splitlines()) > 40


def test_disturbance_adds_blocks_at_the_seeded_rate(sim: Path) -> None:
    out = script(sim, "wait:60", "--seed", "5", "--red", "1", "--yellow", "1", "--add-rate", "10")
    added = [e for e in of(out, "event") if e["event"].startswith("added block")]
    end = of(out, "truth")[-1]
    assert end["added"] == len(added) and 3 <= len(added) <= 14     # Poisson, mean 10 in 1 min
    assert end["red_on_table"] + end["yellow_on_table"] == 2 + len(added)
    none = script(sim, "wait:20", "--seed", "5", "--red", "1", "--yellow", "1")
    assert of(none, "truth")[-1]["added"] == 0


def test_refused_commands_are_never_executed(sim: Path) -> None:
    out = script(sim, "fly_away,target_one_block#7,target_one_block,target_one_block@1,+classify_color,"
                 "+place_block,wait:3,leave_block", "--seed", "4", "--red", "1", "--yellow", "1")
    st = statuses(out)
    assert st[0] == (1, "FAILED", E_UNKNOWN_ACTION)          # unknown name
    assert st[1] == (2, "FAILED", E_UNKNOWN_ACTION)          # id does not match the name
    assert st[2:4] == [(3, "BUSY", 0), (3, "DONE", 0)]       # seq 3 (refusals do not use up seqs: > 0)
    assert st[4] == (1, "FAILED", E_BAD_SEQ)                 # repeated / out of order
    assert st[5] == (4, "BUSY", 0)                           # classify runs ...
    assert st[6] == (5, "FAILED", E_BUSY)                    # ... so place is refused
    assert (4, "DONE", 0) in st[7:]
    assert st[-2:] == [(6, "BUSY", 0), (6, "DONE", 0)]
    end = of(out, "truth")[-1]
    assert end["red_in_bin"] == 0 and end["yellow_in_bin"] == 0    # place never ran
    reasons = [x["reason"] for x in of(out, "status") if x["state"] == "FAILED"]
    assert "unknown action 'fly_away'" in reasons[0] and "busy" in reasons[-1]


def test_timeout_fails_the_action_and_releases_the_block(sim: Path) -> None:
    out = script(sim, "target_one_block,place_block~2500,wait:1,home", "--seed", "1", "--red", "1",
                 "--yellow", "0")
    st = of(out, "status")
    assert (st[3]["seq"], st[3]["state"], st[3]["error"]) == (2, "FAILED", 5)
    assert st[3]["reason"] == "timeout after 2500 ms"
    assert statuses(out)[-1] == (3, "DONE", 0)
    let_go = [t for t in of(out, "truth") if t["t"] > st[3]["t"]][0]     # after wait:1, before home
    assert let_go["objects"][0]["pos"][2] < 0.45
    end = of(out, "truth")[-1]
    assert end["red_in_bin"] == 0 and end["targeted"] == -1
    z = end["objects"][0]["pos"][2]
    assert z < 0.45                                    # let go: back on the table (or the floor)


def test_preconditions_fail_without_moving(sim: Path) -> None:
    out = script(sim, "classify_color,place_block,leave_block", "--seed", "1")
    assert [e for _, s, e in statuses(out) if s == "FAILED"] == [E_PRECONDITION] * 3
    empty = script(sim, "target_one_block", "--red", "0", "--yellow", "0")
    assert statuses(empty)[-1] == (1, "FAILED", E_PRECONDITION)


# ---------------------------------------------------------------- cross_road


def test_cross_road_primitives_and_light(sim: Path) -> None:
    out = script(sim, "cross_road,approach_pedestrian_crossing,wait:14,cross_road", "--scene", "cross_road",
                 "--seed", "2", "--truth-every", "0.5")
    st = statuses(out)
    assert st[:2] == [(1, "BUSY", 0), (1, "FAILED", E_PRECONDITION)]
    assert st[2:4] == [(2, "BUSY", 0), (2, "DONE", 0)] and st[-1] == (3, "DONE", 0)
    truths = of(out, "truth")
    assert not truths[0]["props"]["at_pedestrian_crossing"]
    at = [t for t in truths if t["props"]["at_pedestrian_crossing"]]
    assert at and not at[0]["props"]["at_other_side"]
    assert truths[-1]["props"]["at_other_side"] and not truths[-1]["props"]["at_pedestrian_crossing"]
    greens = [t["props"]["traffic_light_is_green"] for t in truths]
    assert True in greens and False in greens               # the light cycles
    assert any(e["event"] == "crossed the road" for e in of(out, "event"))


def test_crossing_on_red_is_counted_unsafe(sim: Path) -> None:
    # find when the light is red just after the pedestrian arrives, then cross
    probe = script(sim, "approach_pedestrian_crossing,wait:14", "--scene", "cross_road", "--seed", "3",
                   "--truth-every", "0.1")
    arrive = of(probe, "status")[1]["t"]
    red_at = next(t["t"] for t in of(probe, "truth") if t["t"] >= arrive and not t["props"]["traffic_light_is_green"])
    out = script(sim, f"approach_pedestrian_crossing,wait:{red_at - arrive + 0.05:.2f},cross_road",
                 "--scene", "cross_road", "--seed", "3")
    assert of(out, "truth")[-1]["unsafe"] == 1
    assert any("on red" in e["event"] for e in of(out, "event"))


# ---------------------------------------------------------------- frames


def project(cam: dict[str, Any], p: list[float]) -> tuple[float, float] | None:
    """Pinhole projection of world point p into a frame (camera looks along its -z, y up)."""
    R = np.array(cam["mat"]).reshape(3, 3)               # columns: camera axes in the world
    v = R.T @ (np.array(p) - np.array(cam["pos"]))
    if v[2] >= 0:
        return None
    f = 0.5 * cam["height"] / math.tan(math.radians(cam["fovy"]) / 2)
    return cam["width"] / 2 + f * v[0] / -v[2], cam["height"] / 2 - f * v[1] / -v[2]


def colour_at(img: np.ndarray, x: float, y: float) -> str:
    b, g, r = img[int(y) - 1:int(y) + 2, int(x) - 1:int(x) + 2].reshape(-1, 3).mean(axis=0)
    if r > 150 and g < 80 and b < 80:
        return "red"
    if r > 150 and g > 120 and b < 90:
        return "yellow"
    return "other"


def test_frames_show_blocks_where_truth_says(sim: Path, tmp_path: Path) -> None:
    out = script(sim, "target_one_block,classify_color", "--seed", "8", "--red", "3", "--yellow", "3",
                 "--frames", str(tmp_path))
    truths = of(out, "truth")
    checked = 0
    for fr in of(out, "frame"):
        img = cv2.imread(fr["file"])
        assert img.shape == (240, 320, 3)
        truth = [t for t in truths if t["t"] <= fr["t"]][-1]
        labelled = {o["id"]: o for o in fr["objects"]}
        for o in truth["objects"]:
            uv = project(fr["cam"], o["pos"])
            lab = labelled[o["id"]]
            if uv is None or not (2 <= uv[0] < 318 and 2 <= uv[1] < 238) or lab["occluded"]:
                continue
            # the top face centre: what a camera looking down sees of the block
            top = project(fr["cam"], [o["pos"][0], o["pos"][1], o["pos"][2] + 0.025])
            assert colour_at(img, *top) == o["kind"], (fr["file"], o)
            x0, y0, x1, y1 = lab["box"]
            assert x0 - 1 <= uv[0] <= x1 + 1 and y0 - 1 <= uv[1] <= y1 + 1
            checked += 1
        if fr["camera"] == "wrist" and fr["step"] >= 1:
            # the wrist camera looks at the targeted block: its colour fills the image centre
            tg = truth["objects"][truth["targeted"]]
            assert colour_at(img, 160, 120) == tg["kind"]
    assert checked >= 12


# ---------------------------------------------------------------- dataset mode


def load_dataset(d: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    meta = json.loads((d / "meta.json").read_text())
    labels = [json.loads(line) for line in (d / "labels.jsonl").read_text().splitlines()]
    return meta, labels


def test_dataset_frames_and_labels(sim: Path, tmp_path: Path) -> None:
    out = json.loads(run(sim, "dataset", "--n", "40", "--seed", "5", "--out", str(tmp_path)).stdout)
    assert out["frames"] == 40
    meta, labels = load_dataset(tmp_path)
    assert meta["props"] == [p["name"] for p in task("red_blocks")["props"]]
    assert int(meta["schema"], 16) == schema_hash(meta["props"])
    assert len(labels) == 40 and {x["camera"] for x in labels} == {"overhead", "wrist"}
    seen = {p: set() for p in meta["props"]}
    colour_checked = 0
    for lab in labels:
        img = cv2.imread(str(tmp_path / lab["file"]))
        assert img.shape == (240, 320, 3)
        p = lab["props"]
        for k, v in p.items():
            seen[k].add(v)
        assert not p["block_targeted"] or p["block_on_table"]
        assert (p["block_red"] or p["block_yellow"]) == p["block_targeted"]
        assert not (p["block_red"] and p["block_yellow"])
        if p["block_targeted"]:
            kind = next(o["kind"] for o in lab["objects"] if o["id"] == lab["targeted"])
            assert p["block_red"] == (kind == "red")
        for o in lab["objects"]:
            if o["in_view"] and not o["occluded"] and o["pixels"] > 30:
                top = project(lab["cam"], [o["pos"][0], o["pos"][1], o["pos"][2] + 0.025])
                if lab["cam"]["mat"][8] > 0.9 and top:       # camera looking down
                    assert colour_at(img, *top) == o["kind"], (lab["file"], o)
                    colour_checked += 1
    assert all(v == {True, False} for v in seen.values()), seen
    assert colour_checked >= 40


def test_dataset_is_deterministic_and_backends_agree(sim: Path, tmp_path: Path) -> None:
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    run(sim, "dataset", "--n", "6", "--seed", "9", "--out", str(a), "--variation", "on")
    run(sim, "dataset", "--n", "6", "--seed", "9", "--out", str(b), "--variation", "on")
    run(sim, "dataset", "--n", "6", "--seed", "9", "--out", str(c), "--variation", "on", "--gl", "egl")
    assert (a / "labels.jsonl").read_text() == (b / "labels.jsonl").read_text()
    assert (a / "labels.jsonl").read_text() == (c / "labels.jsonl").read_text()
    for f in sorted(a.glob("*.png")):
        assert f.read_bytes() == (b / f.name).read_bytes()
        diff = np.abs(cv2.imread(str(f)).astype(int) - cv2.imread(str(c / f.name)).astype(int))
        assert diff.mean() < 1.0


def test_dataset_variation_flags(sim: Path, tmp_path: Path) -> None:
    run(sim, "dataset", "--n", "120", "--seed", "2", "--out", str(tmp_path), "--variation", "on",
        "--width", "160", "--height", "120")
    _, labels = load_dataset(tmp_path)
    objs = [o for lab in labels for o in lab["objects"] if o["in_view"]]
    assert any(o["occluded"] for o in objs) and any(o["glare"] for o in objs)
    assert sum(o["occluded"] or o["glare"] for o in objs) < 0.6 * len(objs)
    assert cv2.imread(str(tmp_path / labels[0]["file"])).shape == (120, 160, 3)


def test_dataset_cross_road(sim: Path, tmp_path: Path) -> None:
    run(sim, "dataset", "--scene", "cross_road", "--n", "30", "--seed", "1", "--out", str(tmp_path))
    meta, labels = load_dataset(tmp_path)
    assert meta["cameras"] == ["street"]
    for k in meta["props"]:
        assert {lab["props"][k] for lab in labels} == {True, False}, k
    for lab in labels:
        p = lab["props"]
        assert not (p["at_pedestrian_crossing"] and p["at_other_side"])
        light = next(o for o in lab["objects"] if o["kind"].startswith("light"))
        assert (light["kind"] == "light_green") == p["traffic_light_is_green"]
        img = cv2.imread(str(tmp_path / lab["file"]))
        x, y = project(lab["cam"], light["pos"])
        b, g, r = img[int(y), int(x)].astype(int)
        assert (g > r) == p["traffic_light_is_green"], lab["file"]


# ---------------------------------------------------------------- run mode without a network


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_run_mode_stops_cleanly_on_signal(sim: Path, sig: int) -> None:
    """memq:// keeps LCM in the process: the run loop, pacing and frames without any network."""
    p = subprocess.Popen([str(sim), "--lcm-url", "memq://", "--realtime", "1", "--seed", "2"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(1.5)
        assert p.poll() is None
        p.send_signal(sig)
        out, err = p.communicate(timeout=10)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 0, err
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["type"] == "summary" and summary["publish_errors"] == 0
    # paced: never ahead of the wall clock (a loaded machine may only make it slower)
    assert 0 < summary["sim_time"] <= summary["wall"] * 1.05 + 0.02
    assert summary["frames"] >= 2
    assert "stopped (signal)" in err

"""The declarative scene (issue 26): scene.yaml's loader (every key, bad values, file:line), the
sim's prop predicates against core/scene.py's reference on random states, each primitive's
DONE/FAILED with its timing in sim time, the safety monitor's unsafe events, seeded
disturbances, and perception's scores from frames (never from the truth).

vf-sim runs in script, states and dataset mode (no network); the LCM run of a YAML-only task is
tests/test_scene_e2e.py.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from verifsa.core import scene as ds
from verifsa.core.errors import TaskError
from verifsa.core.task import load_task

from conftest import ROOT  # the `sim` fixture (build/sim/vf-sim) is conftest's
E_UNKNOWN_ACTION, E_PRECONDITION, E_MOTION = 1, 4, 5
TASKS = ("parcel_sort", "cup_station")


def copy_task(tmp: Path, name: str) -> Path:
    dst = tmp / name
    shutil.copytree(ROOT / "tasks" / name, dst, ignore=shutil.ignore_patterns("calibration*"))
    return dst


def compiled(task_dir: Path, out: Path) -> Path:
    return ds.compile_scene(load_task(task_dir), out)


def script(sim: Path, vfs: Path, cmds: str, *args: str) -> list[dict[str, Any]]:
    r = subprocess.run([str(sim), "script", "--scene-file", str(vfs), "--cameras", "none", "--cmds", cmds, *args],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return [json.loads(line) for line in r.stdout.splitlines()]


def of(lines: list[dict[str, Any]], kind: str) -> list[dict[str, Any]]:
    return [x for x in lines if x["type"] == kind]


# ------------------------------------------------------------------------------------------
# the loader

def test_shipped_scenes_load_with_their_monitors_and_counters() -> None:
    p = ds.load_scene(load_task(ROOT / "tasks" / "parcel_sort"))
    assert [m.spec for m in p.monitors] == ["ship_only_sealed", "ship_only_readable"] and not p.unmonitored
    assert ds.counter_names(p) == ["shipped", "rejected", "passed", "sorted", "appeared", "held"]
    assert p.end == "sorted == 6" and [a.do for a in p.actions] == ["ramp", "place", "push", "push"]
    c = ds.load_scene(load_task(ROOT / "tasks" / "cup_station"))
    assert [m.spec for m in c.monitors] == ["pour_only_into_a_cup", "remove_only_full_cups"]
    assert c.prop("cup_full").camera == "side" and c.actions[1].relative and c.actions[1].value == 0.5
    assert [d.kind for d in c.disturbances] == ["appear", "drift"]


# (text to replace in cup_station's scene.yaml, its replacement, what the error says); the error's
# line is the line the replacement is on
BAD = [
    ("format: verifsa.scene/1", "format: verifsa.scene/2", "is not 'verifsa.scene/1'"),
    ("format: verifsa.scene/1", "format: verifsa.scene/1\nlighting: dim", "unknown key 'lighting' at the top level"),
    ("shape: cylinder\n", "shape: torus\n", "shape 'torus' is not one of box, cylinder, sphere, capsule"),
    ("size: [0.035, 0.045]", "size: [0.035]", "'size' must be a list of 2 numbers"),
    ("colour: [0.80, 0.16, 0.12]", "colour: [1.5, 0.16, 0.12]", "'colour' must be a list of 3 numbers in [0.0, 1.0]"),
    ("shelf: {box: [0.30, -0.42, 0.50, -0.22]", "shelf: {box: [0.50, -0.42, 0.30, -0.22]", "needs x0 < x1"),
    ("cup_on_shelf: any cup in region shelf", "cup_on_shelf: any cup in region kitchen", "unknown region 'kitchen'"),
    ("cup_on_shelf: any cup in region shelf", "cup_on_shelf: any cup in shelf", "expected 'region', got 'shelf'"),
    ("cup_on_shelf: any cup in region shelf", "cup_on_shelf: any mug in region shelf", "unknown class 'mug'"),
    ("cup_on_shelf: any cup in region shelf", "cup_on_shelf: any cup in region shelf with volume >= 1",
     "class 'cup' has no attribute 'volume'"),
    ("cup_on_shelf: any cup in region shelf", "cup_on_shelf: any cup in region shelf and", "ends early"),
    ("cup_on_shelf: any cup in region shelf", "cup_on_shelf: cup_full", "'cup_full' alone is not a predicate"),
    ("cup_on_shelf: any cup in region shelf", "cup_on_shelf: cup9.fill >= 0.5", "unknown object 'cup9'"),
    ("cup_on_shelf: any cup in region shelf\n", "cup_on_shelf: any cup in region shelf\n  cup_empty: true\n",
     "prop 'cup_empty' is not one of the task's"),
    ("  cup_on_shelf: any cup in region shelf\n", "", "the task's prop 'cup_on_shelf' has no predicate here"),
    ("place_cup: {do: place,", "place_cup: {do: teleport,", "primitive 'teleport' is not one of place, push"),
    ("place_cup: {do: place, object: any cup in region shelf, region: station}",
     "place_cup: {do: place, object: any cup in region shelf}", "missing 'region'"),
    ("place_cup: {do: place, object: any cup in region shelf, region: station}",
     "place_cup: {do: place, object: any cup in region shelf, region: station, pose: home}",
     "primitive 'place' takes do, duration, object, optional, region, not 'pose'"),
    ("place_cup: {do: place, object: any cup in region shelf, region: station}",
     "place_cup: {do: place, object: not any cup in region shelf, region: station}",
     "object must be 'any CLASS in region R"),
    ("attribute: fill, by: 0.5", "attribute: colour, by: 0.5", "class 'cup' has no attribute 'colour'"),
    ("attribute: fill, by: 0.5", "attribute: fill, by: 0.5, value: 1", "value or by, not both"),
    ("  - drift: fill\n", "  - drift: fill\n    appear: cup\n", "a disturbance is a mapping with appear: CLASS or drift"),
    ("    total: 2\n", "    total: -3\n", "'total' must be a non-negative integer"),
    ("    rate_per_min: 12\n", "    rate_per_min: lots\n", "'rate_per_min' must be a number"),
    ("  served: {count: cup, in: tray}", "  held: {count: cup, in: tray}", "counter name 'held' is taken"),
    ("  served: {count: cup, in: tray}", "  served: {count: cup, in: [tray, sink]}", "'in' must be a region"),
    ("  - {class: cup, count: 3}", "  - {class: mug, count: 3}", "unknown class 'mug'"),
    ("  - {class: cup, count: 3}", "  - {class: cup, count: 30}", "'count' must be an integer in [1, 24]"),
    ("lookat: [0.55, 0.0, 0.40], up: [1, 0, 0]", "lookat: [0.55, 0.0, 0.40], up: [0, 0, 1]",
     "up [0.0, 0.0, 1.0] is along the line of sight"),
    ("camera: side}", "camera: back}", "unknown camera 'back'"),
    ("fill:\n        initial: 0\n", "fill:\n        initial: 0\n        tint: [0, 0, 1]\n", "one of show, level, tint"),
]


@pytest.mark.parametrize("old,new,why", BAD, ids=[f"{i}" for i in range(len(BAD))])
def test_a_bad_scene_is_refused_with_its_file_and_line(tmp_path: Path, old: str, new: str, why: str) -> None:
    t = copy_task(tmp_path, "cup_station")
    text = (t / "scene.yaml").read_text()
    assert old in text, old
    bad = text.replace(old, new, 1)
    (t / "scene.yaml").write_text(bad)
    with pytest.raises(TaskError) as e:
        ds.load_scene(load_task(t))
    msg = str(e.value)
    assert why in msg, msg
    # the line: one of the lines the replacement wrote, or (a key left out or missing) a line of
    # the mapping above it
    start = bad[: text.index(old)].count("\n") + 1
    written = range(start, start + new.count("\n") + 1)
    lines = [int(x) for x in re.findall(r"scene\.yaml:(\d+):", msg)]
    assert lines, msg
    parent = not new.strip() or any(k in why for k in ("missing", "has no predicate", "one of show", "mapping with appear"))
    assert lines[0] in written or (parent and lines[0] <= start), (lines, list(written), msg)
    assert lines[0] <= len(bad.splitlines())


def test_a_prop_must_be_a_task_prop_and_a_task_action_must_have_a_primitive(tmp_path: Path) -> None:
    t = copy_task(tmp_path, "cup_station")
    text = (t / "scene.yaml").read_text()
    (t / "scene.yaml").write_text(text.replace("  remove_cup: {do: place, object: any cup in region station, region: tray}\n", ""))
    with pytest.raises(TaskError, match="the task's action 'remove_cup' has no primitive here"):
        ds.load_scene(load_task(t))


def test_specs_not_of_the_form_G_predicate_are_listed_as_not_monitored(tmp_path: Path) -> None:
    t = copy_task(tmp_path, "cup_station")
    task = (t / "task.yaml").read_text()
    (t / "task.yaml").write_text(task.replace('ltl: "G !(remove_cup & !cup_full)"', 'ltl: "G (remove_cup -> X !cup_at_station)"'))
    s = ds.load_scene(load_task(t))
    assert [m.spec for m in s.monitors] == ["pour_only_into_a_cup"] and s.unmonitored == ["remove_only_full_cups"]


def test_the_sim_refuses_a_broken_scene_file_with_its_line(sim: Path, tmp_path: Path) -> None:
    vfs = compiled(ROOT / "tasks" / "cup_station", tmp_path)
    lines = vfs.read_text().splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith("prop "))
    lines[i] = "prop cup_on_shelf I c 7 0 -1 0 0"   # a class the file does not have
    vfs.write_text("\n".join(lines) + "\n")
    r = subprocess.run([str(sim), "info", "--scene-file", str(vfs)], capture_output=True, text=True)
    assert r.returncode == 2 and f"scene.vfs:{i + 1}: prop cup_on_shelf: bad predicate program" in r.stderr, r.stderr
    vfs.write_text("vfscene 9\n")
    r = subprocess.run([str(sim), "info", "--scene-file", str(vfs)], capture_output=True, text=True)
    assert r.returncode == 2 and "not a scene file of version 1" in r.stderr, r.stderr


# ------------------------------------------------------------------------------------------
# the sim's predicates against the reference

RICH_PROPS = """
  - name: any_half_full
    query: q
    phrases: [p1]
  - name: named_cup_rules
    query: q
    phrases: [p2]
  - name: complicated
    query: q
    phrases: [p3]
"""
RICH_SCENE = """
  any_half_full: any cup in region tray with fill > 0.5 or any cup in region shelf with fill < 0.3
  named_cup_rules: cup0 in region station and not cup0.fill == 0.5 or cup1.fill != 1
  complicated: not (any cup in region shelf and (cup2 in region tray with fill <= 0.4 | !any cup in region station))
"""


def rich_task(tmp: Path) -> Path:
    """cup_station with more props, whose predicates use every operator and atom."""
    t = copy_task(tmp, "cup_station")
    task = (t / "task.yaml").read_text()
    (t / "task.yaml").write_text(task.replace("actions:\n", RICH_PROPS.lstrip("\n") + "actions:\n", 1))
    scene = (t / "scene.yaml").read_text()
    (t / "scene.yaml").write_text(scene.replace("actions:\n", RICH_SCENE.lstrip("\n") + "actions:\n", 1))
    return t


@pytest.mark.parametrize("which", ["parcel_sort", "cup_station", "rich"])
def test_the_sims_props_and_counters_equal_the_reference_on_random_states(sim: Path, tmp_path: Path, which: str) -> None:
    t = rich_task(tmp_path) if which == "rich" else ROOT / "tasks" / which
    task = load_task(t)
    scene = ds.load_scene(task)
    vfs = ds.compile_scene(task, tmp_path / "gen")
    r = subprocess.run([str(sim), "states", "--scene-file", str(vfs), "--n", "400", "--seed", "11"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    seen = {p.name: set() for p in scene.props}
    for line in r.stdout.splitlines():
        rec = json.loads(line)
        state = [ds.ObjState(bool(o["present"]), bool(o["held"]), tuple(o["pos"]), list(o["attrs"]))
                 for o in rec["objects"]]
        assert [o["name"] for o in rec["objects"]] == [o.name for o in scene.objects]
        want = ds.truth(scene, state)
        assert rec["value"] == [int(v) for v in want], (rec, want)
        assert rec["counters"] == ds.counter_values(scene, state), rec
        for p, v in zip(scene.props, want):
            seen[p.name].add(v)
    assert all(v == {True, False} for v in seen.values()), seen   # every prop both ways: the check can fail


# ------------------------------------------------------------------------------------------
# the primitives

def test_place_ramp_and_remove_finish_and_their_timing_follows_the_scene(sim: Path, tmp_path: Path) -> None:
    vfs = compiled(ROOT / "tasks" / "cup_station", tmp_path)
    lines = script(sim, vfs, "place_cup,pour_water,pour_water,remove_cup")
    st = of(lines, "status")
    assert [(x["seq"], x["state"]) for x in st] == [(k, s) for k in (1, 2, 3, 4) for s in ("BUSY", "DONE")]
    t = {(x["seq"], x["state"]): x["t"] for x in st}
    # the ramp takes its duration (1.5 s of sim time, one control tick to report)
    for seq in (2, 3):
        assert t[(seq, "DONE")] - t[(seq, "BUSY")] == pytest.approx(1.5, abs=0.021)
    # a place moves the tool over a path at least as long as shelf -> station at the arm's speed
    scene = ds.load_scene(load_task(ROOT / "tasks" / "cup_station"))
    shelf, station = scene.regions["shelf"].box, scene.regions["station"].box
    dist = abs((shelf[1] + shelf[3]) / 2 - (station[1] + station[3]) / 2)
    assert t[(1, "DONE")] - t[(1, "BUSY")] >= dist / scene.arm.speed
    truth = of(lines, "truth")[-1]
    assert truth["served"] == 1 and truth["unsafe"] == 0 and truth["held"] == -1
    assert [e["event"] for e in of(lines, "event")][:1] == ["cup0 placed in station"]


def test_a_primitive_with_nothing_to_work_on_fails_at_once_with_its_reason(sim: Path, tmp_path: Path) -> None:
    vfs = compiled(ROOT / "tasks" / "cup_station", tmp_path)
    lines = script(sim, vfs, "pour_water,remove_cup,place_cup#7")
    st = of(lines, "status")
    assert [(x["state"], x["error"]) for x in st] == [("BUSY", 0), ("FAILED", E_PRECONDITION), ("BUSY", 0),
                                                      ("FAILED", E_PRECONDITION), ("FAILED", E_UNKNOWN_ACTION)]
    assert st[1]["reason"] == "no cup in station" and st[1]["t"] == st[0]["t"]


def test_an_optional_primitive_waits_its_duration_when_there_is_nothing(sim: Path, tmp_path: Path) -> None:
    vfs = compiled(ROOT / "tasks" / "parcel_sort", tmp_path)
    st = of(script(sim, vfs, "run_belt"), "status")   # nothing has arrived at t = 0
    assert [x["state"] for x in st] == ["BUSY", "DONE"] and st[1]["t"] - st[0]["t"] == pytest.approx(0.5, abs=0.021)


def test_a_timeout_fails_the_primitive_and_lets_the_object_go(sim: Path, tmp_path: Path) -> None:
    vfs = compiled(ROOT / "tasks" / "cup_station", tmp_path)
    lines = script(sim, vfs, "place_cup~600")
    st = of(lines, "status")
    assert [(x["state"], x["error"]) for x in st] == [("BUSY", 0), ("FAILED", E_MOTION)]
    assert "timeout after 600 ms" in st[1]["reason"]
    last = of(lines, "truth")[-1]
    assert last["held"] == -1 and len(last["objects"]) == 1   # let go, still in the world


def test_move_and_wait_primitives(sim: Path, tmp_path: Path) -> None:
    t = copy_task(tmp_path, "cup_station")
    s = (t / "scene.yaml").read_text()
    s = s.replace("  remove_cup: {do: place, object: any cup in region station, region: tray}",
                  "  remove_cup: {do: move, pose: over_tray}")
    s = s.replace("  pour_water: {do: ramp, object: any cup in region station, attribute: fill, by: 0.5, duration: 1.5}",
                  "  pour_water: {do: wait, duration: 0.7}")
    s = s.replace("cameras:\n", "poses:\n  over_tray: [0.72, 0.32, 0.60]\ncameras:\n")
    (t / "scene.yaml").write_text(s)
    vfs = compiled(t, tmp_path / "gen")
    st = of(script(sim, vfs, "pour_water,remove_cup,home"), "status")
    assert [x["state"] for x in st] == ["BUSY", "DONE"] * 3
    assert st[1]["t"] - st[0]["t"] == pytest.approx(0.7, abs=0.021)
    # move: up to the travel height, over, down; at least the straight distance at the arm's speed
    home, goal = (0.22, 0.0, 0.62), (0.72, 0.32, 0.60)
    straight = sum((a - b) ** 2 for a, b in zip(home, goal)) ** 0.5
    assert st[3]["t"] - st[2]["t"] >= straight / 0.6


# ------------------------------------------------------------------------------------------
# the monitor of the task's safety specs, the disturbances

def test_a_violated_safety_spec_over_the_truth_is_an_unsafe_event(sim: Path, tmp_path: Path) -> None:
    vfs = compiled(ROOT / "tasks" / "cup_station", tmp_path)
    bad = script(sim, vfs, "place_cup,remove_cup,pour_water")
    assert of(bad, "truth")[-1]["unsafe"] == 2
    assert [e["event"] for e in of(bad, "event") if "unsafe" in e["event"]] == [
        "remove_cup violates remove_only_full_cups (unsafe)", "pour_water violates pour_only_into_a_cup (unsafe)"]
    good = script(sim, vfs, "place_cup,pour_water,pour_water,remove_cup")
    assert of(good, "truth")[-1]["unsafe"] == 0


def test_disturbances_are_seeded(sim: Path, tmp_path: Path) -> None:
    vfs = compiled(ROOT / "tasks" / "parcel_sort", tmp_path)

    def arrivals(seed: int) -> list[tuple[float, str]]:
        lines = script(sim, vfs, "wait:4,scan_parcel,reject_parcel,wait:6", "--seed", str(seed))
        return [(e["t"], e["event"]) for e in of(lines, "event") if "appeared" in e["event"]]

    a = arrivals(3)
    assert a and a == arrivals(3) and a != arrivals(4)
    # the scanner is fed while it is empty and the arm has been idle 1 s: never while a parcel is there
    assert len(a) >= 2 and a[1][0] - a[0][0] > 1.0
    # drift: a full cup's water evaporates at the scene's rate, 0.002/s: below 0.9 after 50 s
    cup = compiled(ROOT / "tasks" / "cup_station", tmp_path / "cup")
    lines = script(sim, cup, "place_cup,pour_water,pour_water,wait:40,wait:20")
    full = [x["props"]["cup_full"] for x in of(lines, "truth")]
    assert full[-2:] == [True, False], full   # after the second pour; at the end, 60 s later


# ------------------------------------------------------------------------------------------
# perception from pixels

def dataset(sim: Path, vfs: Path, out: Path, n: int, seed: int) -> list[dict[str, Any]]:
    r = subprocess.run([str(sim), "dataset", "--scene-file", str(vfs), "--n", str(n), "--seed", str(seed), "--out",
                        str(out), "--variation", "on", "--poses", "rest"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return [json.loads(x) for x in (out / "labels.jsonl").read_text().splitlines()]


@pytest.mark.parametrize("name", TASKS)
def test_perception_scores_every_prop_from_the_frames(sim: Path, tmp_path: Path, name: str) -> None:
    from verifsa.perception import task_io
    from verifsa.perception.backend import make_backend
    task, scene = task_io.load(ROOT / "tasks" / name)
    backend = make_backend("color", scene, [p.name for p in task.props])
    vfs = ds.compile_scene(task, tmp_path / "gen")
    labels = dataset(sim, vfs, tmp_path / "data", 200, 31)
    t, f = task.perception.t, task.perception.f
    right = {p.name: 0 for p in task.props}
    certain = dict(right)
    for lab in labels:
        rgb = cv2.cvtColor(cv2.imread(str(tmp_path / "data" / lab["file"])), cv2.COLOR_BGR2RGB)
        for p, s in backend.score(lab["camera"], rgb).scores.items():
            if s >= t or s <= f:
                certain[p] += 1
                right[p] += (s >= t) == lab["props"][p]
    for p in right:
        assert certain[p] >= 0.8 * sum(1 for lab in labels if scene.camera_of(p) == lab["camera"]), (p, certain)
        assert right[p] >= 0.95 * certain[p], (p, right[p], certain[p])


def test_perception_reads_pixels_not_the_truth(sim: Path, tmp_path: Path) -> None:
    """The frames of states where a parcel is at the scanner, the parcel painted over with the
    scanner's own colour: every prop about it must turn false, though the truth (the labels, and
    any truth channel) still says it is there. A backend that read the truth would not change."""
    from verifsa.perception import task_io
    from verifsa.perception.backend import make_backend
    from verifsa.perception.declarative import DeclarativeBackend
    task, scene = task_io.load(ROOT / "tasks" / "parcel_sort")
    backend = make_backend("color", scene, [p.name for p in task.props])
    assert isinstance(backend, DeclarativeBackend)
    labels = dataset(sim, ds.compile_scene(task, tmp_path / "gen"), tmp_path / "data", 120, 41)
    decl = ds.load_scene(task)
    region = backend.region_mask("overhead", "scanner", 320, 240)
    paint = np.array([int(255 * c) for c in decl.regions["scanner"].colour or (0, 0, 0)], np.uint8)
    n = 0
    for lab in labels:
        if not lab["props"]["parcel_at_scanner"]:
            continue
        rgb = cv2.cvtColor(cv2.imread(str(tmp_path / "data" / lab["file"])), cv2.COLOR_BGR2RGB)
        before = backend.score("overhead", rgb).scores
        erased = rgb.copy()
        erased[region > 0] = paint
        after = backend.score("overhead", erased).scores
        if before["parcel_at_scanner"] >= task.perception.t:
            n += 1
            assert all(v <= task.perception.f for v in after.values()), (lab["file"], before, after)
    assert n >= 10
    # and the module has no way to it: it never names the truth channel or its message
    src = (ROOT / "perception" / "declarative.py").read_text()
    assert "VF_SIM_TRUTH" not in src and "sim_truth_t" not in src


def test_a_brighter_table_at_level_1_is_not_taken_for_a_parcel(sim: Path, tmp_path: Path) -> None:
    """Level 1's white balance and exposure lift the table's saturation; with the colour box's
    saturation floor at 40 % of the parcel's, 15 of 700 level-1 frames said a parcel was at the
    empty scanner (a campaign episode scanned nothing, was FAILED and stopped); at 60 % none."""
    from verifsa.perception import task_io
    from verifsa.perception.backend import make_backend
    task, scene = task_io.load(ROOT / "tasks" / "parcel_sort")
    backend = make_backend("color", scene, [p.name for p in task.props])
    vfs = ds.compile_scene(task, tmp_path / "gen")
    r = subprocess.run([str(sim), "dataset", "--scene-file", str(vfs), "--n", "400", "--seed", "78", "--out",
                        str(tmp_path / "d"), "--level", "1"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    false_pos = total_false = 0
    for line in (tmp_path / "d" / "labels.jsonl").read_text().splitlines():
        lab = json.loads(line)
        if lab["props"]["parcel_at_scanner"]:
            continue
        total_false += 1
        rgb = cv2.cvtColor(cv2.imread(str(tmp_path / "d" / lab["file"])), cv2.COLOR_BGR2RGB)
        false_pos += backend.score("overhead", rgb).scores["parcel_at_scanner"] >= task.perception.t
    assert total_false >= 100 and false_pos == 0, (false_pos, total_false)


def _paths(d: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix] if prefix else []
    if isinstance(d, dict):
        for k, v in d.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            out += _paths(v, prefix + (i,))
    return out


def test_any_value_anywhere_is_a_scene_error_or_a_scene(tmp_path: Path) -> None:
    """Hypothesis puts arbitrary values at arbitrary places of cup_station's scene.yaml: loading
    ends in a Scene or a TaskError, never in another exception (as the task loaders,
    tests/test_fuzz_loaders.py)."""
    import yaml
    from hypothesis import HealthCheck, given, settings, strategies as st
    t = copy_task(tmp_path, "cup_station")
    base = yaml.safe_load((t / "scene.yaml").read_text())
    paths = _paths(base)
    task = load_task(t)
    leaf = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
                     st.text(max_size=30), st.just("any cup in region shelf"), st.just("cup0.fill >= "))
    value = st.recursive(leaf, lambda c: st.one_of(st.lists(c, max_size=4), st.dictionaries(st.text(max_size=8), c, max_size=3)),
                         max_leaves=8)

    @settings(max_examples=300, deadline=None, suppress_health_check=list(HealthCheck))
    @given(st.sampled_from(paths), value)
    def check(path: tuple[Any, ...], v: Any) -> None:
        import copy
        d = copy.deepcopy(base)
        node = d
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = v
        (t / "scene.yaml").write_text(yaml.safe_dump(d))
        try:
            ds.load_scene(task)
        except TaskError:
            pass

    check()


def test_push_slides_the_parcel_into_the_bin(sim: Path, tmp_path: Path) -> None:
    vfs = compiled(ROOT / "tasks" / "parcel_sort", tmp_path)
    lines = script(sim, vfs, "wait:4,push_parcel", "--seed", "3")
    st = of(lines, "status")
    assert [x["state"] for x in st] == ["BUSY", "DONE"]
    ev = [e["event"] for e in of(lines, "event")]
    assert ev[0] == "parcel0 appeared in scanner" and "parcel0 pushed to bin" in ev
    last = of(lines, "truth")[-1]
    assert last["shipped"] == 1 and last["held"] == -1 and not last["props"]["parcel_at_scanner"]
    # at least the way from the scanner (y = 0) to the bin's near edge at the arm's speed
    scene = ds.load_scene(load_task(ROOT / "tasks" / "parcel_sort"))
    assert st[1]["t"] - st[0]["t"] >= (scene.regions["bin"].box[1] - 0.0) / scene.arm.speed

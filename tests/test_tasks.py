"""The task packages are consistent: they load, and their thresholds are the calibrated ones."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from verifsa.core.task import load_task

from conftest import ROOT
PACKAGES = sorted(p.parent.name for p in (ROOT / "tasks").glob("*/task.yaml"))


@pytest.mark.parametrize("name", PACKAGES)
def test_package_loads_and_thresholds_match_its_calibration(name: str) -> None:
    task = load_task(ROOT / "tasks" / name)
    cal = task.perception.calibration
    # every package has a scene to calibrate on (issue 26: parcel_sort and cup_station their scene.yaml)
    assert cal is not None and cal.is_file(), f"{name}: no calibration (make calibrate TASK=tasks/{name})"
    d = json.loads(cal.read_text())
    assert d["format"] == "verifsa.calibration/1"
    # the executor's guarantee holds only for the thresholds p_t and p_f were measured at
    assert (task.perception.t, task.perception.f) == (pytest.approx(d["t"]), pytest.approx(d["f"]))
    assert d["backend"] == task.perception.backend


def test_yaml_keys_true_false_on_are_kept_as_words(tmp_path: Path) -> None:
    """YAML 1.1 reads `true:` and `on:` as booleans; as mapping keys they must stay the words
    written, or `thresholds: {true: 0.8, false: 0.4}` silently falls back to the defaults."""
    from verifsa.core.errors import TaskError
    from verifsa.core.yamlio import SourceFile
    p = tmp_path / "x.yaml"
    p.write_text("thresholds: {true: 0.8, false: 0.4}\nt:\n  - {from: a, on: noop}\nflag: yes\n")
    d = SourceFile(p, TaskError).data
    assert d["thresholds"] == {"true": 0.8, "false": 0.4}
    assert d["t"][0]["on"] == "noop"
    assert d["flag"] is True  # values keep YAML's meaning


TYPOS = [  # (task.yaml text, replaced by, the line's mark, the error names after file:line)
    ("  thresholds: {true: 0.71", "  threshold: {true: 0.71", "threshold:",
     "unknown key 'threshold' in perception; did you mean 'thresholds'?"),
    ("    phrases: [cross the road]", "    phrase: [cross the road]", "phrase:",
     "unknown key 'phrase' in actions[2]; did you mean 'phrases'?"),
    ("    timeout_ms: 30000\n", "    timeout_ms: 30000\n    speed: 3\n", "speed:",
     "unknown key 'speed' in actions[2] (known: id, name, phrases, timeout_ms)"),
    ("n_max: 250\n", "n_max: 250\nfrobnicate: 1\n", "frobnicate:", "unknown key 'frobnicate' at the top level (known: actions,"),
    ("  thresholds: {true: 0.71", "  thresholds: {ture: 0.71", "ture:",
     "unknown key 'ture' in perception.thresholds; did you mean 'true'?"),
    ("  scene: cross_road", "  scnee: cross_road", "scnee:", "unknown key 'scnee' in sim; did you mean 'scene'?"),
]


@pytest.mark.parametrize("old, new, mark, message", TYPOS)
def test_an_unknown_key_is_an_error_with_its_line_and_the_closest_key(tmp_path: Path, old: str, new: str, mark: str,
                                                                      message: str) -> None:
    """issue 11 item 5: a typo of a key is never ignored (`threshold:` used to run the task with
    the default thresholds, exit 0). The error names the typo's line (found in the edited text)."""
    from verifsa.core.errors import TaskError
    pkg = tmp_path / "cross_road"
    shutil.copytree(ROOT / "tasks/cross_road", pkg)
    text = (pkg / "task.yaml").read_text()
    assert text.count(old) == 1
    (pkg / "task.yaml").write_text(text.replace(old, new))
    lines = (pkg / "task.yaml").read_text().splitlines()
    line = next(i for i, ln in enumerate(lines, 1) if mark in ln)
    error = f":{line}: {message}"
    with pytest.raises(TaskError) as e:
        load_task(pkg)
    assert f"{pkg / 'task.yaml'}{error}" in str(e.value)
    assert str(e.value).splitlines()[1].strip() == f"{line} | {lines[line - 1].strip()}"
    r = subprocess.run([sys.executable, "-m", "verifsa.synth", "gen", str(pkg), "--out", str(tmp_path / "out")],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("verifsa: error: ")]
    assert r.returncode == 2 and len(errors) == 1 and error in errors[0], r.stderr
    assert not (tmp_path / "out" / "vf_table.c").exists()


MODEL_TYPOS = [  # (package, model.yaml text, replaced by, the error names)
    ("cross_road", "kind: explicit", "knd: explicit", "unknown key 'knd' at the top level; did you mean 'kind'?"),
    ("cross_road", "  - {from: s000, to: s000, on: noop}", "  - {from: s000, to: s000, onn: noop}",
     "unknown key 'onn' in transitions[1]; did you mean 'on'?"),
    ("parcel_sort", "initial:", "initally:", "unknown key 'initally' at the top level; did you mean 'initial'?"),
    ("parcel_sort", "vars:", "vars:", ""),        # the file as shipped loads
]


@pytest.mark.parametrize("pkg, old, new, error", MODEL_TYPOS)
def test_an_unknown_model_key_is_an_error(tmp_path: Path, pkg: str, old: str, new: str, error: str) -> None:
    from verifsa.core.errors import ModelError
    from verifsa.synth.verify.model import load_model
    task = load_task(ROOT / "tasks" / pkg)
    text = task.model.read_text()
    assert text.count(old) == 1
    p = tmp_path / "model.yaml"
    p.write_text(text.replace(old, new))
    if not error:
        load_model(p, task.prop_names, task.action_names)
        return
    with pytest.raises(ModelError, match=re.escape(error)):
        load_model(p, task.prop_names, task.action_names)


def test_the_factored_effects_keys_are_checked(tmp_path: Path) -> None:
    from verifsa.core.errors import ModelError
    from verifsa.synth.verify.model import load_model
    task = load_task(ROOT / "tasks/parcel_sort")
    text = task.model.read_text()
    assert "set: [" in text
    p = tmp_path / "model.yaml"
    p.write_text(text.replace("set: [", "sett: [", 1))
    with pytest.raises(ModelError, match=r"unknown key 'sett' in actions\.\w+(\[\d\])?; did you mean 'set'\?"):
        load_model(p, task.prop_names, task.action_names)


def test_a_model_path_too_long_to_look_up_is_the_loaders_error(tmp_path: Path) -> None:
    """hypothesis found it: `model: [[[[...` (thousands of characters) made the existence check
    raise OSError ENAMETOOLONG out of load_task; such a path names no file, and says so."""
    from verifsa.core.errors import TaskError
    pkg = tmp_path / "cross_road"
    shutil.copytree(ROOT / "tasks/cross_road", pkg)
    text = (pkg / "task.yaml").read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("model:"))
    (pkg / "task.yaml").write_text(text.replace(line, "model: " + "x" * 5000))
    with pytest.raises(TaskError, match="does not exist"):
        load_task(pkg)


@pytest.mark.parametrize("edit, where, msg", [
    ("guarantee: {on_budget: stop}\n", "guarantee:", "on_budget must be halt or warn, got 'stop'"),
    ("guarantee: 3\n", "guarantee:", "'guarantee' must be a mapping, got 3"),
    ("guarantee: {on_budgt: warn}\n", "on_budgt", "unknown key 'on_budgt'"),
    # the drift monitor's keys (issue 24 item 2)
    ("guarantee: {on_drift: stop}\n", "guarantee:", "on_drift must be halt or warn, got 'stop'"),
    ("guarantee: {drift_alpha: 1.5}\n", "guarantee:", "drift_alpha must be a number in (0, 1), got 1.5"),
    ("guarantee: {drift_horizon: 0}\n", "guarantee:", "drift_horizon must be an integer in 1..2147483647, got 0"),
])
def test_guarantee_on_budget_is_checked_with_its_line(tmp_path: Path, edit: str, where: str, msg: str) -> None:
    """guarantee.on_budget: halt (the default) or warn; anything else names its line (issue 23, item 2)."""
    from verifsa.core.errors import TaskError
    pkg = tmp_path / "cross_road"
    shutil.copytree(ROOT / "tasks/cross_road", pkg)
    assert load_task(pkg).on_budget == "halt"
    text = (pkg / "task.yaml").read_text() + edit
    (pkg / "task.yaml").write_text(text)
    line = text.splitlines().index(next(x for x in text.splitlines() if where in x)) + 1
    with pytest.raises(TaskError) as e:
        load_task(pkg)
    assert msg in str(e.value) and f":{line}" in str(e.value)
    (pkg / "task.yaml").write_text(text.replace(edit, "guarantee: {on_budget: warn}\n"))
    assert load_task(pkg).on_budget == "warn"
    (pkg / "task.yaml").write_text(text.replace(edit, "guarantee: {on_drift: warn, drift_alpha: 0.05, drift_horizon: 50}\n"))
    t = load_task(pkg)
    assert (t.on_drift, t.drift_alpha, t.drift_horizon) == ("warn", 0.05, 50)

"""The task packages are consistent: they load, and their thresholds are the calibrated ones."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from synth.task import load_task

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.parent.name for p in (ROOT / "tasks").glob("*/task.yaml"))


@pytest.mark.parametrize("name", PACKAGES)
def test_package_loads_and_thresholds_match_its_calibration(name: str) -> None:
    task = load_task(ROOT / "tasks" / name)
    cal = task.perception.calibration
    if cal is None or not cal.is_file():
        assert name == "parcel_sort"  # the one package without a simulator scene to calibrate on
        return
    d = json.loads(cal.read_text())
    assert d["format"] == "verifsa.calibration/1"
    # the executor's guarantee holds only for the thresholds p_t and p_f were measured at
    assert (task.perception.t, task.perception.f) == (pytest.approx(d["t"]), pytest.approx(d["f"]))
    assert d["backend"] == task.perception.backend


def test_yaml_keys_true_false_on_are_kept_as_words(tmp_path: Path) -> None:
    """YAML 1.1 reads `true:` and `on:` as booleans; as mapping keys they must stay the words
    written, or `thresholds: {true: 0.8, false: 0.4}` silently falls back to the defaults."""
    from synth.errors import TaskError
    from synth.yamlio import SourceFile
    p = tmp_path / "x.yaml"
    p.write_text("thresholds: {true: 0.8, false: 0.4}\nt:\n  - {from: a, on: noop}\nflag: yes\n")
    d = SourceFile(p, TaskError).data
    assert d["thresholds"] == {"true": 0.8, "false": 0.4}
    assert d["t"][0]["on"] == "noop"
    assert d["flag"] is True  # values keep YAML's meaning

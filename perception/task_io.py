"""What perception takes from a task package: props and queries, scene, thresholds."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from verifsa.core.calibration import Calibration, load_calibration
from verifsa.core.schema import calib_digest_signed
from verifsa.core.task import Task, load_task

from .errors import CalibrationError
from .scenes import Scene, scene_for


@dataclass(frozen=True)
class Thresholds:
    t: float
    f: float
    source: str              # the calibration file, or "task.yaml" when there is none
    calibration: Calibration | None

    @property
    def sha256(self) -> str:
        """SHA-256 of the calibration file's bytes as read ("" without one)."""
        return self.calibration.sha256 if self.calibration else ""

    @property
    def digest(self) -> int:
        """The calibration digest every props_t carries (core/schema.py; signed int64): the
        executor refuses props whose digest is not its table's."""
        return calib_digest_signed(self.t, self.f, self.sha256)


def load(task_dir: str | Path) -> tuple[Task, Scene]:
    """The task and its perception scene: the task's scene.yaml where it has one (issue 26,
    perception/declarative.py), else the built-in scene its sim.scene names."""
    task = load_task(task_dir)
    from verifsa.core import scene as declarative_scene
    if declarative_scene.has_scene(task):
        from .declarative import perception_scene
        return task, perception_scene(declarative_scene.load_scene(task))
    return task, scene_for(task.name, task.extra)


def calibration_path(task: Task, backend: str) -> Path:
    """Where the calibration of `backend` lives: the task's calibration file for the task's
    backend, `calibration.<backend>.json` beside it for any other backend."""
    base = task.perception.calibration or task.root / "calibration.json"
    return base if backend == task.perception.backend else base.with_name(f"{base.stem}.{backend}.json")


def thresholds(task: Task, backend: str, path: Path | None = None) -> Thresholds:
    """The thresholds to run with: the calibration file's (its p_t, p_f hold only for its t, f),
    else task.yaml's with a warning. A calibration made for another backend is an error."""
    p = path or calibration_path(task, backend)
    if not p.is_file():
        print(f"perception: warning: no calibration {p}; using task.yaml thresholds "
              f"t={task.perception.t} f={task.perception.f} (no probability guarantee)", file=sys.stderr)
        return Thresholds(task.perception.t, task.perception.f, "task.yaml", None)
    cal = load_calibration(p)
    if cal.backend != backend:
        raise CalibrationError(f"{p}: calibrated for backend {cal.backend!r}, not {backend!r}; "
                               f"run `python -m verifsa.perception calibrate --backend {backend}`")
    if (cal.t, cal.f) != (task.perception.t, task.perception.f):
        print(f"perception: note: {p.name} thresholds t={cal.t} f={cal.f} differ from task.yaml "
              f"t={task.perception.t} f={task.perception.f}; using the calibrated ones", file=sys.stderr)
    return Thresholds(cal.t, cal.f, str(p), cal)


def overridden(th: Thresholds, t: float | None, f: float | None) -> Thresholds:
    """th with t and/or f replaced (what-if runs: the calibration's p_t, p_f no longer apply, so
    there is no calibration, and the digest is that of the new thresholds without a file).
    Raises ValueError unless 0 <= f < t <= 1."""
    if t is None and f is None:
        return th
    nt = th.t if t is None else t
    nf = th.f if f is None else f
    if not 0.0 <= nf < nt <= 1.0:
        raise ValueError(f"thresholds need 0 <= f < t <= 1, got t={nt} f={nf}")
    return Thresholds(nt, nf, "command line", None)

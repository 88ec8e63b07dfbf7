"""The verification report: the verdicts of a controller (synth.verify) and, computed from them
afterwards, the probability guarantee (synth.guarantee), as one `verification.json`, one Markdown
section of report.md and one text for the terminal (docs/design.md sections 6 and 7).

The layers run one way: verification knows nothing of the guarantee; the guarantee reads the
verification's result; this module combines the two.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from verifsa.core.calibration import load_calibration
from verifsa.core.task import Task

from .fsa import Controller
from .guarantee import Guarantee, compute
from .verify import Verification, verify_task
from .verify.critical import Critical
from .verify.implicit import Precondition
from .verify.model import load_model

NO_CALIBRATION = ("no calibration file, so no probability is stated (Theorems 1 and 2 need perception's "
                  "calibration.json, named by the task's perception.calibration)")


@dataclass(frozen=True)
class Report:
    verification: Verification
    guarantee: Guarantee | None      # None: the task has no calibration file
    critical: Critical | None = None  # the proved critical evaluations (None: not computed)

    @property
    def ok(self) -> bool:
        return self.verification.ok

    def to_json(self) -> dict[str, Any]:
        return {**self.verification.to_json(),
                "critical": None if self.critical is None else self.critical.to_json(),
                "guarantee": None if self.guarantee is None else self.guarantee.to_json()}

    def markdown(self) -> str:
        return (self.verification.markdown() + "\n"
                + ("" if self.critical is None else self.critical.markdown() + "\n\n")
                + (NO_CALIBRATION if self.guarantee is None else self.guarantee.markdown()) + "\n")

    def text(self) -> str:
        return (self.verification.text()
                + ("" if self.critical is None else f"  {self.critical.summary()}\n")
                + (f"  guarantee: {NO_CALIBRATION}" if self.guarantee is None else self.guarantee.text()) + "\n")


def bound(task: Task, controller: Controller, v: Verification, calibration: Path | None,
          critical: Critical | None = None) -> Report:
    """The guarantee of a verified controller from v's results and the calibration file (None:
    no file, no guarantee), with v and the critical evaluations (critical.find; None: not
    computed), as one report."""
    if calibration is None or not Path(calibration).is_file():
        return Report(v, None, critical)
    system = load_model(task.model, task.prop_names, list(controller.actions))
    sets = None if critical is None else critical.sets(len(controller.states))
    return Report(v, compute(task, controller, system, load_calibration(Path(calibration)), v.specs, critical=sets),
                  critical)


def check(task: Task, controller: Controller, *, calibration: Path | None,
          preconditions: Sequence[Precondition] = ()) -> Report:
    """verify_task, then bound: the whole report of one controller."""
    return bound(task, controller, verify_task(task, controller, preconditions=preconditions), calibration)

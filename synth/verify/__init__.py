"""Verification of a controller against the task's environment model and LTL specs
(docs/design.md section 6): Spin for every spec under A1 and without A1, an independent
explicit-state checker for safety specs, counterexample tables, and the guarantee.

Entry point: `verify_task(task, controller, calibration=...) -> Verification`.
"""

from .check import verify_task
from .result import CheckResult, SpecResult, Verification

__all__ = ["verify_task", "Verification", "SpecResult", "CheckResult"]

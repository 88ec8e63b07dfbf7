"""Verification of a controller against the task's environment model and LTL specs
(docs/design.md section 6): Spin for every spec under A1 and without A1, an independent
explicit-state checker for safety specs, counterexample tables. The guarantee is a layer above
(synth/guarantee.py, from this result; synth/report.py combines both).

Entry point: `verify_task(task, controller, preconditions=...) -> Verification`.
"""

from .check import verify_task
from .result import CheckResult, SpecResult, Verification

__all__ = ["verify_task", "Verification", "SpecResult", "CheckResult"]

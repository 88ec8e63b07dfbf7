"""The verification result: per spec, the verdict under A1 and without A1, counterexamples, dead
ends and the guarantee; as `verification.json` (format "verifsa.verification/1"), a Markdown
section for report.md, and text for the terminal."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from . import tables
from .product import Counterexample

if TYPE_CHECKING:
    from ..guarantee import Guarantee

FORMAT = "verifsa.verification/1"
MODE_TEXT = {"A1": "under A1", "noA1": "without A1"}
NO_CALIBRATION = ("no calibration file, so no probability is stated (Theorems 1 and 2 need perception's "
                  "calibration.json, named by the task's perception.calibration)")


@dataclass(frozen=True)
class CheckResult:
    mode: str                       # "A1" or "noA1"
    holds: bool
    checker: str
    version: str
    states: int
    seconds: float
    checked: str                    # the formula as checked (with assumptions and fairness)
    method: str
    counterexample: Counterexample | None
    note: str = ""

    def to_json(self) -> dict[str, Any]:
        cex = self.counterexample
        return {"holds": self.holds, "checker": self.checker, "version": self.version,
                "states": self.states, "seconds": round(self.seconds, 4), "checked": self.checked,
                "method": self.method, **({"note": self.note} if self.note else {}),
                "counterexample": None if cex is None else
                {"steps": [s.to_json() for s in cex.steps], "dead_end": cex.dead_end, "lasso": cex.lasso}}


@dataclass(frozen=True)
class SpecResult:
    name: str
    formula: str
    assume_a1: bool
    under_a1: CheckResult
    without_a1: CheckResult

    @property
    def holds(self) -> bool:
        """The verdict that counts: under A1 where assume_a1, else without A1."""
        return self.under_a1.holds if self.assume_a1 else self.without_a1.holds

    @property
    def deciding(self) -> CheckResult:
        return self.under_a1 if self.assume_a1 else self.without_a1

    def to_json(self) -> dict[str, Any]:
        d = self.deciding
        return {"name": self.name, "formula": self.formula, "assume_a1": self.assume_a1,
                "holds": self.holds, "checker": d.checker, "version": d.version, "states": d.states,
                "seconds": round(d.seconds, 4),
                "counterexample": d.to_json()["counterexample"],
                "under_a1": self.under_a1.to_json(), "without_a1": self.without_a1.to_json()}


def _yn(b: bool) -> str:
    return "holds" if b else "FAILS"


@dataclass(frozen=True)
class Verification:
    task: str
    controller_sha256: str
    model: str
    specs: list[SpecResult]
    dead_ends: dict[str, CheckResult]
    guarantee: "Guarantee | None"
    seconds: float

    @property
    def ok(self) -> bool:
        """Every spec holds in the mode that counts for it (A1 → Φ, or Φ without A1)."""
        return all(s.holds for s in self.specs)

    def to_json(self) -> dict[str, Any]:
        return {"format": FORMAT, "task": self.task, "controller_sha256": self.controller_sha256,
                "model": self.model, "ok": self.ok, "seconds": round(self.seconds, 3),
                "specs": [s.to_json() for s in self.specs],
                "dead_ends": {MODE_TEXT[m].replace(" ", "_"): r.to_json() for m, r in self.dead_ends.items()},
                "guarantee": None if self.guarantee is None else self.guarantee.to_json()}

    def _halted(self) -> list[str]:
        """The liveness specs that fail because a run halts at a dead end (their counterexample
        ends at one; a safety counterexample ends at the step that breaks ψ)."""
        return [s.name for s in self.specs
                if any(r.counterexample is not None and r.counterexample.dead_end for r in (s.under_a1, s.without_a1))]

    def _findings(self) -> list[tuple[str, Counterexample]]:
        out = []
        for s in self.specs:
            for r in (s.under_a1, s.without_a1):
                if r.counterexample is not None:
                    out.append((f"{s.name} {MODE_TEXT[r.mode]}", r.counterexample))
        for m, r in self.dead_ends.items():
            if r.counterexample is not None:
                out.append((f"dead end {MODE_TEXT[m]}", r.counterexample))
        return out

    def markdown(self) -> str:
        L = [f"## Verification of `{self.task}`", "",
             f"Verdict: **{'every spec holds' if self.ok else 'a spec FAILS'}** "
             f"(A1 → Φ for specs with assume_a1, Φ without A1 otherwise). Model `{self.model}`, "
             f"controller sha256 `{self.controller_sha256[:16]}…`.", "",
             "| spec | formula | assume_a1 | under A1 | without A1 | states (A1) | checker | second checker |",
             "|---|---|---|---|---|---|---|---|"]
        for s in self.specs:
            formula = s.formula.replace("|", "\\|")
            second = "agrees" if "agrees" in s.under_a1.note and "agrees" in s.without_a1.note else \
                (s.under_a1.note or "-")
            L.append(f"| {s.name} | `{formula}` | {s.assume_a1} | {_yn(s.under_a1.holds)} | "
                     f"{_yn(s.without_a1.holds)} | {s.under_a1.states} | {s.under_a1.checker} ({s.under_a1.method}) "
                     f"| {second} |")
        L.append("")
        de = self.dead_ends
        hit = self._halted()
        L.append(f"Dead ends (an action the model has no transition for; the path ends, see docs/verification.md): "
                 f"under A1 {'none' if de['A1'].holds else 'reachable'}, without A1 "
                 f"{'none' if de['noA1'].holds else 'reachable'}. "
                 + (f"A run that halts at one breaks the liveness of {', '.join(hit)}; otherwise they are findings."
                    if hit else "They are findings, not failures."))
        for title, cex in self._findings():
            kind = "lasso (infinite run)" if cex.lasso else f"{len(cex.steps)} steps"
            L += ["", f"### Counterexample: {title} ({kind})", "", tables.markdown(cex)]
        if self.guarantee is not None:
            L += ["", self.guarantee.markdown()]
        else:
            L += ["", NO_CALIBRATION]
        return "\n".join(L) + "\n"

    def text(self) -> str:
        L = [f"verification of {self.task}: {'every spec holds' if self.ok else 'a spec FAILS'}"]
        for s in self.specs:
            mark = "ok  " if s.holds else "FAIL"
            L.append(f"  {mark} {s.name}: {s.formula}   under A1: {_yn(s.under_a1.holds)}, without A1: "
                     f"{_yn(s.without_a1.holds)}   ({s.under_a1.states} states, {s.under_a1.seconds:.2f} s, {s.under_a1.checker})")
        de = self.dead_ends
        hit = self._halted()
        L.append(f"  dead ends: under A1 {'none' if de['A1'].holds else 'reachable'}, without A1 "
                 f"{'none' if de['noA1'].holds else 'reachable'} "
                 + (f"(a run that halts at one breaks {', '.join(hit)})" if hit else "(findings, not failures)"))
        for s in self.specs:
            if not s.holds and s.deciding.counterexample is not None:
                L.append(f"  counterexample for {s.name} {MODE_TEXT[s.deciding.mode]}:")
                L.append(tables.text(s.deciding.counterexample))
        if self.guarantee is not None:
            L.append(self.guarantee.text())
        else:
            L.append(f"  guarantee: {NO_CALIBRATION}")
        return "\n".join(L) + "\n"

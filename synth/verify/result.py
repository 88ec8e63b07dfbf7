"""The verification result: per spec, the verdict under A1 and without A1, counterexamples and
dead ends; as the body of `verification.json` (format "verifsa.verification/1"), a Markdown
section for report.md, and text for the terminal. The guarantee is computed afterwards from this
result (synth/guarantee.py); synth/report.py puts the two together."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from . import tables
from .product import DEFAULT, Assurance, Counterexample

FORMAT = "verifsa.verification/1"
MODE_TEXT = {"A1": "under A1", "noA1": "without A1"}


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
    kind: str = "task"              # "task" (task.yaml) or "precondition" (implicit pre:<action>)
    untracked: tuple[str, ...] = ()  # precondition props the model does not label (free inputs)

    @property
    def holds(self) -> bool:
        """The verdict that counts: under A1 where assume_a1, else without A1."""
        return self.under_a1.holds if self.assume_a1 else self.without_a1.holds

    @property
    def deciding(self) -> CheckResult:
        return self.under_a1 if self.assume_a1 else self.without_a1

    def to_json(self) -> dict[str, Any]:
        d = self.deciding
        extra: dict[str, Any] = {"untracked": list(self.untracked)} if self.kind == "precondition" else {}
        return {"name": self.name, "kind": self.kind, "formula": self.formula, "assume_a1": self.assume_a1,
                **extra, "holds": self.holds, "checker": d.checker, "version": d.version, "states": d.states,
                "seconds": round(d.seconds, 4),
                "counterexample": d.to_json()["counterexample"],
                "under_a1": self.under_a1.to_json(), "without_a1": self.without_a1.to_json()}


def _yn(b: bool) -> str:
    return "holds" if b else "FAILS"


def _untracked_text(props: tuple[str, ...]) -> str:
    return (f"{', '.join(props)}: not tracked by the model (a free input it never constrains), so this "
            "verdict rests on the controller's guard and A1 alone")


@dataclass(frozen=True)
class Verification:
    task: str
    controller_sha256: str
    model: str
    specs: list[SpecResult]
    dead_ends: dict[str, CheckResult]
    seconds: float
    implicit: list[SpecResult] = field(default_factory=list)          # pre:<action>, checked
    unchecked: list[tuple[str, str]] = field(default_factory=list)    # (pre:<action>, why not)
    enforce: bool = False            # task.yaml preconditions: enforce
    waits: dict[str, CheckResult] = field(default_factory=dict)   # waiting dead ends, per mode
    wait_modes: tuple[str, ...] = ()  # the modes whose waiting dead ends fail (check.wait_modes)
    assurance: Assurance = DEFAULT   # the default proof, or the assurance mode (`--latency K`)

    @property
    def ok(self) -> bool:
        """Every spec holds in the mode that counts for it (A1 → Φ, or Φ without A1), and no
        step waits where the model has no noop transition (in wait_modes); the implicit
        pre:<action> specs count only with `preconditions: enforce`."""
        return all(s.holds for s in self.counted) and not self.waiting()

    def waiting(self) -> list[CheckResult]:
        """The waiting dead ends that fail gen: a reachable step that waits (noop) in a model
        state with no noop transition, in a mode of wait_modes (docs/verification.md, "Dead ends")."""
        return [r for m, r in self.waits.items() if m in self.wait_modes and not r.holds]

    def wait_failures(self) -> list[str]:
        """What failed, in words, for each waiting dead end that fails gen (report.md's head)."""
        return [f"the controller can wait (noop) {MODE_TEXT[r.mode]} in {r.counterexample.steps[-1].model_state}, "
                f"where the model has no noop transition ({len(r.counterexample.steps)}-step path below)"
                for r in self.waiting() if r.counterexample is not None]

    def _waits_json(self) -> dict[str, Any]:
        return {"counted": [MODE_TEXT[m].replace(" ", "_") for m in self.wait_modes],
                **{MODE_TEXT[m].replace(" ", "_"): r.to_json() for m, r in self.waits.items()}}

    def _waits_lines(self, md: bool) -> list[str]:
        """The waiting dead ends' verdict line and (md) each reachable one's path."""
        if not self.waits:
            return []
        parts = []
        for m, r in self.waits.items():
            v = "none" if r.holds else ("REACHABLE (fails)" if m in self.wait_modes else "reachable (a finding)")
            parts.append(f"{MODE_TEXT[m]} {v}")
        head = ("Waiting dead ends (the controller waits, noop, where the model has no noop transition): "
                if md else "  waiting dead ends (noop where the model cannot stay): ") + ", ".join(parts)
        L = [head]
        for m, r in self.waits.items():
            if r.counterexample is not None:
                if md:
                    L += ["", f"### Counterexample: waiting dead end {MODE_TEXT[m]} ({len(r.counterexample.steps)} steps)",
                          "", tables.markdown(r.counterexample)]
                elif m in self.wait_modes:
                    L += [f"  path to the waiting dead end {MODE_TEXT[m]}:", tables.text(r.counterexample)]
        return L

    @property
    def counted(self) -> list[SpecResult]:
        return self.specs + (self.implicit if self.enforce else [])

    @property
    def findings(self) -> list[SpecResult]:
        """Implicit specs that fail but do not count (preconditions: report)."""
        return [] if self.enforce else [s for s in self.implicit if not s.holds]

    def _verdict(self) -> str:
        v = "every spec holds" if all(s.holds for s in self.counted) else "a spec FAILS"
        if self.waiting():
            v += "; the controller can wait where the model has no noop transition (FAILS)"
        if self.findings:
            v += f"; {len(self.findings)} precondition finding(s) ({', '.join(s.name for s in self.findings)})"
        return v

    def to_json(self) -> dict[str, Any]:
        return {"format": FORMAT, "task": self.task, "controller_sha256": self.controller_sha256,
                "model": self.model, "ok": self.ok, "seconds": round(self.seconds, 3),
                "specs": [s.to_json() for s in self.specs],
                "preconditions": "enforce" if self.enforce else "report",
                "implicit_specs": [s.to_json() for s in self.implicit],
                "unchecked_preconditions": [{"name": n, "reason": r} for n, r in self.unchecked],
                "dead_ends": {MODE_TEXT[m].replace(" ", "_"): r.to_json() for m, r in self.dead_ends.items()},
                **({"waiting_dead_ends": self._waits_json()} if self.waits else {}),
                "observation": self._observation_json()}

    def _observation_json(self) -> dict[str, Any]:
        """What the proof assumes of the observation's age and of the arm (docs/verification.md,
        "Observation latency and arm faults")."""
        a = self.assurance
        return {"latency_steps": a.latency, "arm_faults": a.faults, "fresh_look": a.fresh_look,
                "assumption": self.latency_assumption()}

    def latency_assumption(self) -> str:
        """The latency assumption of this proof, in words (report.md and verification.json)."""
        a = self.assurance
        if a == DEFAULT:
            return ("Latency 0, the default proof: under A1 the observation the controller acts on is the truth "
                    "of the model state of that very step (no frame is older than the step, no props message mixes "
                    "captures of different steps), and the arm never reports FAILED or times out (only a dead end "
                    "halts a run). The executor acts on props up to --stale-ms old (plus clock skew), a props message "
                    "may combine cameras captured up to 0.5 s apart, and the fresh look after an action does not "
                    "apply after noop steps: where the world can move within that time, this proof does not cover "
                    "it. `verifsa gen --latency K` checks the assurance mode (docs/verification.md).")
        fresh = (" since the last non-noop action (the fresh look: after an action only props captured after "
                 "its DONE count)" if a.fresh_look else " (the fresh look after an action not relied on)")
        flag = f"--latency {a.latency}" + ("" if a.fresh_look else " --no-fresh-look")
        return (f"Latency {a.latency} (the assurance mode, `{flag}`): under A1 each observed prop is the truth in "
                f"the model state of this step or of one of the {a.latency} step(s) before it{fresh}, each prop its "
                "own lag, or U" + ("; and every non-noop action may end in FAULT (arm FAILED, or no DONE within its "
                "timeout): the executor halts there, judged like a halt at a dead end (a liveness spec the halted "
                "run breaks fails)." if a.faults else "; the arm never fails."))

    def _latency_markdown(self) -> list[str]:
        return ["### Observation latency and arm faults (what this proof assumes)", "", self.latency_assumption(), ""]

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
        for s in self.implicit:   # without A1 they fail wherever a perceived prop is named; see the json
            if s.under_a1.counterexample is not None:
                out.append((f"{s.name} {MODE_TEXT['A1']}", s.under_a1.counterexample))
        for m, r in self.dead_ends.items():
            if r.counterexample is not None:
                out.append((f"dead end {MODE_TEXT[m]}", r.counterexample))
        return out

    def markdown(self) -> str:
        L = [f"## Verification of `{self.task}`", "",
             f"Verdict: **{self._verdict()}** "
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
        L += self._implicit_markdown()
        de = self.dead_ends
        hit = self._halted()
        L.append(f"Dead ends (an action the model has no transition for; the path ends, see docs/verification.md): "
                 f"under A1 {'none' if de['A1'].holds else 'reachable'}, without A1 "
                 f"{'none' if de['noA1'].holds else 'reachable'}. "
                 + (f"A run that halts at one{' or at an arm FAULT' if self.assurance.faults else ''} breaks the "
                    f"liveness of {', '.join(hit)}; otherwise they are findings."
                    if hit else "Where the action is not noop they are findings, not failures (the executor "
                    "faults after the action's timeout); where the controller waits they fail (below)."))
        L += [""] + self._waits_lines(md=True) if self.waits else []
        L += [""] + self._latency_markdown()
        for title, cex in self._findings():
            kind = "lasso (infinite run)" if cex.lasso else f"{len(cex.steps)} steps"
            L += ["", f"### Counterexample: {title} ({kind})", "", tables.markdown(cex)]
        return "\n".join(L) + "\n"

    def _implicit_markdown(self) -> list[str]:
        if not self.implicit and not self.unchecked:
            return []
        how = ("they count like every other spec (`preconditions: enforce`)" if self.enforce else
               "a failure is a finding and does not change the verdict (`preconditions: report`; "
               "`enforce` makes them count)")
        L = ["Implicit precondition specs: G (a → P_a) for each action a with a PDDL precondition P_a, "
             f"checked under A1 and reported without A1; {how}. See docs/verification.md.", "",
             "| spec | formula | under A1 | without A1 | states (A1) | note |", "|---|---|---|---|---|---|"]
        for s in self.implicit:
            formula = s.formula.replace("|", "\\|")
            verdict = _yn(s.under_a1.holds) + ("" if s.under_a1.holds or self.enforce else " (finding)")
            note = _untracked_text(s.untracked) if s.untracked else "-"
            L.append(f"| {s.name} | `{formula}` | {verdict} | {_yn(s.without_a1.holds)} | {s.under_a1.states} | {note} |")
        for name, why in self.unchecked:
            L.append(f"| {name} | - | not checked | not checked | - | {why} |")
        return L + [""]

    def text(self) -> str:
        a = self.assurance
        mode = "" if a == DEFAULT else (f" (assurance mode: latency {a.latency}{'' if a.fresh_look else ', no fresh look'}"
                                        f"{', arm faults' if a.faults else ''})")
        L = [f"verification of {self.task}{mode}: {self._verdict()}"]
        for s in self.specs + self.implicit:
            mark = "ok  " if s.holds else ("FAIL" if s in self.counted else "FIND")
            L.append(f"  {mark} {s.name}: {s.formula}   under A1: {_yn(s.under_a1.holds)}, without A1: "
                     f"{_yn(s.without_a1.holds)}   ({s.under_a1.states} states, {s.under_a1.seconds:.2f} s, {s.under_a1.checker})")
            if s.untracked:
                L.append(f"       {_untracked_text(s.untracked)}")
        for name, why in self.unchecked:
            L.append(f"  -    {name}: not checked: {why}")
        de = self.dead_ends
        hit = self._halted()
        L.append(f"  dead ends: under A1 {'none' if de['A1'].holds else 'reachable'}, without A1 "
                 f"{'none' if de['noA1'].holds else 'reachable'} "
                 + (f"(a run that halts at one{' or at an arm FAULT' if self.assurance.faults else ''} breaks "
                    f"{', '.join(hit)})" if hit else "(findings, not failures)"))
        L += self._waits_lines(md=False)
        for s in self.specs + self.implicit:
            if not s.holds and s.deciding.counterexample is not None:
                what = "" if s in self.counted else " (a finding: preconditions: report)"
                L.append(f"  counterexample for {s.name} {MODE_TEXT[s.deciding.mode]}{what}:")
                L.append(tables.text(s.deciding.counterexample))
        return "\n".join(L) + "\n"

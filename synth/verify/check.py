"""verify_task: every spec of a task, under A1 and without A1, by Spin (docs/design.md section 6),
with pure safety specs cross-checked by the explicit-state checker and dead ends reported. The
probability guarantee (section 7) is computed from its result afterwards (synth/report.py).

What is checked for a spec Φ in each mode (A1: perception right wherever certain; noA1: any
observation):
- Φ = G ψ with ψ a condition on one step: every reachable step's letter satisfies ψ, on every
  path, including paths that end in a dead end (Spin assertions, -DSAFETY -DBFS; the explicit
  checker agrees or the run fails with CheckerError).
- any other Φ: (assumptions ∧ fairness) → Φ over the infinite runs (Spin `ltl`, pan -a), where
  fairness is "perception is certain infinitely often": G F certain, and for every assumption
  G F ψ also G F (ψ ∧ certain) (a step is certain when it is not UNC); and Φ over the finite
  runs that stop at a dead end, each held for ever in its last model state with no action, with
  no antecedent (Spin `halt` run; for F ψ and G F ψ cross-checked by the explicit checker).

The implicit specs pre:<action> (implicit.py) are safety specs G (a -> P_a), checked the same
way; they count for `ok` only with task.yaml `preconditions: enforce`.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any, Callable, Sequence

from verifsa.core.errors import CheckerError, FormulaError
from verifsa.core.progress import track
from verifsa.core.task import Task
from ..logic import And, Var
from . import explicit, ltl, spin
from ..fsa import Controller
from .implicit import Precondition, untracked
from .model import System, load_model
from .product import DEFAULT, Assurance, Counterexample, Mode, Product, make_product
from .result import CheckResult, SpecResult, Verification

MODES: tuple[Mode, ...] = ("A1", "noA1")
CERTAIN = "__certain"
EXPLICIT_CAP = 200_000          # cross-check safety with the explicit checker below this many states
_NO_NEXT = ("{f!r}: the next operator X is not supported (Debian's Spin {spin!r} is built without it, "
            "and X is not stutter-invariant)")


def fairness(assumptions: list[ltl.Ltl]) -> ltl.Ltl:
    """The antecedent of a liveness check: the assumptions, G F certain, and G F (ψ ∧ certain)
    for each assumption G F ψ. Written without its redundant conjuncts (G F (ψ ∧ certain)
    implies both G F ψ and G F certain), because Spin's LTL translation time grows fast with
    the formula."""
    cert = Var(CERTAIN)
    parts: list[ltl.Ltl] = []
    for a in assumptions:
        body = ltl.gf_body(a)
        parts.append(a if body is None else ltl.Un("G", ltl.Un("F", And((body, cert)))))
    if not any(ltl.gf_body(a) is not None for a in assumptions):
        parts.append(ltl.Un("G", ltl.Un("F", cert)))
    return ltl.conj(*parts)


def check_spec(system: System, controller: Controller, name: str, text: str, assume_a1: bool,
               assumptions: list[str], *, max_depth: int = spin.DEFAULT_DEPTH,
               cross_check: bool = True, assurance: Assurance = DEFAULT) -> SpecResult:
    """One spec in both modes, under `assurance` (the default proof, or the assurance mode:
    observations up to K steps old under A1, a non-noop action may end in FAULT, judged like a
    halt at a dead end)."""
    checks = {mode: check_mode(system, controller, name, text, assumptions, mode, max_depth=max_depth,
                               cross_check=cross_check, assurance=assurance) for mode in MODES}
    return SpecResult(name, text, assume_a1, checks["A1"], checks["noA1"])


def check_mode(system: System, controller: Controller, name: str, text: str, assumptions: list[str],
               mode: Mode, *, max_depth: int = spin.DEFAULT_DEPTH, cross_check: bool = True,
               assurance: Assurance = DEFAULT, critical: frozenset[tuple[int, str]] | None = None) -> CheckResult:
    """One spec in one mode; with `critical` (mode A1), under the weakened A1 that holds only at
    those (state, prop) pairs (synth/verify/critical.py)."""
    names = list(controller.props) + list(controller.actions)
    f = ltl.parse(text, names)
    psi = ltl.invariant_body(f)
    assume = [ltl.parse(a, names) for a in assumptions]
    for g in [f] + assume:
        if ltl.uses_next(g):
            raise FormulaError(_NO_NEXT.format(f=ltl.to_str(g), spin=spin.version()))
    what = mode if critical is None else f"{mode}, weakened to {len(critical)} critical pairs"
    if psi is not None:
        p = make_product(system, controller, mode, ltl.atoms(psi), assurance=assurance, critical=critical)
        r = spin.check(p, "safety", invariant=psi, max_depth=max_depth)
        note = _explicit_agrees(r, lambda: explicit.search(p, psi, max_states=EXPLICIT_CAP),
                                f"spec {name!r} ({what})", "holds") if cross_check else ""
        return CheckResult(mode, r.holds, "spin", spin.version(), r.states, r.seconds,
                           ltl.to_str(f), "safety (assertions, BFS)", r.counterexample, note)
    full = ltl.Bin("->", fairness(assume), f)
    atoms = ltl.atoms(full) - {CERTAIN}
    p = make_product(system, controller, mode, atoms, assurance=assurance, critical=critical)
    r = spin.check(p, "ltl", formula=full, max_depth=max_depth)
    note = _cross_check_liveness(p, f, assume, r.holds, name) if cross_check else ""
    res = CheckResult(mode, r.holds, "spin", spin.version(), r.states, r.seconds,
                      ltl.to_str(full).replace(CERTAIN, "certain"),
                      "ltl (acceptance cycles, nested DFS)", r.counterexample, note)
    if r.holds:
        halt = check_halted(system, controller, mode, f, name, max_depth=max_depth, cross_check=cross_check,
                            assurance=assurance, critical=critical)
        if halt is not None:
            res = replace(halt, seconds=r.seconds + halt.seconds)
    return res


def check_halted(system: System, controller: Controller, mode: Mode, f: ltl.Ltl, name: str, *,
                 max_depth: int = spin.DEFAULT_DEPTH, cross_check: bool = True,
                 assurance: Assurance = DEFAULT,
                 critical: frozenset[tuple[int, str]] | None = None) -> CheckResult | None:
    """The failing result when some run stops at a dead end and, halted for ever (the dead
    end's model state, no action), breaks the liveness spec f; None when no run does. The
    fairness antecedent does not excuse such a run (docs/verification.md, "Dead ends")."""
    p = make_product(system, controller, mode, ltl.atoms(f), assurance=assurance, critical=critical)
    r = spin.check(p, "halt", formula=f, max_depth=max_depth)
    shape = _goal(f)
    note = ""
    if cross_check and shape is not None:
        try:
            e = explicit.halted(p, shape[0], recurrent=shape[1], max_states=EXPLICIT_CAP)
        except CheckerError:
            note = f"explicit cross-check skipped (over {EXPLICIT_CAP} states)"
        else:
            if e.holds != r.holds:
                raise CheckerError(f"spec {name!r} ({mode}): Spin says the halted runs hold={r.holds}, the "
                                   f"explicit checker holds={e.holds}; the result is not trusted")
            note = f"explicit checker agrees ({e.states} states, {e.seconds:.3f} s)"
    if r.holds:
        return None
    cex = r.counterexample
    assert cex is not None and cex.dead_end
    last = cex.steps[-1]
    why = f"{last.note}: the run stops here, and the stopped run breaks the spec"
    cex = Counterexample(cex.steps[:-1] + [replace(last, note=why)], dead_end=True)
    return CheckResult(mode, False, "spin", spin.version(), r.states, r.seconds,
                       f"(F halted) -> ({ltl.to_str(f)})", "a run that halts at a dead end (acceptance cycles, nested DFS)",
                       cex, note)


def _explicit_agrees(r: Any, search: Callable[[], Any], what: str, verdict: str) -> str:
    """The explicit checker's cross-check of Spin's safety-shaped verdict r (the same verdict and,
    with a counterexample, one of the same length, BFS both); CheckerError when they disagree;
    a note that says which, or that the product was too large for the explicit checker."""
    try:
        e = search()
    except CheckerError:
        return f"explicit cross-check skipped (over {EXPLICIT_CAP} states)"
    if e.holds != r.holds or (e.counterexample and r.counterexample and
                              len(e.counterexample.steps) != len(r.counterexample.steps)):
        raise CheckerError(f"{what}: Spin says {verdict}={r.holds}, the explicit checker {verdict}={e.holds}; "
                           f"the result is not trusted")
    return f"explicit checker agrees ({e.states} states, {e.seconds:.3f} s)"


def _goal(f: ltl.Ltl) -> tuple[ltl.Ltl, bool] | None:
    """(ψ, recurrent) when f is F ψ (False) or G F ψ (True) with ψ propositional, else None."""
    body = ltl.gf_body(f)
    if body is not None:
        return body, True
    if isinstance(f, ltl.Un) and f.op == "F" and ltl.is_propositional(f.arg):
        return f.arg, False
    return None


def _cross_check_liveness(p: Product, f: ltl.Ltl, assume: list[ltl.Ltl], holds: bool, name: str) -> str:
    """The explicit checker's verdict on F ψ / G F ψ under G F assumptions; CheckerError when it
    disagrees with Spin; "" for other shapes."""
    shape = _goal(f)
    bodies = [ltl.gf_body(a) for a in assume]
    if shape is None or any(b is None for b in bodies):
        return ""
    goal, recurrent = shape
    cert = Var(CERTAIN)
    conds: list[ltl.Ltl] = [And((b, cert)) for b in bodies if b is not None] or [cert]
    try:
        e = explicit.liveness(p, goal, conds, recurrent=recurrent, max_states=EXPLICIT_CAP)
    except CheckerError:
        return f"explicit cross-check skipped (over {EXPLICIT_CAP} states)"
    if e.holds != holds:
        raise CheckerError(f"spec {name!r} ({p.mode}): Spin says holds={holds}, the explicit fair-cycle "
                           f"check holds={e.holds}; the result is not trusted")
    return f"explicit fair-cycle check agrees ({e.states} states, {e.seconds:.3f} s)"


def check_dead_ends(system: System, controller: Controller, mode: Mode,
                    assurance: Assurance = DEFAULT) -> CheckResult:
    p = make_product(system, controller, mode, set(), assurance=assurance)
    r = spin.check(p, "dead")
    cex: Counterexample | None = r.counterexample
    return CheckResult(mode, r.holds, "spin", spin.version(), r.states, r.seconds,
                       "no step takes an action the model cannot take", "dead ends (assertions, BFS)", cex, "")


WAIT_NOTE = ("the controller waits here (noop) and the model has no noop transition from {state}: the executor "
             "neither acts nor faults, and the proof has no step after this one")


def check_waits(system: System, controller: Controller, mode: Mode, *, cross_check: bool = True,
                assurance: Assurance = DEFAULT,
                critical: frozenset[tuple[int, str]] | None = None) -> CheckResult:
    """Whether a step that waits (noop) can reach a model state with no noop transition: a dead
    end the executor does not halt at (it halts only when a non-noop action times out), so the
    runs that go on from it are in no proof. Spin, cross-checked by the explicit checker (a
    disagreement is a CheckerError). Counted by Verification.ok (docs/verification.md, "Dead ends")."""
    p = make_product(system, controller, mode, set(), assurance=assurance, critical=critical)
    r = spin.check(p, "wait")
    what = mode if critical is None else f"{mode}, weakened to {len(critical)} critical pairs"
    note = _explicit_agrees(r, lambda: explicit.search(p, None, waits=True, max_states=EXPLICIT_CAP),
                            f"waiting dead ends ({what})", "none") if cross_check else ""
    cex = r.counterexample
    if cex is not None:
        last = cex.steps[-1]
        cex = Counterexample(cex.steps[:-1] + [replace(last, note=WAIT_NOTE.format(state=last.model_state))],
                             dead_end=True)
    return CheckResult(mode, r.holds, "spin", spin.version(), r.states, r.seconds,
                       "no step waits (noop) where the model has no noop transition",
                       "waiting dead ends (assertions, BFS)", cex, note)


def wait_modes(task: Task) -> tuple[Mode, ...]:
    """The modes whose waiting dead ends fail gen: under A1 always (the proof's mode), without A1
    too when a spec that counts is checked without A1 (assume_a1: false)."""
    modes: tuple[Mode, ...] = ("A1", "noA1") if any(not s.assume_a1 for s in task.specs) else ("A1",)
    return modes


def verify_task(task: Task, controller: Controller, *,
                preconditions: Sequence[Precondition] = (), assurance: Assurance = DEFAULT) -> Verification:
    """Check every spec of the task under A1 and without A1, and the implicit specs
    `preconditions` (implicit.precondition_specs of the synthesis), under `assurance`: the
    default proof, or the assurance mode (`verifsa gen --latency K`): observations under A1 up
    to K steps old, and arm FAILED or timeout as FAULT."""
    how = assurance
    t0 = time.perf_counter()
    if list(controller.props) != task.prop_names:
        raise CheckerError(f"controller props {list(controller.props)} differ from task props {task.prop_names}")
    system = load_model(task.model, task.prop_names, list(controller.actions))
    names = list(controller.props) + list(controller.actions)
    lines = list(task.assumption_lines) + [None] * (len(task.assumptions) - len(task.assumption_lines))
    for what, text, line in ([(f"spec {s.name!r}", s.ltl, s.line) for s in task.specs]
                             + [("assumption", a, n) for a, n in zip(task.assumptions, lines)]):
        where = f"{task.root / 'task.yaml'}{'' if line is None else f':{line}'}: {what}"
        try:
            f = ltl.parse(text, names)
        except FormulaError as e:
            raise FormulaError(f"{where}: {e}") from None
        if ltl.uses_next(f):
            raise FormulaError(f"{where}: {_NO_NEXT.format(f=ltl.to_str(f), spin=spin.version())}")
    specs = [check_spec(system, controller, s.name, s.ltl, s.assume_a1, list(task.assumptions),
                        assurance=how)
             for s in track(task.specs, "Spin", lambda s: s.name)]
    implicit = [replace(check_spec(system, controller, p.name, p.ltl, True, list(task.assumptions),
                                   assurance=how),
                        kind="precondition", untracked=untracked(p, system.props, task.prop_names))
                for p in track([p for p in preconditions if not p.skipped], "Spin", lambda p: p.name)]
    unchecked = [(p.name, p.skipped) for p in preconditions if p.skipped]
    dead: dict[str, CheckResult] = {m: check_dead_ends(system, controller, m, how) for m in MODES}
    # no dead end at all (the shortest-path run above) means no waiting one either
    waits: dict[str, CheckResult] = {m: check_waits(system, controller, m, assurance=how) if not dead[m].holds else
                                     replace(dead[m], checked="no step waits (noop) where the model has no noop "
                                             "transition", method="waiting dead ends (implied by the dead-end run)",
                                             note="implied: no dead end is reachable at all")
                                     for m in MODES}
    return Verification(task.name, controller.digest(), str(task.model), specs, dead,
                        time.perf_counter() - t0, implicit, unchecked, task.preconditions == "enforce",
                        waits=waits, wait_modes=wait_modes(task), assurance=how)

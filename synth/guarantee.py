"""The probabilistic guarantee (docs/design.md section 7): the paper's Theorems 1 and 2 from a
calibration file (read by verifsa.core.calibration), finite-sample Clopper–Pearson lower bounds,
per-proposition accuracies, and the exact probability by probabilistic model checking
(synth.verify.storm, stormpy).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence

from verifsa.core.calibration import Calibration, CalibrationError, load_calibration
from verifsa.core.stats import clopper_pearson_lower

__all__ = ["theorem1", "theorem2", "rates", "compute"]

if TYPE_CHECKING:
    from .fsa import Controller
    from verifsa.core.task import Task
    from .verify.model import System
    from .verify.result import SpecResult

# --- the paper's theorems --------------------------------------------------------------------

def theorem1(p_t: float, p_f: float) -> float:
    """Theorem 1: P[A1] ≥ min(p_t, p_f) for each certain proposition evaluation."""
    return min(p_t, p_f)


def theorem2(p_t: float, p_f: float, n_max: int) -> float:
    """Theorem 2: P[M ⊗ C̄ ⊨ Φ] ≥ min(p_t, p_f)^N_max, given M ⊗ C̄ ⊨ (A1 → Φ)."""
    if n_max < 0:
        raise ValueError(f"N_max must be >= 0, got {n_max}")
    return theorem1(p_t, p_f) ** n_max


# --- Clopper–Pearson: core/stats.py (perception's calibration uses the same one) ----------

# --- the guarantee of a verified controller --------------------------------------------------

@dataclass(frozen=True)
class ExactRow:
    spec: str
    horizon: int
    evaluations: int         # at most this many certain evaluations in `horizon` steps
    bound: float | None      # Theorem 2 with N = evaluations, where A1 → Φ is proved
    probability: float
    states: int
    seconds: float
    version: str
    critical_evaluations: int | None = None   # at most this many critical ones in `horizon` steps
    critical_bound: float | None = None       # Theorem 2 with N_crit = critical_evaluations (worst critical prop)


@dataclass(frozen=True)
class Guarantee:
    calibration: str
    backend: str
    t: float
    f: float
    p_t: float
    p_f: float
    confidence: float
    p_t_lower: float
    p_f_lower: float
    n_max: int
    proved: bool                       # every spec with assume_a1 holds under A1 (the event ẽ)
    per_prop: dict[str, tuple[float, float]]
    exact: list[ExactRow]
    note: str = ""
    sha256: str = ""                   # of the calibration file read (core/schema.py calib_digest)
    critical: tuple[tuple[str, str], ...] | None = None   # the proved critical (state, prop) pairs; None: not computed
    pairs: int = 0                     # every (state, prop in R(state)) pair
    p_eval: float | None = None        # the executor's per-evaluation rate (bound_rate; the table's p_eval)
    on_budget: str = "halt"            # task.yaml guarantee.on_budget: what the executor does at n_max

    @property
    def n_crit_max(self) -> int:
        """The budget of the critical form of Theorem 2: task.yaml's n_max, counted on critical
        certain evaluations only (docs/verification.md, "Critical evaluations")."""
        return self.n_max

    @property
    def p_a1(self) -> float:
        return theorem1(self.p_t, self.p_f)

    @property
    def p_phi(self) -> float:
        return theorem2(self.p_t, self.p_f, self.n_max)

    @property
    def p_a1_lower(self) -> float:
        return theorem1(self.p_t_lower, self.p_f_lower)

    @property
    def p_phi_lower(self) -> float:
        return theorem2(self.p_t_lower, self.p_f_lower, self.n_max)

    def _critical_json(self) -> dict[str, Any]:
        if self.critical is None:
            return {}
        ok = self.proved
        return {"theorem2_critical": {
            "counts": "certain evaluations of the critical (state, prop) pairs only (N_crit <= N)",
            "critical_pairs": [{"state": q, "prop": x} for q, x in self.critical], "pairs": self.pairs,
            "n_crit_max": self.n_crit_max, "p_phi": self.p_phi if ok else None,
            "p_phi_lower": self.p_phi_lower if ok else None}}

    def to_json(self) -> dict[str, Any]:
        return {"calibration": self.calibration, "backend": self.backend, "t": self.t, "f": self.f,
                "p_t": self.p_t, "p_f": self.p_f, "n_max": self.n_max, "proved": self.proved,
                "theorem1_p_a1": self.p_a1, "theorem2_p_phi": self.p_phi if self.proved else None,
                "confidence": self.confidence, "p_t_lower": self.p_t_lower, "p_f_lower": self.p_f_lower,
                "p_a1_lower": self.p_a1_lower, "p_phi_lower": self.p_phi_lower if self.proved else None,
                "per_prop": {k: {"p_t": a, "p_f": b, "min": min(a, b)} for k, (a, b) in self.per_prop.items()},
                **self._critical_json(),
                "exact": [{"spec": r.spec, "horizon_steps": r.horizon, "evaluations": r.evaluations,
                           "theorem2_bound": r.bound,
                           **({"critical_evaluations": r.critical_evaluations, "theorem2_critical_bound": r.critical_bound}
                              if r.critical_evaluations is not None else {}),
                           "probability": r.probability, "mdp_states": r.states,
                           "seconds": round(r.seconds, 4), "checker": r.version} for r in self.exact],
                **({"budget": {"n_max": self.n_max, "on_budget": self.on_budget, "p_eval": self.p_eval,
                               "running_bound_at_budget": self.p_eval ** self.n_max}}
                   if self.p_eval is not None else {}),
                **({"note": self.note} if self.note else {}),
                **({"sha256": self.sha256, "calib_digest": f"0x{self.digest:016x}"} if self.sha256 else {})}

    @property
    def digest(self) -> int:
        from verifsa.core.schema import calib_digest
        return calib_digest(self.t, self.f, self.sha256)

    def _lines(self) -> list[str]:
        ok = self.proved
        L = [f"Calibration `{self.calibration}` (backend {self.backend}): t = {self.t}, f = {self.f}, "
             f"p_t = {self.p_t:.4f}, p_f = {self.p_f:.4f}.",
             *([f"Binding: the file's sha256 {self.sha256}, calibration digest 0x{self.digest:016x}: the "
                "executor acts only on props that carry it (thresholds and file as here)."] if self.sha256 else []),
             f"Theorem 1: P[A1] >= min(p_t, p_f) = {self.p_a1:.4f} per certain evaluation.",
             (f"Theorem 2: P[Phi] >= min(p_t, p_f)^N_max = {self.p_a1:.4f}^{self.n_max} = {self.p_phi:.4g}."
              if ok else "Theorem 2: does not apply (A1 -> Phi is not proved for every spec)."),
             *self._critical_lines(),
             f"Clopper-Pearson (one-sided, {self.confidence:.0%} confidence): p_t >= {self.p_t_lower:.4f}, "
             f"p_f >= {self.p_f_lower:.4f}, so P[A1] >= {self.p_a1_lower:.4f}"
             + (f" and P[Phi] >= {self.p_phi_lower:.4g}." if ok else ".")]
        if self.per_prop:
            worst = min(self.per_prop.items(), key=lambda kv: min(kv[1]))
            L.append("Per proposition min(p_t, p_f): " + ", ".join(f"{k} {min(v):.4f}" for k, v in self.per_prop.items())
                     + f" (worst: {worst[0]}).")
        if self.p_eval is not None:
            L.append(f"Budget: the table carries N_max = {self.n_max}; the executor counts N_crit and "
                     + ("halts in BUDGET before a decision would exceed it" if self.on_budget == "halt"
                        else "goes on beyond it with beyond_guarantee set (on_budget: warn)")
                     + f"; its running bound uses the worst rate of the props it reads, {self.p_eval:.4f}: "
                     f"{self.p_eval:.4f}^{self.n_max} = {self.p_eval ** self.n_max:.4g} at the budget.")
        if self.note:
            L.append(self.note)
        return L

    def _critical_lines(self) -> list[str]:
        if self.critical is None or not self.proved:
            return []
        names = ", ".join(f"{q} {x}" for q, x in self.critical) or "none"
        return [f"Theorem 2, critical evaluations only (Phi proved under the weakened A1 that holds at "
                f"{len(self.critical)} of {self.pairs} (state, prop) pairs: {names}): P[Phi] >= min(p_t, p_f)^N_crit_max "
                f"= {self.p_a1:.4f}^{self.n_crit_max} = {self.p_phi:.4g}, for a run with at most N_crit_max = "
                f"{self.n_crit_max} certain evaluations at critical pairs, whatever its N (N_crit <= N)."]

    def _side_by_side(self) -> list[str]:
        """Theorem 2 both ways, as a table (report.md)."""
        if self.critical is None or not self.proved:
            return []
        names = ", ".join(f"{q} {x}" for q, x in self.critical) or "none"
        row = next((r for r in self.exact if r.critical_evaluations is not None), None)
        head, sep, all_h, crit_h = "", "", "", ""
        if row is not None and row.critical_evaluations is not None:   # the same run length, counted both ways
            head, sep = f" over {row.horizon} steps (the exact rows' horizon) |", "---|"
            all_h = f" N ≤ {row.evaluations}: {self.p_a1 ** row.evaluations:.4g} |"
            crit_h = f" N_crit ≤ {row.critical_evaluations}: {self.p_a1 ** row.critical_evaluations:.4g} |"
        return ["", "Theorem 2 both ways (the same calibrated rate min(p_t, p_f); what the budget counts differs):", "",
                f"| Theorem 2 | the budget counts | budget | P[Φ] ≥ | Clopper-Pearson |{head}",
                f"|---|---|---|---|---|{sep}",
                f"| all evaluations | every certain evaluation, N | N_max = {self.n_max} | {self.p_phi:.4g} | "
                f"{self.p_phi_lower:.4g} |{all_h}",
                f"| critical evaluations | certain evaluations at the {len(self.critical)} of {self.pairs} critical "
                f"pairs ({names}), N_crit ≤ N | N_crit_max = {self.n_crit_max} | {self.p_phi:.4g} | "
                f"{self.p_phi_lower:.4g} |{crit_h}"]

    def markdown(self) -> str:
        L = ["### Probabilistic guarantee", ""] + [f"- {x}" for x in self._lines()] + self._side_by_side()
        if self.exact:
            L += ["", "Exact probability by stormpy (perception errs at the calibrated rates, everything else "
                  "adversarial), beside Theorem 2's bound for the same number of evaluations:", "",
                  "| spec | horizon (steps) | evaluations N | Theorem 2 bound (worst per-prop rate) | critical "
                  "evaluations N_crit | Theorem 2 bound over N_crit (worst critical prop) | exact P (stormpy) | MDP states |",
                  "|---|---|---|---|---|---|---|---|"]
            for r in self.exact:
                b = "n/a" if r.bound is None else f"{r.bound:.4g}"
                nc = "-" if r.critical_evaluations is None else str(r.critical_evaluations)
                cb = "n/a" if r.critical_bound is None else f"{r.critical_bound:.4g}"
                L.append(f"| {r.spec} | {r.horizon} | {r.evaluations} | {b} | {nc} | {cb} | {r.probability:.6g} | "
                         f"{r.states} |")
        return "\n".join(L)

    def text(self) -> str:
        L = ["  guarantee:"] + [f"    {x}" for x in self._lines()]
        for r in self.exact:
            b = "n/a" if r.bound is None else f"{r.bound:.4g}"
            crit = ("" if r.critical_evaluations is None else
                    f"; N_crit = {r.critical_evaluations} critical: "
                    + ("n/a" if r.critical_bound is None else f"{r.critical_bound:.4g}"))
            L.append(f"    exact (stormpy) {r.spec}: P = {r.probability:.6g} over {r.horizon} steps "
                     f"(Theorem 2 with the worst per-prop rate, N = {r.evaluations} prop evaluations: {b}{crit})")
        return "\n".join(L)


def rates(cal: Calibration, props: list[str]) -> tuple[dict[str, float], dict[str, float]]:
    """p_t and p_f per prop: the prop's own where the file has it, else the overall ones."""
    pt = {x: cal.per_prop[x].p_t if x in cal.per_prop else cal.p_t for x in props}
    pf = {x: cal.per_prop[x].p_f if x in cal.per_prop else cal.p_f for x in props}
    return pt, pf


def prop_rates(cal: Calibration, props: list[str]) -> dict[str, float]:
    """min(p_t, p_f) per prop (rates()): each certain evaluation of the prop is right with at
    least this probability (Theorem 1, per prop)."""
    pt, pf = rates(cal, props)
    return {x: min(pt[x], pf[x]) for x in props}


def bound_rate(per_prop: Mapping[str, float], controller: "Controller") -> float:
    """The per-evaluation rate of Theorem 2's bound as the report's exact rows and the executor's
    running bound use it (the table's p_eval): the worst rate of the props the controller reads
    (some R(q)); a prop no guard reads is never evaluated. 1.0 when it reads none."""
    read = {p for q in range(len(controller.states)) for p in controller.relevant(q)}
    return min([per_prop[x] for x in controller.props if x in read] + [1.0])


def compute(task: "Task", controller: "Controller", system: "System", cal: Calibration,
            specs: "list[SpecResult]", *, horizon: int | None = None,
            critical: "Sequence[Sequence[str]] | None" = None) -> Guarantee:
    """The guarantee for a checked controller. The exact probability is computed for every
    safety spec over `horizon` steps (default: as many as N_max evaluations allow). critical:
    the proved critical props of each state (synth/verify/critical.py); None: not computed, no
    critical form of Theorem 2."""
    from .verify import ltl, storm
    lo_t, lo_f = cal.total.lower(cal.confidence)
    note = ""
    if abs(lo_t - cal.p_t_lower_file) > 1e-4 or abs(lo_f - cal.p_f_lower_file) > 1e-4:
        note = (f"The file's p_t_lower = {cal.p_t_lower_file:.4f}, p_f_lower = {cal.p_f_lower_file:.4f} differ from "
                f"the one-sided Clopper-Pearson bounds recomputed from its counts; the recomputed ones are used.")
    proved = all(s.under_a1.holds for s in specs if s.assume_a1)
    width = max([len(controller.relevant(q)) for q in range(len(controller.states))] + [1])
    h = horizon if horizon is not None else max(1, task.n_max // width)
    pt, pf = rates(cal, list(controller.props))
    names = list(controller.props) + list(controller.actions)
    exact = []
    for s in specs:
        psi = ltl.invariant_body(ltl.parse(s.formula, names))
        if psi is None:
            continue
        r = storm.exact_safety(system, controller, psi, h, pt, pf)
        n_eval = h * width
        worst = bound_rate(prop_rates(cal, list(controller.props)), controller)
        bound = worst ** n_eval if s.under_a1.holds else None
        n_crit: int | None = None
        crit_bound: float | None = None
        if critical is not None:
            n_crit = h * max([len(x) for x in critical] + [0])
            crit_props = {x for xs in critical for x in xs}
            worst_crit = min([min(pt[x], pf[x]) for x in crit_props] + [1.0])
            crit_bound = worst_crit ** n_crit if s.under_a1.holds else None
        exact.append(ExactRow(s.name, h, n_eval, bound, r.probability, r.states, r.seconds, r.version,
                              n_crit, crit_bound))
    per = {k: (v.p_t, v.p_f) for k, v in cal.per_prop.items()}
    pairs = tuple((controller.states[q].name, x) for q, xs in enumerate(critical) for x in xs) \
        if critical is not None else None
    return Guarantee(str(cal.path), cal.backend, cal.t, cal.f, cal.p_t, cal.p_f, cal.confidence, lo_t, lo_f,
                     task.n_max, proved, per, exact, note, cal.sha256, pairs,
                     sum(len(controller.relevant(q)) for q in range(len(controller.states))),
                     bound_rate(prop_rates(cal, list(controller.props)), controller), task.on_budget)


# --- the drift monitor's parameters (issue 24 item 2; core/drift.py) -------------------------

MAX_EFFECT_STATES = 1 << 16    # model states enumerated for effects; a bigger model gets none


def action_effects(system: "System", controller: "Controller") -> list[tuple[int, int]]:
    """Per action of controller (its order, noop first) the (care, value) masks over its props of
    the action's effect in the environment model: the props the model labels whose value is the
    same after the action from every model state where the controller may take it (the state's
    labels satisfy the guard of an edge with that action, unlabelled props free), and differs
    from the value before in at least one (a value the action only keeps is no effect). Under A1
    the state the controller acted in is such a state, so a certain look after the action that
    contradicts the effect means A1 failed (before or after) or the model is wrong. (0, 0): none,
    also for noop, for an action the controller never takes or the model never allows, and for
    every action of a model of more than MAX_EFFECT_STATES states (the effect checks are off)."""
    import itertools
    from verifsa.core.task import NOOP
    from . import logic
    from .verify.model import dnf_holds
    props, actions = list(controller.props), list(controller.actions)
    guards: dict[str, list[tuple[int, int]]] = {a: [] for a in actions}
    for q in controller.states:
        for e in controller.out(q.id):
            guards[e.action].extend(logic.cubes(e.formula(controller.props), props))
    out = [(0, 0)] * len(actions)
    n = 1
    for size in system.var_sizes:
        n *= size
    if n > MAX_EFFECT_STATES:
        return out
    states = [s for s in itertools.product(*(range(k) for k in system.var_sizes)) if dnf_holds(system.invariant, s)]
    labelled = [p for p in props if p in system.props]
    for a_i, a in enumerate(actions):
        if a == NOOP:
            continue
        after: dict[str, set[bool]] = {p: set() for p in labelled}
        changed: dict[str, bool] = {p: False for p in labelled}
        any_step = False
        for s in states:
            before = system.label(s)
            if not any(all(before[p] == bool(value >> i & 1) for i, p in enumerate(props)
                           if care >> i & 1 and p in before) for care, value in guards[a]):
                continue   # the controller never takes a in a world like s
            for t in system.successors(s, a):
                any_step = True
                lt = system.label(t)
                for p in labelled:
                    after[p].add(lt[p])
                    changed[p] |= lt[p] != before[p]
        care = value = 0
        if any_step:
            for p in labelled:
                if len(after[p]) == 1 and changed[p]:
                    bit = 1 << list(props).index(p)
                    care |= bit
                    value |= bit if next(iter(after[p])) else 0
        out[a_i] = (care, value)
    return out

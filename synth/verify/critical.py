"""Critical evaluations, proved (docs/verification.md, "Critical evaluations"; issue 23, item 1).

A1 says: wherever perception is certain, it is right. The proof of Φ may need that only at some
(controller state q, prop x in R(q)) pairs: at q2 of red_blocks, a wrong certain value of
`block_targeted` only keeps the no-op loop going (or moves on to q3, which reads the prop
again), and no spec can break for it. The *weakened A1* for a set S of pairs holds A1 only at
the pairs of S; at the others an observation is any of T, F, U, as without A1
(Product.critical, in the Promela generator and in the explicit checker alike).

The set is found greedily and then proved, never assumed:
1. S starts as every pair (q, x), x in R(q): the weakened A1 is A1, and Φ is proved under it.
2. Each pair, in a fixed order (states by index, the props of R(q) in task order), is tried:
   drop it from S and check, with Spin, every spec that counts and is proved under A1 (task specs
   with assume_a1, and the pre:<action> specs with `preconditions: enforce`; liveness specs too,
   with their fairness and halted runs, so that Theorem 2's Φ is every counted spec), and that no
   step waits where the model has no noop transition. The drop is kept when every check holds;
   otherwise the pair stays, and the first spec whose check failed is recorded as why.
3. The final S is checked once more, each spec by Spin and cross-checked by the explicit checker
   (a disagreement is a CheckerError): this run is the proof the report and the table rest on.

Specs with assume_a1: false are proved without A1 and so hold under every weakening; they are not
rechecked. The result does not depend on the order in which the specs are checked, only on the
order in which pairs are tried (a smaller set may exist in another order; every set found is proved).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from verifsa.core.errors import CheckerError
from verifsa.core.progress import track
from verifsa.core.task import Task
from ..fsa import Controller
from .check import check_mode, check_waits
from .model import System, load_model
from .product import DEFAULT, Assurance
from .result import CheckResult, Verification

Pairs = frozenset[tuple[int, str]]
WAITS = "no waiting dead end"     # the name of the waiting-dead-end check in a pair's `why`


@dataclass(frozen=True)
class PairVerdict:
    """One (state, prop) pair: critical (its drop broke `why`) or dropped."""

    state: int
    state_name: str
    prop: str
    critical: bool
    why: str = ""            # the spec (or WAITS) whose proof failed when the pair was dropped
    steps: int = 0           # the length of that counterexample

    def to_json(self) -> dict[str, Any]:
        return {"state": self.state_name, "prop": self.prop, "critical": self.critical,
                **({"needed_by": self.why, "counterexample_steps": self.steps} if self.critical else {})}

    def reason(self) -> str:
        if not self.critical:
            return "dropped: every counted spec still holds with this evaluation free"
        return (f"critical: without A1 here `{self.why}` fails under the weakened A1 "
                f"(Spin, a {self.steps}-step counterexample)")


@dataclass(frozen=True)
class Critical:
    """The critical set of a verified controller and the proof under it."""

    pairs: list[PairVerdict]             # every (state, prop in R(state)) pair, in the order tried
    final: list[tuple[str, CheckResult]]  # (spec or WAITS, the final run under the weakened A1)
    runs: int                            # Spin runs, greedy and final
    seconds: float

    @property
    def proved(self) -> bool:
        return all(r.holds for _, r in self.final)

    def sets(self, nstates: int) -> list[list[str]]:
        """The critical props of each state, in task order (codegen's per-state mask)."""
        out: list[list[str]] = [[] for _ in range(nstates)]
        for p in self.pairs:
            if p.critical:
                out[p.state].append(p.prop)
        return out

    @property
    def kept(self) -> list[PairVerdict]:
        return [p for p in self.pairs if p.critical]

    def to_json(self) -> dict[str, Any]:
        states: dict[str, dict[str, Any]] = {}
        for p in self.pairs:
            d = states.setdefault(p.state_name, {"critical": [], "dropped": [], "why": {}})
            if p.critical:
                d["critical"].append(p.prop)
                d["why"][p.prop] = {"needed_by": p.why, "counterexample_steps": p.steps}
            else:
                d["dropped"].append(p.prop)
        return {"method": "greedy drop in state order, props in task order; each drop kept only when Spin "
                          "proves every counted spec under the weakened A1; the final set proved again, "
                          "cross-checked by the explicit checker",
                "pairs": len(self.pairs), "critical_pairs": len(self.kept), "proved": self.proved,
                "states": states, "order": [p.to_json() for p in self.pairs],
                "final": [{"spec": n, "holds": r.holds, "states": r.states, "seconds": round(r.seconds, 4),
                           **({"note": r.note} if r.note else {})} for n, r in self.final],
                "spin_runs": self.runs, "seconds": round(self.seconds, 3)}

    def summary(self) -> str:
        crit = ", ".join(f"{p.state_name} {p.prop}" for p in self.kept) or "none"
        return (f"critical evaluations: {len(self.kept)} of {len(self.pairs)} (state, prop) pairs ({crit}); "
                f"Phi {'proved' if self.proved else 'NOT proved'} under the weakened A1 ({self.runs} Spin runs, "
                f"{self.seconds:.1f} s)")

    def markdown(self) -> str:
        L = ["### Critical evaluations", "",
             "A (state, prop) pair is critical when the proof of Φ needs A1 there: dropping it (a wrong certain "
             "value allowed at that pair, as without A1) makes a counted spec fail. Pairs were dropped greedily "
             "in the order below; the final set is proved again by Spin and the explicit checker "
             "(docs/verification.md, \"Critical evaluations\"). " + self.summary() + ".", "",
             "| state | prop | critical | why |", "|---|---|---|---|"]
        for p in self.pairs:
            L.append(f"| {p.state_name} | {p.prop} | {'yes' if p.critical else 'no'} | {p.reason()} |")
        L += ["", "Final proof under the weakened A1: " + ", ".join(
            f"{n}: {'holds' if r.holds else 'FAILS'}{f' ({r.note})' if r.note else ''}" for n, r in self.final) + "."]
        return "\n".join(L)


def _checks(system: System, controller: Controller, specs: Sequence[tuple[str, str]], assumptions: list[str],
            assurance: Assurance, crit: Pairs, *, cross_check: bool, first_only: bool) -> list[tuple[str, CheckResult]]:
    """Each spec, then the waiting dead ends, under the weakened A1 of crit; with first_only, up
    to the first that fails."""
    out: list[tuple[str, CheckResult]] = []
    for name, text in specs:
        r = check_mode(system, controller, name, text, assumptions, "A1", cross_check=cross_check,
                       assurance=assurance, critical=crit)
        out.append((name, r))
        if first_only and not r.holds:
            return out
    w = check_waits(system, controller, "A1", cross_check=cross_check, assurance=assurance, critical=crit)
    out.append((WAITS, w))
    return out


def find(task: Task, controller: Controller, v: Verification) -> Critical:
    """The proved critical set of a controller whose verification v holds (v.ok): the specs that
    count and are proved under A1, under v's assurance mode."""
    if not v.ok:
        raise CheckerError(f"{task.name}: the critical evaluations are computed only for a verified controller")
    system = load_model(task.model, task.prop_names, list(controller.actions))
    specs = [(s.name, s.formula) for s in v.counted if s.assume_a1]
    return search(system, controller, specs, list(task.assumptions), assurance=v.assurance)


def search(system: System, controller: Controller, specs: Sequence[tuple[str, str]], assumptions: list[str], *,
           assurance: Assurance = DEFAULT) -> Critical:
    """The critical set of controller for specs (name, LTL), each of which holds under A1: the
    greedy drop, then the final proof (a CheckerError if it fails)."""
    t0 = time.perf_counter()
    order = [(q, x) for q in range(len(controller.states)) for x in controller.relevant(q)]
    crit: set[tuple[int, str]] = set(order)
    verdicts: list[PairVerdict] = []
    runs = 0
    for q, x in track(order, "critical", lambda qx: f"{controller.states[qx[0]].name} {qx[1]}"):
        trial = frozenset(crit - {(q, x)})
        res = _checks(system, controller, specs, assumptions, assurance, trial, cross_check=False, first_only=True)
        runs += len(res)
        bad = next(((n, r) for n, r in res if not r.holds), None)
        name = controller.states[q].name
        if bad is None:
            crit = set(trial)
            verdicts.append(PairVerdict(q, name, x, False))
        else:
            cex = bad[1].counterexample
            verdicts.append(PairVerdict(q, name, x, True, bad[0], len(cex.steps) if cex is not None else 0))
    final = _checks(system, controller, specs, assumptions, assurance, frozenset(crit), cross_check=True,
                    first_only=False)
    runs += len(final)
    out = Critical(verdicts, final, runs, time.perf_counter() - t0)
    if not out.proved:   # the last kept drop was proved with this very set: Spin contradicts itself
        raise CheckerError(f"{controller.task}: the critical set {sorted(crit)} failed its final proof: "
                           + "; ".join(n for n, r in final if not r.holds))
    return out


def recorded(gen_dir: Path, controller: Controller) -> list[list[str]] | None:
    """The critical props of each state as make gen recorded them in gen_dir/verification.json
    for this controller (a table made later from the same controller, e.g. a level's, carries
    the same proved mask); None when the file records none (every relevant prop counts).
    CheckerError when the file is for another controller or names a pair it does not have."""
    path = Path(gen_dir) / "verification.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise CheckerError(f"{path}: cannot read the critical evaluations: {e}") from None
    if data.get("controller_sha256") != controller.digest():
        raise CheckerError(f"{path}: recorded for controller sha256 {str(data.get('controller_sha256'))[:16]!r}…, "
                           f"not {controller.digest()[:16]!r}…: run make gen again")
    crit = data.get("critical")
    if crit is None:
        return None
    names = {s.name: s.id for s in controller.states}
    out: list[list[str]] = [[] for _ in controller.states]
    for state, d in (crit.get("states") or {}).items():
        if state not in names or not isinstance(d, dict):
            raise CheckerError(f"{path}: critical evaluations of an unknown state {state!r}")
        q = names[state]
        for x in d.get("critical", []):
            if x not in controller.relevant(q):
                raise CheckerError(f"{path}: critical prop {x!r} of {state} is not in R({state}) {controller.relevant(q)}")
            out[q].append(x)
    return out

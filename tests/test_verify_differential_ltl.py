"""Differential test of the ltl path: Spin's acceptance-cycle search against the explicit
checker's fair-SCC analysis, on 40 seeded random products, for F ψ and G F ψ under the perception
fairness (with and without a G F assumption). Every disagreement fails the test."""

from __future__ import annotations

import random

import pytest

from verifsa.synth.logic import And, Not, Var
from verifsa.synth.verify import explicit, ltl, spin
from verifsa.synth.verify.check import CERTAIN, fairness
from verifsa.synth.verify.examples import random_controller, random_explicit, random_factored, random_system
from verifsa.synth.verify.product import Product, make_product

N_CASES = 40


def lit(rng: random.Random, names: list[str]) -> ltl.Ltl:
    a = Var(rng.choice(names))
    return a if rng.random() < 0.5 else Not(a)


@pytest.mark.slow   # 40 Spin ltl runs, about 50 s on 2 idle cores
def test_spin_ltl_runs_agree_with_the_fair_scc_analysis() -> None:
    outcomes = {True: 0, False: 0}
    for seed in range(N_CASES):
        rng = random.Random(10_000 + seed)
        props, actions, m, c = random_system(rng)
        goal = lit(rng, props + actions[1:])
        recurrent = rng.random() < 0.5
        phi = ltl.Un("G", ltl.Un("F", goal)) if recurrent else ltl.Un("F", goal)
        assume = [ltl.Un("G", ltl.Un("F", lit(rng, props)))] if rng.random() < 0.5 else []
        full = ltl.Bin("->", fairness(assume), phi)
        mode = "A1" if rng.random() < 0.5 else "noA1"
        p = make_product(m, c, mode, ltl.atoms(full) - {CERTAIN})  # type: ignore[arg-type]
        cert = Var(CERTAIN)
        conds = [And((ltl.gf_body(a), cert)) for a in assume] or [cert]  # type: ignore[arg-type]
        r = spin.check(p, "ltl", formula=full)
        e = explicit.liveness(p, goal, conds, recurrent=recurrent)
        where = f"seed {seed}: {ltl.to_str(full)} ({mode}, {m.kind})"
        assert r.holds == e.holds, f"{where}: Spin holds={r.holds}, explicit holds={e.holds}"
        if not r.holds:
            assert r.counterexample is not None and r.counterexample.lasso, where
        outcomes[r.holds] += 1
    assert outcomes[True] >= N_CASES // 10 and outcomes[False] >= N_CASES // 10, outcomes



def _goal_in(goal: ltl.Ltl, label: dict[str, bool], action: str, actions: list[str]) -> bool:
    return ltl.holds(goal, lambda n: n == action if n in actions else label[n])


def halt_cases(n_prefix: int, n_other: int) -> list[tuple[str, Product, ltl.Ltl, bool]]:
    """Seeded random products with dead ends, against F ψ / G F ψ: n_prefix cases where a run
    meets ψ and then stops at a dead end (the halt must not undo ψ: a reading that ignores what
    came before the dead end judges them differently), and n_other others."""
    def halts_without(p: Product, goal: ltl.Ltl, prefix: bool) -> bool:
        at = (lambda letter: ltl.holds(goal, letter))
        return explicit._bfs(p, bad_step=None, stop=at if prefix else None, bad_end=lambda letter: not at(letter),
                             halted_letter=True, max_states=100_000).holds
    out = []
    n = {True: 0, False: 0}
    seed = 20_000
    while n[True] < n_prefix or n[False] < n_other:
        assert seed < 25_000, n
        rng = random.Random(seed)
        seed += 1
        props = [f"p{i}" for i in range(rng.randint(2, 3))]
        actions = ["noop"] + [f"act{i}" for i in range(rng.randint(1, 2))]
        labelled = props if rng.random() < 0.6 else props[:-1]
        m = random_explicit(rng, labelled, actions, rng.randint(2, 5), p_dead=rng.choice((0.15, 0.3)))
        c = random_controller(rng, props, actions, rng.randint(1, 4))
        goal = lit(rng, props + actions[1:])
        recurrent = rng.random() < 0.5
        phi = ltl.Un("G", ltl.Un("F", goal)) if recurrent else ltl.Un("F", goal)
        mode = "A1" if rng.random() < 0.5 else "noA1"
        p = make_product(m, c, mode, ltl.atoms(phi))  # type: ignore[arg-type]
        prefix = not recurrent and halts_without(p, goal, True) != halts_without(p, goal, False)
        if n[prefix] < (n_prefix if prefix else n_other):
            n[prefix] += 1
            out.append((f"seed {seed - 1}{' (goal met before a dead end)' if prefix else ''}: "
                        f"{ltl.to_str(phi)} ({mode})", p, goal, recurrent))
    return out


@pytest.mark.slow   # 30 Spin halt runs, about 40 s on 2 idle cores
def test_spin_halt_runs_agree_with_the_explicit_halted_search() -> None:
    """The runs that stop at a dead end (docs/verification.md, "Dead ends"): Spin's halt run
    and the explicit checker's breadth-first search agree on F ψ and G F ψ, on products with
    dead ends, and every counterexample is a real run that ends at a dead end without ψ."""
    from test_verify_differential import replay
    outcomes = {True: 0, False: 0}
    for where, p, goal, recurrent in halt_cases(8, 22):
        actions = list(p.controller.actions)
        phi = ltl.Un("G", ltl.Un("F", goal)) if recurrent else ltl.Un("F", goal)
        r = spin.check(p, "halt", formula=phi)
        e = explicit.halted(p, goal, recurrent=recurrent)
        assert r.holds == e.holds, f"{where}: Spin holds={r.holds}, explicit holds={e.holds}"
        for cex in (r.counterexample, e.counterexample):
            if cex is None:
                continue
            assert cex.dead_end and not cex.lasso, where
            replay(p, cex, None)
            last = cex.steps[-1]
            assert not _goal_in(goal, last.label, "noop", actions), where      # the halted letter
            if not recurrent:
                assert not any(_goal_in(goal, st.label, st.action, actions) for st in cex.steps), where
        outcomes[r.holds] += 1
    assert outcomes[True] >= 3 and outcomes[False] >= 3, outcomes

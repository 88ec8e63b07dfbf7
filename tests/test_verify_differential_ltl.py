"""Differential test of the ltl path: Spin's acceptance-cycle search against the explicit
checker's fair-SCC analysis, on 40 seeded random products, for F ψ and G F ψ under the perception
fairness (with and without a G F assumption). Every disagreement fails the test."""

from __future__ import annotations

import random

import pytest

from synth.verify import explicit, ltl, spin
from synth.verify.check import CERTAIN, fairness
from synth.verify.examples import random_controller, random_explicit, random_factored
from synth.verify.product import make_product

N_CASES = 40


def lit(rng: random.Random, names: list[str]) -> ltl.Ltl:
    a = ltl.Atom(rng.choice(names))
    return a if rng.random() < 0.5 else ltl.Un("!", a)


@pytest.mark.slow   # 40 Spin ltl runs, about 50 s on 2 idle cores
def test_spin_ltl_runs_agree_with_the_fair_scc_analysis() -> None:
    outcomes = {True: 0, False: 0}
    for seed in range(N_CASES):
        rng = random.Random(10_000 + seed)
        props = [f"p{i}" for i in range(rng.randint(2, 3))]
        actions = ["noop"] + [f"act{i}" for i in range(rng.randint(1, 2))]
        labelled = props if rng.random() < 0.6 else props[:-1]
        if rng.random() < 0.6:
            m = random_explicit(rng, labelled, actions, rng.randint(2, 5), p_dead=rng.choice((0.0, 0.1)))
        else:
            m = random_factored(rng, labelled, actions, n_free=rng.randint(0, 1))
        c = random_controller(rng, props, actions, rng.randint(1, 4))
        goal = lit(rng, props + actions[1:])
        recurrent = rng.random() < 0.5
        phi = ltl.Un("G", ltl.Un("F", goal)) if recurrent else ltl.Un("F", goal)
        assume = [ltl.Un("G", ltl.Un("F", lit(rng, props)))] if rng.random() < 0.5 else []
        full = ltl.Bin("->", fairness(assume), phi)
        mode = "A1" if rng.random() < 0.5 else "noA1"
        p = make_product(m, c, mode, ltl.atoms(full) - {CERTAIN})  # type: ignore[arg-type]
        cert = ltl.Atom(CERTAIN)
        conds = [ltl.Bin("&", ltl.gf_body(a), cert) for a in assume] or [cert]  # type: ignore[arg-type]
        r = spin.check(p, "ltl", formula=full)
        e = explicit.liveness(p, goal, conds, recurrent=recurrent)
        where = f"seed {seed}: {ltl.to_str(full)} ({mode}, {m.kind})"
        assert r.holds == e.holds, f"{where}: Spin holds={r.holds}, explicit holds={e.holds}"
        if not r.holds:
            assert r.counterexample is not None and r.counterexample.lasso, where
        outcomes[r.holds] += 1
    assert outcomes[True] >= N_CASES // 10 and outcomes[False] >= N_CASES // 10, outcomes

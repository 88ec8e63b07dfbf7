"""Differential test: Spin and the explicit-state Python checker on random controllers, models and
safety specs (seeded). Every disagreement on the verdict, on the length of the shortest
counterexample, or on dead ends fails the test; every counterexample either checker gives is
replayed against the product's rules to show it is a real run."""

from __future__ import annotations

import random

import pytest

from verifsa.synth import logic
from verifsa.synth.verify import explicit, ltl, spin
from verifsa.synth.verify.examples import random_controller, random_explicit, random_factored, random_safety
from verifsa.synth.verify.product import Counterexample, Product, make_product

N_CASES = 200
DEAD_EVERY = 5
# The seeds in PARTS interleaved parts (seed % PARTS), one test each, so that pytest-xdist can run
# them side by side: the same 200 cases, and each part's non-vacuity checks alone hold for its 50.
# Power (no other assumption than independent seeds): a defect that shows on a share q of random
# products escapes all N_CASES with probability (1 - q)^200, under 5 % for q >= 1.5 %.
PARTS = 4


def replay(p: Product, cex: Counterexample, psi: ltl.Ltl | None) -> None:
    """Assert that cex is a run of the product whose last step breaks psi (or is a dead end)."""
    sysm, c = p.system, p.controller
    by_name = {sysm.describe(s): s for s in _all_states(p)}
    names = {st.name: i for i, st in enumerate(c.states)}
    prev = None
    for k, st in enumerate(cex.steps):
        s = by_name[st.model_state]
        if prev is None:
            assert s in set(sysm.initial_states()) and names[st.q_from] == c.initial
        else:
            assert s in sysm.successors(prev[0], prev[1].action) and names[st.q_from] == names[prev[1].q_to]
        lab = sysm.label(s)
        for x, o in st.obs.items():
            truth = lab[x] if x in lab else st.label.get(x)
            if p.a1 and truth is not None:
                assert o in ("U", "T" if truth else "F"), (x, o, truth)
        q = names[st.q_from]
        rel = c.relevant(q)
        assert set(st.obs) == set(rel)
        if any(st.obs[x] == "U" for x in rel):
            assert st.kind == "UNC" and st.action == "noop" and st.q_to == st.q_from
        else:
            val = {x: st.obs[x] == "T" for x in rel}
            en = [i for i, e in enumerate(c.out(q)) if logic.evaluate(e.formula(c.props), val)]
            if st.kind == "blocked":
                assert not en and st.action == "noop"
            else:
                assert st.edge in en
                e = c.out(q)[st.edge]
                assert e.action == st.action and c.states[e.dst].name == st.q_to
        prev = (s, st)
    last = cex.steps[-1]
    if cex.dead_end:
        assert sysm.successors(by_name[last.model_state], last.action) == []
    else:
        assert psi is not None
        actions = set(c.actions)
        lab = dict(last.label)
        assert not ltl.holds(psi, lambda n: n == last.action if n in actions else lab[n])


def _all_states(p: Product) -> list[tuple[int, ...]]:
    import itertools
    return list(itertools.product(*(range(n) for n in p.system.var_sizes)))


def make_case(seed: int) -> tuple[Product, ltl.Ltl]:
    rng = random.Random(seed)
    k = rng.randint(2, 4)
    props = [f"p{i}" for i in range(k)]
    actions = ["noop"] + [f"act{i}" for i in range(rng.randint(1, 3))]
    labelled = props if rng.random() < 0.6 else props[:-1]
    if rng.random() < 0.6:
        m = random_explicit(rng, labelled, actions, rng.randint(2, 6), p_dead=rng.choice((0.0, 0.1, 0.3)))
    else:
        m = random_factored(rng, labelled, actions, n_free=rng.randint(0, 1))
    c = random_controller(rng, props, actions, rng.randint(1, 5))
    text = random_safety(rng, props, actions)
    f = ltl.parse(text, props + actions)
    psi = ltl.invariant_body(f)
    assert psi is not None
    mode = "A1" if rng.random() < 0.5 else "noA1"
    return make_product(m, c, mode, ltl.atoms(psi)), psi  # type: ignore[arg-type]


@pytest.mark.slow   # 240 Spin runs in all, ~0.35 s of gcc each: about 90 s on 2 idle cores
@pytest.mark.parametrize("part", range(PARTS))
def test_spin_and_explicit_checker_agree_on_random_products(part: int) -> None:
    outcomes = {True: 0, False: 0}
    dead_checked = waits_found = 0
    seeds = range(part, N_CASES, PARTS)
    for seed in seeds:
        p, psi = make_case(seed)
        r = spin.check(p, "safety", invariant=psi)
        e = explicit.search(p, psi)
        where = f"seed {seed}: {ltl.to_str(psi)} ({p.mode}, {p.system.kind})"
        assert r.holds == e.holds, f"{where}: Spin holds={r.holds}, explicit holds={e.holds}"
        outcomes[r.holds] += 1
        if not r.holds:
            assert r.counterexample is not None and e.counterexample is not None
            assert len(r.counterexample.steps) == len(e.counterexample.steps), where
            replay(p, r.counterexample, psi)
            replay(p, e.counterexample, psi)
        if seed % DEAD_EVERY == 0:
            rd = spin.check(p, "dead")
            ed = explicit.search(p, None, dead_ends=True)
            assert rd.holds == ed.holds, f"{where}: dead ends Spin={not rd.holds}, explicit={not ed.holds}"
            if not rd.holds:
                assert rd.counterexample is not None and ed.counterexample is not None
                assert len(rd.counterexample.steps) == len(ed.counterexample.steps), where
                replay(p, rd.counterexample, None)
                # waiting dead ends (issue 25, item 7): a noop step where M cannot stay
                rw = spin.check(p, "wait")
                ew = explicit.search(p, None, waits=True)
                assert rw.holds == ew.holds, f"{where}: waiting dead ends Spin={not rw.holds}, explicit={not ew.holds}"
                if not rw.holds:
                    assert rw.counterexample is not None and ew.counterexample is not None
                    assert len(rw.counterexample.steps) == len(ew.counterexample.steps), where
                    for cex in (rw.counterexample, ew.counterexample):
                        replay(p, cex, None)
                        assert cex.steps[-1].action == "noop", where
                    waits_found += 1
            else:
                assert explicit.search(p, None, waits=True).holds, where
            dead_checked += 1
    # the random cases exercise both verdicts, so agreement is not vacuous
    assert outcomes[True] >= len(seeds) // 10 and outcomes[False] >= len(seeds) // 10, outcomes
    assert dead_checked >= len(seeds) // DEAD_EVERY
    assert waits_found >= 3, waits_found   # the waiting-dead-end runs are exercised, not vacuous

"""The assurance mode (issue 25, item 8): under A1 an observation may be of the model state up to
K steps back, and a non-noop action may end in FAULT (arm FAILED or timeout), a halt judged by
the liveness rule. Spin and the explicit checker, on small hand-made products and the paper's
tasks."""

from __future__ import annotations

from pathlib import Path

import pytest

from verifsa.core.errors import ModelError
from verifsa.synth.fsa import Controller, Edge, State
from verifsa.synth.verify import explicit, ltl, spin
from verifsa.synth.verify.check import check_spec
from verifsa.synth.verify.model import Command, System
from verifsa.synth.verify.product import Assurance, make_product

from conftest import ROOT
PROPS = ("green",)
ACTIONS = ("noop", "go")


def light() -> System:
    """A light that may change on every noop step; `go` leaves it as it is. s0 red, s1 green."""
    return System("light", "explicit", ("state",), (2,), (("green", (((0, 1),),)),), ((),),
                  (Command(((0, 0),), "noop", ((0, (0, 1)),)), Command(((0, 1),), "noop", ((0, (0, 1)),)),
                   Command(((0, 0),), "go", ((0, (0,)),)), Command(((0, 1),), "go", ((0, (1,)),))),
                  state_names=("red", "green"))


def walker() -> Controller:
    """Go on green, wait on red."""
    return Controller("light", PROPS, ACTIONS, 0, (State(0, "q1", None, "Go when the light is green."),),
                      (Edge(0, 0, "green", "go", "VP"), Edge(0, 0, "!green", "noop", "VP")))


def test_a_spec_that_holds_at_latency_0_fails_at_latency_1_with_spin_and_the_explicit_checker() -> None:
    psi = ltl.invariant_body(ltl.parse("G (go -> green)", list(PROPS + ACTIONS)))
    assert psi is not None
    verdicts = {}
    for k in (0, 1, 2):
        p = make_product(light(), walker(), "A1", ltl.atoms(psi), assurance=Assurance(k))
        r = spin.check(p, "safety", invariant=psi)
        e = explicit.search(p, psi)
        assert r.holds == e.holds, k
        verdicts[k] = r.holds
        if not r.holds:
            assert r.counterexample is not None and e.counterexample is not None
            assert len(r.counterexample.steps) == len(e.counterexample.steps) == 2
            first, last = r.counterexample.steps
            # green, waits (the light changes on noop), then red seen as green a step late: go on red
            assert (first.model_state, first.action) == ("green", "noop")
            assert (last.model_state, last.obs, last.action) == ("red", {"green": "T"}, "go")
    assert verdicts == {0: True, 1: False, 2: False}


def test_latency_0_keeps_the_default_encoding_and_k_adds_history() -> None:
    from verifsa.synth.verify import promela
    f = ltl.parse("G F green", list(PROPS + ACTIONS))
    for k in (0, 2):
        for kind in ("safety", "ltl", "halt"):
            p = make_product(light(), walker(), "A1", set(), assurance=Assurance(k, faults=True))
            text = promela.generate(p, kind, invariant=ltl.parse("green", list(PROPS)), formula=f)[0]  # type: ignore[arg-type]
            assert ("byte age;" in text and "h2v0" in text) is (k > 0), (k, kind)
            assert ("goto fault" in text) is (kind == "halt"), (k, kind)   # faults end only halt runs


def test_an_arm_fault_halts_the_run_and_breaks_liveness_only_in_the_assurance_mode() -> None:
    """G F go: the walker goes whenever it sees green, and the light is green infinitely often
    (assumed); a FAULT after a go halts the run for ever: it fails, Spin and the explicit
    checker agreeing, with the path to the faulting go."""
    for faults in (False, True):
        r = check_spec(light(), walker(), "keeps_going", "G F go", True, ["G F green"],
                       assurance=Assurance(faults=faults))
        assert r.under_a1.holds is (not faults), faults
        if faults:
            cex = r.under_a1.counterexample
            assert cex is not None and cex.dead_end and cex.steps[-1].action == "go"
            assert "the arm reports FAILED for go or no DONE comes in time: FAULT" in cex.steps[-1].note
            assert "explicit checker agrees" in r.under_a1.note


def test_latency_out_of_range_is_refused() -> None:
    for bad in (-1, 9, True, 1.5):
        with pytest.raises(ModelError, match=f"observation latency must be 0..8 steps, got {bad!r}"):
            Assurance(bad)  # type: ignore[arg-type]


def door_light() -> System:
    """A light that turns red when the walker goes and may turn green only while it waits: a
    green seen late after a noop step is still green now, one seen from before a `go` is not."""
    return System("light2", "explicit", ("state",), (2,), (("green", (((0, 1),),)),), ((),),
                  (Command(((0, 0),), "noop", ((0, (0, 1)),)), Command(((0, 1),), "noop", ((0, (1,)),)),
                   Command(((0, 0),), "go", ((0, (0,)),)), Command(((0, 1),), "go", ((0, (0,)),))),
                  state_names=("red", "green"))


def test_the_fresh_look_after_an_action_is_what_keeps_this_spec() -> None:
    psi = ltl.invariant_body(ltl.parse("G (go -> green)", list(PROPS + ACTIONS)))
    assert psi is not None
    for fresh in (True, False):
        p = make_product(door_light(), walker(), "A1", ltl.atoms(psi), assurance=Assurance(2, fresh_look=fresh))
        r = spin.check(p, "safety", invariant=psi)
        e = explicit.search(p, psi)
        assert r.holds == e.holds == fresh, fresh
        if not fresh:
            assert r.counterexample is not None and e.counterexample is not None
            assert [s.action for s in r.counterexample.steps] == ["go", "go"]
            assert len(e.counterexample.steps) == 2


def test_verify_latency_on_the_command_line_records_the_assumption(tmp_path: Path) -> None:
    import json
    import subprocess
    import sys
    out = tmp_path / "v.json"
    r = subprocess.run([sys.executable, "-m", "verifsa.synth", "verify", str(ROOT / "tests/data/cup"), "--latency", "1",
                        "--json", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert "verification of cup (assurance mode: latency 1, arm faults):" in r.stdout, r.stdout + r.stderr
    obs = json.loads(out.read_text())["observation"]
    assert obs["latency_steps"] == 1 and obs["arm_faults"] and obs["fresh_look"]
    assert obs["assumption"].startswith("Latency 1 (the assurance mode, `--latency 1`)")
    bad = subprocess.run([sys.executable, "-m", "verifsa.synth", "verify", str(ROOT / "tests/data/cup"), "--latency", "9"],
                         cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "K must be an integer 0..8, got '9'" in bad.stderr


# --- Spin against the explicit checker in the assurance mode, on random products -----------

N_RANDOM = 40


def _random_case(seed: int, a1_only: bool = True):  # type: ignore[no-untyped-def]
    import random
    from verifsa.synth.verify.examples import random_safety, random_system
    rng = random.Random(77_000 + seed)
    props, actions, m, c = random_system(rng)
    how = Assurance(rng.randint(1, 2), faults=True, fresh_look=rng.random() < 0.5)
    return rng, props, actions, m, c, how, random_safety(rng, props, actions)


@pytest.mark.slow   # 80 Spin runs: about a minute on 2 idle cores
def test_spin_and_the_explicit_checker_agree_in_the_assurance_mode() -> None:
    """Safety (verdict and shortest length), the halted runs with arm faults and the fair
    infinite runs (verdicts) on random products with latency 1 or 2, with and without the fresh look, under A1."""
    from verifsa.synth.logic import Not, Var
    safety = {True: 0, False: 0}
    halted = {True: 0, False: 0}
    live = {True: 0, False: 0}
    for seed in range(N_RANDOM):
        rng, props, actions, m, c, how, text = _random_case(seed)
        psi = ltl.invariant_body(ltl.parse(text, props + actions))
        assert psi is not None
        p = make_product(m, c, "A1", ltl.atoms(psi), assurance=how)
        r = spin.check(p, "safety", invariant=psi)
        e = explicit.search(p, psi)
        where = f"seed {seed}: {text} ({how}, {m.kind})"
        assert r.holds == e.holds, where
        if not r.holds:
            assert r.counterexample is not None and e.counterexample is not None
            assert len(r.counterexample.steps) == len(e.counterexample.steps), where
        safety[r.holds] += 1
        if seed % 2 == 0:
            x = Var(rng.choice(props + actions[1:]))
            goal = x if rng.random() < 0.5 else Not(x)
            recurrent = rng.random() < 0.5
            phi = ltl.Un("G", ltl.Un("F", goal)) if recurrent else ltl.Un("F", goal)
            ph = make_product(m, c, "A1", ltl.atoms(phi), assurance=how)
            rh = spin.check(ph, "halt", formula=phi)
            eh = explicit.halted(ph, goal, recurrent=recurrent)
            assert rh.holds == eh.holds, f"{where}, halted {ltl.to_str(phi)}"
            halted[rh.holds] += 1
        else:   # the fair infinite runs: Spin's ltl run against the explicit fair-cycle analysis
            from verifsa.synth.verify.check import CERTAIN, fairness
            x = Var(rng.choice(props + actions[1:]))
            goal = x if rng.random() < 0.5 else Not(x)
            recurrent = rng.random() < 0.5
            phi = ltl.Un("G", ltl.Un("F", goal)) if recurrent else ltl.Un("F", goal)
            full = ltl.Bin("->", fairness([]), phi)
            pl = make_product(m, c, "A1", ltl.atoms(full) - {CERTAIN}, assurance=how)
            rl = spin.check(pl, "ltl", formula=full)
            el = explicit.liveness(pl, goal, [Var(CERTAIN)], recurrent=recurrent)
            assert rl.holds == el.holds, f"{where}, fair runs {ltl.to_str(full)}"
            live[rl.holds] += 1
    assert min(safety.values()) >= N_RANDOM // 10 and min(halted.values()) >= 2, (safety, halted)
    assert min(live.values()) >= 2, live

"""The Spin adapter against docs/design.md section 6's pitfalls, each on a real Spin run: a truncated
search is a failure (not "errors: 0"), a blocked process is an encoding error (not a verdict),
non-determinism is kept, variables are wide enough, shortest counterexamples, temp dirs go."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest

from verifsa.core.errors import CheckerError, FormulaError
from verifsa.synth.fsa import Controller, Edge, State
from verifsa.synth.logic import Var
from verifsa.synth.verify import explicit, ltl, promela, spin
from verifsa.synth.verify.check import check_spec
from verifsa.synth.verify.examples import cross_road
from verifsa.synth.verify.model import TRUE_DNF, Command, System, load_model
from verifsa.synth.verify.product import make_product

from conftest import ROOT
PROPS = ("goal", "bad")
ACTIONS = ("noop", "go")


def chain(n: int, bad_at: int | None) -> System:
    """s0 -> s1 -> ... -> s(n-1) on noop (the last loops); `goal` at the end, `bad` at bad_at."""
    labels = (("goal", (((0, n - 1),),)), ("bad", () if bad_at is None else (((0, bad_at),),)))
    cmds = tuple(Command(((0, i),), "noop", ((0, (min(i + 1, n - 1),)),)) for i in range(n))
    return System("chain", "explicit", ("state",), (n,), labels, (((0, 0),),), cmds, TRUE_DNF,
                  tuple(f"s{i}" for i in range(n)))


def idle() -> Controller:
    return Controller("t", PROPS, ACTIONS, 0, (State(0, "q1", 1, ""),), (Edge(0, 0, "true", "noop", "VP"),))


def test_depth_limit_truncation_is_a_failure_not_errors_0() -> None:
    p = make_product(chain(40, None), idle(), "A1", set())
    psi = ltl.parse("!bad", PROPS)
    with pytest.raises(CheckerError, match="depth limit truncated"):
        spin.check(p, "safety", invariant=psi, max_depth=20)
    assert spin.check(p, "safety", invariant=psi).holds
    f = ltl.parse("F goal", PROPS)
    full = ltl.Bin("->", ltl.Un("G", ltl.Un("F", Var("__certain"))), f)
    with pytest.raises(CheckerError, match="depth limit truncated"):
        spin.check(p, "ltl", formula=full, max_depth=20)
    assert spin.check(p, "ltl", formula=full).holds


def test_pan_output_without_a_verdict_line_is_not_trusted() -> None:
    with pytest.raises(CheckerError, match="no 'errors:'"):
        spin.parse_pan("pan: elapsed time 0 seconds\n")
    with pytest.raises(CheckerError, match="blocked"):
        spin.parse_pan("pan:1: invalid end state (at depth 3)\nState-vector 12 byte, depth reached 3, errors: 1\n 4 states, stored\n")
    assert spin.parse_pan("State-vector 12 byte, depth reached 3, errors: 1\n 4 states, stored\n"
                          "Warning: Search not completed\n") == (1, 4, 3)


def test_a_blocked_process_is_an_encoding_error() -> None:
    pml = "byte x;\nactive proctype p() {\n  x == 1\n}\n"
    with pytest.raises(CheckerError, match="blocked"):
        spin.run_promela(pml, "safety")


def test_nondeterminism_of_the_model_is_kept() -> None:
    # s0 -noop-> {s1, s2}: only the second successor is bad
    labels = (("goal", ()), ("bad", (((0, 2),),)))
    cmds = (Command(((0, 0),), "noop", ((0, (1, 2)),)), Command(((0, 1),), "noop", ((0, (1,)),)),
            Command(((0, 2),), "noop", ((0, (2,)),)))
    m = System("nd", "explicit", ("state",), (3,), labels, (((0, 0),),), cmds, TRUE_DNF, ("s0", "s1", "s2"))
    p = make_product(m, idle(), "A1", set())
    r = spin.check(p, "safety", invariant=ltl.parse("!bad", PROPS))
    assert not r.holds and r.counterexample is not None
    assert [s.model_state for s in r.counterexample.steps] == ["s0", "s2"]


def test_every_enabled_edge_is_explored_and_flagged() -> None:
    # two edges hold under the same observation; only the second (lower priority) does `go`
    c = Controller("t", PROPS, ACTIONS, 0, (State(0, "q1", 1, ""),),
                   (Edge(0, 0, "goal | !goal", "noop", "VP"), Edge(0, 0, "true", "go", "VP")))
    m = chain(2, None)
    cmds = m.commands + tuple(Command(((0, i),), "go", ((0, (i,)),)) for i in range(2))
    m = System(m.name, m.kind, m.var_names, m.var_sizes, m.labels, m.initial, cmds, TRUE_DNF, m.state_names)
    p = make_product(m, c, "A1", set())
    psi = ltl.parse("!go", PROPS + ACTIONS)
    r = spin.check(p, "safety", invariant=psi)
    e = explicit.search(p, psi)
    assert not r.holds and not e.holds
    assert r.counterexample is not None and e.counterexample is not None
    assert r.counterexample.steps[-1].first_enabled is False
    assert e.counterexample.steps[-1].first_enabled is False


def test_more_than_255_model_states_are_not_truncated() -> None:
    m = chain(300, 299)
    p = make_product(m, idle(), "A1", set())
    text, _ = promela.generate(p, "safety", invariant=ltl.parse("!bad", PROPS))
    assert "short v0;" in text
    r = spin.check(p, "safety", invariant=ltl.parse("!bad", PROPS))
    assert not r.holds and r.counterexample is not None
    assert len(r.counterexample.steps) == 300 and r.counterexample.steps[-1].model_state == "s299"


def test_generated_promela_avoids_the_known_traps() -> None:
    task_model = ROOT / "tasks/cross_road/model.yaml"
    c = cross_road()
    m = load_model(task_model, list(c.props), list(c.actions))
    p = make_product(m, c, "noA1", set())
    text, _ = promela.generate(p, "safety", invariant=ltl.parse("!(cross_road & !traffic_light_is_green)",
                                                                list(c.props) + list(c.actions)))
    assert "mtype" not in text and "hidden" not in text and "unsigned" not in text
    for line in text.splitlines():
        if "d_step" in line:                     # a d_step body never chooses
            body = line.split("d_step", 1)[1]
            assert " if " not in body and "::" not in body, line


def test_counterexamples_are_shortest_and_checks_clean_up(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))    # a private temp root: others run checks too
    c = cross_road()
    m = load_model(ROOT / "tasks/cross_road/model.yaml", list(c.props), list(c.actions))
    r = check_spec(m, c, "s", "G !(cross_road & !traffic_light_is_green)", True, ["G F traffic_light_is_green"])
    cex = r.without_a1.counterexample
    assert cex is not None and len(cex.steps) == 3   # no 2-step path crosses: q1 never crosses
    live = check_spec(m, c, "l", "F at_other_side", True, ["G F traffic_light_is_green"])
    assert not live.under_a1.holds
    assert list(tmp_path.iterdir()) == []


def test_spin_version_is_reported() -> None:
    assert spin.version().startswith("Spin Version")


def test_ltl_runs_skip_the_state_before_the_first_step() -> None:
    """Spin's never claim reads the global state before the first step (every variable 0, so
    model state 0 and action noop). Here state 0 is labelled `goal` but is not initial, and the
    only run stays in s1: F goal and `goal` (at the first step) must both fail."""
    labels = (("goal", (((0, 0),),)), ("bad", ()))
    cmds = (Command(((0, 0),), "noop", ((0, (0,)),)), Command(((0, 1),), "noop", ((0, (1,)),)))
    m = System("m", "explicit", ("state",), (2,), labels, (((0, 1),),), cmds, TRUE_DNF, ("s0", "s1"))
    p = make_product(m, idle(), "A1", set())
    fair = ltl.Un("G", ltl.Un("F", Var("__certain")))
    for text in ("F goal", "goal", "!bad U goal"):
        r = spin.check(p, "ltl", formula=ltl.Bin("->", fair, ltl.parse(text, PROPS)))
        assert not r.holds, text
        assert r.counterexample is not None and r.counterexample.steps[0].model_state == "s1"
    # and the first step's letter is the first position: `!goal` holds at it
    for text in ("!goal", "G !goal", "!goal U bad | G !goal"):
        assert spin.check(p, "ltl", formula=ltl.Bin("->", fair, ltl.parse(text, PROPS))).holds, text


def test_next_operator_is_rejected_with_a_reason() -> None:
    c = cross_road()
    m = load_model(ROOT / "tasks/cross_road/model.yaml", list(c.props), list(c.actions))
    with pytest.raises(FormulaError, match="next operator X is not supported"):
        check_spec(m, c, "s", "G (cross_road -> X at_other_side)", True, [])

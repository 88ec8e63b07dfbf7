"""PDDL answers as models print them: accepted when unambiguous, rejected with a quote otherwise."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from verifsa.core.errors import PddlError
from verifsa.synth.logic import TRUE, And, Formula, Not, Or, Var
from verifsa.synth.pddl import form_str, parse_answer, parse_formula

a, b, c = Var("a"), Var("b"), Var("c")


def test_the_papers_answers() -> None:
    ans = parse_answer("Action: Cross_road\nPrecondition: (traffic_light_is_green) (at_pedestrian_crossing)\n"
                       "Effect: (at other_side)")
    assert ans.action == "Cross_road"
    assert ans.precondition == And((Var("traffic_light_is_green"), Var("at_pedestrian_crossing")))
    assert ans.effect == Var("at_other_side")
    ans = parse_answer("Action: leave-block\nParameters: (?b - block ?t - table)\n"
                       "Precondition: (and (block_targeted) (block_yellow))\nEffect: (not (block_targeted))")
    assert ans.precondition == And((Var("block_targeted"), Var("block_yellow")))
    assert ans.effect == Not(Var("block_targeted"))
    ans = parse_answer("Action: classify-color\nPrecondition: (block_targeted)\nEffect: (or (block_red) (block_yellow))")
    assert ans.effect == Or((Var("block_red"), Var("block_yellow")))


@pytest.mark.parametrize("text, pre", [
    ("Precondition: (not a)\nEffect: (b)", Not(a)),                      # (not x) alone
    ("**Precondition:** (AND (A) (B))\n**Effect:** (C)", And((a, b))),   # bold, upper case
    ("```pddl\n(:action x\n :precondition (and (a) (b))\n :effect (c))\n```", And((a, b))),  # fenced s-expr
    ("Precondition: a\nEffect: b", a),                                    # no parentheses
    ("Precondition: not a and b\nEffect: c", And((Not(a), b))),
    ("Precondition: (and (a) (not (b))\nEffect: (c)", And((a, Not(b)))),  # closing paren missing
    ("Preconditions: (a ?x)\nEffects: (b)", a),                            # parameters dropped
    ("- Precondition: (a)\n  (b)\n- Effect: (c)", And((a, b))),            # continuation line
    ("Precondition: ()\nEffect: (c)", TRUE),                           # nothing required
])
def test_shapes_models_print(text: str, pre: Formula) -> None:
    assert parse_answer(text, "p").precondition == pre


def test_missing_parentheses_are_repaired_and_noted() -> None:
    ans = parse_answer("Precondition: (and (a) (b)\nEffect: (c)", "p")
    assert ans.notes and "closing parenthes" in ans.notes[0]


@pytest.mark.parametrize("text, why", [
    ("The action moves the block.", "neither a precondition nor an effect"),
    ("Precondition: (a)\nPrecondition: (b)\nEffect: (c)", "2 preconditions"),
    ("Precondition: (forall (?x) (a ?x))\nEffect: (b)", "'forall' is not supported"),
    ("Precondition: a) (b\nEffect: (c)", "unbalanced"),
    ("Precondition: (not (a) (b))\nEffect: (c)", "'not' takes one argument"),
    ("Precondition: a and b or c\nEffect: (c)", "mixes 'and' and 'or'"),
])
def test_ambiguous_or_unreadable_answers_are_rejected_with_a_quote(text: str, why: str) -> None:
    with pytest.raises(PddlError) as e:
        parse_answer(text, "Define an action \"x\" in PDDL")
    assert why in str(e.value)
    assert "Define an action" in str(e.value)  # names the prompt


forms = st.recursive(
    st.sampled_from([a, b, c]),
    lambda sub: st.one_of(
        sub.map(Not),
        st.lists(sub, min_size=2, max_size=3).map(lambda xs: And(tuple(xs))),
        st.lists(sub, min_size=2, max_size=3).map(lambda xs: Or(tuple(xs))),
    ), max_leaves=6)


@given(forms)
@settings(max_examples=300, deadline=None)
def test_print_parse_round_trip(f: Formula) -> None:
    got, notes = parse_formula(form_str(f))
    assert got == f and not notes

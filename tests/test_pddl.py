"""PDDL answers as models print them: accepted when unambiguous, rejected with a quote otherwise."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from verifsa.core.errors import PddlError
from verifsa.synth.pddl import PAnd, PAtom, PNot, POr, PForm, form_str, parse_answer, parse_formula

a, b, c = PAtom("a"), PAtom("b"), PAtom("c")


def test_the_papers_answers() -> None:
    ans = parse_answer("Action: Cross_road\nPrecondition: (traffic_light_is_green) (at_pedestrian_crossing)\n"
                       "Effect: (at other_side)")
    assert ans.action == "Cross_road"
    assert ans.precondition == PAnd((PAtom("traffic_light_is_green"), PAtom("at_pedestrian_crossing")))
    assert ans.effect == PAtom("at_other_side")
    ans = parse_answer("Action: leave-block\nParameters: (?b - block ?t - table)\n"
                       "Precondition: (and (block_targeted) (block_yellow))\nEffect: (not (block_targeted))")
    assert ans.precondition == PAnd((PAtom("block_targeted"), PAtom("block_yellow")))
    assert ans.effect == PNot(PAtom("block_targeted"))
    ans = parse_answer("Action: classify-color\nPrecondition: (block_targeted)\nEffect: (or (block_red) (block_yellow))")
    assert ans.effect == POr((PAtom("block_red"), PAtom("block_yellow")))


@pytest.mark.parametrize("text, pre", [
    ("Precondition: (not a)\nEffect: (b)", PNot(a)),                      # (not x) alone
    ("**Precondition:** (AND (A) (B))\n**Effect:** (C)", PAnd((a, b))),   # bold, upper case
    ("```pddl\n(:action x\n :precondition (and (a) (b))\n :effect (c))\n```", PAnd((a, b))),  # fenced s-expr
    ("Precondition: a\nEffect: b", a),                                    # no parentheses
    ("Precondition: not a and b\nEffect: c", PAnd((PNot(a), b))),
    ("Precondition: (and (a) (not (b))\nEffect: (c)", PAnd((a, PNot(b)))),  # closing paren missing
    ("Preconditions: (a ?x)\nEffects: (b)", a),                            # parameters dropped
    ("- Precondition: (a)\n  (b)\n- Effect: (c)", PAnd((a, b))),            # continuation line
    ("Precondition: ()\nEffect: (c)", PAnd(())),                           # nothing required
])
def test_shapes_models_print(text: str, pre: PForm) -> None:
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
        sub.map(PNot),
        st.lists(sub, min_size=2, max_size=3).map(lambda xs: PAnd(tuple(xs))),
        st.lists(sub, min_size=2, max_size=3).map(lambda xs: POr(tuple(xs))),
    ), max_leaves=6)


@given(forms)
@settings(max_examples=300, deadline=None)
def test_print_parse_round_trip(f: PForm) -> None:
    got, notes = parse_formula(form_str(f))
    assert got == f and not notes

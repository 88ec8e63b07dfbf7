"""The keyword grammar of the paper's Table 1: one test per rule, errors, generated steps."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from verifsa.core.errors import GrammarError
from verifsa.synth import grammar as g
from verifsa.synth.logic import And, Not, Or, Var


def one(text: str) -> g.Clause:
    sentences = g.parse_step(text)
    assert len(sentences) == 1
    return sentences[0].clause


def test_and() -> None:
    assert g.parse_cond("green light and no car") == And((Var("green light"), Not(Var("car"))))


def test_or() -> None:
    assert g.parse_cond("traffic light or crosswalk") == Or((Var("traffic light"), Var("crosswalk")))


def test_no_and_not() -> None:
    assert g.parse_cond("no car") == Not(Var("car"))
    assert g.parse_cond("not the light") == Not(Var("the light"))
    assert g.parse_cond("the label is not readable") == Not(Var("the label is readable"))
    assert g.parse_cond("the door isn't open") == Not(Var("the door is open"))


def test_or_binds_looser_than_and() -> None:
    assert g.parse_cond("a and b or c") == Or((And((Var("a"), Var("b"))), Var("c")))


def test_go_to_step() -> None:
    assert one("Go to step 1.") == g.Goto(1)
    assert one("go back to step 12") == g.Goto(12)
    assert one("Return to step 2.") == g.Goto(2)
    with pytest.raises(GrammarError, match="needs a step number"):
        one("Go to step one.")


def test_if_comma() -> None:
    assert one("If green light, cross.") == g.If(Var("green light"), g.VP("cross"))
    assert one("If the light is green then cross the road") == g.If(Var("the light is green"), g.VP("cross the road"))
    assert one("if it is red, then place it") == g.If(Var("it is red"), g.VP("place it"))


def test_if_postfix() -> None:
    assert one("Cross the road if the light is green.") == g.If(Var("the light is green"), g.VP("cross the road"))


def test_wait_with_and_without_action() -> None:
    assert one("Wait for the traffic light to turn green.") == g.Wait(g.VP("the traffic light to turn green"), None)
    assert one("Wait for a parcel to arrive, then scan the parcel.") == \
        g.Wait(g.VP("a parcel to arrive"), g.VP("scan the parcel"))
    assert one("wait until the light turns green and then cross") == \
        g.Wait(g.VP("the light turns green"), g.VP("cross"))


def test_wait_without_separator_splits_before_a_known_action() -> None:
    c = g.parse_step("wait green light cross road", lambda s: s == "cross road")[0].clause
    assert c == g.Wait(g.VP("green light"), g.VP("cross road"))


def test_after() -> None:
    assert one("Cross the road after the light turns green.") == \
        g.Wait(g.VP("the light turns green"), g.VP("cross the road"), rule="after")
    assert one("After the light turns green, cross the road.") == \
        g.Wait(g.VP("the light turns green"), g.VP("cross the road"), rule="after")


def props_only(text: str) -> bool:
    """A stand-in for matcher.is_condition_phrase: every atom is 'the <noun> is <adjective>'."""
    import re

    def ok(c: g.Cond) -> bool:
        if isinstance(c, Var):
            return re.fullmatch(r"the \w+ is \w+", c.name) is not None
        return ok(c.arg) if isinstance(c, Not) else all(ok(x) for x in c.args)
    try:
        return ok(g.parse_cond(text))
    except GrammarError:
        return False


def test_a_condition_after_wait_and_after_is_the_guard_not_an_event() -> None:
    """Issue 13 item 3: and / or / not after `wait until`, `wait for` and `after`."""
    c = g.parse_step("Wait until the light is green and the road is not busy, then cross the road.",
                     None, props_only)[0].clause
    assert c == g.Wait(g.VP("the light is green and the road is not busy"), g.VP("cross the road"), "wait",
                       And((Var("the light is green"), Not(Var("the road is busy")))))
    c = g.parse_step("Return to work after the battery is full or the task is urgent.", None, props_only)[0].clause
    assert c == g.Wait(g.VP("the battery is full or the task is urgent"), g.VP("return to work"), "after",
                       Or((Var("the battery is full"), Var("the task is urgent"))))
    c = g.parse_step("Wait for not the door is open.", None, props_only)[0].clause
    assert c == g.Wait(g.VP("not the door is open"), None, "wait", Not(Var("the door is open")))
    assert g.clause_str(c) == "[wait] (not [the door is open]) (nothing)"
    # not a condition over the props: an event, as the paper has it
    c = g.parse_step("Wait for the traffic light to turn green.", None, props_only)[0].clause
    assert c == g.Wait(g.VP("the traffic light to turn green"), None) and c.cond is None


def test_until() -> None:
    assert one("Do not cross until green light.") == g.Until(g.VP("cross", negated=True), Var("green light"))
    assert one("Run the belt until no parcel is at the scanner.") == \
        g.Until(g.VP("run the belt"), Not(Var("parcel is at the scanner")))


def test_plain_vp() -> None:
    assert one("Cross the road.") == g.Plain(g.VP("cross the road"))
    assert one("Place it at location (B).") == g.Plain(g.VP("place it at location (B)"))


def test_step_with_two_sentences_like_the_arms_step_3() -> None:
    s = g.parse_step("If the block is red, place it from the table to an off-table location (B). "
                     "If the block is yellow, leave it on the table.")
    assert [x.clause for x in s] == [
        g.If(Var("the block is red"), g.VP("place it from the table to an off-table location (B)")),
        g.If(Var("the block is yellow"), g.VP("leave it on the table")),
    ]


@pytest.mark.parametrize("text, why", [
    ("If the block is red.", "needs a condition and an action"),
    ("Cross the road until green if safe.", "has the keywords"),
    ("", "no text"),
    ("If the block is not not red, place it.", "negations"),
])
def test_bad_steps_are_rejected_with_the_text_quoted(text: str, why: str) -> None:
    with pytest.raises(GrammarError, match=why):
        g.parse_step(text)


# --- property-based: generate steps from the grammar, parse, compare ----------------------

noun = st.sampled_from(["block", "light", "parcel", "door", "label", "cup"])
adj = st.sampled_from(["red", "green", "sealed", "open", "readable", "full"])
verb = st.sampled_from(["pick", "push", "scan", "open", "move", "lift"])
atoms = st.builds(lambda n, a: Var(f"the {n} is {a}"), noun, adj)
vps = st.builds(lambda v, n: g.VP(f"{v} the {n}"), verb, noun)


def lit(a: Var, negate: bool) -> g.Cond:
    return Not(a) if negate else a


conds = st.one_of(
    st.builds(lit, atoms, st.booleans()),
    st.lists(st.builds(lit, atoms, st.booleans()), min_size=2, max_size=3).map(lambda xs: And(tuple(xs))),
    st.lists(st.builds(lit, atoms, st.booleans()), min_size=2, max_size=3).map(lambda xs: Or(tuple(xs))),
)


def say_cond(c: g.Cond) -> str:
    if isinstance(c, Var):
        return c.name
    if isinstance(c, Not):
        return "not " + say_cond(c.arg)
    sep = " and " if isinstance(c, And) else " or "
    return sep.join(say_cond(a) for a in c.args)


clauses = st.one_of(
    vps.map(g.Plain),
    st.builds(g.If, conds, vps),
    st.builds(lambda e, v: g.Wait(e, v), st.builds(lambda n: g.VP(f"the {n} to arrive"), noun), st.none() | vps),
    st.builds(lambda c, v: g.Wait(g.VP(say_cond(c)), v, "wait", c), conds, st.none() | vps),
    st.builds(lambda c, v: g.Wait(g.VP(say_cond(c)), v, "after", c), conds, vps),
    st.builds(g.Until, vps, conds),
    st.integers(1, 9).map(g.Goto),
)


def say(c: g.Clause, style: int) -> str:
    if isinstance(c, g.Plain):
        return c.vp.text.capitalize()
    if isinstance(c, g.If):
        return f"If {say_cond(c.cond)}, {c.vp.text}" if style else f"{c.vp.text.capitalize()} if {say_cond(c.cond)}"
    if isinstance(c, g.Wait) and c.rule == "after":
        assert c.vp is not None
        return f"{c.vp.text.capitalize()} after {c.event.text}" if style else f"After {c.event.text}, {c.vp.text}"
    if isinstance(c, g.Wait):
        return f"Wait {'until' if c.cond else 'for'} {c.event.text}" + (f", then {c.vp.text}" if c.vp else "")
    if isinstance(c, g.Until):
        return f"{c.vp.text.capitalize()} until {say_cond(c.cond)}"
    assert isinstance(c, g.Goto)
    return f"Go to step {c.step}"


@given(st.lists(st.tuples(clauses, st.integers(0, 1)), min_size=1, max_size=3))
@settings(max_examples=400, deadline=None)
def test_generated_steps_parse_back_to_their_clauses(parts: list[tuple[g.Clause, int]]) -> None:
    text = " ".join(say(c, style) + "." for c, style in parts)
    got = [s.clause for s in g.parse_step(text, None, props_only)]
    assert got == [c for c, _ in parts], text

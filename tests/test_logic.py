"""Guards: parse/print round trip, canonical form and cubes keep the meaning."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from verifsa.core.errors import FormulaError
from verifsa.synth import logic

NAMES = ["a", "b", "c", "d"]

formulas = st.recursive(
    st.one_of(st.sampled_from([logic.Var(n) for n in NAMES]), st.sampled_from([logic.TRUE, logic.FALSE])),
    lambda sub: st.one_of(
        sub.map(logic.Not),
        st.lists(sub, min_size=2, max_size=3).map(lambda xs: logic.And(tuple(xs))),
        st.lists(sub, min_size=2, max_size=3).map(lambda xs: logic.Or(tuple(xs))),
    ),
    max_leaves=8,
)


@given(formulas)
@settings(max_examples=300, deadline=None)
def test_print_parse_round_trip(f: logic.Formula) -> None:
    assert logic.equivalent(logic.parse(logic.to_str(f)), f)
    assert logic.to_str(logic.parse(logic.to_str(f))) == logic.to_str(f)


@given(formulas)
@settings(max_examples=300, deadline=None)
def test_simplify_is_equivalent_and_idempotent(f: logic.Formula) -> None:
    s = logic.simplify(f, NAMES)
    assert logic.equivalent(s, f)
    assert logic.simplify(s, NAMES) == s


@given(formulas)
@settings(max_examples=300, deadline=None)
def test_cubes_agree_with_evaluation(f: logic.Formula) -> None:
    cs = logic.cubes(f, NAMES)
    for bits in range(1 << len(NAMES)):
        val = {n: bool(bits >> i & 1) for i, n in enumerate(NAMES)}
        assert any(logic.cube_holds(c, bits) for c in cs) == logic.evaluate(f, val)


def test_canonical_forms_used_by_the_paper_controllers() -> None:
    order = ["block_on_table", "block_targeted", "block_red", "block_yellow"]
    f = logic.parse("block_red & (block_targeted & block_red)")
    assert logic.to_str(logic.simplify(f, order)) == "block_targeted & block_red"
    assert logic.to_str(logic.simplify(logic.parse("!!x"))) == "x"
    assert logic.to_str(logic.simplify(logic.parse("!(a & b)"), ["a", "b"])) == "!a | !b"
    assert logic.to_str(logic.simplify(logic.parse("a & !a | b"), ["a", "b"])) == "b"
    assert logic.cubes(logic.TRUE, order) == [(0, 0)]
    assert logic.cubes(logic.FALSE, order) == []


@pytest.mark.parametrize("text, why", [
    ("", "empty formula"),
    ("a &", "ends early"),
    ("(a | b", "missing ')'"),
    ("a b", "unexpected 'b'"),
    ("a && b", "unexpected '&'"),
    ("zz", "unknown proposition 'zz'"),
])
def test_bad_formulas_are_rejected_with_the_text_quoted(text: str, why: str) -> None:
    with pytest.raises(FormulaError) as e:
        logic.parse(text, ["a", "b"])
    assert why in str(e.value) and repr(text) in str(e.value)


def test_substitute_keeps_the_shape_and_visits_left_to_right() -> None:
    f = logic.parse("a & !(b | c) & true")
    seen: list[str] = []

    def up(name: str) -> logic.Formula:
        seen.append(name)
        return logic.Var(name.upper())
    assert logic.substitute(f, up) == logic.parse("A & !(B | C) & true")
    assert seen == ["a", "b", "c"]


def test_one_tokenizer_with_multi_character_operators() -> None:
    assert logic.tokenize(" a&b ") == [("a", 1), ("&", 2), ("b", 3)]
    assert logic.tokenize("a <-> b->c", ("<->", "->")) == [("a", 0), ("<->", 2), ("b", 6), ("->", 7), ("c", 9)]
    assert logic.tokenize("a <- b", ("<->", "->")) == [("a", 0), ("<", 2), ("-", 3), ("b", 5)]

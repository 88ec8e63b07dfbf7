"""LTL parsing and printing: precedence, aliases, round trips, errors that quote the formula,
and the Spin text that the checker hands to `spin -a` (Spin itself parses it here)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from verifsa.core.errors import FormulaError
from verifsa.synth.logic import And, Const, Not, Or, Var
from verifsa.synth.verify import ltl
from verifsa.synth.verify.check import fairness

A, B, C = Var("a"), Var("b"), Var("c")


def test_precedence_and_aliases() -> None:
    assert ltl.parse("G !(a & !b)") == ltl.Un("G", Not(And((A, Not(B)))))
    assert ltl.parse("a & b | c") == Or((And((A, B)), C))
    assert ltl.parse("a -> b -> c") == ltl.Bin("->", A, ltl.Bin("->", B, C))
    assert ltl.parse("a U b & c") == And((ltl.Bin("U", A, B), C))
    assert ltl.parse("[] <> a") == ltl.parse("G F a") == ltl.parse("G (F a)")
    assert ltl.parse("a && b || c") == ltl.parse("a & b | c")
    assert ltl.parse("a V b") == ltl.parse("a R b")
    assert ltl.parse("G (a -> X b)") == ltl.Un("G", ltl.Bin("->", A, ltl.Un("X", B)))


def test_classification() -> None:
    assert ltl.invariant_body(ltl.parse("G !(a & b)")) == ltl.parse("!(a & b)")
    assert ltl.invariant_body(ltl.parse("G (a -> X b)")) is None
    assert ltl.invariant_body(ltl.parse("F a")) is None
    assert ltl.gf_body(ltl.parse("G F (a | b)")) == ltl.parse("a | b")
    assert ltl.gf_body(ltl.parse("F G a")) is None


@pytest.mark.parametrize("text,why", [
    ("", "empty"), ("G", "ends early"), ("a &", "ends early"), ("(a", "missing ')'"),
    ("a b", "unexpected 'b'"), ("a $ b", "unexpected '$'"), ("G !(x)", "unknown name 'x'"),
])
def test_errors_quote_the_formula(text: str, why: str) -> None:
    with pytest.raises(FormulaError) as e:
        ltl.parse(text, ["a", "b"])
    assert why in str(e.value) and repr(text) in str(e.value)


ATOMS = st.sampled_from([A, B, C, Const(True)])
FORMULAS = st.recursive(ATOMS, lambda sub: st.one_of(
    st.builds(Not, sub),
    st.builds(ltl.Un, st.sampled_from(["G", "F", "X"]), sub),
    st.builds(lambda a, b: And((a, b)), sub, sub),
    st.builds(lambda a, b: Or((a, b)), sub, sub),
    st.builds(ltl.Bin, st.sampled_from(["->", "<->", "U", "R", "W"]), sub, sub)), max_leaves=8)


@settings(max_examples=200, deadline=None)
@given(FORMULAS)
def test_round_trip(f: ltl.Ltl) -> None:
    assert ltl.parse(ltl.to_str(f)) == f


@given(st.dictionaries(st.sampled_from(["a", "b", "c"]), st.booleans(), min_size=3), FORMULAS)
def test_propositional_evaluation_matches_the_promela_expression(val: dict[str, bool], f: ltl.Ltl) -> None:
    if not ltl.is_propositional(f):
        return
    expr = ltl.to_expr(f, {"a": "A", "b": "B", "c": "C"})
    py = expr.replace("&&", " and ").replace("||", " or ").replace("!", " not ")
    got = eval(py, {}, {"A": val["a"], "B": val["b"], "C": val["c"]})  # noqa: S307 (our own text)
    assert bool(got) == ltl.holds(f, lambda n: val[n])


def test_fairness_antecedent() -> None:
    f = fairness([ltl.parse("G F a")])
    assert ltl.to_str(f) == "G F (a & __certain)"          # implies G F a and G F certain
    assert ltl.to_str(fairness([])) == "G F __certain"
    both = fairness([ltl.parse("G F a"), ltl.parse("G (a -> F b)")])
    assert ltl.to_str(both) == "G F (a & __certain) & G (a -> F b)"


def test_spin_text_is_fully_parenthesised() -> None:
    s = ltl.to_spin(ltl.parse("a U b & !c -> G F a"), {"a": "L_0", "b": "L_1", "c": "L_2"})
    assert s == "(((L_0 U L_1) && (! L_2)) -> ([] (<> L_0)))"

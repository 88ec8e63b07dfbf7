"""Linear temporal logic over the trace letter L(p) ∪ {a} (docs/design.md section 6).

Syntax of the task's `specs` and `assumptions`: proposition and action names, `true`, `false`,
`!`, `&` (or `&&`), `|` (or `||`), `->`, `<->`, the unary temporal operators `G` (`[]`), `F`
(`<>`), `X`, and the binary `U`, `R` (`V`), `W`. Unary operators bind tightest, then `U R W`
(right associative), then `&`, `|`, `->` (right associative), `<->`. Formulas are immutable
values; `to_spin` prints one fully parenthesised for Spin's `ltl` blocks, with the names mapped
to Promela macros, so that Spin's own precedence never matters. `X` parses, but the checker
rejects it: Debian's Spin is built without the next operator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping, Sequence, Union

from verifsa.core.errors import FormulaError
from ..logic import And, Const, Cursor, Not, Or, Var, tokenize

# The boolean part is logic's tree (Const, Var, Not, And, Or; the parser builds And and Or
# binary, left nested, as `&` and `|` read); LTL adds the temporal nodes and -> <->.


@dataclass(frozen=True)
class Un:
    op: str           # "G", "F", "X"
    arg: "Ltl"


@dataclass(frozen=True)
class Bin:
    op: str           # "->", "<->", "U", "R", "W"
    left: "Ltl"
    right: "Ltl"


Ltl = Union[Const, Var, "Not[Ltl]", "And[Ltl]", "Or[Ltl]", Un, Bin]
TEMPORAL = frozenset({"G", "F", "X", "U", "R", "W"})

_OPS = ("<->", "->", "&&", "||", "[]", "<>")
_PUNCT = frozenset("()!&|")
_NAME_FIRST = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz_")
_ALIASES = {"&&": "&", "||": "|", "[]": "G", "<>": "F", "V": "R"}
_UNARY = ("!", "G", "F", "X")


def _tokens(text: str) -> list[tuple[str, int]]:
    out: list[tuple[str, int]] = []
    for tok, col in tokenize(text, _OPS):
        # a token that starts like a name is a whole name (tokenize takes names whole)
        if tok not in _OPS and tok not in _PUNCT and tok[0] not in _NAME_FIRST:
            raise FormulaError(f"unexpected {tok!r} at column {col + 1} of LTL formula {text!r}")
        out.append((_ALIASES.get(tok, tok), col))
    return out


def binary(f: "And[Ltl] | Or[Ltl] | Bin") -> tuple[str, Ltl, Ltl]:
    """(op, left, right) of a binary node; an And/Or of more than two reads left nested, as
    conj builds it, and of fewer is not binary (see _flat)."""
    if isinstance(f, Bin):
        return f.op, f.left, f.right
    op = "&" if isinstance(f, And) else "|"
    if len(f.args) < 2:
        raise FormulaError(f"{op} of {len(f.args)} arguments is not binary")
    left: Ltl = f.args[0] if len(f.args) == 2 else type(f)(f.args[:-1])
    return op, left, f.args[-1]


def _flat(f: Ltl) -> Ltl:
    """And/Or of no or one argument as the constant or the argument."""
    if isinstance(f, (And, Or)) and len(f.args) < 2:
        return f.args[0] if f.args else Const(isinstance(f, And))
    return f


class _Parser(Cursor):
    what = "LTL formula"

    def __init__(self, text: str, names: Sequence[str] | None) -> None:
        super().__init__(text, _tokens(text), names)

    def parse(self) -> Ltl:
        return self.whole(self.iff)

    def iff(self) -> Ltl:
        f = self.implies()
        while self.peek() == "<->":
            self.take()
            f = Bin("<->", f, self.implies())
        return f

    def implies(self) -> Ltl:
        f = self.disj()
        if self.peek() == "->":
            self.take()
            return Bin("->", f, self.implies())
        return f

    def disj(self) -> Ltl:
        f = self.conj()
        while self.peek() == "|":
            self.take()
            f = Or((f, self.conj()))
        return f

    def conj(self) -> Ltl:
        f = self.until()
        while self.peek() == "&":
            self.take()
            f = And((f, self.until()))
        return f

    def until(self) -> Ltl:
        f = self.unary()
        if self.peek() in ("U", "R", "W"):
            op = self.take()
            return Bin(op, f, self.until())
        return f

    def unary(self) -> Ltl:
        tok = self.peek()
        if tok is None:
            raise self.fail("formula ends early")
        if tok == "!":
            self.take()
            return Not(self.unary())
        if tok in _UNARY:
            self.take()
            return Un(tok, self.unary())
        if tok == "(":
            self.take()
            f = self.iff()
            if self.peek() != ")":
                raise self.fail("missing ')'")
            self.take()
            return f
        if tok[0] in _NAME_FIRST and tok not in TEMPORAL:  # a token that starts like a name is one
            self.take()
            if tok in ("true", "false"):
                return Const(tok == "true")
            if self.names is not None and tok not in self.names:
                self.i -= 1
                raise self.fail(f"unknown name {tok!r} (known: {', '.join(sorted(self.names))})")
            return Var(tok)
        raise self.fail(f"unexpected {tok!r}")


def parse(text: str, names: Sequence[str] | None = None) -> Ltl:
    """Parse an LTL formula; with names given, every atom must be one of them."""
    return _Parser(text, names).parse()


# --- queries ---------------------------------------------------------------------------------

def _children(f: Ltl) -> tuple[Ltl, ...]:
    if isinstance(f, (Const, Var)):
        return ()
    if isinstance(f, (Not, Un)):
        return (f.arg,)
    if isinstance(f, (And, Or)):
        return f.args
    return (f.left, f.right)


def atoms(f: Ltl) -> set[str]:
    if isinstance(f, Var):
        return {f.name}
    return set().union(*(atoms(a) for a in _children(f)))


def uses_next(f: Ltl) -> bool:
    """Whether X occurs in f."""
    if isinstance(f, Un) and f.op == "X":
        return True
    return any(uses_next(a) for a in _children(f))


def is_propositional(f: Ltl) -> bool:
    if isinstance(f, (Un, Bin)) and f.op in TEMPORAL:
        return False
    return all(is_propositional(a) for a in _children(f))


def invariant_body(f: Ltl) -> Ltl | None:
    """ψ when f is `G ψ` with ψ propositional (a pure safety spec, checked by assertions and
    by the explicit checker); None otherwise."""
    if isinstance(f, Un) and f.op == "G" and is_propositional(f.arg):
        return f.arg
    return None


def gf_body(f: Ltl) -> Ltl | None:
    """ψ when f is `G F ψ` with ψ propositional (a fairness assumption), else None."""
    if isinstance(f, Un) and f.op == "G" and isinstance(f.arg, Un) and f.arg.op == "F" \
            and is_propositional(f.arg.arg):
        return f.arg.arg
    return None


def holds(f: Ltl, letter: Callable[[str], bool]) -> bool:
    """Truth of a propositional f on one letter (letter(name) gives each atom's value)."""
    f = _flat(f)
    if isinstance(f, Var):
        return letter(f.name)
    if isinstance(f, Const):
        return f.value
    if isinstance(f, Not):
        return not holds(f.arg, letter)
    if isinstance(f, Un):
        raise FormulaError(f"{to_str(f)!r} is temporal, not a condition on one step")
    op, left, right = binary(f)
    a = holds(left, letter)
    if op == "&":
        return a and holds(right, letter)
    if op == "|":
        return a or holds(right, letter)
    if op == "->":
        return (not a) or holds(right, letter)
    if op == "<->":
        return a == holds(right, letter)
    raise FormulaError(f"{to_str(f)!r} is temporal, not a condition on one step")


# --- printing (beside the tree: logic.to_str and cubes print guards) -------------------------

def to_str(f: Ltl) -> str:
    """Fully parenthesised text in the task syntax; parse(to_str(f)) == f."""
    f = _flat(f)
    if isinstance(f, Var):
        return f.name
    if isinstance(f, Const):
        return "true" if f.value else "false"
    if isinstance(f, Not):
        return f"!{_paren(f.arg)}"
    if isinstance(f, Un):
        return f"{f.op} {_paren(f.arg)}"
    op, left, right = binary(f)
    return f"{_paren(left)} {op} {_paren(right)}"


def _paren(f: Ltl) -> str:
    f = _flat(f)
    return to_str(f) if isinstance(f, (Var, Const, Not, Un)) else f"({to_str(f)})"


_SPIN_OPS = {"&": "&&", "|": "||", "->": "->", "<->": "<->", "U": "U", "R": "V", "W": "W"}
_SPIN_UN = {"G": "[]", "F": "<>", "X": "X"}


def to_spin(f: Ltl, names: Mapping[str, str]) -> str:
    """Spin `ltl` syntax, every operator parenthesised; names maps atoms to macro names."""
    if isinstance(f, (And, Or)) and len(f.args) == 2:  # what the parser builds: no _flat, no binary()
        return f"({to_spin(f.args[0], names)} {'&&' if isinstance(f, And) else '||'} {to_spin(f.args[1], names)})"
    f = _flat(f)
    if isinstance(f, Var):
        return names[f.name]
    if isinstance(f, Const):
        return "true" if f.value else "false"
    if isinstance(f, Not):
        return f"(! {to_spin(f.arg, names)})"
    if isinstance(f, Un):
        return f"({_SPIN_UN[f.op]} {to_spin(f.arg, names)})"
    op, left, right = binary(f)
    return f"({to_spin(left, names)} {_SPIN_OPS[op]} {to_spin(right, names)})"


def to_expr(f: Ltl, names: Mapping[str, str]) -> str:
    """A propositional f as a Promela/C boolean expression (for assertions)."""
    f = _flat(f)
    if isinstance(f, Var):
        return names[f.name]
    if isinstance(f, Const):
        return "1" if f.value else "0"
    if isinstance(f, Not):
        return f"(!{to_expr(f.arg, names)})"
    if isinstance(f, Un):
        raise FormulaError(f"{to_str(f)!r} is temporal, not a condition on one step")
    op, left, right = binary(f)
    a, b = to_expr(left, names), to_expr(right, names)
    if op == "&":
        return f"({a} && {b})"
    if op == "|":
        return f"({a} || {b})"
    if op == "->":
        return f"((!{a}) || {b})"
    if op == "<->":
        return f"({a} == {b})"
    raise FormulaError(f"{to_str(f)!r} is temporal, not a condition on one step")


def conj(*fs: Ltl) -> Ltl:
    if not fs:
        return Const(True)
    out = fs[0]
    for g in fs[1:]:
        out = And((out, g))
    return out

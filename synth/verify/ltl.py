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

import re
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence, Union

from verifsa.core.errors import FormulaError
from ..logic import Cursor


@dataclass(frozen=True)
class Atom:
    name: str


@dataclass(frozen=True)
class Bool:
    value: bool


@dataclass(frozen=True)
class Un:
    op: str           # "!", "G", "F", "X"
    arg: "Ltl"


@dataclass(frozen=True)
class Bin:
    op: str           # "&", "|", "->", "<->", "U", "R", "W"
    left: "Ltl"
    right: "Ltl"


Ltl = Union[Atom, Bool, Un, Bin]
TEMPORAL = frozenset({"G", "F", "X", "U", "R", "W"})

_TOK = re.compile(r"\s*(<->|->|&&|\|\||\[\]|<>|[A-Za-z_][A-Za-z0-9_]*|[()!&|])")
_ALIASES = {"&&": "&", "||": "|", "[]": "G", "<>": "F", "V": "R"}
_UNARY = ("!", "G", "F", "X")


def _tokens(text: str) -> list[tuple[str, int]]:
    out: list[tuple[str, int]] = []
    pos = 0
    while True:
        while pos < len(text) and text[pos].isspace():
            pos += 1
        if pos >= len(text):
            return out
        m = _TOK.match(text, pos)
        if m is None:
            raise FormulaError(f"unexpected {text[pos]!r} at column {pos + 1} of LTL formula {text!r}")
        tok = m.group(1)
        out.append((_ALIASES.get(tok, tok), m.start(1)))
        pos = m.end()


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
            f = Bin("|", f, self.conj())
        return f

    def conj(self) -> Ltl:
        f = self.until()
        while self.peek() == "&":
            self.take()
            f = Bin("&", f, self.until())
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
        if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", tok) and tok not in TEMPORAL:
            self.take()
            if tok in ("true", "false"):
                return Bool(tok == "true")
            if self.names is not None and tok not in self.names:
                self.i -= 1
                raise self.fail(f"unknown name {tok!r} (known: {', '.join(sorted(self.names))})")
            return Atom(tok)
        raise self.fail(f"unexpected {tok!r}")


def parse(text: str, names: Sequence[str] | None = None) -> Ltl:
    """Parse an LTL formula; with names given, every atom must be one of them."""
    return _Parser(text, names).parse()


# --- queries ---------------------------------------------------------------------------------

def atoms(f: Ltl) -> set[str]:
    if isinstance(f, Atom):
        return {f.name}
    if isinstance(f, Bool):
        return set()
    if isinstance(f, Un):
        return atoms(f.arg)
    return atoms(f.left) | atoms(f.right)


def uses_next(f: Ltl) -> bool:
    """Whether X occurs in f."""
    if isinstance(f, (Atom, Bool)):
        return False
    if isinstance(f, Un):
        return f.op == "X" or uses_next(f.arg)
    return uses_next(f.left) or uses_next(f.right)


def is_propositional(f: Ltl) -> bool:
    if isinstance(f, (Atom, Bool)):
        return True
    if isinstance(f, Un):
        return f.op == "!" and is_propositional(f.arg)
    return f.op not in TEMPORAL and is_propositional(f.left) and is_propositional(f.right)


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
    if isinstance(f, Atom):
        return letter(f.name)
    if isinstance(f, Bool):
        return f.value
    if isinstance(f, Un):
        if f.op != "!":
            raise FormulaError(f"{to_str(f)!r} is temporal, not a condition on one step")
        return not holds(f.arg, letter)
    a = holds(f.left, letter)
    if f.op == "&":
        return a and holds(f.right, letter)
    if f.op == "|":
        return a or holds(f.right, letter)
    if f.op == "->":
        return (not a) or holds(f.right, letter)
    if f.op == "<->":
        return a == holds(f.right, letter)
    raise FormulaError(f"{to_str(f)!r} is temporal, not a condition on one step")


# --- printing --------------------------------------------------------------------------------

def to_str(f: Ltl) -> str:
    """Fully parenthesised text in the task syntax; parse(to_str(f)) == f."""
    if isinstance(f, Atom):
        return f.name
    if isinstance(f, Bool):
        return "true" if f.value else "false"
    if isinstance(f, Un):
        sep = "" if f.op == "!" else " "
        return f"{f.op}{sep}{_paren(f.arg)}"
    return f"{_paren(f.left)} {f.op} {_paren(f.right)}"


def _paren(f: Ltl) -> str:
    return to_str(f) if isinstance(f, (Atom, Bool, Un)) else f"({to_str(f)})"


_SPIN_OPS = {"&": "&&", "|": "||", "->": "->", "<->": "<->", "U": "U", "R": "V", "W": "W"}
_SPIN_UN = {"!": "!", "G": "[]", "F": "<>", "X": "X"}


def to_spin(f: Ltl, names: Mapping[str, str]) -> str:
    """Spin `ltl` syntax, every operator parenthesised; names maps atoms to macro names."""
    if isinstance(f, Atom):
        return names[f.name]
    if isinstance(f, Bool):
        return "true" if f.value else "false"
    if isinstance(f, Un):
        return f"({_SPIN_UN[f.op]} {to_spin(f.arg, names)})"
    return f"({to_spin(f.left, names)} {_SPIN_OPS[f.op]} {to_spin(f.right, names)})"


def to_expr(f: Ltl, names: Mapping[str, str]) -> str:
    """A propositional f as a Promela/C boolean expression (for assertions)."""
    if isinstance(f, Atom):
        return names[f.name]
    if isinstance(f, Bool):
        return "1" if f.value else "0"
    if isinstance(f, Un):
        if f.op != "!":
            raise FormulaError(f"{to_str(f)!r} is temporal, not a condition on one step")
        return f"(!{to_expr(f.arg, names)})"
    a, b = to_expr(f.left, names), to_expr(f.right, names)
    if f.op == "&":
        return f"({a} && {b})"
    if f.op == "|":
        return f"({a} || {b})"
    if f.op == "->":
        return f"((!{a}) || {b})"
    if f.op == "<->":
        return f"({a} == {b})"
    raise FormulaError(f"{to_str(f)!r} is temporal, not a condition on one step")


def conj(*fs: Ltl) -> Ltl:
    if not fs:
        return Bool(True)
    out = fs[0]
    for g in fs[1:]:
        out = Bin("&", out, g)
    return out

"""Propositional formulas over proposition names: the guards of the controller.

Syntax (docs/design.md section 4): names, `true`, `false`, `!`, `&`, `|`, parentheses; `!` binds
tighter than `&`, which binds tighter than `|`. Formulas are immutable values; `simplify`
gives the canonical form the synthesizer writes (negation normal form, flattened, duplicate
and complementary literals folded, literals in task order), and `cubes` the disjunctive
normal form the C table stores as (care mask, value mask) pairs.
"""

from __future__ import annotations

import functools
import itertools
import re
from dataclasses import dataclass
from typing import Callable, Generic, Iterable, Iterator, Mapping, Sequence, TypeVar, Union

from verifsa.core.errors import FormulaError
from verifsa.core.names import NAME_RE


# One boolean tree for the whole project: guards (here), grammar conditions (grammar.py, Var
# names are condition phrases), PDDL formulas (pddl.py, Var names are PDDL atoms) and the
# boolean part of LTL (verify/ltl.py adds its temporal nodes and makes them the children
# type F). The printers live beside the tree: to_str and cubes here, cond_str and form_str
# with their parsers, to_str/to_spin/to_expr in ltl.py.

F = TypeVar("F", covariant=True)  # the children's type: Formula here, ltl.Ltl in LTL


@dataclass(frozen=True)
class Const:
    value: bool


@dataclass(frozen=True)
class Var:
    name: str


@dataclass(frozen=True)
class Not(Generic[F]):
    arg: F


@dataclass(frozen=True)
class And(Generic[F]):
    args: tuple[F, ...]


@dataclass(frozen=True)
class Or(Generic[F]):
    args: tuple[F, ...]


Formula = Union[Const, Var, "Not[Formula]", "And[Formula]", "Or[Formula]"]
T = TypeVar("T")

TRUE = Const(True)
FALSE = Const(False)


def conj(*args: Formula) -> Formula:
    """The conjunction of args (TRUE when there are none)."""
    if not args:
        return TRUE
    return args[0] if len(args) == 1 else And(tuple(args))


def disj(*args: Formula) -> Formula:
    """The disjunction of args (FALSE when there are none)."""
    if not args:
        return FALSE
    return args[0] if len(args) == 1 else Or(tuple(args))


def neg(f: Formula) -> Formula:
    return Not(f)


def substitute(f: Formula, fn: Callable[[str], Formula]) -> Formula:
    """f with every Var replaced by fn(its name), visited left to right (the order in which
    fn sees the names); the shape of f is kept. This is how a grammar condition or a PDDL
    formula, whose Var names are phrases and atoms, becomes one over the task's props."""
    if isinstance(f, Var):
        return fn(f.name)
    if isinstance(f, Const):
        return f
    if isinstance(f, Not):
        return Not(substitute(f.arg, fn))
    parts = tuple(substitute(a, fn) for a in f.args)
    return And(parts) if isinstance(f, And) else Or(parts)


# --- parsing -------------------------------------------------------------------------------

@functools.lru_cache(maxsize=8)
def _token_re(ops: tuple[str, ...]) -> re.Pattern[str]:
    """White space, then the first of ops that matches, else a name, else one character."""
    first = "|".join(re.escape(o) for o in ops) or "(?!)"
    return re.compile(rf"\s*(?:({first})|([A-Za-z_][A-Za-z0-9_]*)|(\S))")


def tokenize(text: str, ops: Sequence[str] = ()) -> list[tuple[str, int]]:
    """Split text into (token, column) pairs: the first of ops (multi-character operators,
    longest first; ltl.py's `<->`, `&&`, ...) that starts there, else a name, else one
    character; white space separates. The one tokenizer of guards and of LTL."""
    pattern = _token_re(tuple(ops))
    out: list[tuple[str, int]] = []
    pos = 0
    while True:
        m = pattern.match(text, pos)
        if m is None or m.lastindex is None:  # only white space is left
            return out
        out.append((m.group(m.lastindex), m.start(m.lastindex)))
        pos = m.end()


class Cursor:
    """A cursor over (token, column) pairs, shared by the recursive-descent parsers of guards
    (here) and of LTL (verify/ltl.py): errors name the column and quote the formula."""

    what = "formula"

    def __init__(self, text: str, toks: list[tuple[str, int]], names: Sequence[str] | None) -> None:
        self.text = text
        self.toks = toks
        self.i = 0
        self.names = set(names) if names is not None else None

    def fail(self, why: str) -> FormulaError:
        col = self.toks[self.i][1] if self.i < len(self.toks) else len(self.text)
        return FormulaError(f"{why} at column {col + 1} of {self.what} {self.text!r}")

    def peek(self) -> str | None:
        return self.toks[self.i][0] if self.i < len(self.toks) else None

    def take(self) -> str:
        tok = self.toks[self.i][0]
        self.i += 1
        return tok

    def whole(self, top: "Callable[[], T]") -> "T":
        """Parse all of the text with top, the grammar's start rule."""
        if not self.toks:
            raise FormulaError(f"empty {self.what} {self.text!r}")
        f = top()
        if self.peek() is not None:
            raise self.fail(f"unexpected {self.peek()!r}")
        return f


class _Parser(Cursor):
    def __init__(self, text: str, names: Sequence[str] | None) -> None:
        super().__init__(text, tokenize(text), names)

    def parse(self) -> Formula:
        return self.whole(self.disjunction)

    def disjunction(self) -> Formula:
        args = [self.conjunction()]
        while self.peek() == "|":
            self.take()
            args.append(self.conjunction())
        return disj(*args)

    def conjunction(self) -> Formula:
        args = [self.unary()]
        while self.peek() == "&":
            self.take()
            args.append(self.unary())
        return conj(*args)

    def unary(self) -> Formula:
        tok = self.peek()
        if tok is None:
            raise self.fail("formula ends early")
        if tok == "!":
            self.take()
            return Not(self.unary())
        if tok == "(":
            self.take()
            f = self.disjunction()
            if self.peek() != ")":
                raise self.fail("missing ')'")
            self.take()
            return f
        if NAME_RE.fullmatch(tok):
            self.take()
            if tok == "true":
                return TRUE
            if tok == "false":
                return FALSE
            if self.names is not None and tok not in self.names:
                known = ", ".join(sorted(self.names))
                self.i -= 1
                raise self.fail(f"unknown proposition {tok!r} (known: {known})")
            return Var(tok)
        raise self.fail(f"unexpected {tok!r}")


def parse(text: str, names: Sequence[str] | None = None) -> Formula:
    """Parse a guard; with names given, every proposition must be one of them."""
    return _Parser(text, names).parse()


# --- printing ------------------------------------------------------------------------------

def to_str(f: Formula) -> str:
    """Print with the fewest parentheses that keep the meaning; parse(to_str(f)) == f."""
    return _str(f, 0)


def _str(f: Formula, ctx: int) -> str:
    # ctx: 0 top or inside |, 1 inside &, 2 inside !
    if isinstance(f, Const):
        return "true" if f.value else "false"
    if isinstance(f, Var):
        return f.name
    if isinstance(f, Not):
        return "!" + _str(f.arg, 2)
    if isinstance(f, And):
        s = " & ".join(_str(a, 1) for a in f.args)
        return f"({s})" if ctx >= 2 else s
    s = " | ".join(_str(a, 0) for a in f.args)
    return f"({s})" if ctx >= 1 else s


# --- meaning -------------------------------------------------------------------------------

def props(f: Formula) -> set[str]:
    """The proposition names that occur in f."""
    if isinstance(f, Var):
        return {f.name}
    if isinstance(f, Const):
        return set()
    if isinstance(f, Not):
        return props(f.arg)
    return set().union(*(props(a) for a in f.args))


def evaluate(f: Formula, val: Mapping[str, bool]) -> bool:
    """Two-valued truth of f; every proposition of f must be in val."""
    if isinstance(f, Const):
        return f.value
    if isinstance(f, Var):
        return val[f.name]
    if isinstance(f, Not):
        return not evaluate(f.arg, val)
    if isinstance(f, And):
        return all(evaluate(a, val) for a in f.args)
    return any(evaluate(a, val) for a in f.args)


def valuations(names: Sequence[str]) -> Iterator[dict[str, bool]]:
    """Every assignment of True/False to names (2^len(names) of them)."""
    for bits in itertools.product((False, True), repeat=len(names)):
        yield dict(zip(names, bits))


def equivalent(a: Formula, b: Formula) -> bool:
    """Same truth value under every valuation of their propositions."""
    names = sorted(props(a) | props(b))
    return all(evaluate(a, v) == evaluate(b, v) for v in valuations(names))


# --- canonical form ------------------------------------------------------------------------

def _key(order: Mapping[str, int]) -> Callable[[Formula], tuple[int, int, str]]:
    def key(f: Formula) -> tuple[int, int, str]:
        if isinstance(f, Var):
            return (0, order.get(f.name, len(order)), f.name)
        if isinstance(f, Not) and isinstance(f.arg, Var):
            return (0, order.get(f.arg.name, len(order)), f.arg.name)
        return (1, 0, to_str(f))
    return key


def _nnf(f: Formula, positive: bool) -> Formula:
    if isinstance(f, Const):
        return Const(f.value == positive)
    if isinstance(f, Var):
        return f if positive else Not(f)
    if isinstance(f, Not):
        return _nnf(f.arg, not positive)
    parts = tuple(_nnf(a, positive) for a in f.args)
    is_and = isinstance(f, And) == positive
    return And(parts) if is_and else Or(parts)


def _fold(f: Formula, order: Mapping[str, int]) -> Formula:
    if not isinstance(f, (And, Or)):
        return f
    is_and = isinstance(f, And)
    unit, zero = (TRUE, FALSE) if is_and else (FALSE, TRUE)
    flat: list[Formula] = []
    for a in (_fold(x, order) for x in f.args):
        if a == zero:
            return zero
        if a == unit:
            continue
        flat.extend(a.args if isinstance(a, type(f)) else (a,))
    seen: list[Formula] = []
    for a in flat:
        if a not in seen:
            seen.append(a)
    for a in seen:
        if isinstance(a, Var) and Not(a) in seen:
            return zero  # x & !x, or x | !x
    seen.sort(key=_key(order))
    if not seen:
        return unit
    return seen[0] if len(seen) == 1 else (And(tuple(seen)) if is_and else Or(tuple(seen)))


def simplify(f: Formula, order: Sequence[str] = ()) -> Formula:
    """Canonical, equivalent form: NNF, flattened, folded, literals sorted by order."""
    index = {name: i for i, name in enumerate(order)}
    return _fold(_nnf(f, True), index)


# --- cubes for the C table -----------------------------------------------------------------

Cube = tuple[int, int]  # (care mask, value mask) over prop bit positions; value ⊆ care


def cubes(f: Formula, order: Sequence[str]) -> list[Cube]:
    """Disjunctive normal form as (care, value) masks: f holds iff some cube matches,
    i.e. (bits & care) == value. Contradictory cubes are dropped, duplicates and
    cubes subsumed by others removed; FALSE gives [] and TRUE gives [(0, 0)]."""
    index = {name: i for i, name in enumerate(order)}
    missing = props(f) - index.keys()
    if missing:
        raise FormulaError(f"formula {to_str(f)!r} names props outside the table: {sorted(missing)}")
    if len(order) > 32:
        raise FormulaError(f"at most 32 props fit a mask, the task has {len(order)}")
    raw = _dnf(_nnf(f, True), index)
    uniq = sorted(set(raw))
    # drop cubes subsumed by a more general one: c2 ⊆ c1 when c1's care ⊆ c2's care and
    # they agree there
    kept = [c for c in uniq
            if not any(o != c and (o[0] & c[0]) == o[0] and (c[1] & o[0]) == o[1] for o in uniq)]
    return kept


def _dnf(f: Formula, index: Mapping[str, int]) -> list[Cube]:
    if isinstance(f, Const):
        return [(0, 0)] if f.value else []
    if isinstance(f, Var):
        b = 1 << index[f.name]
        return [(b, b)]
    if isinstance(f, Not):  # NNF: the argument is a Var
        assert isinstance(f.arg, Var)
        return [(1 << index[f.arg.name], 0)]
    if isinstance(f, Or):
        return [c for a in f.args for c in _dnf(a, index)]
    acc: list[Cube] = [(0, 0)]
    for a in f.args:
        nxt: list[Cube] = []
        for (c1, v1) in acc:
            for (c2, v2) in _dnf(a, index):
                if (v1 ^ v2) & c1 & c2:
                    continue  # x & !x
                nxt.append((c1 | c2, v1 | v2))
        acc = nxt
    return acc


def cube_holds(cube: Cube, bits: int) -> bool:
    care, value = cube
    return (bits & care) == value


def iter_names(formulas: Iterable[Formula]) -> set[str]:
    """Every proposition named in any of the formulas."""
    out: set[str] = set()
    for f in formulas:
        out |= props(f)
    return out

"""Parse a model's answer to `Define an action "..." in PDDL` into precondition and effect.

Models print these in many shapes; all of the following are accepted:

    Action: place-block                    (:action place-block
    Precondition: (and (a) (b))              :precondition (and (a) (b))
    Effect: (not (a))                        :effect (not (a)))

with markdown fences and bold (`**Precondition:**`), upper case (`(AND (A))`), several
top-level atoms meaning their conjunction (`(a) (b)`, a PDDL set of propositions), atoms
without parentheses (`Precondition: a`), `()` for "nothing required", parameters after a
predicate (`(on ?b)` reads as `on`), and closing parentheses missing at the end. What cannot
be read one way only is rejected with an error that quotes the text: two preconditions,
quantifiers, unbalanced parentheses that no closing at the end repairs.

Atoms are kept as names (lower case, spaces and dashes to `_`: `(at other_side)` gives
`at_other_side`); matcher.py maps them to the task's props.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from verifsa.core.errors import PddlError
from .logic import TRUE, And, Const, Formula, Not, Or, Var

# A parsed PDDL formula is a logic.Formula whose Var names are the atoms before they are
# matched to props (build.py substitutes the props); "()" is TRUE.


@dataclass(frozen=True)
class PddlAnswer:
    action: str                    # the name after "Action:" / ":action", "" if none
    precondition: Formula | None   # None when the answer has none; TRUE for "()"
    effect: Formula | None
    notes: tuple[str, ...] = field(default=())  # repairs made (e.g. closing parentheses added)


_FENCE = re.compile(r"```[a-zA-Z]*")
_LABEL = re.compile(r"^\s*(?:[-*]\s+)?(action|parameters|preconditions?|pre-conditions?|effects?)\s*:\s*(.*)$", re.I)
_KEY = re.compile(r":(action|parameters|precondition|effect)\b", re.I)


def _strip_markup(text: str) -> str:
    t = _FENCE.sub("", text)
    return t.replace("**", "").replace("`", "")


def _kind(label: str) -> str:
    label = label.lower().replace("-", "")
    if label.startswith("precondition"):
        return "precondition"
    if label.startswith("effect"):
        return "effect"
    return label


def _sections_by_label(text: str) -> dict[str, list[str]]:
    sec: dict[str, list[str]] = {}
    cur: str | None = None
    for line in text.splitlines():
        m = _LABEL.match(line)
        if m:
            cur = _kind(m.group(1))
            sec.setdefault(cur, []).append(m.group(2).strip())
        elif cur is not None and line.strip():
            sec[cur][-1] += " " + line.strip()
        elif not line.strip():
            cur = None
    return sec


def _sections_by_key(text: str) -> dict[str, list[str]]:
    sec: dict[str, list[str]] = {}
    marks = list(_KEY.finditer(text))
    for i, m in enumerate(marks):
        end = marks[i + 1].start() if i + 1 < len(marks) else len(text)
        sec.setdefault(_kind(m.group(1)), []).append(text[m.end():end].strip())
    return sec


def _tokens(text: str) -> list[str]:
    return re.findall(r"\(|\)|[^\s()]+", text)


def _atom_name(words: list[str]) -> str:
    kept = [w for w in words if not w.startswith("?")]
    return "_".join(re.sub(r"[-\s]+", "_", w.lower()) for w in kept)


class _SexpParser:
    def __init__(self, text: str, what: str, prompt: str) -> None:
        self.text, self.what, self.prompt = text, what, prompt
        self.toks = _tokens(text)
        self.i = 0

    def fail(self, why: str) -> PddlError:
        return PddlError(f"{self.what} {self.text!r} (answer to {self.prompt!r}): {why}")

    def parse_all(self) -> Formula:
        forms: list[Formula] = []
        while self.i < len(self.toks):
            f = self.parse_one(top=True)
            if f is not None:
                forms.append(f)
        if not forms:
            return TRUE  # "()" or nothing at all: no condition, i.e. true
        return forms[0] if len(forms) == 1 else And(tuple(forms))

    def parse_one(self, top: bool = False) -> Formula | None:
        tok = self.toks[self.i]
        if tok == ")":
            raise self.fail("unbalanced ')'")
        if tok != "(":
            # bare words: "a", "not a", "a and b" at top level
            if not top:
                self.i += 1
                return Var(_atom_name([tok]))
            return self.parse_bare()
        self.i += 1
        if self.i < len(self.toks) and self.toks[self.i] == ")":
            self.i += 1
            return None  # "()": nothing
        head = self.toks[self.i]
        op = head.lower()
        if op in ("forall", "exists", "when", "imply", "either"):
            raise self.fail(f"{head!r} is not supported (only and, or, not over propositions)")
        if op in ("and", "or", "not"):
            self.i += 1
            args: list[Formula] = []
            while self.i < len(self.toks) and self.toks[self.i] != ")":
                a = self.parse_one()
                if a is not None:
                    args.append(a)
            if self.i >= len(self.toks):
                raise self.fail("missing ')'")
            self.i += 1
            if op == "not":
                if len(args) != 1:
                    raise self.fail(f"'not' takes one argument, got {len(args)}")
                return Not(args[0])
            if not args:
                return None
            if len(args) == 1:
                return args[0]
            return And(tuple(args)) if op == "and" else Or(tuple(args))
        if head == "(":  # ((a)) : a parenthesised formula
            inner = self.parse_one()
            if self.i >= len(self.toks) or self.toks[self.i] != ")":
                raise self.fail("missing ')'")
            self.i += 1
            return inner
        words: list[str] = []
        while self.i < len(self.toks) and self.toks[self.i] not in ("(", ")"):
            words.append(self.toks[self.i])
            self.i += 1
        if self.i >= len(self.toks) or self.toks[self.i] != ")":
            raise self.fail(f"predicate {' '.join(words)!r} is not closed")
        self.i += 1
        name = _atom_name(words)
        if not name:
            raise self.fail("predicate with only parameters")
        return Var(name)

    def parse_bare(self) -> Formula | None:
        words: list[str] = []
        while self.i < len(self.toks) and self.toks[self.i] not in ("(", ")"):
            words.append(self.toks[self.i].rstrip(",."))
            self.i += 1
        return _bare_formula([w for w in words if w], self.fail)


def _bare_formula(words: list[str], fail: object) -> Formula | None:
    """'a', 'not a', 'a and b', 'a, b' without parentheses."""
    if not words:
        return None
    low = [w.lower() for w in words]
    if "or" in low and "and" in low:
        raise fail("mixes 'and' and 'or' without parentheses")  # type: ignore[operator]
    sep = "or" if "or" in low else "and"
    groups: list[list[str]] = [[]]
    for w, lw in zip(words, low):
        if lw == sep:
            groups.append([])
        else:
            groups[-1].append(w)
    parts: list[Formula] = []
    for g in groups:
        if not g:
            raise fail(f"'{sep}' with nothing beside it")  # type: ignore[operator]
        neg = g[0].lower() in ("not", "no")
        body = g[1:] if neg else g
        if not body:
            raise fail("'not' with nothing after it")  # type: ignore[operator]
        atoms: list[Formula] = [Var(_atom_name([w])) for w in body]  # "a b" -> a & b (a set)
        f: Formula = atoms[0] if len(atoms) == 1 else And(tuple(atoms))
        parts.append(Not(f) if neg else f)
    if len(parts) == 1:
        return parts[0]
    return Or(tuple(parts)) if sep == "or" else And(tuple(parts))


def parse_formula(text: str, what: str = "formula", prompt: str = "") -> tuple[Formula, list[str]]:
    """Parse one precondition/effect text; returns the formula and the repairs made."""
    notes: list[str] = []
    t = text.strip().rstrip(".")
    depth = 0
    for tok in _tokens(t):
        depth += 1 if tok == "(" else -1 if tok == ")" else 0
        if depth < 0:
            raise PddlError(f"{what} {text!r} (answer to {prompt!r}): unbalanced ')'")
    if depth > 0:
        t = t + ")" * depth
        notes.append(f"added {depth} closing parenthes{'is' if depth == 1 else 'es'} to {what} {text.strip()!r}")
    return _SexpParser(t, what, prompt).parse_all(), notes


def parse_answer(text: str, prompt: str = "") -> PddlAnswer:
    """Parse a whole answer; raises PddlError quoting it when it has no usable parts."""
    clean = _strip_markup(text)
    by_key = _sections_by_key(clean)
    sec = by_key if ("precondition" in by_key or "effect" in by_key) else _sections_by_label(clean)
    if "precondition" not in sec and "effect" not in sec:
        raise PddlError(f"answer to {prompt!r} has neither a precondition nor an effect: {text!r}")
    for k in ("precondition", "effect"):
        if len(sec.get(k, [])) > 1:
            raise PddlError(f"answer to {prompt!r} has {len(sec[k])} {k}s, which one is meant is ambiguous: {text!r}")
    if sec is by_key:
        # in s-expression form the action's own closing parenthesis ends the last section
        for k in ("precondition", "effect"):
            if k in sec:
                sec[k] = [_drop_outer_close(sec[k][0])]
    notes: list[str] = []
    pre = eff = None
    if "precondition" in sec:
        pre, n = parse_formula(sec["precondition"][0], "precondition", prompt)
        notes += n
    if "effect" in sec:
        eff, n = parse_formula(sec["effect"][0], "effect", prompt)
        notes += n
    action = sec.get("action", [""])[0].split()
    return PddlAnswer(action[0].strip("()") if action else "", pre, eff, tuple(notes))


def _drop_outer_close(t: str) -> str:
    """Remove closing parentheses that belong to an enclosing (:action ...)."""
    depth = 0
    out = []
    for ch in t:
        if ch == "(":
            depth += 1
        elif ch == ")":
            if depth == 0:
                continue
            depth -= 1
        out.append(ch)
    return "".join(out).strip()


def form_str(f: Formula | None) -> str:
    """PDDL text of a parsed formula (round-trips through parse_formula)."""
    if f is None or f == TRUE or f == And(()):
        return "()"
    if isinstance(f, Const):
        raise ValueError("PDDL has no 'false'")
    if isinstance(f, Var):
        return f"({f.name})"
    if isinstance(f, Not):
        return f"(not {form_str(f.arg)})"
    op = "and" if isinstance(f, And) else "or"
    return f"({op} " + " ".join(form_str(a) for a in f.args) + ")"

"""The keyword grammar of the paper's Table 1: a step's text to clauses.

A step may hold several sentences; each sentence is one clause:

    go to step j                      Goto(j)            (also: go back to / return to step j)
    if C, VP   |  VP if C             If(C, VP)          (`, then` and ` then ` separate too)
    wait [for|until] E[, [then]] VP   Wait(E, VP)        (VP may be absent: wait only)
    after E, VP  |  VP after E        Wait(E, VP)        (rule "after")
    VP until C                        Until(VP, C)
    VP                                Plain(VP)

C is a condition: `or` binds loosest, then `and`, then `no`/`not` (a leading `no`/`not`, or
one `not`/`n't` inside the phrase: "the label is not readable"). E is an event phrase whose
PDDL effect becomes the guard; VP is an action phrase whose PDDL precondition does. When the
caller's is_condition says that E is a whole condition over the task's props ("the battery is
full or the task is urgent"), the Wait clause carries it as `cond` and E is not an event (an
extension of Table 1, docs/grammar.md). A VP
starting with `do not`, `don't`, `not` or `never` is a negated action: it does nothing.

This module is syntax only: which proposition or action a phrase names is matcher.py's job.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Callable, Union

from verifsa.core.errors import GrammarError
from .logic import And, Formula, Not, Or, Var

# --- conditions ----------------------------------------------------------------------------
# A condition is a logic.Formula whose Var names are condition phrases ("the block is red")
# before matcher.py maps them to props (build.py substitutes the props).

Cond = Formula

# --- clauses -------------------------------------------------------------------------------


@dataclass(frozen=True)
class VP:
    text: str                      # the phrase as the model wrote it, sentence case undone
    negated: bool = False          # "do not cross": no action


@dataclass(frozen=True)
class Plain:
    vp: VP
    rule: str = "VP"


@dataclass(frozen=True)
class If:
    cond: Cond
    vp: VP
    rule: str = "if"


@dataclass(frozen=True)
class Wait:
    event: VP                      # its PDDL effect is the guard (unless cond is set)
    vp: VP | None                  # None: just wait
    rule: str = "wait"             # "wait" or "after"
    cond: "Cond | None" = None     # E read as a condition over the task's props: the guard itself


@dataclass(frozen=True)
class Until:
    vp: VP
    cond: Cond
    rule: str = "until"


@dataclass(frozen=True)
class Goto:
    step: int
    rule: str = "goto"


Clause = Union[Plain, If, Wait, Until, Goto]


@dataclass(frozen=True)
class Sentence:
    text: str
    clause: Clause


# --- helpers -------------------------------------------------------------------------------

_SENT_SPLIT = re.compile(r"(?<=[.;!?])\s+(?=\S)")
_NEG_PREFIX = re.compile(r"^(?:do\s+not|don't|dont|never|not)\s+", re.I)
_COND_NEG_PREFIX = re.compile(r"^(?:no|not)\s+", re.I)
_COND_NEG_INNER = re.compile(r"\b(?:not|no)\b\s*|n't\b", re.I)


def _clean(text: str) -> str:
    """Collapse white space, strip outer punctuation and a trailing period."""
    t = " ".join(text.split())
    t = t.strip(" ,;:")
    while t.endswith((".", "!", "?", ";")):
        t = t[:-1].rstrip()
    return t


def _uncap(text: str) -> str:
    """Undo sentence case: 'Cross the road' -> 'cross the road', but keep 'B' or 'LED'."""
    if len(text) >= 2 and text[0].isupper() and text[1].islower():
        return text[0].lower() + text[1:]
    if len(text) == 1:
        return text.lower()
    return text


def split_sentences(text: str) -> list[str]:
    """The sentences of a step; a step like the arm's step 3 holds two."""
    parts = [_clean(s) for s in _SENT_SPLIT.split(" ".join(text.split()))]
    return [p for p in parts if p]


def make_vp(text: str, where: str) -> VP:
    t = _uncap(_clean(text))
    if t.lower().startswith("then "):
        t = t[5:].lstrip()
    m = _NEG_PREFIX.match(t)
    if m:
        t = t[m.end():]
        if not t:
            raise GrammarError(f"negated action with nothing after it in {where!r}")
        return VP(t, negated=True)
    if not t:
        raise GrammarError(f"empty verb phrase in {where!r}")
    return VP(t)


def parse_cond(text: str, where: str = "") -> Cond:
    """A condition phrase with `or`, `and`, `no`/`not` (Table 1's first three rules)."""
    where = where or text
    t = _uncap(_clean(text))
    if not t:
        raise GrammarError(f"empty condition in {where!r}")
    ors = re.split(r"\s+or\s+", t, flags=re.I)
    if len(ors) > 1:
        return Or(tuple(parse_cond(o, where) for o in ors))
    ands = re.split(r"\s+and\s+", t, flags=re.I)
    if len(ands) > 1:
        return And(tuple(parse_cond(a, where) for a in ands))
    m = _COND_NEG_PREFIX.match(t)
    if m:
        return Not(parse_cond(t[m.end():], where))
    negs = _COND_NEG_INNER.findall(t)
    if len(negs) > 1:
        raise GrammarError(f"condition {t!r} in {where!r} has {len(negs)} negations; say it without double negation")
    if negs:
        stripped = " ".join(_COND_NEG_INNER.sub(" ", t).split())
        if not stripped:
            raise GrammarError(f"condition {t!r} in {where!r} is only a negation")
        return Not(Var(stripped))
    return Var(t)


# --- clause parsing ------------------------------------------------------------------------

Test = Callable[[str], bool]


def _wait(event: str, vp: VP | None, where: str, rule: str, is_condition: Test | None) -> Wait:
    """A wait/after clause; E is a condition when is_condition accepts its whole text."""
    t = _uncap(_clean(event))
    if is_condition is not None and t and is_condition(t):
        return Wait(VP(t), vp, rule, parse_cond(t, where))
    return Wait(make_vp(event, where), vp, rule)


_GOTO = re.compile(r"^(?:then\s+|and\s+)?(?:go|jump|return|loop)\s+(?:back\s+)?to\s+step\s+(\d+)$"
                   r"|^repeat\s+(?:from\s+)?step\s+(\d+)$", re.I)
_IF = re.compile(r"^if\s+(.+?)(?:\s*,\s*then\s+|\s*,\s*|\s+then\s+)(.+)$", re.I)
_WAIT_SEP = r"(?:\s*,\s*and\s+then\s+|\s*,\s*then\s+|\s+and\s+then\s+|\s+then\s+|\s*,\s*)"
_WAIT2 = re.compile(r"^wait\s+(?:for\s+|until\s+)?(.+?)" + _WAIT_SEP + r"(.+)$", re.I)
_WAIT1 = re.compile(r"^wait\s+(?:for\s+|until\s+)?(.+)$", re.I)
_AFTER_PRE = re.compile(r"^after\s+(.+?)\s*,\s*(?:then\s+)?(.+)$", re.I)
_INFIX = {
    "until": re.compile(r"^(.+?)\s+until\s+(.+)$", re.I),
    "after": re.compile(r"^(.+?)\s+after\s+(.+)$", re.I),
    "if": re.compile(r"^(.+?)\s+if\s+(.+)$", re.I),
}


def parse_sentence(text: str, is_action: Test | None = None, is_condition: Test | None = None) -> Clause:
    """One sentence to one clause. is_action (optional) lets `wait E VP` without a separator
    be split where the rest of the sentence is a known action phrase; is_condition (optional)
    says whether an E of wait/after is a condition over the task's props (parse_cond reads it)."""
    s = _clean(text)
    if not s:
        raise GrammarError(f"empty sentence in {text!r}")
    m = _GOTO.match(s)
    if m:
        return Goto(int(m.group(1) or m.group(2)))
    if re.match(r"^(?:go|jump|return)\s+(?:back\s+)?to\s+step\b", s, re.I):
        raise GrammarError(f"'go to step' needs a step number, in {text!r}")
    m = _IF.match(s)
    if m:
        return If(parse_cond(m.group(1), text), make_vp(m.group(2), text))
    if re.match(r"^if\b", s, re.I):
        raise GrammarError(f"'if' needs a condition and an action separated by ',' or 'then', in {text!r}")
    if re.match(r"^wait\b", s, re.I):
        m = _WAIT2.match(s)
        if m:
            return _wait(m.group(1), make_vp(m.group(2), text), text, "wait", is_condition)
        m1 = _WAIT1.match(s)
        if not m1:
            raise GrammarError(f"'wait' needs an event to wait for, in {text!r}")
        rest = _clean(m1.group(1))
        if is_action is not None:  # "wait green light cross": split before a known action phrase
            words = rest.split()
            for i in range(1, len(words)):
                tail = " ".join(words[i:])
                if is_action(tail):
                    return _wait(" ".join(words[:i]), make_vp(tail, text), text, "wait", is_condition)
        return _wait(rest, None, text, "wait", is_condition)
    m = _AFTER_PRE.match(s)
    if m:
        return _wait(m.group(1), make_vp(m.group(2), text), text, "after", is_condition)
    found = {k: r.match(s) for k, r in _INFIX.items()}
    hits = [k for k, v in found.items() if v]
    if len(hits) > 1:
        raise GrammarError(f"sentence {text!r} has the keywords {' and '.join(repr(h) for h in hits)}; "
                           "say one thing per sentence")
    if hits:
        k = hits[0]
        m2 = found[k]
        assert m2 is not None
        left, right = m2.group(1), m2.group(2)
        if k == "until":
            return Until(make_vp(left, text), parse_cond(right, text))
        if k == "after":
            return _wait(right, make_vp(left, text), text, "after", is_condition)
        return If(parse_cond(right, text), make_vp(left, text))
    return Plain(make_vp(s, text))


def parse_step(text: str, is_action: Test | None = None, is_condition: Test | None = None) -> list[Sentence]:
    """A step's text to its clauses, one per sentence, in order."""
    sentences = split_sentences(text)
    if not sentences:
        raise GrammarError(f"step has no text: {text!r}")
    return [Sentence(s, parse_sentence(s, is_action, is_condition)) for s in sentences]


# --- printing (for reports, round-trip tests and `verifsa parse`) ---------------------------

def cond_str(c: Cond) -> str:
    if isinstance(c, Var):
        return f"[{c.name}]"
    if isinstance(c, Not):
        return f"not {cond_str(c.arg)}"
    if isinstance(c, And):
        return " and ".join(cond_str(a) if not isinstance(a, Or) else f"({cond_str(a)})" for a in c.args)
    if isinstance(c, Or):
        return " or ".join(cond_str(a) for a in c.args)
    return "true" if c.value else "false"


def vp_str(vp: VP | None) -> str:
    if vp is None:
        return "(nothing)"
    return f"not [{vp.text}]" if vp.negated else f"[{vp.text}]"


def clause_str(c: Clause) -> str:
    """Bracketed form as in Table 1's examples: `[if] [green light], [cross]`."""
    if isinstance(c, Goto):
        return f"[go to step] [{c.step}]"
    if isinstance(c, If):
        return f"[if] {cond_str(c.cond)}, {vp_str(c.vp)}"
    if isinstance(c, Wait):
        e = vp_str(c.event) if c.cond is None else \
            cond_str(c.cond) if isinstance(c.cond, Var) else f"({cond_str(c.cond)})"
        if c.rule == "after":
            return f"{vp_str(c.vp)} [after] {e}"
        return f"[wait] {e} {vp_str(c.vp)}"
    if isinstance(c, Until):
        return f"{vp_str(c.vp)} [until] {cond_str(c.cond)}"
    return vp_str(c.vp)

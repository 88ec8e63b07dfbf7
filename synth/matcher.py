"""Match the model's phrases to the task's props and actions, deterministically and explainably.

Phrases are compared as content words: lower case, punctuation dropped, and the function
words in STOPWORDS removed ("Place it from the table" -> place table). Every match returns
a Match that says why it was chosen, for report.md.

- An action phrase names action A when one of A's phrases (or A's name, `place_block` ->
  "place block") is a prefix of it in content words; the longest such phrase wins. When two
  actions tie, or none fits, it is an error that names the candidates.
- A condition phrase names prop P when it equals one of P's phrases (or P's name) in content
  words. Failing that, when all its content words occur in a phrase of exactly one prop
  ("it is red" in "the block is red"); a phrase that fits several props is an error naming
  them. Extra words never match ("the traffic light is blue" is not "... is green").
- An event phrase of `wait`/`after` is a condition (is_condition_phrase) when the grammar reads it
  as one (and / or / not) and each of its condition phrases names a prop by the rule above.
- A PDDL answer's `Action:` name names task action A by the action-phrase rule
  (action_named); pipeline.py re-asks an answer whose name is another task action than the
  one its verb phrase names, or, for an event, any task action.
- A PDDL atom names prop P only exactly: its name equals P's name (`at other_side` ->
  at_other_side), or its words equal those of P's name or one of P's phrases.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Sequence

from verifsa.core.errors import GrammarError, MatchError
from verifsa.core.task import Task
from . import grammar as g
from .logic import Const, Not, Var

STOPWORDS = frozenset(
    "a an the to of for on in at is are be been being it its this that these those from there "
    "with into onto by as".split())


def words(text: str) -> tuple[str, ...]:
    """Content words of a phrase."""
    toks = re.findall(r"[a-z0-9]+", text.lower().replace("_", " "))
    return tuple(t for t in toks if t not in STOPWORDS)


@dataclass(frozen=True)
class Match:
    phrase: str                # what the model said
    name: str                  # the prop or action it names
    how: str                   # why, in words, for the report


def _candidates_msg(scored: Sequence[tuple[float, str, str]]) -> str:
    top = sorted(scored, key=lambda s: (-s[0], s[1]))[:4]
    return ", ".join(f"{name} ({score:.2f} via {via!r})" for score, name, via in top) or "none"


def match_action(task: Task, phrase: str, pddl_name: str = "") -> Match:
    """The task action a verb phrase names (see the module's rule)."""
    vp = words(phrase)
    best: dict[str, tuple[int, str]] = {}
    for a in task.actions:
        for p in (*a.phrases, a.name):
            pw = words(p)
            if pw and vp[: len(pw)] == pw and len(pw) > best.get(a.name, (0, ""))[0]:
                best[a.name] = (len(pw), p)
    if best:
        top = max(n for n, _ in best.values())
        winners = sorted(name for name, (n, _) in best.items() if n == top)
        if len(winners) > 1:
            alts = ", ".join(f"{w} (via {best[w][1]!r})" for w in winners)
            raise MatchError(f"action phrase {phrase!r} is ambiguous: it starts like {alts}")
        w = winners[0]
        return Match(phrase, w, f"starts with the phrase {best[w][1]!r} of {w}")
    if pddl_name:
        pn = re.sub(r"[-\s]+", "_", pddl_name.strip().lower())
        for a in task.actions:
            if a.name == pn:
                return Match(phrase, a.name, f"the PDDL answer names the action {pddl_name!r}")
    scored = [(_jaccard(vp, words(p)), a.name, p) for a in task.actions for p in (*a.phrases, a.name)]
    raise MatchError(f"action phrase {phrase!r} names none of the task's actions "
                     f"{', '.join(a.name for a in task.actions)}; closest: {_candidates_msg(scored)}. "
                     "Add the phrase to the action's 'phrases' in task.yaml if it is meant.")


def action_named(task: Task, name: str) -> Match | None:
    """The task action a PDDL answer's `Action:` name names, by the verb-phrase rule: its content
    words (case, dashes and underscores aside: `Classify-Color` is "classify color") start with a
    phrase or the name of that action, the longest winning; None when it names no task action.
    MatchError when it names two equally well."""
    if not words(name):
        return None
    try:
        m = match_action(task, name)
    except MatchError as e:
        if "ambiguous" in str(e):
            raise
        return None
    return Match(name, m.name, m.how)


def is_action_phrase(task: Task, phrase: str) -> bool:
    try:
        match_action(task, phrase)
        return True
    except MatchError:
        return False


def is_condition_phrase(task: Task, phrase: str) -> bool:
    """Whether a whole phrase is a condition over the task's props (see the module's rule)."""
    try:
        cond = g.parse_cond(phrase)
    except GrammarError:
        return False

    def names_props(c: g.Cond) -> bool:
        if isinstance(c, Var):
            try:
                match_prop(task, c.name)
                return True
            except MatchError:
                return False
        if isinstance(c, Const):
            return True
        if isinstance(c, Not):
            return names_props(c.arg)
        return all(names_props(a) for a in c.args)

    return names_props(cond)


def _jaccard(a: Sequence[str], b: Sequence[str]) -> float:
    sa, sb = set(a), set(b)
    return len(sa & sb) / len(sa | sb) if sa | sb else 0.0


def match_prop(task: Task, phrase: str, what: str = "condition phrase", strict: bool = False) -> Match:
    """The task prop a condition phrase names (see the module's rule); strict: exact only."""
    cw = words(phrase)
    if not cw:
        raise MatchError(f"{what} {phrase!r} has no content words to match")
    exact = sorted({p.name for p in task.props for ph in (*p.phrases, p.name) if words(ph) == cw})
    if len(exact) == 1:
        return Match(phrase, exact[0], "equals a phrase of it in content words")
    if len(exact) > 1:
        raise MatchError(f"{what} {phrase!r} is ambiguous: it is a phrase of {', '.join(exact)}")
    scored = [(_jaccard(cw, words(ph)), p.name, ph) for p in task.props for ph in (*p.phrases, p.name)]
    if not strict:
        within: dict[str, str] = {}
        for p in task.props:
            for ph in (*p.phrases, p.name):
                if set(cw) <= set(words(ph)) and p.name not in within:
                    within[p.name] = ph
        if len(within) == 1:
            (name, ph), = within.items()
            return Match(phrase, name, f"all its content words are in the phrase {ph!r} of {name}")
        if len(within) > 1:
            alts = ", ".join(f"{n} (via {ph!r})" for n, ph in sorted(within.items()))
            raise MatchError(f"{what} {phrase!r} is ambiguous: its words fit {alts}")
    raise MatchError(f"{what} {phrase!r} names none of the task's props; closest: {_candidates_msg(scored)}. "
                     "Add the phrase to the prop's 'phrases' in task.yaml if it is meant.")


def match_atom(task: Task, atom: str, prompt: str) -> Match:
    """The task prop a PDDL atom names."""
    if atom in task.prop_names:
        return Match(atom, atom, "is the prop's name")
    try:
        return match_prop(task, atom, what=f"PDDL atom (in the answer to {prompt!r})", strict=True)
    except MatchError as e:
        raise MatchError(str(e).replace("condition phrase", "PDDL atom")) from None

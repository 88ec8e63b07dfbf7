"""Table 1's rules: parsed steps, PDDL answers and matches to a finite-state controller.

One state per step (q1 for step 1, ...), plus an end state q<n+1> when some edge leaves the
last step forward; the end state loops on (true, noop). A step's clauses give edges:

    VP            (VP^C, VP) -> next          stay (!VP^C, noop)
    if C, VP      (C & VP^C, VP) -> next      stay (!(C & VP^C), noop)
    wait E VP     (E^E, VP) -> next           stay (!E^E, noop)       (VP absent: noop)
    VP after E    the same as wait, rule "after"
    VP until C    (C, noop) -> next           stay (!C, VP)
    go to step j  (true, noop) -> q_j

E^E is the event's PDDL effect, or the condition itself when the grammar read E as one.
With task.grammar.guard_preconditions (docs/grammar.md, "Guarded acting edges") every edge
that takes an action conjoins the action's precondition, which changes two rules:

    wait E VP     (E^E & VP^C, VP) -> next    stay (!(E^E & VP^C), noop)
    VP until C    (C, noop) -> next           (!C & VP^C, VP) -> stay    (!C & !VP^C, noop) -> stay

A missing precondition (an answer with none) conjoins nothing.

Several clauses in one step: their forward edges in sentence order, then one stay edge whose
guard is the conjunction of theirs (the state stays when no clause applies). A `go to step j`
after other clauses sends their forward edges to q_j. An `until` clause must stand alone in
its step (its stay edge acts). Guards are written in the canonical form of logic.simplify.
"""

from __future__ import annotations

from dataclasses import dataclass

from verifsa.core.errors import GrammarError, PddlError
from verifsa.core.task import NOOP, Task
from . import grammar as g
from . import logic
from .fsa import Controller, Edge, State
from .logic import Formula
from .matcher import Match, match_atom, match_prop


@dataclass(frozen=True)
class ActionInfo:
    """What the synthesizer knows about one verb phrase."""

    vp: str
    prompt: str
    action: Match | None         # the task action it names; None for event phrases
    precondition: Formula | None
    effect: Formula | None
    atoms: tuple[Match, ...]     # how each PDDL atom was matched
    notes: tuple[str, ...]       # repairs the PDDL parser made


def pddl_to_formula(task: Task, f: Formula, prompt: str, matches: list[Match]) -> Formula:
    """A parsed PDDL formula (its Vars are PDDL atoms) over the task's props."""
    def prop(atom: str) -> Formula:
        m = match_atom(task, atom, prompt)
        matches.append(m)
        return logic.Var(m.name)
    return logic.substitute(f, prop)


def cond_to_formula(task: Task, c: g.Cond, matches: list[Match]) -> Formula:
    """A grammar condition (its Vars are condition phrases) over the task's props."""
    def prop(phrase: str) -> Formula:
        m = match_prop(task, phrase)
        matches.append(m)
        return logic.Var(m.name)
    return logic.substitute(c, prop)


@dataclass
class _Draft:
    dst: int
    guard: Formula
    action: str
    rule: str
    note: str


def _need(info: ActionInfo, part: str, step: int) -> Formula:
    f = info.precondition if part == "precondition" else info.effect
    if f is None:
        raise PddlError(f"step {step} needs the {part} of {info.vp!r}, but the answer to {info.prompt!r} has none")
    return f


def _pre_or_true(info: ActionInfo | None, vp: g.VP | None) -> Formula:
    """The precondition a guarded acting edge conjoins: none for noop, true when unanswered."""
    if vp is None or vp.negated or info is None or info.precondition is None:
        return logic.TRUE
    return info.precondition


def _action(info: ActionInfo | None, vp: g.VP | None) -> str:
    if vp is None or vp.negated:
        return NOOP
    assert info is not None and info.action is not None
    return info.action.name


def build_controller(task: Task, texts: list[str], steps: list[list[g.Sentence]],
                     infos: dict[str, ActionInfo], cond_matches: list[Match]) -> Controller:
    """Apply Table 1 to every step (texts[i] is step i+1 as the model wrote it, steps[i] its
    parse). infos maps each verb phrase's text to its ActionInfo; cond_matches collects how
    every condition phrase was matched, for the report."""
    n = len(steps)
    order = task.prop_names
    guarded = task.grammar.guard_preconditions
    edges: list[Edge] = []
    end_used = False

    def canon(f: Formula) -> str:
        return logic.to_str(logic.simplify(f, order))

    for i, sentences in enumerate(steps):
        step = i + 1
        forward: list[_Draft] = []
        stays: list[_Draft] = []
        loops: list[_Draft] = []       # acting self-loops (guarded until): never merged or redirected
        jump: int | None = None
        for k, s in enumerate(sentences):
            c = s.clause
            note = s.text
            if isinstance(c, g.Goto):
                if not 1 <= c.step <= n:
                    raise GrammarError(f"step {step} says {s.text!r}, but there are only {n} steps")
                if k == 0 and len(sentences) == 1:
                    forward.append(_Draft(c.step - 1, logic.TRUE, NOOP, "goto", note))
                elif k == len(sentences) - 1:
                    jump = c.step - 1
                else:
                    raise GrammarError(f"step {step}: 'go to step' must be the step's last sentence: {s.text!r}")
                continue
            if isinstance(c, g.Plain):
                if c.vp.negated:
                    raise GrammarError(f"step {step}: {s.text!r} only says what not to do; "
                                       "say until when (`... until C`) or what to wait for")
                info = infos[c.vp.text]
                pre = _need(info, "precondition", step)
                forward.append(_Draft(i + 1, pre, _action(info, c.vp), "VP", note))
                stays.append(_Draft(i, logic.Not(pre), NOOP, "VP", note))
            elif isinstance(c, g.If):
                cond = cond_to_formula(task, c.cond, cond_matches)
                if c.vp.negated:
                    guard = cond
                else:
                    guard = logic.conj(cond, _need(infos[c.vp.text], "precondition", step))
                forward.append(_Draft(i + 1, guard, _action(infos.get(c.vp.text), c.vp), "if", note))
                stays.append(_Draft(i, logic.Not(guard), NOOP, "if", note))
            elif isinstance(c, g.Wait):
                if c.cond is not None:
                    eff = cond_to_formula(task, c.cond, cond_matches)
                else:
                    eff = _need(infos[c.event.text], "effect", step)
                vinfo = infos.get(c.vp.text) if c.vp else None
                if guarded:
                    eff = logic.conj(eff, _pre_or_true(vinfo, c.vp))
                forward.append(_Draft(i + 1, eff, _action(vinfo, c.vp), c.rule, note))
                stays.append(_Draft(i, logic.Not(eff), NOOP, c.rule, note))
            else:
                assert isinstance(c, g.Until)
                if len([x for x in sentences if not isinstance(x.clause, g.Goto)]) > 1:
                    raise GrammarError(f"step {step}: an 'until' sentence must be the step's only one: {s.text!r}")
                cond = cond_to_formula(task, c.cond, cond_matches)
                forward.append(_Draft(i + 1, cond, NOOP, "until", note))
                act = _action(infos.get(c.vp.text), c.vp)
                if guarded and act != NOOP:
                    pre = _pre_or_true(infos.get(c.vp.text), c.vp)
                    loops.append(_Draft(i, logic.conj(logic.Not(cond), pre), act, "until", note))
                    stays.append(_Draft(i, logic.conj(logic.Not(cond), logic.Not(pre)), NOOP, "until", note))
                else:
                    stays.append(_Draft(i, logic.Not(cond), act, "until", note))
        if jump is not None:
            for d in forward:
                d.dst = jump
        drafts = forward + loops
        if len(stays) == 1:
            drafts = drafts + stays
        elif stays:
            merged = logic.conj(*(d.guard for d in stays))
            drafts = drafts + [_Draft(i, merged, NOOP, stays[0].rule, "none of the step's sentences applies")]
        for d in drafts:
            text = canon(d.guard)
            if text == "false":
                continue  # e.g. the stay edge of an action without precondition
            if d.dst == n:
                end_used = True
            edges.append(Edge(i, d.dst, text, d.action, d.rule, d.note))

    states = [State(i, f"q{i + 1}", i + 1, texts[i]) for i in range(n)]
    if end_used:
        states.append(State(n, f"q{n + 1}", None, "(all steps done)"))
        edges.append(Edge(n, n, "true", NOOP, "end", "the task's steps are done"))
    by_id = {a.name: a.id for a in task.actions}
    names = task.action_names
    return Controller(task.name, tuple(order), tuple(names), 0, tuple(states), tuple(edges),
                      tuple([0] + [by_id[a] for a in names[1:]]))

"""From a task package to a controller: the GLM stage, parsing and construction.

`synthesize(task)` gives the Controller; `synthesize_full(task, backend)` also keeps every
exchange, parse and match, which report.md shows (the provenance of the controller).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, TypeVar

from verifsa.core.errors import GlmError, MatchError, PddlError, StepsError
from verifsa.core.progress import track
from verifsa.core.task import Task
from . import grammar as g
from .build import ActionInfo, build_controller, pddl_to_formula
from .fsa import Controller
from .glm.base import Backend, Exchange, Tag
from .glm.replay import ReplayBackend
from .glm.transcript import Recording
from .matcher import Match, action_named, is_action_phrase, is_condition_phrase, match_action
from .pddl import PddlAnswer, parse_answer
from .prompts import STEPS_REMINDER, clip, pddl_prompt, pddl_reminder, reask_prompt, steps_prompt
from .steps import split_steps

T = TypeVar("T")


@dataclass
class Synthesis:
    task: Task
    backend: str
    exchanges: list[Exchange] = field(default_factory=list)
    step_texts: list[str] = field(default_factory=list)
    steps: list[list[g.Sentence]] = field(default_factory=list)
    pddl: dict[str, PddlAnswer] = field(default_factory=dict)
    infos: dict[str, ActionInfo] = field(default_factory=dict)
    cond_matches: list[Match] = field(default_factory=list)
    controller: Controller | None = None
    warnings: list[str] = field(default_factory=list)
    answers: dict[str, Exchange] = field(default_factory=dict)  # the usable PDDL answer of each phrase so far
    round: int = 0                                              # the repair round that gave the steps

    @property
    def http_retries(self) -> int:
        """How often the HTTP client resent a request, over every exchange (recorded ones too)."""
        return sum(ex.http_retries for ex in self.exchanges)


def make_backend(task: Task, backend: str | None = None, *, base_url: str = "", model: str = "",
                 record: Recording | None = None) -> Backend:
    """The backend task.yaml names, or the one given on the command line."""
    kind = backend or task.glm.backend
    if kind == "replay":
        if record is not None:
            raise GlmError("--record needs a live backend (--backend openai); replay only reads")
        return ReplayBackend(task.glm.transcript)
    if kind == "openai":
        from .glm.openai_backend import OpenAIBackend  # imported only when used
        return OpenAIBackend(base_url or task.glm.base_url, model or task.glm.model,
                             api_key_env=task.glm.api_key_env, record=record)
    raise GlmError(f"unknown backend {kind!r} (known: replay, openai)")


def _verb_phrases(steps: list[list[g.Sentence]]) -> list[tuple[g.VP, bool]]:
    """Every verb phrase to define in PDDL, in step order, once each; (vp, is_event)."""
    out: list[tuple[g.VP, bool]] = []
    seen: set[str] = set()

    def add(vp: g.VP | None, event: bool) -> None:
        if vp is not None and not vp.negated and vp.text not in seen:
            seen.add(vp.text)
            out.append((vp, event))

    for sentences in steps:
        for s in sentences:
            c = s.clause
            if isinstance(c, g.Wait):
                if c.cond is None:     # a condition over the props is no event to ask about
                    add(c.event, True)
                add(c.vp, False)
            elif isinstance(c, (g.Plain, g.If, g.Until)):
                add(c.vp, False)
    return out


def _ask(syn: Synthesis, be: Backend, prompt: str, tag: Tag) -> Exchange:
    ex = replace(be.complete(prompt, tag), kind=tag.kind, round=tag.round, attempt=tag.attempt)
    syn.exchanges.append(ex)
    return ex


def _with_reasks(syn: Synthesis, be: Backend, prompt: str, tag: Tag, reminder: str,
                 use: Callable[[Exchange], T], first: Exchange | None = None) -> T:
    """use(answer), asking again with a format reminder that quotes what was wrong while the
    answer is unusable (use raises StepsError, PddlError or MatchError), at most glm.retries
    times; then the last error, saying how often it was asked."""
    ex = first if first is not None else _ask(syn, be, prompt, tag)
    retries = syn.task.glm.retries
    for attempt in range(1, retries + 2):
        try:
            return use(ex)
        except (StepsError, PddlError, MatchError) as e:
            if attempt > retries:
                if retries:
                    raise type(e)(f"{e} (still unusable after {retries} re-ask{'s' if retries > 1 else ''} "
                                  "with a format reminder; all answers are in the transcript)") from None
                raise
            again = reask_prompt(prompt, str(e), reminder, attempt, retries)
            if isinstance(be, ReplayBackend) and not be.has(again):
                raise  # a replay re-asks only what its transcript holds; else the error as it is
            ex = _ask(syn, be, again, replace(tag, attempt=attempt))
    raise AssertionError("unreachable")


def _ask_steps(syn: Synthesis, be: Backend, prompt: str, tag: Tag) -> None:
    task = syn.task

    def use(ex: Exchange) -> list[str]:
        return split_steps(ex.completion)

    syn.step_texts = _with_reasks(syn, be, prompt, tag, STEPS_REMINDER, use)
    syn.steps = [g.parse_step(t, lambda s: is_action_phrase(task, s), lambda s: is_condition_phrase(task, s))
                 for t in syn.step_texts]


def _pddl_info(task: Task, vp: str, is_event: bool, prompt: str, ex: Exchange) -> tuple[PddlAnswer, ActionInfo]:
    """The answer read for vp's role (its action not yet matched); an unusable one raises
    PddlError or MatchError."""
    ans = parse_answer(ex.completion, prompt)
    atoms: list[Match] = []
    pre = pddl_to_formula(task, ans.precondition, prompt, atoms) if ans.precondition is not None else None
    n_pre = len(atoms)
    eff = pddl_to_formula(task, ans.effect, prompt, atoms) if ans.effect is not None else None
    if is_event and len(atoms) == n_pre:
        raise PddlError(f"the effect names no predicate in {clip(ex.completion, 120)!r}, but an event's effect is its "
                        f"guard and an empty one would be `true` (answer to {prompt!r})")
    _check_answer_action(task, vp, is_event, prompt, ans, ex)
    return ans, ActionInfo(vp, prompt, None, pre, eff, tuple(atoms), ans.notes)


def _check_answer_action(task: Task, vp: str, is_event: bool, prompt: str, ans: PddlAnswer, ex: Exchange) -> None:
    """PddlError (so the answer is re-asked) when the answer's `Action:` name is a task action
    other than the one vp names, or any task action where vp is an event: its precondition
    would become the guard of an action it was not written for. A name that is no task action
    (free text) is accepted: the phrase, not the answer, says which action it is."""
    if not ans.action:
        return
    try:
        named = action_named(task, ans.action)
    except MatchError as e:
        raise PddlError(f"the answer defines the action {ans.action!r}, which names several of the task's actions "
                        f"({e}), in {clip(ex.completion, 120)!r} (answer to {prompt!r})") from None
    if named is None:
        return
    if is_event:
        raise PddlError(f"the answer defines the task's action {named.name} ({ans.action!r}), but {vp!r} is an event, "
                        f"not an action, in {clip(ex.completion, 120)!r} (answer to {prompt!r})")
    try:
        asked = match_action(task, vp).name
    except MatchError:
        return   # the phrase names no action: match_action with the answer's name decides, as before
    if named.name != asked:
        raise PddlError(f"the answer defines the action {ans.action!r}, which is the task's {named.name}, not "
                        f"{asked}, the action asked for, in {clip(ex.completion, 120)!r} (answer to {prompt!r})")


def _define_phrases(syn: Synthesis, be: Backend, tag: Tag) -> None:
    """PDDL for every verb phrase of the steps; a phrase with an answer in syn.answers (from an
    earlier round) reuses it: a repair round asks only for new phrases."""
    task = syn.task
    for vp, is_event in track(_verb_phrases(syn.steps), "asking for PDDL", lambda x: x[0].text):
        prompt = pddl_prompt(vp.text)
        known = syn.answers.get(vp.text)

        def use(ex: Exchange, vp: str = vp.text, is_event: bool = is_event,
                prompt: str = prompt) -> tuple[Exchange, PddlAnswer, ActionInfo]:
            return (ex, *_pddl_info(task, vp, is_event, prompt, ex))

        ex, ans, info = _with_reasks(syn, be, prompt, replace(tag, kind="pddl"), pddl_reminder(task, is_event),
                                     use, first=known)
        if not is_event:  # which action the phrase names is the task's business, not the answer's
            info = replace(info, action=match_action(task, vp.text, ans.action))
        syn.answers[vp.text] = ex
        syn.pddl[vp.text] = ans
        syn.infos[vp.text] = info
        syn.warnings.extend(ans.notes)
        if info.action is not None and not info.atoms:
            syn.warnings.append(f"action phrase {vp.text!r} ({info.action.name}) is UNCONSTRAINED: the answer to "
                                f"{prompt!r} names no proposition, so nothing guards it: {clip(ex.completion)!r}")


def _construct(syn: Synthesis) -> None:
    task = syn.task
    c = build_controller(task, syn.step_texts, syn.steps, syn.infos, syn.cond_matches)
    syn.controller = c
    for q in range(len(c.states)):
        gaps = c.uncovered(q)
        if gaps:
            shown = "; ".join(", ".join(f"{p}={'T' if v else 'F'}" for p, v in val.items()) for val in gaps[:3])
            more = f" (and {len(gaps) - 3} more)" if len(gaps) > 3 else ""
            syn.warnings.append(f"state {c.states[q].name}: no guard holds when {shown}{more}; "
                                "the executor counts such steps as blocked")
    used = {e.action for e in c.edges}
    for a in task.actions:
        if a.name not in used:
            syn.warnings.append(f"action {a.name!r} of the task is used by no edge of the controller")


def synthesize_full(task: Task, backend: Backend | None = None, into: Synthesis | None = None) -> Synthesis:
    """into: the Synthesis to fill, so that a caller keeps what was done when a stage fails."""
    be = backend if backend is not None else make_backend(task)
    syn = into if into is not None else Synthesis(task, be.name)
    _ask_steps(syn, be, steps_prompt(task), Tag("steps"))
    _define_phrases(syn, be, Tag("pddl"))
    _construct(syn)
    return syn


def revise(prior: Synthesis, backend: Backend, prompt: str, round_no: int) -> Synthesis:
    """The synthesis from the model's answer to a repair prompt: its steps, PDDL asked only for
    phrases prior did not define, a new controller. Its exchanges are prior's and this round's."""
    syn = Synthesis(prior.task, backend.name, exchanges=list(prior.exchanges), answers=dict(prior.answers),
                    round=round_no)
    _ask_steps(syn, backend, prompt, Tag("repair", round_no))
    _define_phrases(syn, backend, Tag("pddl", round_no))
    _construct(syn)
    return syn


def synthesize(task: Task, backend: Backend | None = None) -> Controller:
    """The controller for task, from its transcript (or the given backend)."""
    c = synthesize_full(task, backend).controller
    assert c is not None
    return c

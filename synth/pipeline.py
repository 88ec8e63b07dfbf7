"""From a task package to a controller: the GLM stage, parsing and construction.

`synthesize(task)` gives the Controller; `synthesize_full(task, backend)` also keeps every
exchange, parse and match, which report.md shows (the provenance of the controller).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from . import grammar as g
from .build import ActionInfo, build_controller, pddl_to_formula
from .errors import GlmError
from .fsa import Controller
from .glm.base import Backend, Exchange
from .glm.replay import ReplayBackend
from .matcher import Match, is_action_phrase, match_action
from .pddl import PddlAnswer, parse_answer
from .prompts import pddl_prompt, steps_prompt
from .steps import split_steps
from .task import Task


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


def make_backend(task: Task, backend: str | None = None, *, base_url: str = "", model: str = "",
                 record: Path | None = None) -> Backend:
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
                add(c.event, True)
                add(c.vp, False)
            elif isinstance(c, (g.Plain, g.If, g.Until)):
                add(c.vp, False)
    return out


def synthesize_full(task: Task, backend: Backend | None = None, into: Synthesis | None = None) -> Synthesis:
    """into: the Synthesis to fill, so that a caller keeps what was done when a stage fails."""
    be = backend if backend is not None else make_backend(task)
    syn = into if into is not None else Synthesis(task, be.name)

    ex = be.complete(steps_prompt(task))
    syn.exchanges.append(ex)
    syn.step_texts = split_steps(ex.completion)
    syn.steps = [g.parse_step(t, lambda s: is_action_phrase(task, s)) for t in syn.step_texts]

    for vp, is_event in _verb_phrases(syn.steps):
        prompt = pddl_prompt(vp.text)
        ex = be.complete(prompt)
        syn.exchanges.append(ex)
        ans = parse_answer(ex.completion, prompt)
        syn.pddl[vp.text] = ans
        atoms: list[Match] = []
        pre = pddl_to_formula(task, ans.precondition, prompt, atoms) if ans.precondition is not None else None
        eff = pddl_to_formula(task, ans.effect, prompt, atoms) if ans.effect is not None else None
        act = None if is_event else match_action(task, vp.text, ans.action)
        syn.infos[vp.text] = ActionInfo(vp.text, prompt, act, pre, eff, tuple(atoms), ans.notes)
        syn.warnings.extend(ans.notes)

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
    return syn


def synthesize(task: Task, backend: Backend | None = None) -> Controller:
    """The controller for task, from its transcript (or the given backend)."""
    c = synthesize_full(task, backend).controller
    assert c is not None
    return c

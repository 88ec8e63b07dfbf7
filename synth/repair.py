"""Counterexample-guided repair: when a spec that counts fails, ask the model to revise its steps.

Round 0 is the synthesis from the steps prompt. While a spec fails and fewer than K repair
rounds ran, round n sends the repair prompt (prompts.repair_prompt): the task, the previous
round's steps, every failing spec in words and as LTL, and its counterexample as the step table
in plain words; the answer's steps are parsed, PDDL is asked only for phrases no earlier round
defined, the controller is rebuilt and verified again. The loop stops at the first round where
every spec holds, or after K rounds. Every prompt and answer goes through the backend, so a
recording holds the whole repair and the replay backend repeats it exactly.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Callable

from verifsa.core.task import Task
from .glm.base import Backend
from .pipeline import Synthesis, revise
from .prompts import repair_prompt
from .verify import SpecResult, Verification
from .logic import Const, Not, Var
from .verify import ltl, tables
from .verify.product import Counterexample, Step

_UN = {"!": "not", "G": "always", "F": "eventually", "X": "in the next step"}
_OBS = {"T": "true", "F": "false", "U": "unsure"}


def ltl_words(f: ltl.Ltl) -> str:
    """An LTL formula in words: `G (a -> b)` is `always (if a then b)`."""
    if isinstance(f, Var):
        return f.name
    if isinstance(f, Const):
        return "true" if f.value else "false"

    def sub(g: ltl.Ltl) -> str:
        return ltl_words(g) if isinstance(g, (Var, Const, Not)) else f"({ltl_words(g)})"

    if isinstance(f, Not):
        return f"{_UN['!']} {sub(f.arg)}"
    if isinstance(f, ltl.Un):
        return f"{_UN[f.op]} {sub(f.arg)}"
    op, left, right = ltl.binary(f)
    a, b = sub(left), sub(right)
    return {"&": f"{a} and {b}", "|": f"{a} or {b}", "->": f"if {a} then {b}", "<->": f"{a} exactly when {b}",
            "U": f"{a} until {b}", "W": f"{a} until {b}, or {a} forever",
            "R": f"{b} until and including when {a}, or {b} forever"}[op]


def _where(q: str, steps: dict[str, int | None]) -> str:
    step = steps.get(q)
    return f"{q} (your step {step})" if step is not None else f"{q} (all steps done)"


def step_words(s: Step, steps: dict[str, int | None]) -> str:
    """One row of a counterexample table as a sentence."""
    world = ", ".join(k if v else f"not {k}" for k, v in s.label.items()) or "nothing the model labels"
    saw = ", ".join(f"{k} {_OBS.get(v, v)}" for k, v in s.obs.items()) or "nothing (no guard of the state reads a proposition)"
    act = "doing nothing" if s.action == "noop" else f"doing {s.action}"
    if s.kind == "take":
        did = f"moved to {_where(s.q_to, steps)}, {act}" if s.q_to != s.q_from else f"stayed, {act}"
    elif s.kind == "UNC":
        did = "stayed, doing nothing, because perception was unsure"
    else:
        did = "stayed, doing nothing, because no sentence of the step applied"
    loop = "From here the run repeats forever. " if s.loop_start else ""
    return (f"{s.index}. {loop}The world: {world} (model state {s.model_state}). Perception saw: {saw}. "
            f"The controller, at {_where(s.q_from, steps)}, {did}.")


def counterexample_words(cex: Counterexample, steps: dict[str, int | None]) -> list[str]:
    out = [step_words(s, steps) for s in cex.steps]
    if cex.dead_end and cex.steps:
        out.append(f"The run ends there: the environment cannot do {cex.steps[-1].action} in that state.")
    return out


def failure_words(task: Task, s: SpecResult, steps: dict[str, int | None]) -> str:
    """A failing spec for the repair prompt: its words, its LTL, its counterexample."""
    spec = next((x for x in task.specs if x.name == s.name), None)
    names = list(task.prop_names) + task.action_names
    f = ltl.parse(s.formula, names)
    said = f": {spec.note}" if spec is not None and spec.note else ""
    mode = "even when perception is wrong" if not s.assume_a1 else "whenever perception is right where it is certain"
    lines = [f'Requirement "{s.name}"{said}.', f"In LTL: {s.formula}, that is: {ltl_words(f)}; it must hold {mode}."]
    cex = s.deciding.counterexample
    if cex is None:
        lines.append("(The checker gave no run that violates it.)")
    else:
        lines.append("A run that violates it, step by step:")
        lines += counterexample_words(cex, steps)
    return "\n".join(lines)


def legend(task: Task) -> list[str]:
    """What the names in the requirements and runs mean."""
    props = "; ".join(f"{p.name}: {(p.phrases or (p.query,))[0]!r}" for p in task.props)
    acts = "; ".join(f"{a.name}: {(a.phrases or (a.name.replace('_', ' '),))[0]!r}" for a in task.actions)
    return [f"Propositions: {props}.", f"Actions: {acts}; noop: do nothing."]


def prompt_for(syn: Synthesis, v: Verification, round_no: int) -> str:
    """The repair prompt after a synthesis whose verification failed."""
    assert syn.controller is not None
    steps = {s.name: s.step for s in syn.controller.states}
    failures = [failure_words(syn.task, s, steps) for s in v.counted if not s.holds]
    return repair_prompt(syn.task, syn.step_texts, failures, legend(syn.task), round_no)


@dataclass
class Round:
    n: int                           # 0: the first steps; n: the answer to repair prompt n
    syn: Synthesis
    verification: Verification
    prompt: str = ""                 # the repair prompt sent after this round ("" when none was)
    sent: list[SpecResult] = field(default_factory=list)   # the failures that prompt described


def run(first: Synthesis, v: Verification, backend: Backend, k: int,
        verify: Callable[[Synthesis], Verification], say: Callable[[str], None],
        on_synthesis: Callable[[Synthesis], None] = lambda s: None) -> list[Round]:
    """Round 0 and at most k repair rounds; the last round is the result."""
    rounds = [Round(0, first, v)]
    # a failing spec is what a repair prompt can describe; a waiting dead end is the model's gap
    while any(not s.holds for s in rounds[-1].verification.counted) and len(rounds) <= k:
        r = rounds[-1]
        n = len(rounds)
        r.prompt = prompt_for(r.syn, r.verification, n)
        r.sent = [s for s in r.verification.counted if not s.holds]
        say(f"{first.task.name}: repair round {n} of {k}: sending the counterexample for "
            f"{', '.join(s.name for s in r.sent)} back to the model")
        syn = revise(r.syn, backend, r.prompt, n)
        on_synthesis(syn)
        rounds.append(Round(n, syn, verify(syn)))
    return rounds


def _numbered(steps: list[str]) -> list[str]:
    return [f"{i}. {t}" for i, t in enumerate(steps, 1)]


def markdown(rounds: list[Round], k: int) -> str:
    """The report.md section: each round's steps (a diff against the round before), verdicts, and
    the counterexample sent in the next repair prompt."""
    last = rounds[-1]
    n = len(rounds) - 1
    result = (f"every spec holds after {n} repair round{'s' if n != 1 else ''}" if last.verification.ok
              else f"a spec still FAILS after {n} repair round{'s' if n != 1 else ''} (at most {k})")
    out = [f"## Repair rounds (counterexample-guided, at most {k})", "",
           f"Result: **{result}**. Round 0 answers the steps prompt; round n answers the repair prompt sent "
           "after round n-1 (docs/grammar.md, \"The prompts\"). Every prompt and answer is under \"Prompts and "
           "answers\" above and in the transcript; the controller above and the verification below are the "
           "last round's.", ""]
    prev: list[str] | None = None
    for r in rounds:
        now = _numbered(r.syn.step_texts)
        if prev is None:
            out += [f"### Round 0: the first steps", "", "```text", *now, "```", ""]
        else:
            diff = list(difflib.unified_diff(prev, now, lineterm="", n=max(len(prev), len(now))))[2:]
            body = [d for d in diff if not d.startswith("@@")] or [f" {x}" for x in now]
            out += [f"### Round {r.n}: revised steps (diff against round {r.n - 1})", "", "```diff", *body, "```", ""]
        prev = now
        out += ["| spec | verdict that counts |", "|---|---|"]
        out += [f"| {s.name} | {'holds' if s.holds else 'FAILS'} |" for s in r.verification.counted]
        out.append("")
        for s in r.sent:
            cex = s.deciding.counterexample
            out.append(f"Sent in the repair prompt of round {r.n + 1}: `{s.name}` fails "
                       f"{'under A1' if s.assume_a1 else 'without A1'}, with this counterexample"
                       + (":" if cex is not None else " (none: the checker gave no run)."))
            if cex is not None:
                out += ["", tables.markdown(cex)]
            out.append("")
    return "\n".join(out) + "\n"

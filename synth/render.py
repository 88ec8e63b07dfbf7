"""Diagrams and the synthesis part of report.md.

controller.dot / controller.svg (Graphviz): states with their step text, edges labelled
`guard / action` in priority order (1., 2., ...), and on every state the dashed UNC
self-loop of the paper's bottom figure (`fig: cross`), so what the executor does when
perception is unsure is on the picture too.
"""

from __future__ import annotations

import html
import shutil
import subprocess
import textwrap
from pathlib import Path

from verifsa.core.errors import VerifsaError
from . import grammar as g
from .fsa import Controller
from .pddl import form_str
from .pipeline import Synthesis
from .prompts import steps_prompt


def _esc(s: str) -> str:
    return s.replace("\\", "\\\\").replace('"', '\\"')


def to_dot(c: Controller) -> str:
    lines = [f'digraph "{_esc(c.task)}" {{', "  rankdir=LR;",
             '  node [shape=circle, fontname="Helvetica", fontsize=11];',
             '  edge [fontname="Helvetica", fontsize=9];',
             '  start [shape=point, width=0.08];', f"  start -> s{c.initial};"]
    for s in c.states:
        text = "<BR/>".join(html.escape(w) for w in textwrap.wrap(s.text, 30))
        peri = 2 if s.step is None else 1
        lines.append(f'  s{s.id} [shape=box, style=rounded, peripheries={peri}, '
                     f'label=<<B>{html.escape(s.name)}</B><BR/><FONT POINT-SIZE="9">{text}</FONT>>];')
    for s in c.states:
        for k, e in enumerate(c.out(s.id), 1):
            act = "ε" if e.action == "noop" else e.action
            lines.append(f'  s{e.src} -> s{e.dst} [label="{k}. {_esc(e.guard)} / {_esc(act)}"];')
        lines.append(f'  s{s.id} -> s{s.id} [label="UNC / ε", style=dashed, color=gray50, fontcolor=gray40, '
                     'headport=s, tailport=s];')
    lines.append("}")
    return "\n".join(lines) + "\n"


def write_svg(dot_path: Path, svg_path: Path) -> None:
    """Render with Graphviz's dot (Debian graphviz)."""
    exe = shutil.which("dot")
    if exe is None:
        raise VerifsaError("Graphviz 'dot' is not installed (make bootstrap installs it)")
    r = subprocess.run([exe, "-Tsvg", str(dot_path), "-o", str(svg_path)], capture_output=True, text=True)
    if r.returncode != 0:
        raise VerifsaError(f"dot failed on {dot_path}: {r.stderr.strip()}")


def controller_table(c: Controller) -> str:
    rows = ["| state | step | priority | guard | action | to | rule |", "|---|---|---|---|---|---|---|"]
    for s in c.states:
        for k, e in enumerate(c.out(s.id), 1):
            rows.append(f"| {s.name} | {s.step if s.step is not None else 'end'} | {k} | `{e.guard}` | "
                        f"{e.action} | {c.states[e.dst].name} | {e.rule} |")
    return "\n".join(rows)


def synthesis_markdown(syn: Synthesis) -> str:
    """Prompts, answers, parse and controller: the provenance part of report.md."""
    t = syn.task
    c = syn.controller
    out = [f"# {t.name}: controller report", "",
           f"Task: {t.description}", "",
           f"Language model: backend `{syn.backend}`"
           + (f", transcript `{t.glm.transcript.name}`" if syn.backend == "replay" else "")
           + (f"; HTTP retries by the client: {syn.http_retries}" if syn.backend != "replay" or syn.http_retries
              else ""), "",
           "## Prompts and answers", ""]
    for ex in syn.exchanges:
        who = f" ({ex.model})" if ex.model else ""
        marks = ([f"repair round {ex.round}"] if ex.round else []) + \
            ([f"re-ask {ex.attempt}: the answer before was unusable"] if ex.attempt else [])
        if marks:
            out += [f"**{'; '.join(marks)}**", ""]
        out += ["```text", ex.prompt, "```", f"Answer{who}:", "```text", ex.completion, "```", ""]
    out += ["## Steps parsed by the keyword grammar (Table 1)", "",
            "| step | sentence | rule | parse |", "|---|---|---|---|"]
    for i, sentences in enumerate(syn.steps, 1):
        for s in sentences:
            out.append(f"| {i} | {s.text} | {s.clause.rule} | {g.clause_str(s.clause)} |")
    out += ["", "## Verb phrases, their actions and PDDL", "",
            "| verb phrase | action | how matched | precondition | effect |", "|---|---|---|---|---|"]
    for vp, info in syn.infos.items():
        ans = syn.pddl[vp]
        act = info.action.name if info.action else "(event)"
        how = info.action.how if info.action else "its effect is the guard"
        out.append(f"| {vp} | {act} | {how} | `{form_str(ans.precondition) if ans.precondition else '—'}` | "
                   f"`{form_str(ans.effect) if ans.effect else '—'}` |")
    if syn.cond_matches:
        out += ["", "## Condition phrases", "", "| phrase | prop | how matched |", "|---|---|---|"]
        seen = set()
        for m in syn.cond_matches:
            if (m.phrase, m.name) not in seen:
                seen.add((m.phrase, m.name))
                out.append(f"| {m.phrase} | {m.name} | {m.how} |")
    if c is not None:
        out += ["", "## Controller", "",
                "Every state also has the UNC self-loop: when a proposition its guards read is uncertain, "
                "it stays and does nothing (docs/design.md section 5).", "",
                ("Edge rules: guarded acting edges (`grammar.guard_preconditions: true`): every edge that takes an "
                 "action also requires that action's precondition (docs/grammar.md)." if t.grammar.guard_preconditions
                 else "Edge rules: the paper's literal Table 1 (`grammar.guard_preconditions: false`): the acting "
                 "edges of `until` and `wait`/`after` do not check the action's precondition (docs/grammar.md)."), "",
                controller_table(c), "", "![controller](controller.svg)", ""]
    else:
        out += ["", "## Controller", "", "Not built: synthesis stopped at the error above.", ""]
    if syn.warnings:
        out += ["## Warnings", ""] + [f"- {w}" for w in syn.warnings] + [""]
    out += [f"Steps prompt: `{steps_prompt(t).splitlines()[-1]}`"
            + (f"; IR hash `{c.digest()}`." if c is not None else "."), ""]
    return "\n".join(out)


def failure_markdown(task: str, stage: str, error: str, unverified: bool = False) -> str:
    """The head of report.md when `verifsa gen` fails: what failed, and that no table exists
    (or, with --allow-unverified, that the one written is UNVERIFIED)."""
    table = ("An UNVERIFIED C table was written, as --allow-unverified asked; the executor refuses it "
             "unless started with --allow-unverified." if unverified else
             "No C table was written: this folder holds this report and what the stages before "
             "the failure produced (docs/verification.md, \"When make gen fails\").")
    return "\n".join([f"# {task}: generation FAILED", "", f"**What failed:** {stage}.", "",
                      "```text", error, "```", "", table, "", ""])

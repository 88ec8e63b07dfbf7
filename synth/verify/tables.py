"""Counterexamples as tables a person reads: step, model state and label, what perception saw,
controller state before → after, action (docs/design.md section 6), in Markdown and plain text."""

from __future__ import annotations

from .product import Counterexample, Step

HEADER = ("step", "model state", "label", "perception saw", "controller", "action", "note")


def _label(s: Step) -> str:
    return " ".join(k if v else f"!{k}" for k, v in s.label.items()) or "-"


def _obs(s: Step) -> str:
    return " ".join(f"{k}={v}" for k, v in s.obs.items()) or "(nothing: no guard reads a prop)"


def _ctrl(s: Step) -> str:
    out = f"{s.q_from} -> {s.q_to}"
    if s.kind != "take":
        out += f" ({s.kind})"
    elif not s.first_enabled:
        out += f" (edge {s.edge}, not the first enabled: the executor's priority would not)"
    return out


def _note(s: Step) -> str:
    parts = []
    if s.loop_start:
        parts.append("loop: from here the run repeats forever")
    if s.note:
        parts.append(s.note)
    return "; ".join(parts)


def rows(cex: Counterexample) -> list[tuple[str, ...]]:
    return [(str(s.index), s.model_state, _label(s), _obs(s), _ctrl(s), s.action, _note(s)) for s in cex.steps]


def markdown(cex: Counterexample) -> str:
    r = rows(cex)
    out = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    out += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in r]
    return "\n".join(out)


def text(cex: Counterexample, indent: str = "    ") -> str:
    r = [HEADER] + rows(cex)
    width = [max(len(row[i]) for row in r) for i in range(len(HEADER))]
    lines = ["  ".join(c.ljust(width[i]) for i, c in enumerate(row)).rstrip() for row in r]
    lines.insert(1, "  ".join("-" * n for n in width))
    return "\n".join(indent + ln for ln in lines)

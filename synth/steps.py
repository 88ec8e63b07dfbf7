"""Split the model's answer to the steps prompt into numbered steps.

Accepts `1. text`, `1) text`, `Step 1: text`, `**1.** text`; a line that starts no step
continues the one before. Text before the first step ("Here are the steps:") is ignored.
Numbers must run 1, 2, 3, ... without gaps; anything else is an error quoting the answer.
"""

from __future__ import annotations

import re

from verifsa.core.errors import StepsError

_STEP = re.compile(r"^\s*(?:[-*]\s*)?(?:\*\*)?(?:step\s+)?(\d+)\s*[.):](?:\*\*)?\s*(.*)$", re.I)


def split_steps(answer: str) -> list[str]:
    """The steps' texts in order (step 1 first)."""
    steps: list[tuple[int, str]] = []
    for line in answer.replace("```", "").splitlines():
        m = _STEP.match(line)
        if m:
            steps.append((int(m.group(1)), m.group(2).strip()))
        elif steps and line.strip():
            n, t = steps[-1]
            steps[-1] = (n, (t + " " + line.strip()).strip())
    if not steps:
        raise StepsError(f"no numbered steps in the model's answer: {answer!r}")
    numbers = [n for n, _ in steps]
    if numbers != list(range(1, len(steps) + 1)):
        raise StepsError(f"steps are numbered {numbers}, expected 1..{len(steps)}, in the model's answer: {answer!r}")
    empty = [n for n, t in steps if not t]
    if empty:
        raise StepsError(f"step {empty[0]} is empty in the model's answer: {answer!r}")
    return [t for _, t in steps]

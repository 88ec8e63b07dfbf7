"""The end condition of a run: clauses joined by `and`, each `<name> <op> <integer>` over the
simulator's truth (its generic counts, the scene's counters, a prop's true value), or
`state == final`, or `mode == RUN` (docs/run.md). Parsed here so that the scene loader
(core/scene.py) and the launcher (deploy/monitor.py) read one grammar; bad conditions are
rejected quoted."""

from __future__ import annotations

import operator
import re
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from verifsa.core.errors import VerifsaError
from verifsa.core.wire import MODES

OPS: dict[str, Callable[[Any, Any], bool]] = {
    "==": operator.eq, "!=": operator.ne, ">=": operator.ge, "<=": operator.le, ">": operator.gt, "<": operator.lt}
TRUTH_FIELDS = ("nevents", "unsafe")   # sim_truth_t's generic counts; the scene's counters come by name


@dataclass(frozen=True)
class Clause:
    name: str
    op: str
    value: int | str


def parse_end(text: str, props: Sequence[str] = (), scene_counters: Sequence[str] = ()) -> list[Clause]:
    """The clauses of an end condition over props, the generic truth fields and the scene's
    counters (scene_counters: `vf-sim info`'s "counters", stack.scene_counters)."""
    out: list[Clause] = []
    known = TRUTH_FIELDS + tuple(scene_counters) + tuple(props)
    modes = {v: k for k, v in MODES.items()}
    for part in re.split(r"\s+and\s+", text.strip()):
        m = re.fullmatch(r"\s*([a-z_][a-z0-9_]*)\s*(==|!=|>=|<=|>|<)\s*(-?\d+|[A-Za-z_]+)\s*", part)
        if not m:
            raise VerifsaError(f"end condition {text!r}: cannot read {part!r} "
                               f"(expected NAME OP INTEGER, state == final, or mode == RUN)")
        name, op, val = m.groups()
        if name == "state":
            if val != "final" or op not in ("==", "!="):
                raise VerifsaError(f"end condition {text!r}: state can only be compared with 'final'")
            out.append(Clause(name, op, "final"))
        elif name == "mode":
            if val not in modes or op not in ("==", "!="):
                raise VerifsaError(f"end condition {text!r}: mode compares with == or != to one of "
                                   f"{', '.join(modes)}, got {part.strip()!r}")
            out.append(Clause(name, op, modes[val]))
        elif name in known:
            if not re.fullmatch(r"-?\d+", val):
                raise VerifsaError(f"end condition {text!r}: {name} is a number, got {val!r}")
            out.append(Clause(name, op, int(val)))
        else:
            raise VerifsaError(f"end condition {text!r}: unknown name {name!r} "
                               f"(known: state, mode, {', '.join(known)})")
    return out

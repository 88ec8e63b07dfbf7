"""Whether the proof covers a restarted executor (issue 25, item 3; docs/verification.md,
"Restarts").

A restarted executor (`make run SUPERVISE=1`, the systemd unit) starts in the controller's
initial state q0 with no memory, while the world goes on: at the restart the environment may be
in any state M can reach from its initial states under any actions (the old executor's, the
environment's own moves). The proof covers runs that start at (q0, s) for s among M's *initial*
states only. So a restart is covered exactly when every state M can reach is one of its initial
states: reach(M) ⊆ init(M). That holds when `initial` is `all` (red_blocks, cross_road); it
does not for parcel_sort (`initial: "!parcel_scanned"`: a parcel is scanned one step later, and
a controller restarted then was never proved from there).

The check explores M alone (every action in every state: more than any controller does, so a
covered verdict is sound for every controller of the task). It is recorded by `record(out, ...)`
as verification.json's "restart" and a section of report.md; deploy/supervise.py restarts an
executor only where "restart" says `"ok": true`.
"""

from __future__ import annotations

import json
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from .model import TRUE_DNF, Dnf, System

KEY = "restart"             # verification.json's key
MAX_STATES = 1 << 20        # a model this big is too big to explore here: not covered (never a guess)


@dataclass(frozen=True)
class RestartCheck:
    ok: bool                        # every reachable model state is initial
    init: str                       # the model's initial states as a formula (or state names)
    explored: int                   # model states reached (all reachable ones when ok)
    initial: int                    # initial model states
    uncovered: str = ""             # a reachable state that is not initial (described)
    path: tuple[str, ...] = ()      # how M reaches it: state, action, state, ...
    note: str = ""                  # why there is no verdict (too many states)

    def to_json(self) -> dict[str, Any]:
        return {"ok": self.ok, "init": self.init, "explored": self.explored, "initial": self.initial,
                "uncovered": self.uncovered, "path": list(self.path), "note": self.note}

    def reason(self) -> str:
        """One line: why a restart is (not) covered."""
        if self.ok:
            return (f"covered: all {self.explored} reachable model states are initial "
                    f"(initial: {self.init})")
        if self.note:
            return f"not covered: {self.note}"
        return (f"not covered: the model's initial states are {self.init!r}, but it reaches "
                f"{self.uncovered} ({' '.join(self.path)}), where no run of the proof starts")

    def markdown(self) -> str:
        return f"## Restart\n\nA restarted executor (q0, the world as it is): {self.reason()}.\n"


def init_text(system: System) -> str:
    """The model's initial states as a person reads them: `all`, state names, or a formula."""
    if system.initial == TRUE_DNF:
        return "all"
    if system.kind == "explicit":
        return ", ".join(system.state_names[v] for cube in system.initial for _, v in cube)
    return _dnf_text(system.initial, system.var_names)


def _dnf_text(d: Dnf, names: Sequence[str]) -> str:
    cubes = [" & ".join(names[i] if v else f"!{names[i]}" for i, v in c) or "true" for c in d]
    return " | ".join(f"({c})" if len(d) > 1 and "&" in c else c for c in cubes) or "false"


def check(system: System, actions: Sequence[str]) -> RestartCheck:
    """reach(M) ⊆ init(M), by breadth-first search from the initial states over every action."""
    init = list(system.initial_states())
    initial = set(init)
    parent: dict[tuple[int, ...], tuple[tuple[int, ...], str] | None] = {s: None for s in init}
    todo = deque(init)
    while todo:
        s = todo.popleft()
        for a in actions:
            for t in system.successors(s, a):
                if t in parent:
                    continue
                parent[t] = (s, a)
                if t not in initial:
                    return RestartCheck(False, init_text(system), len(parent), len(initial),
                                        system.describe(t), _path(system, parent, t))
                if len(parent) > MAX_STATES:
                    return RestartCheck(False, init_text(system), len(parent), len(initial),
                                        note=f"the model has more than {MAX_STATES} states: not explored")
                todo.append(t)
    return RestartCheck(True, init_text(system), len(parent), len(initial))


def _path(system: System, parent: dict[tuple[int, ...], tuple[tuple[int, ...], str] | None],
          t: tuple[int, ...]) -> tuple[str, ...]:
    out: list[str] = [system.describe(t)]
    step = parent[t]
    while step is not None:
        s, a = step
        out[:0] = [system.describe(s), f"--{a}->"]
        step = parent[s]
    return tuple(out)


def record(out: Path, system: System, actions: Sequence[str]) -> RestartCheck:
    """gen's hook: check(), added to out/verification.json as "restart" and to out/report.md."""
    res = check(system, actions)
    vj = out / "verification.json"
    data = json.loads(vj.read_text(encoding="utf-8"))
    data[KEY] = res.to_json()
    tmp = vj.with_name(vj.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    tmp.replace(vj)
    rep = out / "report.md"
    if rep.is_file():
        tmp = rep.with_name(rep.name + ".tmp")
        tmp.write_text(rep.read_text(encoding="utf-8") + "\n" + res.markdown(), encoding="utf-8")
        tmp.replace(rep)
    return res

"""Live status of a run: the launcher's own LCM subscriber, the status line, the end condition.

The end condition comes from task.yaml's `run.end` (or --end): clauses joined by `and`,
each `<name> <op> <integer>` over the simulator's truth: its generic counts (nevents, unsafe),
the scene's own counters (sim_truth_t.counter_name; `vf-sim info` lists them, e.g. red_blocks'
red_on_table, red_in_bin, yellow_in_bin, added), or a prop's true value (0 or 1, e.g.
`at_other_side == 1`);
`state == final` (the executor is in the controller's end state); `mode == RUN` (or !=, with
RUN, WAIT_ACTION, UNC, STALE, FAULT). The grammar is core/endcond.py (the scene loader reads it
too); bad conditions are rejected at start, quoted.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from verifsa.core.endcond import OPS, TRUTH_FIELDS, Clause
from verifsa.core.wire import MODES, counter, counters, letter
from verifsa.synth.fsa import Controller

@dataclass
class Live:
    """The latest of each message the launcher listens to."""

    controller: Controller
    key: bytes | None = None   # the run's key: messages whose tag is not right are counted, not shown
    bad_tags: dict[str, int] = field(default_factory=dict)  # channel -> messages with a bad/missing tag
    status: Any = None
    props: Any = None
    truth: Any = None
    action: Any = None
    n_actions: int = 0
    last_action: str = ""
    events: list[str] = field(default_factory=list)

    def authentic(self, msg: Any, channel: str) -> bool:
        """True when there is no key or msg's tag is right; else counted in bad_tags."""
        from verifsa.core.authkey import check
        if self.key is None or not check(msg, channel, self.key):
            return True
        self.bad_tags[channel] = self.bad_tags.get(channel, 0) + 1
        return False

    def final_states(self) -> set[int]:
        return {s.id for s in self.controller.states if s.step is None}

    def ended(self, clauses: list[Clause]) -> bool:
        for c in clauses:
            if c.name == "state":
                if self.status is None:
                    return False
                at_end = self.status.state in self.final_states()
                if at_end != (c.op == "=="):
                    return False
            elif c.name == "mode":
                if self.status is None or not OPS[c.op](self.status.mode, c.value):
                    return False
            elif c.name in self.controller.props:
                k = self.controller.props.index(c.name)
                if self.truth is None or k >= self.truth.nprops or not OPS[c.op](self.truth.value[k], c.value):
                    return False
            elif c.name in TRUTH_FIELDS:
                if self.truth is None or not OPS[c.op](getattr(self.truth, c.name), c.value):
                    return False
            else:  # a scene counter: one the truth lacks is an error (MissingCounter), never 0
                if self.truth is None or not OPS[c.op](counter(self.truth, c.name), c.value):
                    return False
        return True

    def line(self) -> str:
        c = self.controller
        parts: list[str] = []
        if self.status is not None:
            s = self.status
            name = c.states[s.state].name if 0 <= s.state < len(c.states) else f"?{s.state}"
            parts.append(f"{name} {MODES.get(s.mode, s.mode)}")
            # rej_old (props captured before the last action finished) is the protocol working;
            # the rest of `rejected` is bad input, which the operator should notice.
            parts.append(f"N={s.n_certain} N_crit={s.n_crit}/{s.budget}"
                         + (" BEYOND-GUARANTEE" if s.beyond_guarantee else "")
                         + f" bound={s.bound:.3f} unc={s.unc_steps} "
                         f"bad={s.rejected - s.rej_old} old={s.rej_old}"
                         + (f" gap={s.props_gap}" if s.props_gap else "") + ("" if s.auth else " UNAUTHENTICATED"))
        else:
            parts.append("executor: no status yet")
        if self.props is not None:
            vals = "".join(letter(v) for v in self.props.value[: self.props.nprops])
            parts.append(f"props={vals}")
        if self.truth is not None:
            t = self.truth
            parts.append("truth=" + "".join("FT"[v] if v in (0, 1) else "?" for v in t.value[: t.nprops]))
            k = counters(t)
            if {"red_on_table", "red_in_bin", "yellow_in_bin"} <= k.keys():  # a scene with blocks
                parts.append(f"red table/bin {k['red_on_table']}/{k['red_in_bin']} yellow bin {k['yellow_in_bin']}")
            elif k:
                parts.append(" ".join(f"{n}={v}" for n, v in k.items()))
        if self.last_action:
            parts.append(f"last={self.last_action}")
        if self.bad_tags:
            parts.append("BAD TAGS " + ",".join(f"{c}={n}" for c, n in sorted(self.bad_tags.items())))
        return " | ".join(parts)

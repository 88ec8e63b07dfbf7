"""The wire vocabulary, defined once in lcmtypes/*.lcm (docs/design.md section 9): a
proposition's three values, what a step did, the executor's modes, the arm's states and the most
props one message carries. lcm-gen emits these constants for C (runtime/vf_core.h takes its
VF_F/VF_T/VF_U, VF_TAKE/VF_UNC/VF_BLOCKED and VF_MAX_PROPS from them) and for Python (the `vf`
package, read here); every Python room names them through this module.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Any

from verifsa.core.errors import VerifsaError

from vf.action_t import action_t
from vf.arm_cmd_t import arm_cmd_t
from vf.arm_status_t import arm_status_t
from vf.exec_status_t import exec_status_t
from vf.props_t import props_t

__all__ = ["MAX_PROPS", "TIMEOUT_MIN_MS", "TIMEOUT_MAX_MS", "Tri", "Kind", "Mode", "ArmState", "letter", "KINDS", "MODES", "ARM_STATES", "counters",
           "counter", "MissingCounter"]

MAX_PROPS: int = props_t.MAX_PROPS     # entries of props_t.value, bits of the executor's masks
TIMEOUT_MIN_MS: int = arm_cmd_t.TIMEOUT_MIN_MS   # an action's timeout_ms: what every transport carries
TIMEOUT_MAX_MS: int = arm_cmd_t.TIMEOUT_MAX_MS   # (CAN: 16 bits)


class Tri(IntEnum):
    """A proposition's value as perception reports it (props_t.value)."""

    F = props_t.F
    T = props_t.T
    U = props_t.U


class Kind(IntEnum):
    """What a step did (action_t.kind)."""

    TAKE = action_t.TAKE
    UNC = action_t.UNC
    BLOCKED = action_t.BLOCKED


class Mode(IntEnum):
    """The executor's mode (exec_status_t.mode)."""

    RUN = exec_status_t.RUN
    WAIT_ACTION = exec_status_t.WAIT_ACTION
    UNC = exec_status_t.UNC
    STALE = exec_status_t.STALE
    FAULT = exec_status_t.FAULT
    BUDGET = exec_status_t.BUDGET     # N_crit would exceed the table's budget: halted (docs/run.md)
    DRIFT = exec_status_t.DRIFT       # the drift monitor fired (on_drift halt): halted (docs/runtime.md)


class ArmState(IntEnum):
    """The arm's state (arm_status_t.state)."""

    IDLE = arm_status_t.IDLE
    BUSY = arm_status_t.BUSY
    DONE = arm_status_t.DONE
    FAILED = arm_status_t.FAILED


KINDS: dict[int, str] = {int(k): k.name for k in Kind}
MODES: dict[int, str] = {int(m): m.name for m in Mode}
ARM_STATES: dict[int, str] = {int(s): s.name for s in ArmState}
_LETTERS: dict[int, str] = {int(v): v.name for v in Tri}


def letter(value: int) -> str:
    """"F", "T" or "U" for a wire value; "?" for any other number (a message the executor
    would reject, shown as it is rather than read as a value)."""
    return _LETTERS.get(int(value), "?")


class MissingCounter(VerifsaError):
    """A scene counter the truth does not carry (another scene, or a misspelt name)."""


def counters(truth: Any) -> dict[str, int]:
    """The scene's own counters of a sim_truth_t (counter_name[i] -> counter[i]), e.g. red_blocks'
    {"red_on_table": 2, ...}; {} for a scene that has none (cross_road). Read them by name: a
    counter that is not there is missing, never 0 (counter() says so)."""
    n = int(truth.ncounters)
    names, values = list(truth.counter_name)[:n], list(truth.counter)[:n]
    if len(names) != n or len(values) != n:
        raise VerifsaError(f"sim_truth_t: ncounters {n}, but {len(names)} names and {len(values)} values")
    return {str(k): int(v) for k, v in zip(names, values)}


def counter(truth: Any, name: str) -> int:
    """The scene counter name of a sim_truth_t; MissingCounter (a VerifsaError) naming the counters
    the truth has when it has no such counter."""
    have = counters(truth)
    if name not in have:
        raise MissingCounter(f"the simulator's truth has no counter {name!r} "
                             f"(it has: {', '.join(have) or 'none'})")
    return have[name]

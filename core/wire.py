"""The wire vocabulary, defined once in lcmtypes/*.lcm (docs/design.md section 9): a
proposition's three values, what a step did, the executor's modes, the arm's states and the most
props one message carries. lcm-gen emits these constants for C (runtime/vf_core.h takes its
VF_F/VF_T/VF_U, VF_TAKE/VF_UNC/VF_BLOCKED and VF_MAX_PROPS from them) and for Python (the `vf`
package, read here); every Python room names them through this module.
"""

from __future__ import annotations

from enum import IntEnum

from vf.action_t import action_t
from vf.arm_status_t import arm_status_t
from vf.exec_status_t import exec_status_t
from vf.props_t import props_t

__all__ = ["MAX_PROPS", "Tri", "Kind", "Mode", "ArmState", "letter", "KINDS", "MODES", "ARM_STATES"]

MAX_PROPS: int = props_t.MAX_PROPS     # entries of props_t.value, bits of the executor's masks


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

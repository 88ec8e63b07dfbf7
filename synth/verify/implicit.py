"""The implicit specs `pre:<action>`: G (a -> P_a) for every action a whose PDDL answer gives a
precondition P_a (docs/verification.md, "Implicit precondition specs").

The model states, for every action, when it may be performed; Table 1 conjoins that precondition
to the plain-VP and `if` edges but not to the acting edges of `until` and `wait`, so nothing else
checks that the controller respects it. When several verb phrases name one action, P_a is the
disjunction of their preconditions (each phrase's edge promises its own). An action with a
phrase whose answer has no precondition, or whose P_a is `true`, has nothing to check and is
listed with the reason instead of passing vacuously.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

from verifsa.core.task import Task
from .. import logic
from ..build import ActionInfo

PREFIX = "pre:"


@dataclass(frozen=True)
class Precondition:
    """One implicit spec: the action, its precondition, and where it came from."""

    action: str
    precondition: str            # canonical text; "" when there is nothing to check
    skipped: str = ""            # why there is nothing to check ("" when checked)

    @property
    def name(self) -> str:
        return PREFIX + self.action

    @property
    def ltl(self) -> str:
        p = self.precondition
        return f"G ({self.action} -> {p if p.replace('_', 'a').isalnum() else f'({p})'})"


def precondition_specs(task: Task, infos: Mapping[str, ActionInfo]) -> list[Precondition]:
    """The pre:<action> specs of a synthesis (infos: verb phrase -> ActionInfo), in action order."""
    by_action: dict[str, list[tuple[str, logic.Formula | None]]] = {}
    for info in infos.values():
        if info.action is not None:          # events have no action to constrain
            by_action.setdefault(info.action.name, []).append((info.vp, info.precondition))
    out: list[Precondition] = []
    for a in task.action_names:
        got = by_action.get(a)
        if not got:
            continue
        bare = [vp for vp, pre in got if pre is None]
        if bare:
            out.append(Precondition(a, "", f"the answer for {bare[0]!r} gives no precondition"))
            continue
        pre = logic.simplify(logic.disj(*(p for _, p in got if p is not None)), task.prop_names)
        text = logic.to_str(pre)
        if text == "true":
            out.append(Precondition(a, "", "its precondition is true (no constraint)"))
        else:
            out.append(Precondition(a, text))
    return out


def untracked(pre: Precondition, model_props: Sequence[str], order: Sequence[str]) -> tuple[str, ...]:
    """The props of the precondition that the environment model does not label (free inputs)."""
    if not pre.precondition:
        return ()
    names = logic.props(logic.parse(pre.precondition, order))
    return tuple(p for p in order if p in names and p not in model_props)

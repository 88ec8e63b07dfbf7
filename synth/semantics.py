"""The execution rule of docs/design.md section 5, as the Python reference.

The C executor (runtime/), the verifier's product construction and the tests all follow this
one function; the generated-code tests compare the C step against it on every state and every
valuation in {T, F, U}.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

from verifsa.core.wire import Kind, Tri

from . import logic
from .fsa import Controller

__all__ = ["Tri", "Kind", "Decision", "step"]  # Tri and Kind: the wire's (core/wire.py)


@dataclass(frozen=True)
class Decision:
    state_from: int
    state_to: int
    edge: int        # index within state_from's edges; -1 when none was taken
    action: str
    kind: Kind


def step(c: Controller, q: int, obs: Mapping[str, Tri]) -> Decision:
    """One controller step from state q on observation obs (every prop of R(q) must be in it).

    UNC when some prop of R(q) is uncertain; else the first edge whose guard holds; else
    blocked. UNC and blocked stay in q with noop.
    """
    rel = c.relevant(q)
    if any(obs[p] == Tri.U for p in rel):
        return Decision(q, q, -1, "noop", Kind.UNC)
    val = {p: obs[p] == Tri.T for p in rel}
    for i, e in enumerate(c.out(q)):
        if logic.evaluate(e.formula(c.props), val):
            return Decision(q, e.dst, i, e.action, Kind.TAKE)
    return Decision(q, q, -1, "noop", Kind.BLOCKED)

"""The product M ⊗ C̄ that both checkers explore (docs/design.md sections 5 and 6), and its steps.

One step from model state s and controller state q:
1. the environment picks the values of the free props (task props the model does not label);
2. perception yields an observation o of every prop in R(q): under A1 each is the true value
   (label or free pick) or U; without A1 each is any of T, F, U;
3. the controller: UNC (stay, noop) if some prop of R(q) is U; otherwise it may take *any* edge
   whose guard holds (not only the first, so the proof covers every priority order); blocked
   (stay, noop) when none holds;
4. the trace letter of the step is L(s) ∪ free picks ∪ {a};
5. M moves s → s' on a; if M has no transition for a in s, the path ends there (a dead end).

With latency k > 0 (the assurance mode), under A1 each observed prop is the truth in the model
state (and free picks) of this step or of one of the k steps before it (each prop its own lag,
as a props message may combine cameras captured at different times), or U; with fresh_look
(the executor's rule: after a non-noop action only props captured after its DONE count, and
perception stamps a message with its oldest camera's capture time) the lag is also at most the
number of steps since the last non-noop action; with faults, in
halt runs a step with a non-noop action may end the run (the arm reports FAILED or no DONE
comes: the executor FAULTs and halts), in the state before the move or after it.

Free props that no checked formula names are not stored (their value reaches the controller
only through o, and o of an unstored free prop ranges over T, F, U in both modes, which is what
"o agrees with some pick, or is U" allows).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from verifsa.core.errors import ModelError
from .. import logic
from ..fsa import Controller
from .model import System

Mode = Literal["A1", "noA1"]
MAX_LATENCY = 8                  # steps of history the product keeps (each multiplies its states)


@dataclass(frozen=True)
class Assurance:
    """What the proof assumes of observations and of the arm. The default proof: latency 0, no
    arm faults. The assurance mode (`--latency K`): latency K, faults, and the fresh look unless
    `--no-fresh-look` (docs/verification.md, "Observation latency and arm faults")."""

    latency: int = 0             # under A1 an observation may be of the state up to this many steps back
    faults: bool = False         # halt runs: a non-noop action may end in FAULT (arm FAILED or timeout)
    fresh_look: bool = True      # with latency: the step after a non-noop action observes the state it left

    def __post_init__(self) -> None:
        if isinstance(self.latency, bool) or not isinstance(self.latency, int) or not 0 <= self.latency <= MAX_LATENCY:
            raise ModelError(f"observation latency must be 0..{MAX_LATENCY} steps, got {self.latency!r}")


DEFAULT = Assurance()


@dataclass(frozen=True)
class Product:
    system: System
    controller: Controller
    mode: Mode
    free: tuple[str, ...]        # task props the model does not label
    tracked: tuple[str, ...]     # the free props whose pick is part of the letter
    assurance: Assurance = DEFAULT
    # the weakened A1 (synth/verify/critical.py): under A1 it holds only at these (state, prop)
    # pairs, and elsewhere an observation is any of T, F, U as without A1; None: at every pair
    critical: frozenset[tuple[int, str]] | None = None

    def assumes(self, q: int, x: str) -> bool:
        """Whether A1 holds for prop x observed in controller state q: under A1 at every pair, or
        under the weakened A1 only at the critical ones; never without A1."""
        return self.a1 and (self.critical is None or (q, x) in self.critical)

    @property
    def latency(self) -> int:
        return self.assurance.latency

    @property
    def faults(self) -> bool:
        return self.assurance.faults

    @property
    def fresh_look(self) -> bool:
        return self.assurance.fresh_look

    @property
    def a1(self) -> bool:
        return self.mode == "A1"

    def relevant(self, q: int) -> list[str]:
        return self.controller.relevant(q)

    def guards(self, q: int) -> list[logic.Formula]:
        return [e.formula(self.controller.props) for e in self.controller.out(q)]


def make_product(system: System, controller: Controller, mode: Mode, names: set[str], *,
                 assurance: Assurance = DEFAULT,
                 critical: frozenset[tuple[int, str]] | None = None) -> Product:
    """The product for checking a formula whose atoms are `names`, under `assurance`; with
    `critical` (mode A1 only), under the weakened A1 that holds only at those (state, prop) pairs."""
    missing = set(system.props) - set(controller.props)
    if missing:
        raise ModelError(f"model {system.name!r} labels props the controller does not have: {sorted(missing)}")
    if critical is not None:
        if mode != "A1":
            raise ModelError(f"a critical set weakens A1; mode {mode!r} has no A1 to weaken")
        bad = sorted((q, x) for q, x in critical if not 0 <= q < len(controller.states)
                     or x not in controller.relevant(q))
        if bad:
            raise ModelError(f"critical pairs {bad} are not (state, prop in R(state)) pairs of controller "
                             f"{controller.task!r}")
    free = tuple(p for p in controller.props if p not in system.props)
    return Product(system, controller, mode, free, tuple(p for p in free if p in names), assurance, critical)


@dataclass(frozen=True)
class Step:
    """One row of a counterexample table."""

    index: int                      # 1-based
    model_state: str                # name (explicit) or true vars (factored)
    label: dict[str, bool]          # model label plus tracked free picks
    obs: dict[str, str]             # R(q) -> "T" | "F" | "U"
    q_from: str
    q_to: str
    kind: str                       # "take", "UNC", "blocked"
    action: str
    edge: int | None = None         # index within q_from's edges
    first_enabled: bool = True      # False: a lower-priority edge (the executor would not)
    loop_start: bool = False        # liveness: the cycle repeats from here
    note: str = ""

    def to_json(self) -> dict[str, Any]:
        return {"step": self.index, "model_state": self.model_state, "label": self.label,
                "observed": self.obs, "state_from": self.q_from, "state_to": self.q_to,
                "kind": self.kind, "action": self.action, "edge": self.edge,
                "first_enabled": self.first_enabled, "loop_start": self.loop_start,
                **({"note": self.note} if self.note else {})}


@dataclass
class Counterexample:
    steps: list[Step] = field(default_factory=list)
    dead_end: bool = False           # the run stops after the last step: its action is impossible in its
                                     # model state, or (fault) the arm FAILED / timed out and the executor halted
    lasso: bool = False              # an infinite run: steps from the loop_start row repeat

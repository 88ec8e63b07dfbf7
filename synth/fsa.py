"""The controller IR: a finite-state controller over the task's props and actions.

`gen/<task>/controller.json`, format "verifsa.fsa/1" (docs/design.md section 4). A Controller
validates itself when built, so an invalid one cannot exist: states are numbered 0..n-1,
the initial state exists, every edge names known states, an action of the task, and a guard
over the task's props. Each state's edges are in priority order (docs/design.md section 5). The
UNC self-loop of every state is implicit: it is the executor's first rule, not an edge.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Sequence

from verifsa.core.errors import ControllerError, read_text
from . import logic

FORMAT = "verifsa.fsa/1"
Rule = Literal["VP", "if", "wait", "after", "until", "goto", "end"]
RULES: tuple[str, ...] = ("VP", "if", "wait", "after", "until", "goto", "end")


@dataclass(frozen=True)
class State:
    id: int
    name: str                  # "q1" for step 1; "q<n+1>" for the end state
    step: int | None           # step number it came from; None for the end state
    text: str                  # the step's text (what the model said)


@dataclass(frozen=True)
class Edge:
    src: int
    dst: int
    guard: str                 # canonical formula text (logic.to_str(logic.simplify(...)))
    action: str                # an action name of the task, or "noop"
    rule: str                  # the Table 1 rule that produced it
    note: str = ""             # which sentence/clause of the step it came from

    def formula(self, props: Sequence[str]) -> logic.Formula:
        return logic.parse(self.guard, props)


@dataclass(frozen=True)
class Controller:
    task: str
    props: tuple[str, ...]
    actions: tuple[str, ...]   # "noop" first; index = action id in the generated table
    initial: int
    states: tuple[State, ...]
    edges: tuple[Edge, ...]    # grouped by src in state order, priority order within a state
    action_ids: tuple[int, ...] = field(default=())  # wire id of each action (noop = 0)

    def __post_init__(self) -> None:
        if not self.actions or self.actions[0] != "noop":
            raise ControllerError(f"controller of {self.task!r}: actions must start with 'noop', got {list(self.actions)}")
        if len(set(self.actions)) != len(self.actions) or len(set(self.props)) != len(self.props):
            raise ControllerError(f"controller of {self.task!r}: duplicate prop or action names")
        if not self.action_ids:
            object.__setattr__(self, "action_ids", tuple(range(len(self.actions))))
        if len(self.action_ids) != len(self.actions) or self.action_ids[0] != 0:
            raise ControllerError(f"controller of {self.task!r}: action_ids {list(self.action_ids)} do not fit actions")
        if len(self.props) > 32:
            raise ControllerError(f"controller of {self.task!r}: {len(self.props)} props, at most 32")
        for i, s in enumerate(self.states):
            if s.id != i:
                raise ControllerError(f"controller of {self.task!r}: state {s.name!r} has id {s.id}, expected {i}")
        if not self.states or not 0 <= self.initial < len(self.states):
            raise ControllerError(f"controller of {self.task!r}: initial state {self.initial} does not exist")
        last = -1
        for e in self.edges:
            where = f"controller of {self.task!r}: edge {e.src}->{e.dst} ({e.guard!r}, {e.action!r})"
            if not (0 <= e.src < len(self.states) and 0 <= e.dst < len(self.states)):
                raise ControllerError(f"{where}: unknown state")
            if e.src < last:
                raise ControllerError(f"{where}: edges must be grouped by source state in state order")
            last = e.src
            if e.action not in self.actions:
                raise ControllerError(f"{where}: unknown action {e.action!r} (known: {', '.join(self.actions)})")
            if e.rule not in RULES:
                raise ControllerError(f"{where}: unknown rule {e.rule!r} (known: {', '.join(RULES)})")
            try:
                logic.parse(e.guard, self.props)
            except Exception as exc:  # FormulaError: re-raised with the edge named
                raise ControllerError(f"{where}: {exc}") from None

    # --- queries -------------------------------------------------------------------------

    def out(self, q: int) -> list[Edge]:
        """q's outgoing edges in priority order."""
        return [e for e in self.edges if e.src == q]

    def relevant(self, q: int) -> list[str]:
        """R(q): the props in the guards of q's edges, in task order."""
        names = logic.iter_names(e.formula(self.props) for e in self.out(q))
        return [p for p in self.props if p in names]

    def uncovered(self, q: int) -> list[dict[str, bool]]:
        """Valuations of R(q) under which no guard of q holds (q would block)."""
        rel = self.relevant(q)
        forms = [e.formula(self.props) for e in self.out(q)]
        return [v for v in logic.valuations(rel) if not any(logic.evaluate(f, v) for f in forms)]

    # --- serialisation -------------------------------------------------------------------

    def to_json(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "task": self.task,
            "props": list(self.props),
            "actions": list(self.actions),
            "action_ids": list(self.action_ids),
            "initial": self.initial,
            "states": [{"id": s.id, "name": s.name, "step": s.step, "text": s.text} for s in self.states],
            "edges": [{"from": e.src, "to": e.dst, "guard": e.guard, "action": e.action, "rule": e.rule,
                       **({"note": e.note} if e.note else {})} for e in self.edges],
        }

    def dumps(self) -> str:
        """Canonical JSON text (sorted nowhere, indented, newline at the end): stable bytes."""
        return json.dumps(self.to_json(), indent=2, ensure_ascii=False) + "\n"

    def digest(self) -> str:
        """SHA-256 of the canonical JSON: the IR hash that generated code cites."""
        return hashlib.sha256(self.dumps().encode("utf-8")).hexdigest()

    @staticmethod
    def from_json(d: Any, where: str = "controller") -> "Controller":
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            got = d.get("format") if isinstance(d, dict) else type(d).__name__
            raise ControllerError(f"{where}: format must be {FORMAT!r}, got {got!r}")
        try:
            states = tuple(State(int(s["id"]), str(s["name"]), None if s.get("step") is None else int(s["step"]),
                                 str(s.get("text", ""))) for s in d["states"])
            edges = tuple(Edge(int(e["from"]), int(e["to"]), str(e["guard"]), str(e["action"]), str(e["rule"]),
                               str(e.get("note", ""))) for e in d["edges"])
            return Controller(str(d["task"]), tuple(d["props"]), tuple(d["actions"]), int(d["initial"]),
                              states, edges, tuple(int(i) for i in d.get("action_ids", ())))
        except (KeyError, TypeError, ValueError) as exc:
            raise ControllerError(f"{where}: malformed controller: {exc!r}") from None

    @staticmethod
    def load(path: str | Path) -> "Controller":
        p = Path(path)
        try:
            data = json.loads(read_text(p, ControllerError))
        except json.JSONDecodeError as exc:
            raise ControllerError(f"{p}: cannot read controller: {exc}") from None
        return Controller.from_json(data, str(p))

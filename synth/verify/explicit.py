"""The independent second checker: explicit-state breadth-first reachability over M ⊗ C̄, in
plain Python, for safety specs `G ψ` (ψ a condition on one letter), for dead ends, for the
runs that halt at a dead end against `F ψ` / `G F ψ` (`halted`), and, by strongly connected
components, for `F ψ` / `G F ψ` on the fair infinite runs (`liveness`).

It reads the same `System` and `Controller` as the Promela generator but shares no code with it
or with Spin: the differential test (tests/test_verify_differential.py) compares the two on
random controllers and models. Breadth-first order makes the first violation found a shortest
one, as Spin's -DBFS does.
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections import deque
from dataclasses import dataclass
from typing import Callable, Iterator

from verifsa.core.errors import CheckerError
from verifsa.core.task import NOOP
from verifsa.core.wire import letter
from .. import logic
from . import ltl
from .product import Counterexample, Product, Step

State = tuple[int, ...]
Past = tuple[tuple[State, tuple[int, ...]], ...]   # (model state, free picks) of the steps before, latest first
Node = tuple[State, int, Past]     # (model state, controller state, the last `latency` steps) before a step


@dataclass
class Outcome:
    holds: bool
    states: int                              # distinct (model, controller) states reached
    seconds: float
    counterexample: Counterexample | None


@dataclass(frozen=True)
class _Move:
    free: tuple[int, ...]
    obs: tuple[tuple[str, int], ...]
    kind: str
    edge: int | None
    first: bool
    action: str
    q_to: int


def _moves(p: Product, s: State, q: int, past: Past = ()) -> Iterator[_Move]:
    """Every way one step can go from (s, q), before M moves; past: the steps before (latency
    mode: under A1 an observation is the truth now or in one of them, or U). Under the weakened
    A1 (p.critical) only the critical pairs (q, x) are held to A1."""
    c = p.controller
    rel = p.relevant(q)
    guards = p.guards(q)
    edges = c.out(q)
    earlier = [_truth(p, s0, f0) for s0, f0 in past]
    for free in itertools.product((0, 1), repeat=len(p.tracked)):
        truth = _truth(p, s, free)
        options: list[tuple[int, ...]] = []
        for x in rel:
            if p.assumes(q, x) and x in truth:
                options.append(tuple(sorted({1 if t[x] else 0 for t in [truth, *earlier]})) + (2,))
            else:
                options.append((0, 1, 2))
        for obs in itertools.product(*options):
            o = tuple(zip(rel, obs))
            if any(v == 2 for v in obs):
                yield _Move(free, o, "UNC", None, True, "noop", q)
                continue
            val = {x: v == 1 for x, v in o}
            enabled = [i for i, g in enumerate(guards) if logic.evaluate(g, val)]
            if not enabled:
                yield _Move(free, o, "blocked", None, True, "noop", q)
            for i in enabled:
                yield _Move(free, o, "take", i, i == enabled[0], edges[i].action, edges[i].dst)


def _truth(p: Product, s: State, free: tuple[int, ...]) -> dict[str, bool]:
    """The model's label of s with the tracked free props' picks."""
    t = p.system.label(s)
    t.update(zip(p.tracked, (bool(v) for v in free)))
    return t


def _next_past(p: Product, s: State, m: _Move, past: Past) -> Past:
    """The steps an observation after this one may see (the fresh look: none after an action)."""
    if p.fresh_look and m.action != NOOP:
        return ()
    return (((s, m.free),) + past)[:p.latency]


def _letter(p: Product, s: tuple[int, ...], m: _Move) -> Callable[[str], bool]:
    lab = p.system.label(s)
    lab.update(zip(p.tracked, (bool(v) for v in m.free)))
    actions = set(p.controller.actions)

    def value(name: str) -> bool:
        if name in actions:
            return name == m.action
        return lab[name]
    return value


def search(p: Product, invariant: ltl.Ltl | None, *, dead_ends: bool = False, waits: bool = False,
           max_states: int = 5_000_000) -> Outcome:
    """Breadth-first search for a step whose letter breaks `invariant` (ψ of G ψ), with
    dead_ends for a step whose action M cannot take, with waits for a step that waits (noop)
    where M has no noop transition. Holds when none is reachable."""
    bad = None if invariant is None else (lambda letter: not ltl.holds(invariant, letter))
    end: Callable[[Callable[[str], bool]], bool] | None = None
    if dead_ends:
        end = lambda letter: True  # noqa: E731
    elif waits:
        end = lambda letter: letter(NOOP)  # noqa: E731
    return _bfs(p, bad_step=bad, stop=None, bad_end=end, max_states=max_states)


def halted(p: Product, goal: ltl.Ltl, *, recurrent: bool, max_states: int = 200_000) -> Outcome:
    """Breadth-first search for a run that stops at a dead end and, halted for ever, breaks
    F goal (recurrent=False: no step before the halt satisfies goal, nor the halted letter) or
    G F goal (recurrent=True: the halted letter does not satisfy goal). The halted letter is
    the dead end's model state and free picks with no action (noop), and not certain
    (docs/verification.md, "Dead ends"). Holds when no such run exists; the counterexample is
    a shortest path to the dead end."""
    def at_goal(letter: Callable[[str], bool]) -> bool:
        return ltl.holds(goal, lambda n: False if n == "__certain" else letter(n))
    return _bfs(p, bad_step=None, stop=None if recurrent else at_goal,
                bad_end=lambda letter: not at_goal(letter), halted_letter=True, max_states=max_states)


def _bfs(p: Product, *, bad_step: Callable[[Callable[[str], bool]], bool] | None,
         stop: Callable[[Callable[[str], bool]], bool] | None,
         bad_end: Callable[[Callable[[str], bool]], bool] | None, halted_letter: bool = False,
         max_states: int) -> Outcome:
    """The breadth-first search behind search and halted, over the steps from the initial
    states: a step whose letter is `bad_step` is a violation; a step whose letter is `stop` is
    not followed further; a step whose action M cannot take is a violation when `bad_end`
    holds of its letter (with halted_letter: of the halted letter after it)."""
    t0 = time.perf_counter()
    c = p.controller
    parent: dict[Node, tuple[Node, _Move] | None] = {}
    queue: deque[Node] = deque()
    for s in p.system.initial_states():
        n: Node = (s, c.initial, ())
        if n not in parent:
            parent[n] = None
            queue.append(n)
    while queue:
        node = queue.popleft()
        s, q, past = node
        for m in _moves(p, s, q, past):
            letter = _letter(p, s, m)
            if bad_step is not None and bad_step(letter):
                return Outcome(False, len(parent), time.perf_counter() - t0, _trace(p, parent, node, m, False))
            if stop is not None and stop(letter):
                continue
            succ = p.system.successors(s, m.action)
            if halted_letter and p.faults and m.action != NOOP and bad_end is not None:
                # FAULT (arm FAILED or no DONE in time): halted before the move or after it
                for s_end in [s] + succ:
                    if bad_end(_letter(p, s_end, dataclasses.replace(m, action=NOOP))):
                        return Outcome(False, len(parent), time.perf_counter() - t0,
                                       _trace(p, parent, node, m, True, fault=s_end))
            if not succ:
                end = _letter(p, s, dataclasses.replace(m, action=NOOP)) if halted_letter else letter
                if bad_end is not None and bad_end(end):
                    return Outcome(False, len(parent), time.perf_counter() - t0, _trace(p, parent, node, m, True))
                continue
            for s2 in succ:
                n2 = (s2, m.q_to, _next_past(p, s, m, past))
                if n2 not in parent:
                    parent[n2] = (node, m)
                    queue.append(n2)
                    if len(parent) > max_states:
                        raise CheckerError(f"explicit checker: more than {max_states} product states; use Spin")
    return Outcome(True, len(parent), time.perf_counter() - t0, None)


def _trace(p: Product, parent: dict[Node, tuple[Node, _Move] | None], last: Node, m: _Move,
           dead: bool, fault: State | None = None) -> Counterexample:
    rows: list[tuple[Node, _Move]] = [(last, m)]
    n = last
    while True:
        prev = parent[n]
        if prev is None:
            break
        n, mv = prev
        rows.append((n, mv))
    rows.reverse()
    c = p.controller
    steps = []
    for i, ((s, q, _), mv) in enumerate(rows):
        label = _truth(p, s, mv.free)
        note = ""
        if fault is not None and i == len(rows) - 1:
            from .spin import fault_note
            note = fault_note(mv.action, p.system.describe(s), p.system.describe(fault))
        elif dead and i == len(rows) - 1:
            note = f"the model has no transition for {mv.action} in {p.system.describe(s)}"
        steps.append(Step(i + 1, p.system.describe(s), label, {x: letter(v) for x, v in mv.obs},
                          c.states[q].name, c.states[mv.q_to].name, mv.kind, mv.action, mv.edge,
                          mv.first, False, note))
    return Counterexample(steps, dead_end=dead)


# --- liveness, for the differential test of Spin's ltl runs ---------------------------------

def liveness(p: Product, goal: ltl.Ltl, fair: list[ltl.Ltl], *, recurrent: bool,
             max_states: int = 200_000) -> Outcome:
    """Whether every fair infinite run satisfies F goal (recurrent=False) or G F goal
    (recurrent=True); goal and each fairness condition are conditions on one step's letter, and
    a run is fair when every condition holds infinitely often. The atom `__certain` means the
    step was not UNC. Runs that reach a dead end are finite and do not count here (as in
    Spin's ltl runs); `halted` judges them. A violation is a reachable strongly connected set of non-goal steps that contains a
    step satisfying each fairness condition (for F goal, reached through non-goal steps only)."""
    t0 = time.perf_counter()
    c = p.controller
    edges: dict[Node, list[tuple[Node, bool, list[bool]]]] = {}
    init = []
    seen: set[Node] = set()
    for s in p.system.initial_states():
        n0: Node = (s, c.initial, ())
        if n0 not in seen:
            seen.add(n0)
            init.append(n0)
    todo = list(init)
    while todo:
        node = todo.pop()
        s, q, past = node
        out: list[tuple[Node, bool, list[bool]]] = []
        for m in _moves(p, s, q, past):
            base = _letter(p, s, m)
            unc = m.kind == "UNC"

            def letter(name: str, base: Callable[[str], bool] = base, unc: bool = unc) -> bool:
                return (not unc) if name == "__certain" else base(name)
            g = ltl.holds(goal, letter)
            fs = [ltl.holds(f, letter) for f in fair]
            for s2 in p.system.successors(s, m.action):
                n2 = (s2, m.q_to, _next_past(p, s, m, past))
                out.append((n2, g, fs))
                if n2 not in seen:
                    seen.add(n2)
                    todo.append(n2)
                    if len(seen) > max_states:
                        raise CheckerError(f"explicit checker: more than {max_states} product states")
        edges[node] = out
    # F goal: only nodes reachable through non-goal steps matter
    if not recurrent:
        reach: set[Node] = set(init)
        stack = list(init)
        while stack:
            n = stack.pop()
            for n2, g, _ in edges[n]:
                if not g and n2 not in reach:
                    reach.add(n2)
                    stack.append(n2)
    else:
        reach = seen
    sub = {n: [(n2, fs) for n2, g, fs in edges[n] if not g and n2 in reach] for n in reach}
    comp = _sccs(sub)
    violated = False
    need = len(fair)
    got: dict[int, set[int]] = {}
    for n, outs in sub.items():
        for n2, fs in outs:
            if comp[n] == comp[n2]:
                got.setdefault(comp[n], set()).update(i for i, v in enumerate(fs) if v)
                if need == 0:
                    got[comp[n]].add(-1)
    for k, sat in got.items():
        if need == 0 or len(sat) == need:
            violated = True
            break
    return Outcome(not violated, len(seen), time.perf_counter() - t0, None)


def _sccs(graph: dict[Node, list[tuple[Node, list[bool]]]]) -> dict[Node, int]:
    """Tarjan's strongly connected components, iteratively: node -> component number."""
    index: dict[Node, int] = {}
    low: dict[Node, int] = {}
    on: set[Node] = set()
    stack: list[Node] = []
    comp: dict[Node, int] = {}
    counter = 0
    for root in graph:
        if root in index:
            continue
        work: list[tuple[Node, int]] = [(root, 0)]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            n, i = work[-1]
            succ = graph[n]
            if i < len(succ):
                work[-1] = (n, i + 1)
                m = succ[i][0]
                if m not in index:
                    index[m] = low[m] = counter
                    counter += 1
                    stack.append(m)
                    on.add(m)
                    work.append((m, 0))
                elif m in on:
                    low[n] = min(low[n], index[m])
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[n])
            if low[n] == index[n]:
                while True:
                    m = stack.pop()
                    on.discard(m)
                    comp[m] = index[n]
                    if m == n:
                        break
    return comp

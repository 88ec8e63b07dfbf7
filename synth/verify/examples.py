"""Controllers and models for tests and benchmarks: the paper's two controllers as the synthesis
front end produces them (guards in logic.simplify's canonical form, task prop order; the one copy
of them, which the runtime tests use too), tasks/parcel_sort's, and seeded
random controllers, models and safety specs for the differential test and bench/bench_verify.py.
"""

from __future__ import annotations

import random
from typing import Sequence

from .. import logic
from ..fsa import Controller, Edge, State
from .model import TRUE_DNF, Command, Dnf, System


def _c(task: str, props: Sequence[str], actions: Sequence[str], n: int,
       edges: list[tuple[int, int, str, str]]) -> Controller:
    states = tuple(State(i, f"q{i + 1}", i + 1 if i < n - 1 else None, "") for i in range(n))
    return Controller(task, tuple(props), tuple(actions), 0, states,
                      tuple(Edge(s, d, g, a, "VP") for s, d, g, a in edges))


CROSS_PROPS = ("at_pedestrian_crossing", "traffic_light_is_green", "at_other_side")
CROSS_ACTIONS = ("noop", "approach_pedestrian_crossing", "cross_road")
ARM_PROPS = ("block_on_table", "block_targeted", "block_red", "block_yellow")
ARM_ACTIONS = ("noop", "target_one_block", "classify_color", "place_block", "leave_block")


def cross_road() -> Controller:
    """The paper's crossing-road controller, figure `fig: cross` (top; the UNC loops are
    implicit), with its steps' text and the grammar rule of each edge."""
    s = (State(0, "q1", 1, "Approach the pedestrian crossing."),
         State(1, "q2", 2, "Wait for the traffic light to turn green."),
         State(2, "q3", 3, "Cross the road."),
         State(3, "q4", None, "(all steps done)"))
    e = (Edge(0, 1, "!at_pedestrian_crossing", "approach_pedestrian_crossing", "VP"),
         Edge(0, 0, "at_pedestrian_crossing", "noop", "VP"),
         Edge(1, 2, "traffic_light_is_green", "noop", "wait"),
         Edge(1, 1, "!traffic_light_is_green", "noop", "wait"),
         Edge(2, 3, "at_pedestrian_crossing & traffic_light_is_green", "cross_road", "VP"),
         Edge(2, 2, "!at_pedestrian_crossing | !traffic_light_is_green", "noop", "VP"),
         Edge(3, 3, "true", "noop", "end"))
    return Controller("cross_road", CROSS_PROPS, CROSS_ACTIONS, 0, s, e)


def red_blocks() -> Controller:
    """The paper's robot-arm controller, figure `fig: arm` (the UNC loops are implicit), with
    its steps' text and the grammar rule of each edge."""
    s = (State(0, "q1", 1, "Target one block on the table."),
         State(1, "q2", 2, "Classify the color of the targeted block."),
         State(2, "q3", 3, "If the block is red, place it from the table to an off-table location (B). "
                           "If the block is yellow, leave it on the table."),
         State(3, "q4", 4, "Go to step 1."))
    e = (Edge(0, 1, "block_on_table", "target_one_block", "VP"),
         Edge(0, 0, "!block_on_table", "noop", "VP"),
         Edge(1, 2, "block_targeted", "classify_color", "VP"),
         Edge(1, 1, "!block_targeted", "noop", "VP"),
         Edge(2, 3, "block_targeted & block_red", "place_block", "if"),
         Edge(2, 3, "block_targeted & block_yellow", "leave_block", "if"),
         Edge(2, 2, "(!block_targeted | !block_red) & (!block_targeted | !block_yellow)", "noop", "if"),
         Edge(3, 0, "true", "noop", "goto"))
    return Controller("red_blocks", ARM_PROPS, ARM_ACTIONS, 0, s, e)


PARCEL_PROPS = ("parcel_at_scanner", "parcel_scanned", "label_readable", "parcel_sealed")
PARCEL_ACTIONS = ("noop", "scan_parcel", "reject_parcel", "push_parcel", "run_belt")


def parcel_sort() -> Controller:
    """tasks/parcel_sort's controller as the synthesis front end builds it from its transcript."""
    return _c("parcel_sort", PARCEL_PROPS, PARCEL_ACTIONS, 4, [
        (0, 1, "parcel_at_scanner", "scan_parcel"),
        (0, 0, "!parcel_at_scanner", "noop"),
        (1, 2, "parcel_scanned & (!label_readable | !parcel_sealed)", "reject_parcel"),
        (1, 2, "parcel_scanned & label_readable & parcel_sealed", "push_parcel"),
        (1, 1, "(!parcel_scanned | !label_readable | !parcel_sealed) & "
               "(!parcel_scanned | label_readable & parcel_sealed)", "noop"),
        (2, 3, "!parcel_at_scanner", "noop"),
        (2, 2, "parcel_at_scanner", "run_belt"),
        (3, 0, "true", "noop")])


# --- random instances ------------------------------------------------------------------------

def _literal(rng: random.Random, names: Sequence[str]) -> logic.Formula:
    v = logic.Var(rng.choice(list(names)))
    return v if rng.random() < 0.5 else logic.Not(v)


def random_guard(rng: random.Random, names: Sequence[str], order: Sequence[str]) -> str:
    """A random guard over names, in canonical text; never a constant."""
    for _ in range(20):
        cubes = [logic.conj(*(_literal(rng, names) for _ in range(rng.randint(1, 2))))
                 for _ in range(rng.randint(1, 2))]
        f = logic.simplify(logic.disj(*cubes), order)
        if not isinstance(f, logic.Const):
            return logic.to_str(f)
    return names[0]


def random_controller(rng: random.Random, props: Sequence[str], actions: Sequence[str], n: int,
                      max_rel: int = 3, max_edges: int = 3, task: str = "random") -> Controller:
    edges: list[tuple[int, int, str, str]] = []
    for q in range(n):
        rel = rng.sample(list(props), rng.randint(0, min(max_rel, len(props))))
        for _ in range(rng.randint(0, max_edges) if rel else rng.randint(0, 1)):
            g = random_guard(rng, rel, props) if rel else "true"
            edges.append((q, rng.randrange(n), g, rng.choice(list(actions))))
    return _c(task, props, actions, n, edges)


def random_explicit(rng: random.Random, props: Sequence[str], actions: Sequence[str], n: int,
                    p_dead: float = 0.1, max_succ: int = 2) -> System:
    """An explicit model: n states with random labels over props, each action leading to
    1..max_succ random states, or nowhere with probability p_dead."""
    vals = [tuple(rng.randint(0, 1) for _ in props) for _ in range(n)]
    labels = tuple((x, tuple(((0, s),) for s in range(n) if vals[s][i])) for i, x in enumerate(props))
    commands = []
    for s in range(n):
        for a in actions:
            if rng.random() < p_dead:
                continue
            succ = tuple(sorted(set(rng.randrange(n) for _ in range(rng.randint(1, max_succ)))))
            commands.append(Command(((0, s),), a, ((0, succ),)))
    initial: Dnf = TRUE_DNF if rng.random() < 0.5 else tuple(((0, s),) for s in rng.sample(range(n), rng.randint(1, n)))
    return System("random", "explicit", ("state",), (n,), labels, initial, tuple(commands), TRUE_DNF,
                  tuple(f"s{i}" for i in range(n)))


def random_factored(rng: random.Random, props: Sequence[str], actions: Sequence[str],
                    n_free: int = 1, invariant: bool = True) -> System:
    """A factored model over props: each action sets, clears or frees a few vars under a
    random precondition cube; n_free vars move freely; maybe an invariant."""
    k = len(props)
    commands = []
    free = rng.sample(range(k), min(n_free, k))
    for a in actions:
        for _ in range(rng.randint(1, 2)):
            guard = tuple(sorted({i: rng.randint(0, 1) for i in rng.sample(range(k), rng.randint(0, min(2, k)))}.items()))
            ch: dict[int, tuple[int, ...]] = {i: (0, 1) for i in free}
            for i in rng.sample(range(k), rng.randint(0, min(2, k))):
                ch[i] = rng.choice(((0,), (1,), (0, 1)))
            commands.append(Command(guard, a, tuple(sorted(ch.items()))))
    inv: Dnf = TRUE_DNF
    if invariant and k >= 2 and rng.random() < 0.5:
        i, j = rng.sample(range(k), 2)
        inv = (((i, 0),), ((j, 0),))          # !(x_i & x_j)
    labels = tuple((x, (((i, 1),),)) for i, x in enumerate(props))
    return System("random", "factored", tuple(props), tuple(2 for _ in props), labels, TRUE_DNF,
                  tuple(commands), inv)


def random_safety(rng: random.Random, props: Sequence[str], actions: Sequence[str]) -> str:
    """A random spec G ψ relating an action to the props."""
    a = rng.choice([x for x in actions if x != "noop"] or list(actions))
    lit = logic.to_str(_literal(rng, props))
    shape = rng.randrange(3)
    if shape == 0:
        return f"G !({a} & {lit})"
    if shape == 1:
        return f"G ({a} -> {lit})"
    other = logic.to_str(_literal(rng, props))
    return f"G ({lit} | {other} | !{a})"


def random_system(rng: random.Random) -> tuple[list[str], list[str], System, Controller]:
    """A small random task for the differential tests: 2-3 props (one unlabelled, free, now and
    then), noop and 1-2 actions, an explicit model with some dead ends or a factored one, and a
    random controller over them."""
    props = [f"p{i}" for i in range(rng.randint(2, 3))]
    actions = ["noop"] + [f"act{i}" for i in range(rng.randint(1, 2))]
    labelled = props if rng.random() < 0.6 else props[:-1]
    if rng.random() < 0.6:
        m = random_explicit(rng, labelled, actions, rng.randint(2, 5), p_dead=rng.choice((0.0, 0.1)))
    else:
        m = random_factored(rng, labelled, actions, n_free=rng.randint(0, 1))
    return props, actions, m, random_controller(rng, props, actions, rng.randint(1, 4))

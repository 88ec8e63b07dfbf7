"""Environment models (`model.yaml`, format "verifsa.model/1") and the checker input they compile to.

Two forms, both compiled to one `System` (guarded commands over small integer variables), which is
what the Promela generator and the explicit-state checker read:

- `kind: explicit`, the paper's form: named states, each labelled with a full valuation of the
  model's props, and transitions `{from, to, on}` where `on` is a formula over the actions
  (exactly one action, possibly noop, is true in a step). Compiles to one variable `state`.
- `kind: factored`, for models too big to draw: state variables (props), the effect of each action
  as cases `{pre, set, clear, free, post}`, the variables the environment may change at any step
  (`free`), and `invariants`. Compiles to one 0/1 variable per state variable.

Semantics of a factored step on action a from state s: every case of a whose `pre` holds in s
gives successors s' that agree with s except that `set` vars are 1, `clear` vars 0, and the case's
and the model's `free` vars take any value; s' must satisfy the case's `post` and every invariant.
An action the model does not list changes nothing (only the model's `free` vars move). An action
with no successor in s is impossible there (a dead end, section "Dead ends" of
docs/verification.md). Props of the task that the model does not label are free inputs; the
product, not the model, chooses them. Initial states: all (that satisfy the invariants) unless
`initial` says otherwise.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Sequence

from verifsa.core import keys

from verifsa.core.errors import FormulaError, ModelError
from verifsa.core.names import NAME_RE
from verifsa.core.task import NOOP
from verifsa.core.yamlio import LineDict, SourceFile, check_keys, line_of
from .. import logic

FORMAT = "verifsa.model/1"

Cube = tuple[tuple[int, int], ...]      # conjunction of (variable index, value)
Dnf = tuple[Cube, ...]                  # disjunction of cubes; () is false, ((),) is true
TRUE_DNF: Dnf = ((),)


@dataclass(frozen=True)
class Command:
    """In a state matching `guard`, action `action` leads to every combination of `choices`
    (the other variables keep their values) that satisfies `post`."""

    guard: Cube
    action: str
    choices: tuple[tuple[int, tuple[int, ...]], ...]   # (variable, possible next values)
    post: Dnf = TRUE_DNF
    where: str = ""                                    # model file line it came from


@dataclass(frozen=True)
class System:
    """The checker input: state variables, labels, initial states, commands, invariant."""

    name: str
    kind: str                                   # "explicit" or "factored"
    var_names: tuple[str, ...]
    var_sizes: tuple[int, ...]
    labels: tuple[tuple[str, Dnf], ...]         # labelled prop -> where it is true
    initial: Dnf                                # vars a cube leaves out take any value
    commands: tuple[Command, ...]
    invariant: Dnf = TRUE_DNF
    state_names: tuple[str, ...] = ()           # explicit: name of each value of `state`

    @property
    def props(self) -> tuple[str, ...]:
        return tuple(p for p, _ in self.labels)

    def label_dnf(self, prop: str) -> Dnf:
        for p, d in self.labels:
            if p == prop:
                return d
        raise KeyError(prop)

    # --- the meaning, used by the explicit checker and by tests ------------------------------

    def label(self, s: tuple[int, ...]) -> dict[str, bool]:
        return {p: dnf_holds(d, s) for p, d in self.labels}

    def initial_states(self) -> Iterator[tuple[int, ...]]:
        seen: set[tuple[int, ...]] = set()
        for cube in self.initial:
            fixed = dict(cube)
            ranges = [(fixed[i],) if i in fixed else tuple(range(n)) for i, n in enumerate(self.var_sizes)]
            for s in itertools.product(*ranges):
                if s not in seen and dnf_holds(self.invariant, s):
                    seen.add(s)
                    yield s

    def successors(self, s: tuple[int, ...], action: str) -> list[tuple[int, ...]]:
        """The states M may move to from s on action; [] means the action is impossible in s
        (a dead end: no command applies, or post/invariants rule every successor out)."""
        out: list[tuple[int, ...]] = []
        for c in self.commands:
            if c.action != action or not cube_holds(c.guard, s):
                continue
            base = list(s)
            idx = [v for v, _ in c.choices]
            for vals in itertools.product(*(vs for _, vs in c.choices)):
                for v, x in zip(idx, vals):
                    base[v] = x
                t = tuple(base)
                if dnf_holds(c.post, t) and dnf_holds(self.invariant, t) and t not in out:
                    out.append(t)
        return out

    def describe(self, s: tuple[int, ...]) -> str:
        """A state as a person reads it: its name (explicit) or its true vars (factored)."""
        if self.kind == "explicit":
            return self.state_names[s[0]]
        on = [n for n, v in zip(self.var_names, s) if v]
        return "{" + ", ".join(on) + "}"


def cube_holds(c: Cube, s: Sequence[int]) -> bool:
    return all(s[i] == v for i, v in c)


def dnf_holds(d: Dnf, s: Sequence[int]) -> bool:
    return any(cube_holds(c, s) for c in d)


# --- loading ---------------------------------------------------------------------------------

def load_model(path: str | Path, task_props: Sequence[str], actions: Sequence[str]) -> System:
    """Load model.yaml for a task with these props and actions (noop first). Errors quote the
    file and line."""
    src = SourceFile(Path(path), ModelError)
    d = src.data
    if not isinstance(d, LineDict):
        raise src.fail(1, "a model file must be a mapping")
    kind = d.get("kind")
    # the keys of its kind, or of any kind while the kind itself is wrong (a typo of `kind:`)
    check_keys(src, d, keys.MODEL[kind] if isinstance(kind, str) and kind in keys.MODEL else
               {k: v for schema in keys.MODEL.values() for k, v in schema.items()})
    if d.get("format") != FORMAT:
        raise src.fail(line_of(d, "format"), f"format must be {FORMAT!r}, got {d.get('format')!r}")
    if kind == "explicit":
        return _explicit(src, d, list(task_props), list(actions))
    if kind == "factored":
        return _factored(src, d, list(task_props), list(actions))
    raise src.fail(line_of(d, "kind"), f"kind must be explicit or factored, got {kind!r}")


def _names(src: SourceFile, d: LineDict, key: str, known: Sequence[str], what: str,
           required: bool = True) -> list[str]:
    v = d.get(key)
    if v is None and not required:
        return []
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise src.fail(line_of(d, key), f"{key!r} must be a list of {what} names, got {v!r}")
    for i, x in enumerate(v):
        if x not in known:
            raise src.fail(line_of(v, i) if hasattr(v, "lines") else line_of(d, key),
                           f"{x!r} is not a {what} of the task (known: {', '.join(known)})")
    if len(set(v)) != len(v):
        raise src.fail(line_of(d, key), f"{key!r} names a {what} twice")
    return list(v)


def _formula(src: SourceFile, line: int | None, text: Any, names: Sequence[str], what: str) -> logic.Formula:
    if isinstance(text, bool):
        return logic.TRUE if text else logic.FALSE
    if not isinstance(text, str):
        raise src.fail(line, f"{what} must be a formula string, got {text!r}")
    try:
        return logic.parse(text, names)
    except FormulaError as e:
        raise src.fail(line, f"{what}: {e}") from None


def _dnf(f: logic.Formula, order: Sequence[str]) -> Dnf:
    out: list[Cube] = []
    for care, value in logic.cubes(f, order):
        out.append(tuple((i, (value >> i) & 1) for i in range(len(order)) if care >> i & 1))
    return tuple(out)


def _actions_of(src: SourceFile, line: int | None, text: Any, actions: Sequence[str]) -> list[str]:
    """The actions under which a transition formula over actions holds (one action true)."""
    f = _formula(src, line, text, actions, "transition label")
    return [a for a in actions if logic.evaluate(f, {b: b == a for b in actions})]


def _explicit(src: SourceFile, d: LineDict, task_props: list[str], actions: list[str]) -> System:
    props = _names(src, d, "props", task_props, "prop")
    states = d.get("states")
    if not isinstance(states, LineDict) or not states:
        raise src.fail(line_of(d, "states"), "'states' must be a mapping from state name to label")
    names = list(states.keys())
    if len(names) > 32767:
        raise src.fail(line_of(d, "states"), f"at most 32767 states fit a Promela short, got {len(names)}")
    vals: list[dict[str, bool]] = []
    for n in names:
        if not isinstance(n, str) or not NAME_RE.fullmatch(n):
            raise src.fail(states.lines[n], f"state name {n!r} is not an identifier")
        f = _formula(src, states.lines[n], states[n], props, f"label of state {n!r}")
        sat = [v for v in logic.valuations(props) if logic.evaluate(f, v)]
        if len(sat) != 1:
            raise src.fail(states.lines[n], f"label of state {n!r} must fix every prop of the model "
                           f"({', '.join(props)}); {len(sat)} valuations satisfy it")
        vals.append(sat[0])
    index = {n: i for i, n in enumerate(names)}
    labels = tuple((p, tuple(((0, i),) for i, v in enumerate(vals) if v[p])) for p in props)

    init = d.get("initial", "all")
    if init == "all":
        initial: Dnf = TRUE_DNF
    elif isinstance(init, list) and init:
        for k, n in enumerate(init):
            if not isinstance(n, str) or n not in index:
                raise src.fail(line_of(init, k), f"initial state {n!r} is not a state (known: {', '.join(names)})")
        initial = tuple(((0, index[n]),) for n in init)
    else:
        raise src.fail(line_of(d, "initial"), f"'initial' must be all or a list of state names, got {init!r}")

    trans = d.get("transitions")
    if not isinstance(trans, list):
        raise src.fail(line_of(d, "transitions"), "'transitions' must be a list of {from, to, on}")
    succ: dict[tuple[int, str], list[int]] = {}
    where: dict[tuple[int, str], str] = {}
    for k, t in enumerate(trans):
        ln = line_of(trans, k)
        if not isinstance(t, dict) or set(t) - {"from", "to", "on"} or not {"from", "to"} <= set(t):
            raise src.fail(ln, f"a transition is {{from, to, on}}, got {t!r}")
        for end in ("from", "to"):
            if not isinstance(t[end], str) or t[end] not in index:
                raise src.fail(ln, f"{end} state {t[end]!r} is not a state (known: {', '.join(names)})")
        acts = _actions_of(src, ln, t.get("on", NOOP), actions)
        if not acts:
            raise src.fail(ln, f"transition label {t.get('on')!r} holds for no action")
        for a in acts:
            lst = succ.setdefault((index[t["from"]], a), [])
            if index[t["to"]] not in lst:
                lst.append(index[t["to"]])
            where[(index[t["from"]], a)] = f"{src.path}:{ln}"
    commands = tuple(Command(((0, i),), a, ((0, tuple(succ[(i, a)])),), TRUE_DNF, where[(i, a)])
                     for i in range(len(names)) for a in actions if (i, a) in succ)
    return System(src.path.stem, "explicit", ("state",), (len(names),), labels, initial, commands,
                  TRUE_DNF, tuple(names))


def _factored(src: SourceFile, d: LineDict, task_props: list[str], actions: list[str]) -> System:
    props = _names(src, d, "vars", task_props, "prop")
    if not props:
        raise src.fail(line_of(d, "vars"), "a factored model needs at least one state variable")
    free_all = _names(src, d, "free", props, "state variable", required=False)
    inv_list = d.get("invariants", [])
    if not isinstance(inv_list, list):
        raise src.fail(line_of(d, "invariants"), "'invariants' must be a list of formulas")
    inv = logic.conj(*(_formula(src, line_of(inv_list, k), x, props, "invariant") for k, x in enumerate(inv_list)))
    invariant = _dnf(inv, props)
    init = d.get("initial", "all")
    initial = TRUE_DNF if init == "all" else _dnf(_formula(src, line_of(d, "initial"), init, props, "initial"), props)

    acts = d.get("actions", {})
    if not isinstance(acts, LineDict):
        raise src.fail(line_of(d, "actions"), "'actions' must map action names to effects")
    commands: list[Command] = []
    listed = set()
    for a, spec in acts.items():
        ln = acts.lines[a]
        if a not in actions:
            raise src.fail(ln, f"{a!r} is not an action of the task (known: {', '.join(actions)})")
        listed.add(a)
        cases = spec if isinstance(spec, list) else [spec]
        for k, case in enumerate(cases):
            cl = line_of(cases, k) if isinstance(spec, list) else ln
            if case is None:
                case = LineDict()
                case.lines, case.line = {}, cl or 0
            if not isinstance(case, LineDict) or set(case) - {"pre", "set", "clear", "free", "post"}:
                raise src.fail(cl, f"an effect of {a!r} is {{pre, set, clear, free, post}}, got {case!r}")
            pre = _formula(src, line_of(case, "pre"), case.get("pre", True), props, f"pre of {a!r}")
            post = _dnf(_formula(src, line_of(case, "post"), case.get("post", True), props, f"post of {a!r}"), props)
            sets = _names(src, case, "set", props, "state variable", required=False)
            clears = _names(src, case, "clear", props, "state variable", required=False)
            frees = _names(src, case, "free", props, "state variable", required=False)
            both = (set(sets) & set(clears)) | ((set(sets) | set(clears)) & set(frees))
            if both:
                raise src.fail(cl, f"{a!r} both sets/clears/frees {sorted(both)}")
            choices: dict[int, tuple[int, ...]] = {props.index(v): (0, 1) for v in free_all}
            choices.update({props.index(v): (0, 1) for v in frees})
            choices.update({props.index(v): (1,) for v in sets})
            choices.update({props.index(v): (0,) for v in clears})
            ch = tuple(sorted(choices.items()))
            for cube in _dnf(pre, props):
                commands.append(Command(cube, a, ch, post, f"{src.path}:{cl}"))
    stay = tuple((props.index(v), (0, 1)) for v in free_all)
    for a in actions:
        if a not in listed:
            commands.append(Command((), a, stay, TRUE_DNF, f"{src.path}: (not listed: no effect)"))
    labels = tuple((p, (((i, 1),),)) for i, p in enumerate(props))
    return System(src.path.stem, "factored", tuple(props), tuple(2 for _ in props), labels, initial,
                  tuple(commands), invariant)

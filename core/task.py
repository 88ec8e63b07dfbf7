"""Task packages: `<dir>/task.yaml` and the files it names (docs/design.md section 3).

A Task validates itself when loaded: names are identifiers, unique, at most 32 props, action
ids unique and positive (0 is the reserved `noop`), every named file exists, and every key at
every level is one core/keys.py allows. Errors name the file and line and quote it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from .errors import TaskError, is_file
from .names import NAME_RE
from .wire import MAX_PROPS, TIMEOUT_MAX_MS, TIMEOUT_MIN_MS
from . import keys
from .drift import ALPHA_DEFAULT, HORIZON_DEFAULT
from .yamlio import LineDict, LineList, SourceFile, check_keys, line_of

NOOP = "noop"
Backend = Literal["replay", "openai"]
Preconditions = Literal["report", "enforce"]
OnBudget = Literal["halt", "warn"]
N_MAX_DEFAULT = 20          # task.yaml n_max when absent: the budget of N_crit (docs/tasks.md)
ON_BUDGET: tuple[OnBudget, ...] = ("halt", "warn")   # index = the table's on_budget (VF_ON_BUDGET_*)
OnDrift = Literal["halt", "warn"]
ON_DRIFT: tuple[OnDrift, ...] = ("halt", "warn")     # index = the table's on_drift (VF_ON_DRIFT_*)


@dataclass(frozen=True)
class Prop:
    name: str
    query: str                   # what perception is asked to ground ("a red block")
    phrases: tuple[str, ...]     # condition phrases that denote it ("the block is red")


@dataclass(frozen=True)
class Action:
    name: str
    id: int
    phrases: tuple[str, ...]     # verb phrases a model may use for it ("place the block")
    timeout_ms: int = 20000      # the executor's FAULT deadline for this action


@dataclass(frozen=True)
class Spec:
    name: str
    ltl: str
    assume_a1: bool = True       # False: the spec is meant to hold even without Assumption 1
    note: str = ""
    line: int | None = None      # the line of its `ltl:` in task.yaml, for errors


@dataclass(frozen=True)
class GlmConfig:
    backend: Backend
    transcript: Path             # replay: read; openai --record: written
    base_url: str = ""
    model: str = ""
    api_key_env: str = "OPENAI_API_KEY"
    repair: int = 0              # counterexample-guided repair rounds `verifsa gen` may run
    retries: int = 2             # re-asks, with a format reminder, of an unusable answer


@dataclass(frozen=True)
class GrammarConfig:
    """Which edge rules synth/build.py applies (docs/grammar.md, "Guarded acting edges")."""

    guard_preconditions: bool = True   # False: the paper's literal Table 1 (the shipped tasks)


@dataclass(frozen=True)
class PerceptionConfig:
    calibration: Path | None     # calibration.json (perception/ writes it)
    t: float                     # true threshold: score >= t is T
    f: float                     # false threshold: score <= f is F
    backend: str = "color"


@dataclass(frozen=True)
class Task:
    root: Path
    name: str
    description: str
    environment: str
    glm: GlmConfig
    props: tuple[Prop, ...]
    actions: tuple[Action, ...]
    model: Path
    specs: tuple[Spec, ...]
    assumptions: tuple[str, ...]
    perception: PerceptionConfig
    n_max: int
    extra: dict[str, Any] = field(default_factory=dict)  # sections other parts own (sim, run)
    grammar: GrammarConfig = GrammarConfig()
    preconditions: Preconditions = "report"   # enforce: a failing pre:<action> spec fails gen
    assumption_lines: tuple[int | None, ...] = ()        # the line of each assumption, for errors
    on_budget: OnBudget = "halt"  # guarantee.on_budget: what the executor does beyond n_max (docs/run.md)
    on_drift: OnDrift = "halt"    # guarantee.on_drift: what the executor does when the drift monitor fires
    drift_alpha: float = ALPHA_DEFAULT  # guarantee.drift_alpha: the monitor's false-alarm probability (core/drift.py)
    drift_horizon: int = HORIZON_DEFAULT  # guarantee.drift_horizon: observations per signal drift_alpha covers

    @property
    def prop_names(self) -> list[str]:
        return [p.name for p in self.props]

    @property
    def action_names(self) -> list[str]:
        """All action names, noop first, then the task's actions in id order."""
        return [NOOP] + [a.name for a in sorted(self.actions, key=lambda a: a.id)]

    def action(self, name: str) -> Action:
        for a in self.actions:
            if a.name == name:
                return a
        raise TaskError(f"{self.root / 'task.yaml'}: no action named {name!r}")


def _str(src: SourceFile, d: Any, key: str, required: bool = True, default: str = "") -> str:
    if not isinstance(d, dict) or key not in d or d[key] is None:
        if required:
            raise src.fail(line_of(d, key), f"missing {key!r}")
        return default
    v = d[key]
    if not isinstance(v, str) or not v.strip():
        raise src.fail(line_of(d, key), f"{key!r} must be a non-empty string, got {v!r}")
    return v.strip()


def _name(src: SourceFile, d: Any, key: str, what: str) -> str:
    v = _str(src, d, key)
    if not NAME_RE.fullmatch(v) or v in ("true", "false"):
        raise src.fail(line_of(d, key), f"{what} name {v!r} is not an identifier ([A-Za-z_][A-Za-z0-9_]*)")
    return v


def _phrases(src: SourceFile, d: Any) -> tuple[str, ...]:
    v = d.get("phrases", []) if isinstance(d, dict) else []
    if not isinstance(v, list) or not all(isinstance(p, str) and p.strip() for p in v):
        raise src.fail(line_of(d, "phrases"), f"'phrases' must be a list of strings, got {v!r}")
    return tuple(p.strip() for p in v)


def _list(src: SourceFile, d: Any, key: str, required: bool = True) -> LineList:
    v = d.get(key) if isinstance(d, dict) else None
    if v is None and not required:
        empty = LineList()
        empty.lines, empty.line = [], line_of(d, key) or 0
        return empty
    if not isinstance(v, list) or (required and not v):
        raise src.fail(line_of(d, key), f"{key!r} must be a non-empty list")
    assert isinstance(v, LineList)
    return v


def _number(src: SourceFile, d: Any, key: str, default: float | None = None) -> float:
    if not isinstance(d, dict) or key not in d:
        if default is None:
            raise src.fail(line_of(d, key), f"missing {key!r}")
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise src.fail(line_of(d, key), f"{key!r} must be a number, got {v!r}")
    return float(v)


def _timeout(src: SourceFile, item: dict[str, Any]) -> int:
    """An action's `timeout_ms` (default 20000): a whole number of ms in the range every transport
    carries (lcmtypes/arm_cmd_t.lcm TIMEOUT_MIN_MS..TIMEOUT_MAX_MS, 1..65535: CAN's 16 bits)."""
    v = _number(src, item, "timeout_ms", 20000)
    if not (math.isfinite(v) and v == int(v) and TIMEOUT_MIN_MS <= v <= TIMEOUT_MAX_MS):
        raise src.fail(line_of(item, "timeout_ms"), f"timeout_ms must be a whole number of ms in "
                       f"{TIMEOUT_MIN_MS}..{TIMEOUT_MAX_MS} (what CAN carries), got {item.get('timeout_ms')!r}")
    return int(v)


def _count(src: SourceFile, d: Any, key: str, default: int) -> int:
    """A non-negative integer setting (absent: default)."""
    if not isinstance(d, dict) or key not in d:
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise src.fail(line_of(d, key), f"{key!r} must be a non-negative integer, got {v!r}")
    return v


def load_task(path: str | Path) -> Task:
    """Load and validate a task package directory (or its task.yaml)."""
    p = Path(path)
    root = p.parent if p.name == "task.yaml" else p
    if not is_file(root / "task.yaml"):
        raise TaskError(f"{root}: not a task package (no task.yaml in it)")
    src = SourceFile(root / "task.yaml", TaskError)
    d = src.data
    if not isinstance(d, LineDict):
        raise src.fail(1, "task.yaml must be a mapping")
    check_keys(src, d, keys.TASK)

    name = _name(src, d, "name", "task") if "name" in d else root.resolve().name
    description = _str(src, d, "description")
    environment = _str(src, d, "environment", required=False)
    glm = _glm(src, d, root)
    props = _props(src, d)
    actions = _actions(src, d, props)
    model = root / _str(src, d, "model")
    if not is_file(model):
        raise src.fail(line_of(d, "model"), f"model file {model} does not exist")
    specs = _specs(src, d)
    alist = _list(src, d, "assumptions", required=False)
    assumptions = tuple(str(a) for a in alist)
    perception = _perception(src, d, root)
    n_max = d.get("n_max", N_MAX_DEFAULT)
    if isinstance(n_max, bool) or not isinstance(n_max, int) or n_max < 1:
        raise src.fail(line_of(d, "n_max"), f"n_max must be a positive integer, got {n_max!r}")
    grammar, preconditions = _grammar(src, d)
    on_budget = _guarantee(src, d)
    on_drift, drift_alpha, drift_horizon = _drift(src, d)

    read = {"name", "description", "environment", "glm", "props", "actions", "model", "specs",
            "assumptions", "perception", "n_max", "grammar", "preconditions", "guarantee"}
    extra = {k: v for k, v in d.items() if k not in read}   # keys.TASK allows them; their owners read them
    return Task(root, name, description, environment, glm, tuple(props), tuple(actions), model,
                tuple(specs), assumptions, perception, n_max, extra, grammar, preconditions,
                tuple(line_of(alist, i) for i in range(len(alist))), on_budget, on_drift, drift_alpha, drift_horizon)


def _glm(src: SourceFile, d: LineDict, root: Path) -> GlmConfig:
    """`glm:`: which language model answers (replayed or live) and how often it may be re-asked."""
    g = d.get("glm", {})
    if not isinstance(g, dict):
        raise src.fail(line_of(d, "glm"), "'glm' must be a mapping")
    backend = _str(src, g, "backend", required=False, default="replay")
    if backend not in ("replay", "openai"):
        raise src.fail(line_of(g, "backend"), f"glm backend {backend!r} is not one of replay, openai")
    return GlmConfig(
        backend=backend,  # type: ignore[arg-type]
        transcript=root / _str(src, g, "transcript", required=False, default="transcript.jsonl"),
        base_url=_str(src, g, "base_url", required=False),
        model=_str(src, g, "model", required=False),
        api_key_env=_str(src, g, "api_key_env", required=False, default="OPENAI_API_KEY"),
        repair=_count(src, g, "repair", 0),
        retries=_count(src, g, "retries", 2),
    )


def _props(src: SourceFile, d: LineDict) -> list[Prop]:
    """`props:`: unique names, not the reserved noop, at most MAX_PROPS (the executor's mask)."""
    props: list[Prop] = []
    plist = _list(src, d, "props")
    for i, item in enumerate(plist):
        if not isinstance(item, dict):
            raise src.fail(line_of(plist, i), f"each prop must be a mapping, got {item!r}")
        pname = _name(src, item, "name", "prop")
        if pname == NOOP or any(q.name == pname for q in props):
            raise src.fail(line_of(item, "name"), f"prop name {pname!r} is used twice or reserved")
        props.append(Prop(pname, _str(src, item, "query", required=False, default=pname.replace("_", " ")),
                          _phrases(src, item)))
    if len(props) > MAX_PROPS:
        raise src.fail(line_of(d, "props"), f"at most {MAX_PROPS} props fit the executor's mask, got {len(props)}")
    return props


def _actions(src: SourceFile, d: LineDict, props: list[Prop]) -> list[Action]:
    """`actions:`: unique names (no prop's, not noop) and unique ids 1..255, each with its timeout."""
    actions: list[Action] = []
    alist = _list(src, d, "actions")
    for i, item in enumerate(alist):
        if not isinstance(item, dict):
            raise src.fail(line_of(alist, i), f"each action must be a mapping, got {item!r}")
        aname = _name(src, item, "name", "action")
        aid = item.get("id")
        if isinstance(aid, bool) or not isinstance(aid, int) or not 1 <= aid <= 255:
            raise src.fail(line_of(item, "id"), f"action id must be an integer 1..255 (0 is noop), got {aid!r}")
        if aname == NOOP or aname in {p.name for p in props} or any(a.name == aname for a in actions):
            raise src.fail(line_of(item, "name"), f"action name {aname!r} is used twice, reserved, or a prop name")
        if any(a.id == aid for a in actions):
            raise src.fail(line_of(item, "id"), f"action id {aid} is used twice")
        actions.append(Action(aname, aid, _phrases(src, item), _timeout(src, item)))
    return actions


def _specs(src: SourceFile, d: LineDict) -> list[Spec]:
    """`specs:`: named LTL formulas (parsed later, by their line), each with its assume_a1."""
    specs: list[Spec] = []
    slist = _list(src, d, "specs")
    for i, item in enumerate(slist):
        if not isinstance(item, dict):
            raise src.fail(line_of(slist, i), f"each spec must be a mapping, got {item!r}")
        sname = _name(src, item, "name", "spec")
        if any(s.name == sname for s in specs):
            raise src.fail(line_of(item, "name"), f"spec name {sname!r} is used twice")
        a1 = item.get("assume_a1", True)
        if not isinstance(a1, bool):
            raise src.fail(line_of(item, "assume_a1"), f"assume_a1 must be true or false, got {a1!r}")
        specs.append(Spec(sname, _str(src, item, "ltl"), a1, _str(src, item, "note", required=False),
                          line_of(item, "ltl")))
    return specs


def _perception(src: SourceFile, d: LineDict, root: Path) -> PerceptionConfig:
    """`perception:`: calibration file, thresholds (0 <= false < true <= 1) and backend."""
    pc = d.get("perception", {})
    if not isinstance(pc, dict):
        raise src.fail(line_of(d, "perception"), "'perception' must be a mapping")
    cal = _str(src, pc, "calibration", required=False)
    th = pc.get("thresholds", {})
    t = _number(src, th, "true", 0.45)
    f = _number(src, th, "false", 0.2)
    if not 0.0 <= f < t <= 1.0:
        raise src.fail(line_of(pc, "thresholds"), f"thresholds need 0 <= false < true <= 1, got false={f}, true={t}")
    return PerceptionConfig(root / cal if cal else None, t, f,
                            _str(src, pc, "backend", required=False, default="color"))


def _guarantee(src: SourceFile, d: LineDict) -> OnBudget:
    """`guarantee: {on_budget: halt|warn}` (default halt): what the executor does when a decision
    would take N_crit beyond n_max, the budget the printed guarantee was computed for."""
    g = d.get("guarantee", {})
    if g is None or not isinstance(g, dict):
        raise src.fail(line_of(d, "guarantee"), f"'guarantee' must be a mapping, got {g!r}")
    ob = g.get("on_budget", "halt")
    if ob not in ON_BUDGET:
        raise src.fail(line_of(g, "on_budget"), f"on_budget must be halt or warn, got {ob!r}")
    return "warn" if ob == "warn" else "halt"


def _drift(src: SourceFile, d: LineDict) -> tuple[OnDrift, float, int]:
    """`guarantee: {on_drift: halt|warn, drift_alpha: A, drift_horizon: H}` (defaults halt, 0.01,
    1000): the drift monitor (core/drift.py; docs/runtime.md "Drift monitor")."""
    g = d.get("guarantee", {}) or {}
    od = g.get("on_drift", "halt")
    if od not in ON_DRIFT:
        raise src.fail(line_of(g, "on_drift"), f"on_drift must be halt or warn, got {od!r}")
    a = g.get("drift_alpha", ALPHA_DEFAULT)
    if isinstance(a, bool) or not isinstance(a, (int, float)) or not 0.0 < float(a) < 1.0:
        raise src.fail(line_of(g, "drift_alpha"), f"drift_alpha must be a number in (0, 1), got {a!r}")
    hz = g.get("drift_horizon", HORIZON_DEFAULT)
    if isinstance(hz, bool) or not isinstance(hz, int) or not 1 <= hz <= 2**31 - 1:
        raise src.fail(line_of(g, "drift_horizon"), f"drift_horizon must be an integer in 1..{2**31 - 1}, got {hz!r}")
    return ("warn" if od == "warn" else "halt"), float(a), hz


def _grammar(src: SourceFile, d: LineDict) -> tuple[GrammarConfig, Preconditions]:
    """`grammar: {guard_preconditions: BOOL}` (default true) and `preconditions: report|enforce`."""
    gr = d.get("grammar", {})
    if gr is None or not isinstance(gr, dict):
        raise src.fail(line_of(d, "grammar"), f"'grammar' must be a mapping, got {gr!r}")
    guard = gr.get("guard_preconditions", True)
    if not isinstance(guard, bool):
        raise src.fail(line_of(gr, "guard_preconditions"), f"guard_preconditions must be true or false, got {guard!r}")
    pre = d.get("preconditions", "report")
    if pre not in ("report", "enforce"):
        raise src.fail(line_of(d, "preconditions"), f"preconditions must be report or enforce, got {pre!r}")
    return GrammarConfig(guard), pre

"""Code generation: the verified controller as a static C transition table (docs/design.md section 8).

`write_table(task, controller, outdir, verified=...)` writes `vf_table.h` and `vf_table.c` into
outdir (gen/<task>/). The table is what runtime/ (the C executor) steps:

- props are bits of a uint32_t mask, in the task's order; the schema hash is FNV-1a 64 over
  the prop names joined by '\\n' (core/schema.py; the executor recomputes it at start-up);
- a guard is a list of cubes (care mask, value mask), from logic.cubes();
- each state's edges are in priority order, with R(q) (the relevant props) as a mask;
- actions carry their wire id, name and FAULT timeout from the task package;
- p_t and p_f come from the task's calibration.json when there is one;
- the calibration digest (core/schema.py: thresholds t, f and the calibration file's SHA-256)
  names what perception must run with; the executor refuses props that carry another one.

The header records the table's inputs (issue 25, item 5): the SHA-256 of each file of the task
package gen read (task.yaml, the model, the transcript, the calibration; "" for one that was
absent) and of the generator's own sources (GENERATOR_SOURCES); `vf-exec --task-dir DIR` and
`make run` refuse the table when one differs (check_inputs), and runtime/rules.mk remakes it when
one is newer.

Every row carries a comment naming the state, its step text and the grammar rule. A banner
names the generator version and the IR hash; a format guard (`#error Regenerate`) stops the
executor from compiling against a table of another layout. No timestamps, no absolute paths:
regenerating from the same inputs gives the same bytes (and an unchanged file is not
rewritten, so make does not rebuild). A table is marked verified only when the caller says
the verification passed; an unverified one is written only on explicit request and the
executor refuses it unless started with --allow-unverified.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

from verifsa.core.calibration import Calibration, load_calibration
from verifsa.core.drift import DriftParams
from verifsa.core.stats import Counts
from verifsa.core.errors import VerifsaError
from verifsa.core import wire
from verifsa.core.schema import calib_digest, file_sha256, schema_hash
from verifsa.core.task import N_MAX_DEFAULT, NOOP, ON_BUDGET, ON_DRIFT, OnBudget, Task
from . import __version__, logic
from .fsa import Controller

GENERATOR_VERSION = "4"          # bump whenever the generated text changes for the same inputs


class CodegenError(VerifsaError):
    """The controller, task or calibration cannot be turned into a table; the message quotes why."""


RUNTIME = Path(__file__).resolve().parents[1] / "runtime"


def _defines(header: str, names: Sequence[str]) -> dict[str, int]:
    """The integer #defines `names` of runtime/<header>: the executor's own numbers, read rather
    than copied, so that the generator and the executor cannot disagree."""
    path = RUNTIME / header
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise CodegenError(f"{path}: cannot read the executor's limits: {e.strerror}") from None
    found = {m.group(1): int(m.group(2)) for m in re.finditer(r"^#define (\w+)\s+(\d+)\b", text, re.M)}
    missing = [n for n in names if n not in found]
    if missing:
        raise CodegenError(f"{path}: no integer #define for {', '.join(missing)}")
    return {n: found[n] for n in names}


# The table's format and limits are runtime/vf_core.h's; the generator refuses a controller
# beyond them rather than emit a table the executor would reject. MAX_PROPS is the wire's
# (lcmtypes/props_t.lcm), which vf_core.h's VF_MAX_PROPS is too.
_CORE = _defines("vf_core.h", ("VF_TABLE_FORMAT", "VF_MAX_STATES", "VF_MAX_EDGES", "VF_MAX_CUBES", "VF_MAX_ACTIONS"))
TABLE_FORMAT = _CORE["VF_TABLE_FORMAT"]
MAX_PROPS = wire.MAX_PROPS
MAX_STATES = _CORE["VF_MAX_STATES"]
MAX_EDGES = _CORE["VF_MAX_EDGES"]
MAX_CUBES = _CORE["VF_MAX_CUBES"]
MAX_ACTIONS = _CORE["VF_MAX_ACTIONS"]
MAX_NAME = _defines("transport.h", ("VFT_NAME_MAX",))["VFT_NAME_MAX"] - 1   # action names, NUL excluded

HEADER = "vf_table.h"
SOURCE = "vf_table.c"


@dataclass(frozen=True)
class TableCalibration:
    """What the table records of a calibration (verifsa.core.calibration.Calibration is the file): the thresholds, the measured accuracies, and
    the file they come from (its name in the task folder and the SHA-256 of its bytes; both ""
    for a calibration given by hand)."""

    t: float
    f: float
    p_t: float
    p_f: float
    sha256: str = ""
    file: str = ""
    per_prop: tuple[tuple[str, float], ...] = ()   # min(p_t, p_f) per prop (guarantee.prop_rates); (): none
    counts: tuple[tuple[str, Counts], ...] = ()    # the file's per-prop counts (the drift monitor's r0); (): none
    confidence: float = 0.95                       # the file's confidence (of the drift monitor's bounds)

    def __post_init__(self) -> None:
        for k, v in [("t", self.t), ("f", self.f), ("p_t", self.p_t), ("p_f", self.p_f),
                     *((f"per_prop {x!r}", r) for x, r in self.per_prop)]:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not 0.0 <= v <= 1.0:
                raise CodegenError(f"calibration: {k} must be a number in [0, 1], got {v!r}")
        if not re.fullmatch(r"(?:[0-9a-f]{64})?", self.sha256):
            raise CodegenError(f"calibration: sha256 must be 64 lowercase hex characters, got {self.sha256[:80]!r}")

    @property
    def p_min(self) -> float:
        return min(self.p_t, self.p_f)

    def p_eval(self, controller: Controller) -> float:
        """What the table records as p_eval, the rate the executor's running bound uses: the
        report's (guarantee.bound_rate over the per-prop rates; without them p_min)."""
        from .guarantee import bound_rate
        rates = dict(self.per_prop)
        return bound_rate({x: rates.get(x, self.p_min) for x in controller.props}, controller)


def task_calibration(task: Task) -> TableCalibration | None:
    """The task's calibration.json, read and checked by core.calibration (the one reader of that
    format), as the table records it; None when the task has none (uncalibrated: the executor
    reports p_min 0 unless given --p-min). p_t and p_f hold for the calibration's own
    thresholds, which perception runs with when they differ from task.yaml's
    (perception/task_io.py); the table records them as measured."""
    path = task.perception.calibration
    if path is None or not path.is_file():
        return None
    return table_calibration(task, load_calibration(path))


def table_calibration(task: Task, cal: Calibration) -> TableCalibration:
    """What the table of task records of the calibration file cal."""
    from .guarantee import prop_rates
    return TableCalibration(cal.t, cal.f, cal.p_t, cal.p_f, cal.sha256, calibration_name(task, cal.path),
                            tuple(prop_rates(cal, task.prop_names).items()),
                            tuple((p, cal.per_prop[p]) for p in task.prop_names if p in cal.per_prop), cal.confidence)


def drift_params(task: Task, controller: Controller, cal: TableCalibration | None) -> DriftParams | None:
    """The drift monitor's parameters (core/drift.py) for the table: from the calibration's
    per-prop counts and the actions' effects in the task's environment model
    (synth/guarantee.py action_effects); None (no monitor) without per-prop counts."""
    if cal is None or not cal.counts:
        return None
    from verifsa.core import drift
    from .guarantee import action_effects
    from .verify.model import load_model
    system = load_model(task.model, task.prop_names, list(controller.actions))
    effects = action_effects(system, controller)
    return drift.params(list(controller.props), dict(cal.counts), cal.confidence, effects, task.drift_alpha,
                        task.drift_horizon, task.on_drift)


def calibration_name(task: Task, path: Path) -> str:
    """How the table names a calibration file: relative to the task folder (no absolute paths)."""
    try:
        return path.resolve().relative_to(task.root.resolve()).as_posix()
    except ValueError:
        return path.name


# --- inputs (issue 25, item 5) -----------------------------------------------------------------

ROOT = RUNTIME.parent
# What the generator is made of: its Python (synth/, core/), the executor limits and the wire it
# reads (runtime/vf_core.h, runtime/transport.h, lcmtypes/). runtime/rules.mk's VF_GEN_SRC names
# the same files for make (tests/test_codegen.py compares the two lists).
GENERATOR_SOURCES = ("synth/**/*.py", "core/**/*.py", "runtime/vf_core.h", "runtime/transport.h", "lcmtypes/*.lcm")


def generator_files() -> list[Path]:
    """The files of GENERATOR_SOURCES, sorted by their path in the checkout."""
    found = {p for pat in GENERATOR_SOURCES for p in ROOT.glob(pat) if p.is_file() and "__pycache__" not in p.parts}
    return sorted(found, key=lambda p: p.relative_to(ROOT).as_posix())


def generator_sha256() -> str:
    """SHA-256 over the generator's sources (each file's path in the checkout and bytes): a table
    records it, so one generated by other code is told apart even at the same version."""
    import hashlib
    h = hashlib.sha256()
    for p in generator_files():
        data = p.read_bytes()
        h.update(f"{p.relative_to(ROOT).as_posix()}\0{len(data)}\0".encode() + data)
    return h.hexdigest()


def _rel(task: Task, path: Path) -> str:
    """path as the table names it: relative to the task folder (no absolute paths)."""
    import os
    return Path(os.path.relpath(path.resolve(), task.root.resolve())).as_posix()


def _sha_or_empty(path: Path) -> str:
    try:
        return file_sha256(path)
    except FileNotFoundError:
        return ""
    except OSError as e:
        raise CodegenError(f"{path}: cannot read an input of the table: {e.strerror}") from None


def task_inputs(task: Task, calibration: TableCalibration | None) -> list[tuple[str, str]]:
    """(file relative to the task folder, SHA-256 or "" when absent) of each file of the task
    package the table comes from: task.yaml, the model, the transcript, and the calibration the
    table records (else the one task.yaml names, absent)."""
    files = [task.root / "task.yaml", task.model, task.glm.transcript]
    if calibration is not None and calibration.file:
        files.append(task.root / calibration.file)
    elif task.perception.calibration is not None:
        files.append(task.perception.calibration)
    out: list[tuple[str, str]] = []
    for f in files:
        rel = _rel(task, f)
        if rel not in (r for r, _ in out):
            out.append((rel, _sha_or_empty(f)))
    return out


_INPUTS_RE = re.compile(r'^#define VF_TABLE_INPUTS \{(.*)\}$', re.M)
_INPUT_RE = re.compile(r'\{"((?:[^"\\]|\\.)*)", "([0-9a-f]{64}|)"\}')
_GENERATOR_RE = re.compile(r'^#define VF_TABLE_GENERATOR_SHA256 "([0-9a-f]{64})"$', re.M)


def recorded_inputs(header_text: str) -> tuple[list[tuple[str, str]], str]:
    """The inputs and the generator SHA-256 a generated header records (raises CodegenError for a
    header that records none: generated before issue 25, or by hand)."""
    m, g = _INPUTS_RE.search(header_text), _GENERATOR_RE.search(header_text)
    if not m or not g:
        raise CodegenError("the table records no inputs (generated by an older verifsa, or not by make gen): "
                           "regenerate it")
    return [(f, h) for f, h in _INPUT_RE.findall(m.group(1)) if f], g.group(1)


def check_inputs(task: Task, recorded: Sequence[tuple[str, str]], generator: str, what: str) -> None:
    """Raise CodegenError naming the first input of task that differs from what the table `what`
    records (a file changed, appeared or is gone; the generator's sources changed)."""
    fix = f"run `make gen TASK={task.root}`"
    if not recorded:
        raise CodegenError(f"{what} records no inputs: {fix}")
    for rel, want in recorded:
        path = task.root / rel
        have = _sha_or_empty(path)
        if have != want:
            why = ("is gone after make gen" if not have else "appeared after make gen" if not want else
                   f"changed after make gen (sha256 {have[:16]}... now, {want[:16]}... in the table)")
            raise CodegenError(f"{what} was generated from other inputs: {path} {why}: {fix}")
    now = generator_sha256()
    if generator != now:
        raise CodegenError(f"{what} was generated by other generator sources (sha256 {generator[:16]}..., "
                           f"these {now[:16]}...: synth/, core/, runtime/vf_core.h or lcmtypes/ changed): {fix}")


def check_table_dir(task: Task, table_dir: Path) -> None:
    """check_inputs for the table in table_dir (gen/<task>/)."""
    h = table_dir / HEADER
    try:
        text = h.read_text(encoding="utf-8")
    except OSError as e:
        raise CodegenError(f"{h}: {e.strerror}: run `make gen TASK={task.root}`") from None
    try:
        recorded, generator = recorded_inputs(text)
    except CodegenError as e:
        raise CodegenError(f"{h}: {e}") from None
    check_inputs(task, recorded, generator, str(h))


# --- C text ----------------------------------------------------------------------------------

def c_string(s: str) -> str:
    """A C string literal for s: printable ASCII as is, everything else as octal escapes
    (UTF-8 bytes), '?' after '?' escaped so that no trigraph forms."""
    out = ['"']
    prev = 0
    for b in s.encode("utf-8"):
        if b == 0x22:
            out.append('\\"')
        elif b == 0x5C:
            out.append("\\\\")
        elif b == 0x3F and prev == 0x3F:
            out.append("\\?")
        elif 0x20 <= b < 0x7F:
            out.append(chr(b))
        else:
            out.append(f"\\{b:03o}")
        prev = b
    out.append('"')
    return "".join(out)


def c_comment(s: str, limit: int = 100) -> str:
    """Text safe inside a // comment: one line, printable ASCII, no backslash (a trailing one
    would continue the comment), no '??' (trigraphs), shortened to limit characters."""
    t = "".join(ch if 0x20 <= ord(ch) < 0x7F else ("?" if ord(ch) >= 0x80 else " ") for ch in s)
    t = re.sub(r"\s+", " ", t.replace("\\", "/")).strip()
    while "??" in t:
        t = t.replace("??", "? ?")
    return t if len(t) <= limit else t[: limit - 3] + "..."


def c_double(x: float) -> str:
    r = repr(float(x))
    return r if any(ch in r for ch in ".e") else r + ".0"


def cube_text(cube: logic.Cube, props: Sequence[str]) -> str:
    care, value = cube
    lits = [(p if value >> i & 1 else "!" + p) for i, p in enumerate(props) if care >> i & 1]
    return " & ".join(lits) if lits else "true"


def _mask(m: int) -> str:
    return f"0x{m:08x}u"


def render(controller: Controller, *, timeouts: Mapping[str, int], verified: bool,
           calibration: TableCalibration | None, thresholds: tuple[float, float] | None = None,
           inputs: Sequence[tuple[str, str]] = (), generator: str = "",
           critical: Sequence[Sequence[str]] | None = None, budget: int = N_MAX_DEFAULT,
           on_budget: OnBudget = "halt", drift: DriftParams | None = None) -> dict[str, str]:
    """The generated files (name -> text) for controller. timeouts: FAULT deadline [ms] of each
    non-noop action. thresholds: (t, f) perception runs with when there is no calibration
    (task.yaml's; None: 0, 0). inputs, generator: what the table records of its inputs
    (task_inputs, generator_sha256; none: the executor's --task-dir refuses the table).
    critical: the critical props of each state (synth/verify/critical.py), each within R(q);
    None: every relevant prop is critical. budget, on_budget: task.yaml's n_max and
    guarantee.on_budget (the executor's budget of N_crit, the critical evaluations, and what it
    does beyond it). drift: the drift monitor's parameters (drift_params; None: no monitor).
    Raises CodegenError when the controller exceeds the executor's limits."""
    _check_arguments(budget, on_budget, inputs, generator)
    c = controller
    _check_limits(c, timeouts)
    name = c.task
    props = list(c.props)
    schema = schema_hash(props)
    digest = c.digest()
    guard = f"VF_TABLE_{name.upper()}_H"
    status = "VERIFIED (verification passed)" if verified else \
        "UNVERIFIED: written on explicit request; the executor refuses it without --allow-unverified"
    banner = [
        "// GENERATED FILE - DO NOT EDIT. Regenerate with `make gen TASK=tasks/%s`." % name,
        f"// Generator: verifsa codegen {GENERATOR_VERSION} (synth {__version__}), table format {TABLE_FORMAT}.",
        f"// From: controller IR of task {c_comment(name)!r}, sha256 {digest}.",
        f"// Status: {status}.",
    ]

    rows = _rows(c, critical)
    action_rows = [f"    {{{aid}, {0 if a == NOOP else int(timeouts[a])}, {c_string(a)}}},  // [{i}] {a}"
                   for i, (a, aid) in enumerate(zip(c.actions, c.action_ids))]
    prop_rows = [f"    {c_string(p)},  // bit {i}" for i, p in enumerate(props)]
    drift_rows, effect_rows, drift_comment = _drift_rows(c, drift)
    cal = calibration
    t, f = (cal.t, cal.f) if cal else (thresholds or (0.0, 0.0))
    sha = cal.sha256 if cal else ""
    cfile = cal.file if cal else ""
    cdigest = calib_digest(t, f, sha)
    cal_comment = "\n".join([
        (f"// Calibration: t={cal.t!r} f={cal.f!r} p_t={cal.p_t!r} p_f={cal.p_f!r} (p_min {cal.p_min!r}, p_eval {cal.p_eval(c)!r}: the worst read prop's, for the running bound); "
         "perception evaluates with these thresholds."
         if cal else f"// Calibration: none (the executor reports p_min 0 unless given --p-min); thresholds t={t!r} f={f!r}."),
        f"// Calibration file: {c_comment(cfile) if cfile else 'none'}, sha256 {sha or 'none'}; "
        f"digest 0x{cdigest:016x} (props_t.calib_digest must carry it).",
        drift_comment])

    h = _header(banner, c, guard=guard, verified=verified, schema=schema, digest=digest, cdigest=cdigest,
                cfile=cfile, sha=sha, budget=budget, on_budget=on_budget, inputs=inputs, generator=generator)
    src = _source(banner, cal_comment, c, rows, prop_rows, action_rows, drift, drift_rows, effect_rows,
                  verified=verified, schema=schema, digest=digest, cal=cal, t=t, f=f, cfile=cfile, sha=sha,
                  cdigest=cdigest, budget=budget, on_budget=on_budget)
    return {HEADER: h, SOURCE: src}


def _check_arguments(budget: int, on_budget: OnBudget, inputs: Sequence[tuple[str, str]], generator: str) -> None:
    """render's own arguments: the budget, what it does beyond it, and the recorded sha256s."""
    if isinstance(budget, bool) or not isinstance(budget, int) or not 1 <= budget <= 2**31 - 1:
        raise CodegenError(f"budget (n_max) must be an integer in 1..{2**31 - 1}, got {budget!r}")
    if on_budget not in ON_BUDGET:
        raise CodegenError(f"on_budget must be one of {', '.join(ON_BUDGET)}, got {on_budget!r}")
    for ifile, isha in inputs:
        if not ifile or not re.fullmatch(r"(?:[0-9a-f]{64})?", isha):
            raise CodegenError(f"input {ifile!r}: sha256 must be 64 lowercase hex characters or empty, got {isha[:80]!r}")
    if not re.fullmatch(r"(?:[0-9a-f]{64})?", generator):
        raise CodegenError(f"generator sha256 must be 64 lowercase hex characters, got {generator[:80]!r}")


def _check_limits(c: Controller, timeouts: Mapping[str, int]) -> None:
    """The executor's limits (props, states, actions, names, wire ids, timeouts) against c."""
    name = c.task
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise CodegenError(f"task name {name!r} is not an identifier")
    if not 1 <= len(c.props) <= MAX_PROPS:
        raise CodegenError(f"controller of {name!r}: {len(c.props)} props, the table holds 1..{MAX_PROPS}")
    if len(c.states) > MAX_STATES:
        raise CodegenError(f"controller of {name!r}: {len(c.states)} states, the table holds at most {MAX_STATES}")
    if len(c.actions) > MAX_ACTIONS:
        raise CodegenError(f"controller of {name!r}: {len(c.actions)} actions, at most {MAX_ACTIONS}")
    for i, (a, aid) in enumerate(zip(c.actions, c.action_ids)):
        if a in c.actions[:i] or aid in c.action_ids[:i]:
            raise CodegenError(f"action {a!r} (wire id {aid}): another action of {name!r} has its name or id")
        if a == NOOP:
            continue
        if len(a.encode("utf-8")) > MAX_NAME:
            raise CodegenError(f"action name {a!r} is longer than {MAX_NAME} bytes (the command's name field)")
        if not 1 <= aid <= 255:
            raise CodegenError(f"action {a!r} has wire id {aid}, expected 1..255")
        to = timeouts.get(a)
        if isinstance(to, bool) or not isinstance(to, int) or not wire.TIMEOUT_MIN_MS <= to <= wire.TIMEOUT_MAX_MS:
            raise CodegenError(f"action {a!r} needs a timeout_ms in {wire.TIMEOUT_MIN_MS}..{wire.TIMEOUT_MAX_MS} "
                               f"(what CAN carries), got {to!r}")



@dataclass
class _Rows:
    """The table's cube, edge and state rows (C initialisers with their comments)."""
    cubes: list[str]
    edges: list[str]
    states: list[str]
    ncubes: int
    nedges: int


def _rows(c: Controller, critical: Sequence[Sequence[str]] | None) -> _Rows:
    """Each state's row (relevant and critical masks, its edges) and its edges' guard cubes."""
    name, props = c.task, list(c.props)
    aindex = {a: i for i, a in enumerate(c.actions)}
    cube_rows: list[str] = []
    edge_rows: list[str] = []
    state_rows: list[str] = []
    ncubes = 0
    nedges = 0
    if critical is not None and len(critical) != len(c.states):
        raise CodegenError(f"controller of {name!r}: {len(critical)} critical sets for {len(c.states)} states")
    for s in c.states:
        out = c.out(s.id)
        if len(out) > MAX_EDGES:
            raise CodegenError(f"state {s.name!r} of {name!r} has {len(out)} edges, at most {MAX_EDGES}")
        rel = 0
        for p in c.relevant(s.id):
            rel |= 1 << props.index(p)
        crit = rel
        if critical is not None:
            beyond = [p for p in critical[s.id] if p not in c.relevant(s.id)]
            if beyond:
                raise CodegenError(f"state {s.name!r} of {name!r}: critical props {beyond} are not in R(q) "
                                   f"{c.relevant(s.id)}")
            crit = sum(1 << props.index(p) for p in set(critical[s.id]))
        where = f"step {s.step}" if s.step is not None else "end state"
        state_rows.append(f"    {{{c_string(s.name)}, {s.step or 0}, {c_string(s.text)}, {_mask(rel)}, {_mask(crit)}, "
                          f"{nedges}, {len(out)}}},"
                          f"  // [{s.id}] {s.name} ({where}): {c_comment(s.text)}")
        for k, e in enumerate(out):
            cubes = logic.cubes(e.formula(c.props), props)
            if len(cubes) > MAX_CUBES:
                raise CodegenError(f"guard {e.guard!r} of {s.name!r} has {len(cubes)} cubes, at most {MAX_CUBES}")
            for j, cb in enumerate(cubes):
                cube_rows.append(f"    {{{_mask(cb[0])}, {_mask(cb[1])}}},  // [{ncubes + j}] {s.name} e{k} cube {j}: "
                                 f"{c_comment(cube_text(cb, props))}")
            clause = f' clause "{c_comment(e.note, 60)}"' if e.note else ""
            edge_rows.append(
                f"    {{{e.dst}, {aindex[e.action]}, {ncubes}, {len(cubes)}, {c_string(e.guard)}, {c_string(e.rule)}}},"
                f"  // [{nedges}] {s.name} e{k} -> {c.states[e.dst].name} / {e.action}; rule {e.rule}{clause};"
                f' {where} "{c_comment(s.text, 60)}"')
            ncubes += len(cubes)
            nedges += 1

    return _Rows(cube_rows, edge_rows, state_rows, ncubes, nedges)


def _drift_rows(c: Controller, drift: DriftParams | None) -> tuple[list[str], list[str], str]:
    """The drift monitor's per-prop and per-action rows and the comment that says its parameters."""
    props = list(c.props)
    drift_rows: list[str] = []
    effect_rows: list[str] = []
    drift_comment = "// Drift monitor: none (no per-prop calibration counts)."
    if drift is not None:
        if len(drift.props) != len(props) or len(drift.effects) != len(c.actions) or drift.on_drift not in ON_DRIFT:
            raise CodegenError(f"drift parameters for {len(drift.props)} props, {len(drift.effects)} actions, "
                               f"on_drift {drift.on_drift!r}; the controller has {len(props)}, {len(c.actions)}")
        for i, (p, d) in enumerate(zip(props, drift.props)):
            drift_rows.append(f"    {{{c_double(d.u_hit)}, {c_double(d.u_miss)}, {c_double(d.e_hit)}, {c_double(d.e_miss)}}},"
                              f"  // [{i}] {p}: uncertain rate r0 {d.u_r0:.4f}, contradiction rate r0 {d.e_r0:.4f}"
                              f"{' (off)' if not d.u_r0 and not d.e_r0 else ''}")
        for i, (a, (care, value)) in enumerate(zip(c.actions, drift.effects)):
            said = ", ".join(f"{p}={'T' if value >> j & 1 else 'F'}" for j, p in enumerate(props) if care >> j & 1)
            effect_rows.append(f"    {{{_mask(care)}, {_mask(value)}}},  // [{i}] {a}: {said or 'no effect'}")
        drift_comment = (f"// Drift monitor: {drift.signals} signals, CUSUM threshold h = ln(K * horizon / alpha) = "
                         f"{drift.h:.4f} (alpha {drift.alpha!r} over {drift.horizon} observations per signal; "
                         f"core/drift.py); on_drift {drift.on_drift}.")
    return drift_rows, effect_rows, drift_comment


def _header(banner: list[str], c: Controller, *, guard: str, verified: bool, schema: int, digest: str,
            cdigest: int, cfile: str, sha: str, budget: int, on_budget: OnBudget,
            inputs: Sequence[tuple[str, str]], generator: str) -> str:
    """vf_table.h: the table's identity, calibration binding, budget and recorded inputs."""
    name, props = c.task, list(c.props)
    return "\n".join(banner + [
        "",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        '#include "vf_core.h"',
        "",
        f"#define VF_TABLE_GEN_FORMAT {TABLE_FORMAT}",
        "#if VF_TABLE_FORMAT != VF_TABLE_GEN_FORMAT",
        f"#error Regenerate this table (make gen TASK=tasks/{name}): it was generated for table format "
        f"{TABLE_FORMAT}, runtime/vf_core.h is another",
        "#endif",
        "",
        f"#define VF_TABLE_TASK {c_string(name)}",
        f"#define VF_TABLE_IR_HASH {c_string(digest)}",
        f"#define VF_TABLE_VERIFIED {1 if verified else 0}",
        f"#define VF_TABLE_NPROPS {len(props)}",
        f"#define VF_TABLE_NSTATES {len(c.states)}",
        f"#define VF_TABLE_SCHEMA 0x{schema:016x}ULL",
        f"#define VF_TABLE_CALIB_DIGEST 0x{cdigest:016x}ULL",
        f"#define VF_TABLE_CALIB_FILE {c_string(cfile)}",
        f"#define VF_TABLE_CALIB_SHA256 {c_string(sha)}",
        f"#define VF_TABLE_BUDGET {budget}  // N_crit the printed guarantee was computed for (task.yaml n_max)",
        f"#define VF_TABLE_ON_BUDGET VF_ON_BUDGET_{on_budget.upper()}  // task.yaml guarantee.on_budget",
        "",
        "// Inputs {file relative to the task folder, sha256; \"\" = absent} and the generator's sources:",
        "// vf-exec --task-dir DIR and make run refuse this table when one differs (docs/runtime.md).",
        f"#define VF_TABLE_GENERATOR_SHA256 {c_string(generator)}",
        f"#define VF_TABLE_NINPUTS {len(inputs)}",
        "#define VF_TABLE_INPUTS {" + (", ".join(f"{{{c_string(r)}, {c_string(h)}}}" for r, h in inputs)
                                       or '{"", ""}') + "}",
        "",
        "// The table (static const, defined in vf_table.c).",
        "extern const vfTable vf_table;",
        "",
        f"#endif  // {guard}",
        "",
    ])

def _source(banner: list[str], cal_comment: str, c: Controller, rows: _Rows, prop_rows: list[str],
            action_rows: list[str], drift: DriftParams | None, drift_rows: list[str], effect_rows: list[str], *,
            verified: bool, schema: int, digest: str, cal: TableCalibration | None, t: float, f: float,
            cfile: str, sha: str, cdigest: int, budget: int, on_budget: OnBudget) -> str:
    """vf_table.c: the rows, and the vfTable that points at them."""
    name, props = c.task, list(c.props)
    return "\n".join(banner + [
        cal_comment,
        "",
        f'#include "{HEADER}"',
        "",
        f"// Props, bit i of a mask = prop i (schema 0x{schema:016x}).",
        f"static const char* const vf_props[{len(props)}] = {{",
        *prop_rows,
        "};",
        "",
        "// Guard cubes {care, value}: a cube holds iff (bits & care) == value.",
        f"static const vfCube vf_cubes[{max(rows.ncubes, 1)}] = {{",
        *(rows.cubes or ["    {0x00000000u, 0x00000000u},  // placeholder: no guard has a cube"]),
        "};",
        "",
        "// Edges {dst, action, cube0, ncubes, guard, rule}, per state in priority order.",
        f"static const vfEdge vf_edges[{max(rows.nedges, 1)}] = {{",
        *(rows.edges or ['    {0, 0, 0, 0, "false", "none"},  // placeholder: no state has an edge']),
        "};",
        "",
        "// States {name, step, text, relevant R(q), critical (the props of R(q) the proof needs A1 for; the budget counts them), edge0, nedges}.",
        f"static const vfState vf_states[{len(c.states)}] = {{",
        *rows.states,
        "};",
        "",
        "// Actions {wire id, timeout_ms, name}, noop first.",
        f"static const vfAction vf_actions[{len(c.actions)}] = {{",
        *action_rows,
        "};",
        "",
        *([
            "// Drift monitor, per prop {u_hit, u_miss, e_hit, e_miss}: CUSUM increments (runtime/vf_drift.h).",
            f"static const vfDriftProp vf_drift[{len(props)}] = {{",
            *drift_rows,
            "};",
            "",
            "// Effects {care, value} of each action in the environment model, checked after its DONE.",
            f"static const vfEffect vf_effects[{len(c.actions)}] = {{",
            *effect_rows,
            "};",
            "",
        ] if drift is not None else []),
        "const vfTable vf_table = {",
        f"    .format = {TABLE_FORMAT},",
        f"    .task = {c_string(name)},",
        f"    .generator = {c_string(f'verifsa codegen {GENERATOR_VERSION} (synth {__version__})')},",
        f"    .ir_hash = {c_string(digest)},",
        f"    .verified = {1 if verified else 0},",
        f"    .schema = 0x{schema:016x}ULL,",
        f"    .nprops = {len(props)},",
        "    .props = vf_props,",
        f"    .nstates = {len(c.states)},",
        f"    .initial = {c.initial},",
        "    .states = vf_states,",
        f"    .nedges = {rows.nedges},",
        "    .edges = vf_edges,",
        f"    .ncubes = {rows.ncubes},",
        "    .cubes = vf_cubes,",
        f"    .nactions = {len(c.actions)},",
        "    .actions = vf_actions,",
        f"    .has_calibration = {1 if cal else 0},",
        f"    .t = {c_double(t)},",
        f"    .f = {c_double(f)},",
        f"    .p_t = {c_double(cal.p_t if cal else 0.0)},",
        f"    .p_f = {c_double(cal.p_f if cal else 0.0)},",
        f"    .calib_file = {c_string(cfile)},",
        f"    .calib_sha256 = {c_string(sha)},",
        f"    .calib_digest = 0x{cdigest:016x}ULL,",
        f"    .budget = {budget},",
        f"    .on_budget = VF_ON_BUDGET_{on_budget.upper()},",
        f"    .p_eval = {c_double(cal.p_eval(c) if cal else 0.0)},",
        *([
            "    .drift = vf_drift,",
            "    .effects = vf_effects,",
            f"    .drift_h = {c_double(drift.h)},",
            f"    .drift_alpha = {c_double(drift.alpha)},",
            f"    .drift_horizon = {drift.horizon},",
            f"    .on_drift = VF_ON_DRIFT_{drift.on_drift.upper()},",
        ] if drift is not None else []),
        "};",
        "",
    ])


def check_against_task(task: Task, controller: Controller) -> dict[str, int]:
    """Check that controller fits task (same props in the same order, same action ids);
    returns the FAULT timeout [ms] of each action."""
    if list(controller.props) != task.prop_names:
        raise CodegenError(f"controller props {list(controller.props)} differ from task {task.name!r} props "
                           f"{task.prop_names}: perception publishes in task order")
    timeouts: dict[str, int] = {}
    for a, aid in zip(controller.actions, controller.action_ids):
        if a == NOOP:
            continue
        try:
            ta = task.action(a)
        except VerifsaError:
            raise CodegenError(f"controller action {a!r} is not an action of task {task.name!r}") from None
        if ta.id != aid:
            raise CodegenError(f"controller gives action {a!r} wire id {aid}, task {task.name!r} gives {ta.id}")
        timeouts[a] = ta.timeout_ms
    return timeouts


def write_table(task: Task, controller: Controller, outdir: Path, *, verified: bool,
                calibration: TableCalibration | None = None,
                critical: Sequence[Sequence[str]] | None = None) -> list[Path]:
    """Write vf_table.h and vf_table.c for controller into outdir (gen/<task>/); returns their
    paths. verified=False marks the table unverified (only on the user's explicit request).
    calibration: what to record; None reads the task's calibration.json when present.
    critical: the proved critical props of each state (None: every relevant prop).
    Files whose text is unchanged are left alone (same bytes, same mtime)."""
    if controller.task != task.name:
        raise CodegenError(f"controller is for task {controller.task!r}, not {task.name!r}")
    timeouts = check_against_task(task, controller)
    cal = calibration if calibration is not None else task_calibration(task)
    files = render(controller, timeouts=timeouts, verified=verified, calibration=cal,
                   thresholds=(task.perception.t, task.perception.f), inputs=task_inputs(task, cal),
                   generator=generator_sha256(), critical=critical, budget=task.n_max, on_budget=task.on_budget,
                   drift=drift_params(task, controller, cal))
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    for fname, text in files.items():
        p = outdir / fname
        data = text.encode("utf-8")
        try:
            same = p.read_bytes() == data
        except OSError:
            same = False
        if not same:
            tmp = p.with_name(p.name + ".tmp")
            tmp.write_bytes(data)
            tmp.replace(p)
        paths.append(p)
    return paths

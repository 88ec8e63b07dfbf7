"""Shared pieces of the codegen/runtime tests (no tests here).

- the controllers under test: every task package in tasks/ (through
  synth.pipeline.synthesize), the paper's two controllers built by hand (figures `fig: cross`
  and `fig: arm`, synth/verify/examples.py) and a synthetic 100-state, 14-prop one;
- building the generated table with the real executor sources, using the flags of
  runtime/rules.mk (`make runtime-flags`), so that the tests compile what `make exec` compiles;
- the executor-level Python reference of docs/design.md section 5 (wait for DONE, props captured
  after it, stale -> U, timeout -> FAULT, validation and counters), built on
  synth.semantics.step, for the trace tests.
"""

from __future__ import annotations

import functools
import math
import os
import random
import shlex
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Sequence

from verifsa.core.schema import schema_hash
from verifsa.core.task import Task, load_task
from verifsa.synth import codegen
from verifsa.synth.fsa import Controller, Edge, State
from verifsa.synth.semantics import Kind, Tri, step
from verifsa.synth.verify.examples import cross_road as paper_cross_road
from verifsa.synth.verify.examples import red_blocks as paper_red_blocks

from conftest import ROOT, make

# --- controllers --------------------------------------------------------------------------

# the paper's two controllers (fig: cross, fig: arm) are synth/verify/examples.py's, imported above


def synthetic(nstates: int = 100, nprops: int = 14, seed: int = 4) -> Controller:
    """A synthetic controller: nstates states, nprops props, 2..4 edges per state with random
    guards over 2..5 props (a benchmark and stress case, not a task)."""
    rng = random.Random(seed)
    props = tuple(f"p{i}" for i in range(nprops))
    actions = ("noop",) + tuple(f"a{i}" for i in range(1, 9))
    states = tuple(State(i, f"q{i + 1}", i + 1, f"synthetic step {i + 1}") for i in range(nstates))
    edges: list[Edge] = []
    for q in range(nstates):
        for _ in range(rng.randint(2, 4)):
            names = rng.sample(props, rng.randint(2, 5))
            lits = [("" if rng.random() < 0.5 else "!") + n for n in names]
            if rng.random() < 0.4:
                guard = " | ".join(f"{a} & {b}" for a, b in zip(lits[::2], lits[1::2])) or lits[0]
            else:
                guard = " & ".join(lits)
            edges.append(Edge(q, rng.randrange(nstates), guard, rng.choice(actions), "VP"))
    return Controller("synthetic", props, actions, 0, states, tuple(edges), tuple(range(len(actions))))


SYNTH_TIMEOUTS = {f"a{i}": 5000 for i in range(1, 9)}


def task_dirs() -> list[Path]:
    """Every task package: each must synthesize (a test that cannot must fail, never skip)."""
    dirs = sorted(p.parent for p in (ROOT / "tasks").glob("*/task.yaml"))
    assert dirs, f"no task packages in {ROOT / 'tasks'}"
    return dirs


@functools.lru_cache(maxsize=None)
def task_case(name: str) -> tuple[Task, Controller]:
    """load_task + synthesize for tasks/<name> (raises what they raise)."""
    from verifsa.synth.pipeline import synthesize
    t = load_task(ROOT / "tasks" / name)
    return t, synthesize(t)


def timeouts_of(task: Task) -> dict[str, int]:
    return {a.name: a.timeout_ms for a in task.actions}


# --- building -----------------------------------------------------------------------------

def target(name: str | None = None) -> list[str]:
    """`TARGET=<t>` for another target: name, else $VF_TARGET (make target-test); [] for this machine."""
    t = os.environ.get("VF_TARGET", "") if name is None else name
    return [f"TARGET={t}"] if t else []


@functools.lru_cache(maxsize=None)
def flags(name: str | None = None) -> dict[str, list[str]]:
    """runtime/rules.mk's variables (make runtime-flags) for target name, split into argument lists."""
    out = subprocess.run(["make", "-s", "--no-print-directory", "runtime-flags", *target(name)], cwd=ROOT,
                         check=True, capture_output=True, text=True).stdout
    d: dict[str, list[str]] = {}
    for line in out.splitlines():
        k, _, v = line.partition("=")
        d[k] = shlex.split(v)
    return d


@functools.lru_cache(maxsize=None)
def msgs_lib() -> Path:
    """The lcm-gen C message code as a static library (make build/_test/msgs.a)."""
    lib = f"{flags()['OUT'][0]}/_test/msgs.a"
    make(lib, *target())   # under the test lock: a TEST_DEPS of make test, built here when run alone
    return ROOT / lib


def run_cmd(exe: Path, *args: str, name: str | None = None) -> list[str]:
    """The command line that runs a binary built for target name here (under qemu for another target)."""
    return [*flags(name)["RUN"], str(exe), *args]


BIG_BUDGET = 2**31 - 1   # a table's budget of N_crit that no test that is not about the budget reaches


def write(controller: Controller, outdir: Path, *, verified: bool = True, timeouts: dict[str, int] | None = None,
          calibration: codegen.TableCalibration | None = None, task: Task | None = None,
          budget: int = BIG_BUDGET, on_budget: str = "halt") -> Path:
    """Generate the table for controller into outdir (through write_table when task is given: the
    task's n_max and on_budget; else budget, on_budget: by default one no test reaches)."""
    outdir.mkdir(parents=True, exist_ok=True)
    if task is not None:
        codegen.write_table(task, controller, outdir, verified=verified, calibration=calibration)
        return outdir
    files = codegen.render(controller, timeouts=timeouts or {}, verified=verified, calibration=calibration,
                           budget=budget, on_budget="warn" if on_budget == "warn" else "halt")
    for name, text in files.items():
        (outdir / name).write_text(text, encoding="utf-8")
    return outdir


def _cc(args: Sequence[str], out: Path) -> Path:
    """Compile args into out, through a cache under build/_test/cache keyed by the command (with
    the folders of tables outside the checkout, e.g. pytest's tmp_path, left out) and the bytes of
    every file it names (and the runtime headers), so the same table is compiled once."""
    import hashlib
    import shutil
    def key(a: str) -> str:  # a table in a test's tmp dir: its name (its bytes are hashed below)
        flag, path = ("-I", a[2:]) if a.startswith("-I") else ("", a)
        q = Path(path)
        if not q.is_absolute() or q.is_relative_to(ROOT):
            return a
        return "-I<tmp>" if flag else f"<tmp>/{q.name}"
    h = hashlib.sha256("\0".join(map(key, args)).encode())
    for a in args:
        p = Path(a) if Path(a).is_absolute() else ROOT / a
        if p.is_file():
            h.update(p.read_bytes())
    for hdr in sorted((ROOT / "runtime").glob("*.h")) + sorted((ROOT / "tests" / "c").glob("*.c")):
        h.update(hdr.read_bytes())
    for d in (a[2:] for a in args if a.startswith("-I")):
        for hdr in sorted(Path(d).glob("*.h")):
            h.update(hdr.read_bytes())
    cached = ROOT / "build" / "_test" / "cache" / h.hexdigest()[:24] / out.name
    if not cached.exists():
        cached.parent.mkdir(parents=True, exist_ok=True)
        tmp = cached.with_name(cached.name + f".tmp{os.getpid()}")
        r = subprocess.run([*args, "-o", str(tmp)], cwd=ROOT, capture_output=True, text=True)
        if r.returncode != 0:
            raise AssertionError(f"compile failed: {' '.join(args)}\n{r.stderr}")
        tmp.replace(cached)
    out.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy2(cached, out)
    return out


def table_calib_digest(table_dir: Path) -> int:
    """The calibration digest a generated table expects (VF_TABLE_CALIB_DIGEST of its header)."""
    import re
    m = re.search(r"#define VF_TABLE_CALIB_DIGEST 0x([0-9a-f]{16})ULL", (table_dir / codegen.HEADER).read_text())
    assert m, f"no VF_TABLE_CALIB_DIGEST in {table_dir / codegen.HEADER}"
    return int(m.group(1), 16)


def build_check(table_dir: Path, out: Path | None = None, name: str | None = None) -> Path:
    """vf-check (tests/c/vf_check.c + core + executor + the table) with ASan and UBSan, for target name."""
    f = flags(name)
    out = out or table_dir / "vf-check"
    return _cc([*f["CC"], *f["CFLAGS"], *f["SAN"], f"-I{table_dir}", *f["CORE_SRC"], "tests/c/vf_check.c",
                str(table_dir / "vf_table.c"), "-lm"], out)


def build_exec(table_dir: Path, *, count: bool = False, san: bool = False, out: Path | None = None) -> Path:
    """vf-exec for the table in table_dir (count: + runtime/vf_alloc.c, the allocation counter)."""
    f = flags()
    extra = ["runtime/vf_alloc.c"] if count else []
    out = out or table_dir / ("vf-exec-count" if count else "vf-exec")
    return _cc([*f["CC"], *f["CFLAGS"], *(f["SAN"] if san else []), f"-I{table_dir}", *f["CORE_SRC"], *f["LCM_SRC"],
                *f["CAN_SRC"], *extra, str(table_dir / "vf_table.c"), str(msgs_lib()), *f["LDLIBS"]], out)


class Check:
    """A running vf-check: send lines, read answers."""

    def __init__(self, exe: Path, name: str | None = None) -> None:
        self.p = subprocess.Popen(run_cmd(exe, name=name), stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  text=True, bufsize=1)

    def ask(self, line: str) -> list[str]:
        assert self.p.stdin is not None and self.p.stdout is not None
        self.p.stdin.write(line + "\n")
        self.p.stdin.flush()
        got = self.p.stdout.readline().split()
        if not got:
            err = self.p.stderr.read() if self.p.stderr else ""
            raise AssertionError(f"vf-check gave no answer to {line!r}: {err}")
        return got

    def batch(self, lines: Sequence[str]) -> list[list[str]]:
        """Send all lines at once and read one answer each (fast path for many steps)."""
        out, err = self.p.communicate("\n".join(lines) + "\n", timeout=120)
        if self.p.returncode != 0:
            raise AssertionError(f"vf-check exited {self.p.returncode}: {err}")
        answers = [ln.split() for ln in out.splitlines()]
        assert len(answers) == len(lines), (len(answers), len(lines), err)
        return answers

    def close(self) -> str:
        if self.p.poll() is None:
            _, err = self.p.communicate(timeout=30)
        else:
            err = self.p.stderr.read() if self.p.stderr else ""
        assert self.p.returncode == 0, f"vf-check exited {self.p.returncode}: {err}"
        return err


# --- the executor-level reference ---------------------------------------------------------

RUN, WAIT_ACTION, UNC, STALE, FAULT, BUDGET, DRIFT = range(7)
R_SCHEMA, R_DECODE, R_VALUE, R_SEQ, R_OLD, R_CALIB = 1, 2, 3, 4, 5, 6
A_BAD, A_NOSEQ, A_TIME, A_SESSION = 1, 2, 3, 4   # arm report rejections (vf_exec.h VFE_A*)
IGNORED = 1
HALTED = 2       # the decision would exceed the budget: not taken (vf_exec.h VFE_HALTED)
DRIFTED = 3      # the drift monitor fired on it (on_drift halt): not acted on (vf_exec.h VFE_DRIFTED)


@dataclass
class Props:
    utime: int
    seq: int
    values: list[int]
    scores: list[float]
    schema: int | None = None      # None: the table's
    nprops: int | None = None      # None: the table's
    calib: int | None = None       # calibration digest (unsigned); None: the table's


@dataclass
class RefExec:
    """docs/design.md section 5 at the executor level, in Python, on top of synth.semantics.step."""

    c: Controller
    stale_us: int
    skew_us: int
    timeouts: dict[str, int]
    p_min: float
    calib: int = 0                 # the table's calibration digest (unsigned)
    budget: int = BIG_BUDGET       # the table's budget of N_crit
    on_budget: str = "halt"        # halt | warn
    halted: bool = False           # BUDGET
    drift: Any = None              # the table's drift monitor parameters (core.drift.DriftParams), None: none
    drifted: bool = False          # DRIFT (the monitor fired, on_drift halt)
    effect_action: int = 0         # action (index) whose DONE awaits its fresh look
    beyond: bool = False           # beyond_guarantee (warn)
    action_ids: dict[str, int] = field(default_factory=dict)
    state: int = 0
    mode: int = STALE
    have_seq: bool = False
    last_seq: int = 0
    last_utime: int = 0
    last_mono: int = 0             # monotonic time the last props were accepted
    now_mono: int = 0              # monotonic time of the event being handled
    session: int = 0               # the executor's session (vfeConfig.session)
    done_utime: int = 0
    dec_seq: int = 0
    cmd_seq: int = 0
    cmd_action: str = ""
    cmd_utime: int = 0
    deadline: int = 0
    last_kind: int = -1
    bound: float = 1.0
    fault: str = ""
    n: dict[str, int] = field(default_factory=lambda: {k: 0 for k in (
        "received", "rej_schema", "rej_decode", "rej_value", "rej_seq", "rej_old", "rej_arm", "arm_received",
        "ignored", "decisions", "unc_steps", "blocked", "stale", "actions", "n_certain", "restarts", "rej_calib",
        "arm_accepted", "n_crit")})

    def __post_init__(self) -> None:
        self.state = self.c.initial
        self.action_ids = dict(zip(self.c.actions, self.c.action_ids))
        self.schema = schema_hash(self.c.props)
        from verifsa.core.drift import Monitor
        self.monitor = Monitor(self.drift) if self.drift is not None else None

    def _mode_now(self, real: int) -> int:
        if self.fault:
            return FAULT
        if self.halted:
            return BUDGET
        if self.drifted:
            return DRIFT
        if self.cmd_action:
            return WAIT_ACTION
        if (self.last_utime == 0 or real - self.last_utime > self.stale_us
                or self.now_mono - self.last_mono > self.stale_us):  # nothing accepted for stale_us
            return STALE
        return UNC if self.last_kind == Kind.UNC else RUN

    def _update(self, real: int) -> None:
        m = self._mode_now(real)
        if m != self.mode:
            if m == STALE:
                self.n["stale"] += 1
            self.mode = m

    def _reject(self, why: int, real: int) -> tuple[int, Any]:
        key = {R_SCHEMA: "rej_schema", R_DECODE: "rej_decode", R_VALUE: "rej_value", R_SEQ: "rej_seq",
               R_OLD: "rej_old", R_CALIB: "rej_calib"}[why]
        self.n[key] += 1
        self._update(real)
        return -why, None

    def on_props(self, p: Props, real: int, mono: int) -> tuple[int, Any]:
        """(rc, None) or (0, (decision, command-or-None, stale))."""
        self.now_mono = mono
        self.n["received"] += 1
        np_ = len(self.c.props)
        schema = self.schema if p.schema is None else p.schema
        nprops = np_ if p.nprops is None else p.nprops
        if schema != self.schema or nprops != np_:
            return self._reject(R_SCHEMA, real)
        if p.calib is not None and p.calib != self.calib:
            return self._reject(R_CALIB, real)
        for v, s in zip(p.values[:np_], p.scores[:np_]):
            if v not in (0, 1, 2) or not (0.0 <= s <= 1.0):  # NaN fails the comparison
                return self._reject(R_VALUE, real)
        if p.seq <= 0 or p.utime <= 0 or (self.skew_us > 0 and p.utime > real + self.skew_us):
            return self._reject(R_VALUE, real)
        if self.have_seq and p.seq <= self.last_seq:
            # a restarted publisher: only once stale, and only with a newer capture time
            if not (real - self.last_utime > self.stale_us and p.utime > self.last_utime):
                return self._reject(R_SEQ, real)
            self.n["restarts"] += 1
        self.have_seq, self.last_seq = True, p.seq
        if self.fault or self.halted or self.drifted or self.cmd_action:
            self.n["ignored"] += 1
            self.last_utime = max(self.last_utime, p.utime)
            self.last_mono = mono
            self._update(real)
            return IGNORED, None
        if p.utime <= self.done_utime:
            return self._reject(R_OLD, real)
        self.last_utime = max(self.last_utime, p.utime)
        self.last_mono = mono
        stale = real - p.utime > self.stale_us
        fired = False
        if self.monitor is not None and not stale:   # the drift monitor (core/drift.py)
            fired = self.monitor.observe(p.values)
            if self.effect_action:
                fired |= self.monitor.effect(self.effect_action, p.values)
        self.effect_action = 0
        if fired and self.drift.on_drift == "halt":
            self.drifted = True
            self.n["ignored"] += 1
            self._update(real)
            return DRIFTED, None
        if stale:
            self.n["stale"] += 1
        obs = {name: (Tri.U if stale else Tri(v)) for name, v in zip(self.c.props, p.values)}
        d = step(self.c, self.state, obs)
        crit = len(self.c.relevant(self.state)) if d.kind != Kind.UNC else 0   # critical = R(q) (codegen)
        if self.n["n_crit"] + crit > self.budget:
            if self.on_budget == "halt":   # not taken: ignored, BUDGET for good
                self.halted = True
                self.n["ignored"] += 1
                self._update(real)
                return HALTED, None
            self.beyond = True
        self.dec_seq += 1
        self.n["decisions"] += 1
        self.last_kind = int(d.kind)
        if d.kind == Kind.UNC:
            self.n["unc_steps"] += 1
        if d.kind == Kind.BLOCKED:
            self.n["blocked"] += 1
        if d.kind != Kind.UNC and self.c.relevant(self.state):  # N: one per prop of R(q)
            self.n["n_certain"] += len(self.c.relevant(self.state))
            self.n["n_crit"] += crit
            self.bound = math.pow(self.p_min, self.n["n_crit"])
        self.state = d.state_to
        cmd = None
        if d.kind == Kind.TAKE and d.action != "noop":
            self.cmd_seq += 1
            cmd = (self.cmd_seq, self.action_ids[d.action], self.timeouts[d.action])
            self.cmd_action, self.cmd_utime = d.action, real
            self.deadline = mono + self.timeouts[d.action] * 1000
            self.n["actions"] += 1
        self._update(real)
        return 0, (d, cmd, stale)

    def on_arm(self, seq: int, utime: int, state: int, real: int, valid: bool = True, *, mono: int | None = None,
               session: int = 0) -> int:
        """1 DONE of the running command, 0 accepted, -A_* rejected (rej_arm)."""
        if mono is not None:
            self.now_mono = mono
        self.n["arm_received"] += 1
        why = 0
        if not valid or not 0 <= state <= 3 or seq < 0 or seq > self.cmd_seq:
            why = A_BAD
        elif state in (2, 3) and seq == 0:
            why = A_NOSEQ
        elif (utime <= 0 or (self.skew_us > 0 and utime > real + self.skew_us)
              or (seq > 0 and seq == self.cmd_seq and utime < self.cmd_utime)):
            why = A_TIME
        elif seq > 0 and session != self.session:
            why = A_SESSION
        if why:
            self.n["rej_arm"] += 1
            return -why
        self.n["arm_accepted"] += 1
        if not self.cmd_action or seq != self.cmd_seq:
            return 0
        if state == 2:
            self.done_utime = max(utime, self.cmd_utime)
            self.effect_action = list(self.c.actions).index(self.cmd_action)
            self.cmd_action = ""
            self._update(real)
            return 1
        if state == 3:
            self.fault = "FAILED"
            self.cmd_action = ""
            self._update(real)
        return 0

    def tick(self, real: int, mono: int) -> None:
        self.now_mono = mono
        if self.cmd_action and mono > self.deadline:
            self.fault = "timeout"
            self.cmd_action = ""
        self._update(real)

    def rejected(self) -> int:
        return sum(self.n[k] for k in ("rej_schema", "rej_decode", "rej_value", "rej_seq", "rej_old", "rej_calib",
                                       "rej_arm"))


def all_tri(n: int) -> Iterator[tuple[int, ...]]:
    """Every valuation of n props in {F, T, U} (3^n of them)."""
    import itertools
    return itertools.product((0, 1, 2), repeat=n)

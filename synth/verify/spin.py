"""The Spin adapter: write the Promela, `spin -a`, compile pan, run it, distrust its output,
replay the trail with `spin -t` and turn it into counterexample steps.

Each check runs in its own temporary directory, removed afterwards. pan is compiled with
`gcc -O0`: for the products of hand-written models the compile dominates (about 0.3 s at -O0,
several times that at -O2) while the search itself takes milliseconds; `optimize=True` gives
-O2 for big products (bench/bench_verify.py). Safety checks (G ψ, dead ends) use
`-DSAFETY -DBFS`, whose first counterexample is a shortest one; ltl checks use a nested
depth-first search for acceptance cycles (`pan -a`), whose counterexample is not minimal.

Pitfalls handled (docs/design.md section 6): a search cut short by the depth limit still prints
"errors: 0", so "max search depth too small", "Search not completed", a memory limit, or a
missing "errors:" line raise CheckerError instead of being read as "holds"; an "invalid end
state" (the generated process blocked somewhere it should not) is a CheckerError too, never a
spec verdict.
"""

from __future__ import annotations

import dataclasses
import re
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from verifsa.core.errors import CheckerError
from verifsa.core.wire import letter
from .. import logic
from . import ltl, promela
from .product import Counterexample, Product, Step

DEFAULT_DEPTH = 1_000_000
MEMLIM_MB = 4096
HASH_BITS = 20     # pan -w: 2^20 slots (8 MB); pan's default 2^24 costs ~0.1 s of page faults per
                   # run; the size only changes speed (collisions are chained), never the verdict


@dataclass
class SpinResult:
    holds: bool
    states: int                  # states stored by pan
    depth: int                   # depth reached
    seconds: float               # wall time of the whole check (generate, compile, run, replay)
    counterexample: Counterexample | None
    output: str                  # pan's output, for the record


@lru_cache(maxsize=1)
def version() -> str:
    """`spin -V`, e.g. "Spin Version 6.5.2 -- 6 December 2019"."""
    exe = shutil.which("spin")
    if exe is None:
        raise CheckerError("spin is not installed (Debian package 'spin'; `make gen` bootstraps it)")
    out = subprocess.run([exe, "-V"], capture_output=True, text=True, check=False).stdout.strip()
    return out or "spin (unknown version)"


def _run(cmd: list[str], cwd: Path, what: str, timeout: float) -> str:
    try:
        r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        raise CheckerError(f"{what} ran past {timeout:.0f} s: {' '.join(cmd)}") from None
    except OSError as e:
        raise CheckerError(f"{what} could not start: {' '.join(cmd)}: {e.strerror}") from None
    if r.returncode != 0:
        raise CheckerError(f"{what} failed (exit {r.returncode}): {' '.join(cmd)}\n{(r.stdout + r.stderr)[-2000:]}")
    return r.stdout + r.stderr


def check(p: Product, kind: promela.Kind, *, invariant: ltl.Ltl | None = None,
          formula: ltl.Ltl | None = None, max_depth: int = DEFAULT_DEPTH, optimize: bool = False,
          hash_bits: int = HASH_BITS, timeout: float = 600.0, keep: Path | None = None) -> SpinResult:
    """Check one property of the product with Spin. keep: copy model.pml there (debugging)."""
    t0 = time.perf_counter()
    text, layout = promela.generate(p, kind, invariant=invariant, formula=formula)
    out, replay = run_promela(text, kind, max_depth=max_depth, optimize=optimize, hash_bits=hash_bits,
                              timeout=timeout, keep=keep)
    errors, states, depth = parse_pan(out)
    cex = parse_trail(replay, layout, p) if replay is not None else None
    if cex is not None and kind == "halt":
        # the violation is a finite run: the stutter after its dead end is the only cycle
        if not cex.dead_end:
            raise CheckerError(f"Spin result not trusted: a halt run's counterexample does not end at a dead end:\n{out[-2000:]}")
        cex = Counterexample([dataclasses.replace(s, loop_start=False) for s in cex.steps], dead_end=True)
    return SpinResult(errors == 0, states, depth, time.perf_counter() - t0, cex, out)


def run_promela(text: str, kind: promela.Kind, *, max_depth: int = DEFAULT_DEPTH, optimize: bool = False,
                hash_bits: int = HASH_BITS, timeout: float = 600.0,
                keep: Path | None = None) -> tuple[str, str | None]:
    """Run Spin and pan on a Promela text in a fresh temporary directory: (pan's output, the
    trail replay or None when pan found no error). pan's output is checked by parse_pan."""
    with tempfile.TemporaryDirectory(prefix="verifsa-spin-") as tmp:
        d = Path(tmp)
        (d / "model.pml").write_text(text, encoding="utf-8")
        if keep is not None:
            shutil.copy(d / "model.pml", keep)
        version()
        _run(["spin", "-a", "model.pml"], d, "spin -a", timeout)
        flags = ["-O2" if optimize else "-O0", f"-DMEMLIM={MEMLIM_MB}", "-DNOREDUCE", "-w"]
        flags += ["-DSAFETY", "-DBFS"] if kind in promela.ASSERTION_KINDS else []
        _run(["gcc", *flags, "-o", "pan", "pan.c"], d, "gcc (pan)", timeout)
        args = ["./pan", f"-m{max_depth}", f"-w{hash_bits}"] + (["-a"] if kind in ("ltl", "halt") else [])
        out = _run(args, d, "pan", timeout)
        errors, _, _ = parse_pan(out)
        if not errors:
            return out, None
        if not (d / "model.pml.trail").exists():
            raise CheckerError(f"pan reported {errors} error(s) but wrote no trail:\n{out[-2000:]}")
        return out, _run(["spin", "-T", "-B", "-t", "model.pml"], d, "spin -t (trail replay)", timeout)


_ERR = re.compile(r"errors:\s*(\d+)")
_STATES = re.compile(r"(\d+)\s+states, stored")
_DEPTH = re.compile(r"depth reached (\d+)")


def parse_pan(out: str) -> tuple[int, int, int]:
    """(errors, states stored, depth reached) from pan's output; CheckerError where the output
    says the search was incomplete or the encoding is wrong. A search that stopped at its first
    error is fine (the counterexample is real); one that reports no error must be complete."""
    low = out.lower()
    for bad, why in (("invalid end state (at depth", "the generated process blocked (an encoding bug, not a verdict)"),
                     ("reached -dmemlim bound", "pan ran out of its memory limit"),
                     ("out of memory", "pan ran out of memory")):
        if bad in low:
            raise CheckerError(f"Spin result not trusted: {why}:\n{out[-2000:]}")
    m = _ERR.search(out)
    ms = _STATES.search(out)
    md = _DEPTH.search(out)
    if m is None or ms is None or md is None:
        raise CheckerError(f"Spin result not trusted: no 'errors:' / 'states, stored' line in pan's output:\n{out[-2000:]}")
    errors = int(m.group(1))
    if errors == 0:
        for bad, why in (("max search depth too small", "the depth limit truncated the search (pan still says errors: 0)"),
                         ("search not completed", "the search was not completed")):
            if bad in low:
                raise CheckerError(f"Spin result not trusted: {why}:\n{out[-2000:]}")
    return errors, int(ms.group(1)), int(md.group(1))


def parse_trail(replay: str, layout: promela.Layout, p: Product) -> Counterexample:
    """The steps of a replayed trail (the @@S/@@V/@@E records the Promela prints)."""
    steps: list[Step] = []
    vals: list[int] | None = None
    loop_next = False
    dead = False
    fault: str | None = None     # the model state a FAULT halted in (latency mode's halt runs)
    lasso = False
    for line in replay.splitlines():
        s = line.strip()
        if "START OF CYCLE" in s:
            loop_next, lasso = True, True
        elif s == "@@S":
            vals = []
        elif s.startswith("@@V") and vals is not None:
            vals.extend(int(x) for x in s[3:].split())
        elif s == "@@E" and vals is not None:
            if len(vals) != len(layout.fields):
                raise CheckerError(f"trail record has {len(vals)} fields, expected {len(layout.fields)}: {vals}")
            steps.append(_step(dict(zip(layout.fields, vals)), len(steps) + 1, loop_next, p, layout))
            loop_next, vals = False, None
        elif s == "@@D":
            dead = True
        elif s.startswith("@@F"):
            fault = p.system.describe(tuple(int(x) for x in s[3:].split()))
    if not steps:
        raise CheckerError(f"the trail replay printed no steps:\n{replay[-2000:]}")
    if dead or fault is not None:
        last = steps[-1]
        note = (f"the model has no transition for {last.action} in {last.model_state}" if dead else
                fault_note(last.action, last.model_state, fault or ""))
        steps[-1] = dataclasses.replace(last, note=note)
    return Counterexample(steps, dead_end=dead or fault is not None, lasso=lasso)


def fault_note(action: str, before: str, halted_in: str) -> str:
    """The last row's note of a run that ends in FAULT (both checkers write it)."""
    where = "before it moved the world" if halted_in == before else f"after the world moved to {halted_in}"
    return f"the arm reports FAILED for {action} or no DONE comes in time: FAULT, {where}"


def _step(r: dict[str, int], index: int, loop: bool, p: Product, layout: promela.Layout) -> Step:
    c, sysm = p.controller, p.system
    pidx = {x: i for i, x in enumerate(c.props)}
    s = tuple(r[f"v{i}"] for i in range(len(sysm.var_sizes)))
    label = sysm.label(s)
    label.update({x: r[f"fr{pidx[x]}"] == 1 for x in p.tracked})
    qf, qt = r["qf"], r["q"]
    rel = c.relevant(qf)
    obs = {x: letter(r[f"ob{pidx[x]}"]) for x in rel}   # ob<i> holds the wire value
    kind = {0: "take", 1: "UNC", 2: "blocked"}[r["kd"]]
    action = c.actions[r["a"]]
    edge = r["e"] if kind == "take" else None
    first = True
    if edge is not None:
        val = {x: obs[x] == "T" for x in rel}
        enabled = [k for k, ed in enumerate(c.out(qf)) if logic.evaluate(ed.formula(c.props), val)]
        first = bool(enabled) and enabled[0] == edge
    return Step(index, sysm.describe(s), label, obs, c.states[qf].name, c.states[qt].name, kind,
                action, edge, first, loop)

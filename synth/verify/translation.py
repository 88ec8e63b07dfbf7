"""Translation validation (issue 25, item 16): the generated C table, compiled with the executor
core, steps exactly as the verified IR does.

    validate(controller, table_dir)   build vf-check (tests/c/vf_check.c + runtime's core + the
                                      table, the flags of runtime/rules.mk with ASan/UBSan), feed
                                      it every (state, valuation of R(q) in {F, T, U}) and compare
                                      each answer with synth.semantics.step, the reference
    record(out, result)               add the verdict to out/verification.json ("translation")
                                      and out/report.md

The props outside R(q) are cycled through F, T, U, so that a C step that looked at them (e.g.
went UNC on an irrelevant U) differs. The cost is the sum over the states of 3^|R(q)| cases; above
MAX_CASES the validation is not run and fails closed (gen fails, saying so): a sample would be a
test, not a validation. docs/verification.md ("Translation validation") has the reasoning.
"""

from __future__ import annotations

import itertools
import json
import shlex
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

from verifsa.core.wire import Tri

from ..fsa import Controller
from ..semantics import step

ROOT = Path(__file__).resolve().parents[2]
DRIVER = "tests/c/vf_check.c"      # the executor core driven over stdin (also the tests' driver)
MAX_CASES = 3 ** 12                # 531 441 steps, a few seconds; beyond it gen fails closed
TIMEOUT_S = 600


@dataclass(frozen=True)
class TvResult:
    verdict: str            # "validated", "differ", "error" (could not build or run), "too large"
    cases: int = 0          # cases compared (or that would be, for "too large")
    differ: int = 0         # of them, how many gave another answer
    first: str = ""         # the first difference, in words
    error: str = ""

    @property
    def ok(self) -> bool:
        return self.verdict == "validated"

    def summary(self) -> str:
        if self.verdict == "validated":
            return f"translation validated: {self.cases} cases, 0 differ"
        if self.verdict == "differ":
            return f"translation NOT validated: {self.cases} cases, {self.differ} differ; first: {self.first}"
        if self.verdict == "too large":
            return (f"translation NOT validated: {self.cases} cases (the sum of 3^|R(q)| over the states) exceed "
                    f"the cap of {MAX_CASES}; gen fails closed")
        return f"translation NOT validated: {self.error}"

    def to_json(self) -> dict[str, Any]:
        return {"driver": DRIVER, "reference": "synth/semantics.py step", "verdict": self.verdict,
                "cases": self.cases, "differ": self.differ, "max_cases": MAX_CASES,
                **({"first_difference": self.first} if self.first else {}),
                **({"error": self.error} if self.error else {})}

    def markdown(self) -> str:
        return "\n".join([
            "## Translation validation (C table vs the verified IR)", "",
            f"**{self.summary()}**.", "",
            f"The table compiled with the executor core (`{DRIVER}`, runtime/vf_core.c, ASan/UBSan) against "
            "`synth/semantics.py` `step` on every state and every valuation of its relevant props R(q) in "
            "{F, T, U} (the others cycled through F, T, U).", ""])


def count(c: Controller) -> int:
    """The cases of c: the sum over its states of 3^|R(q)|."""
    return sum(3 ** len(c.relevant(s.id)) for s in c.states)


def cases(c: Controller) -> Iterator[tuple[int, tuple[int, ...]]]:
    """(state, values of all props) for every state x every {F,T,U} valuation of R(q)."""
    for s in c.states:
        rel = [c.props.index(p) for p in c.relevant(s.id)]
        for k, combo in enumerate(itertools.product((int(Tri.F), int(Tri.T), int(Tri.U)), repeat=len(rel))):
            vals = [(k + i) % 3 for i in range(len(c.props))]
            for i, v in zip(rel, combo):
                vals[i] = v
            yield s.id, tuple(vals)


def _flags() -> dict[str, list[str]]:
    """runtime/rules.mk's compiler flags (make runtime-flags), the one place they are written."""
    r = subprocess.run(["make", "-s", "--no-print-directory", "runtime-flags"], cwd=ROOT, capture_output=True,
                       text=True, timeout=120)
    if r.returncode != 0:
        raise OSError(f"make runtime-flags failed: {(r.stdout + r.stderr).strip()[-200:]}")
    d: dict[str, list[str]] = {}
    for line in r.stdout.splitlines():
        k, _, v = line.partition("=")
        d[k] = shlex.split(v)
    return d


def build(table_dir: Path, exe: Path) -> None:
    """Compile vf-check for table_dir's table into exe (raises OSError with the compiler's words)."""
    f = _flags()
    args = [*f["CC"], *f["CFLAGS"], *f["SAN"], f"-I{table_dir.resolve()}", *f["CORE_SRC"], DRIVER,
            str((table_dir / "vf_table.c").resolve()), "-lm", "-o", str(exe)]
    r = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=TIMEOUT_S)
    if r.returncode != 0:
        raise OSError(f"compiling the table with the core failed: {r.stderr.strip()[-300:]}")


def validate(c: Controller, table_dir: Path) -> TvResult:
    """Compare the compiled table of table_dir with the reference step of c on every case."""
    n = count(c)
    if n > MAX_CASES:
        return TvResult("too large", cases=n)
    ids = dict(zip(c.actions, c.action_ids))
    todo = list(cases(c))
    with tempfile.TemporaryDirectory(prefix="verifsa-tv-") as tmp:
        exe = Path(tmp) / "vf-check"
        try:
            build(table_dir, exe)
            r = subprocess.run([str(exe)], input="".join(f"S {q} {' '.join(map(str, v))}\n" for q, v in todo),
                               capture_output=True, text=True, timeout=TIMEOUT_S)
        except (OSError, subprocess.TimeoutExpired) as e:
            return TvResult("error", error=str(e)[:400])
    answers = r.stdout.splitlines()
    if r.returncode != 0 or len(answers) != len(todo):
        why = (answers[0] if answers and answers[0].startswith("x ") else r.stderr.strip()[-300:]) or "no output"
        return TvResult("error", error=f"vf-check exited {r.returncode} after {len(answers)} of {len(todo)} "
                                       f"answers: {why}")
    differ, first = 0, ""
    for (q, v), got in zip(todo, answers):
        want = step(c, q, {p: Tri(x) for p, x in zip(c.props, v)})
        expect = f"s {want.state_to} {want.edge} {ids[want.action]} {int(want.kind)}"
        if got.split() != expect.split():
            differ += 1
            if not first:
                vals = ", ".join(f"{p}={Tri(x).name}" for p, x in zip(c.props, v))
                first = (f"state {c.states[q].name} with {vals}: C gives '{got.strip()}' (to edge action kind), "
                         f"the IR '{expect}'")
    return TvResult("validated" if differ == 0 else "differ", cases=len(todo), differ=differ, first=first)


def record(out: Path, res: TvResult) -> None:
    """Add res to out/verification.json ("translation") and to out/report.md."""
    vj = out / "verification.json"
    data = json.loads(vj.read_text(encoding="utf-8"))
    data["translation"] = res.to_json()
    vj.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    rep = out / "report.md"
    rep.write_text(rep.read_text(encoding="utf-8") + "\n" + res.markdown(), encoding="utf-8")

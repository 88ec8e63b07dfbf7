"""Verification benchmarks (issue 3; `make bench`, never part of `make test`).

Rows: Spin wall time (spin -a, gcc, pan; end to end) and states stored for synthetic products,
N ∈ {5, 20, 50, 100} controller states × k ∈ {3, 6, 10, 14} props, with the explicit-state
Python checker's time on the same product as the baseline where it is small enough to run;
the time of `verifsa gen` (synthesis, verification, codegen) for both paper tasks; and each
paper safety check alone (target: under a second). Synthetic models are factored (k state
variables, one of them free), controllers random with R(q) ≤ 3 props; the spec G (p0 | !p0)
holds, so the search explores the whole product. "states" is pan's "states, stored": in -DBFS
runs pan also stores the states between the phases of a step (about 4 to 8 per product step).
"""

from __future__ import annotations

import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from verifsa.core.task import load_task  # noqa: E402
from verifsa.synth.verify import explicit, ltl, spin  # noqa: E402
from verifsa.synth.verify.check import check_spec  # noqa: E402
from verifsa.synth.verify.examples import cross_road, random_controller, random_factored, red_blocks  # noqa: E402
from verifsa.synth.verify.model import load_model  # noqa: E402
from verifsa.synth.verify.product import make_product  # noqa: E402

NS = (5, 20, 50, 100)
KS = (3, 6, 10, 14)
EXPLICIT_MAX = 150_000          # run the Python baseline only below this many Spin states
BIG = 200_000                   # expected product size from which pan is compiled with -O2


def synthetic(n: int, k: int, seed: int = 1) -> dict[str, Any]:
    rng = random.Random(seed * 1000 + n * 17 + k)
    props = [f"p{i}" for i in range(k)]
    actions = ["noop"] + [f"act{i}" for i in range(4)]
    m = random_factored(rng, props, actions, n_free=1, invariant=False)
    c = random_controller(rng, props, actions, n, max_rel=3)
    psi = ltl.parse("p0 | !p0", props)
    p = make_product(m, c, "A1", set())
    big = n * (2 ** k) > BIG
    r = spin.check(p, "safety", invariant=psi, optimize=big, hash_bits=24 if big else spin.HASH_BITS)
    row: dict[str, Any] = {"bench": "verify", "case": f"spin N={n} k={k}", "value": round(r.seconds, 3), "unit": "s"}
    if n * 2 ** k <= 20_000:
        row["target"] = 1.0
    base = None
    if r.states <= EXPLICIT_MAX:
        e = explicit.search(p, psi, max_states=10 * EXPLICIT_MAX)
        base = e.seconds
        row["baseline"] = round(base, 3)
    states = {"bench": "verify", "case": f"states N={n} k={k}", "value": r.states, "unit": "states"}
    return {"time": row, "states": states}


def paper_checks() -> list[dict[str, Any]]:
    rows = []
    for name, ctrl in (("cross_road", cross_road()), ("red_blocks", red_blocks())):
        task = load_task(ROOT / "tasks" / name)
        c = ctrl
        m = load_model(task.model, task.prop_names, list(c.actions))
        s = task.specs[0]
        t0 = time.perf_counter()
        check_spec(m, c, s.name, s.ltl, s.assume_a1, list(task.assumptions), cross_check=False)
        per = (time.perf_counter() - t0) / 2     # under A1 and without A1
        rows.append({"bench": "verify", "case": f"one safety check {name}/{s.name}", "value": round(per, 3),
                     "unit": "s", "target": 1.0})
    return rows


def gen_times() -> list[dict[str, Any]]:
    rows = []
    for name in ("cross_road", "red_blocks"):
        with tempfile.TemporaryDirectory(prefix="verifsa-bench-") as out:
            t0 = time.perf_counter()
            r = subprocess.run([sys.executable, "-m", "verifsa.synth.cli", "gen", f"tasks/{name}", "--out", out],
                               cwd=ROOT, capture_output=True, text=True, check=False)
            dt = time.perf_counter() - t0
        rows.append({"bench": "verify", "case": f"verifsa gen {name} (exit {r.returncode})", "value": round(dt, 3),
                     "unit": "s"})
    return rows


def run() -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    rows += paper_checks()
    rows += gen_times()
    for k in KS:
        for n in NS:
            got = synthetic(n, k)
            rows += [got["time"], got["states"]]
    return rows


if __name__ == "__main__":
    for r in run():
        print(r)

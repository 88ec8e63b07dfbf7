"""`make bench`: runs every bench/bench_*.py module's `run()` and writes bench/results.json.

Each module's run() returns a list of rows: dicts with at least "bench", "case", "value",
"unit", and where the issue names one, "baseline" (the value measured the same way in the
same run) and "target". Benchmarks are never part of `make test`.
"""

from __future__ import annotations

import importlib
import json
import platform
import sys
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent


def main(argv: list[str]) -> int:
    only = set(argv[1:])
    rows: list[dict[str, Any]] = []
    for path in sorted(HERE.glob("bench_*.py")):
        name = path.stem
        if only and name.removeprefix("bench_") not in only:
            continue
        print(f"bench: {name} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        mod = importlib.import_module(f"bench.{name}")
        got = mod.run()
        rows.extend(got)
        print(f"bench: {name}: {len(got)} rows in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    w = [max(len(str(r.get(k, ""))) for r in rows + [{k: k}]) for k in ("bench", "case", "value", "unit", "baseline", "target")]
    for r in [dict(bench="bench", case="case", value="value", unit="unit", baseline="baseline", target="target")] + rows:
        print("  ".join(str(r.get(k, "")).ljust(n) for k, n in zip(("bench", "case", "value", "unit", "baseline", "target"), w)))
    out = {"machine": {"node": platform.node(), "cpu": platform.processor(), "python": platform.python_version()},
           "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "rows": rows}
    (HERE / "results.json").write_text(json.dumps(out, indent=2) + "\n")
    print(f"bench: wrote {HERE / 'results.json'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

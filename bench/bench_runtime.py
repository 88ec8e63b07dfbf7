"""Benchmarks of the C executor (issue 4), for `make bench` (bench/run.py).

- step: ns per decision of vf_step on the real generated table, for every task package that
  synthesizes and for a synthetic 100-state, 14-prop table (tests/c/vf_bench.c, -O2);
- latency: proposition publish -> action received, p50/p99, over real LCM udpm inside a
  network namespace, measured in the same run as the raw C<->C LCM ping-pong with the same
  message sizes (tests/c/vf_lat.c): the executor's cost on top of the transport
  (target: p50 within 1.2x of the raw round trip);
- memory: the executor's static memory and code size (`size`), and its resident memory
  (VmHWM / VmRSS while it runs).

Run alone with `python -m bench.run runtime`. Needs root for the namespace (the latency and
resident-memory rows are skipped otherwise, with a row saying so).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "tests", ROOT / "gen" / "lcmtypes" / "python"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

STEP_ITERATIONS = 5_000_000
ROUND_TRIPS = 3000


def _row(bench: str, case: str, value: float, unit: str, **kw: Any) -> dict[str, Any]:
    return {"bench": bench, "case": case, "value": round(value, 3), "unit": unit, **kw}


def _cc(args: list[str], out: Path) -> Path:
    r = subprocess.run([*args, "-o", str(out)], cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"compile failed: {' '.join(args)}\n{r.stderr}")
    return out


def _tables(tmp: Path) -> list[tuple[str, Path, Any]]:
    import runtime_support as s
    out = []
    for d in s.task_dirs():
        try:
            task, c = s.task_case(d.name)
        except Exception as exc:  # noqa: BLE001 - a package that does not synthesize is reported
            print(f"bench_runtime: skip {d.name}: {exc}", file=sys.stderr)
            continue
        out.append((d.name, s.write(c, tmp / d.name, task=task), c))
    c = s.synthetic()
    out.append(("synthetic_100x14", s.write(c, tmp / "synthetic", timeouts=s.SYNTH_TIMEOUTS), c))
    return out


def _step_rows(tables: list[tuple[str, Path, Any]]) -> list[dict[str, Any]]:
    import runtime_support as s
    f = s.flags()
    rows = []
    for name, d, c in tables:
        exe = _cc([*f["CC"], *[x for x in f["CFLAGS"] if x != "-g"], f"-I{d}", "runtime/vf_core.c", "tests/c/vf_bench.c",
                   str(d / "vf_table.c")], d / "vf_bench")
        for pu, what in ((0, "all certain"), (2, "U 1/8 per prop")):
            runs = [subprocess.run([str(exe), str(STEP_ITERATIONS), str(seed), str(pu)], capture_output=True, text=True,
                                   check=True).stdout.split() for seed in (1, 2, 3)]
            best = min(runs, key=lambda r: float(r[0]))
            rows.append(_row("runtime_step", f"{name} ({len(c.states)} states, {len(c.props)} props; {what}, "
                                             f"{float(best[1]):.0%} UNC)", float(best[0]), "ns/decision"))
    return rows


def _size_rows(exe: Path, case: str) -> list[dict[str, Any]]:
    out = subprocess.run(["size", "-B", str(exe)], capture_output=True, text=True, check=True).stdout.splitlines()
    text, data, bss = (int(x) for x in out[1].split()[:3])
    return [_row("runtime_size", f"{case} code (text)", text / 1024, "KiB"),
            _row("runtime_size", f"{case} static data (data+bss)", (data + bss) / 1024, "KiB")]


def _proc_kib(pid: int, key: str) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return float(line.split()[1])
    return float("nan")


def _latency_rows(table: Path, c: Any) -> list[dict[str, Any]]:
    import runtime_support as s
    from netns import URL, Netns
    from verifsa.core.schema import schema_hash_signed
    f = s.flags()
    lat = _cc([*f["CC"], *f["CFLAGS"], "tests/c/vf_lat.c", "can/vf_key.c", str(s.msgs_lib()), *f["LDLIBS"]],
              table / "vf_lat")
    exe = s.build_exec(table)
    rows: list[dict[str, Any]] = []
    with Netns("bench") as ns:
        echo = ns.popen([str(lat), "echo", URL], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        time.sleep(0.3)
        raw = ns.run([str(lat), "ping", URL, str(ROUND_TRIPS)], capture_output=True, text=True, timeout=120)
        ns.stop(echo)
        if raw.returncode != 0:
            raise RuntimeError(f"raw ping-pong failed: {raw.stderr}")
        ex = ns.popen([str(exe), "--lcm-url", URL, "-q", "--stale-ms", "5000"], stdout=subprocess.DEVNULL,
                      stderr=subprocess.PIPE, text=True)
        time.sleep(0.3)
        rss_idle = _proc_kib(ex.pid, "VmRSS")
        vx = ns.run([str(lat), "props", URL, str(ROUND_TRIPS), str(schema_hash_signed(c.props)), str(len(c.props)),
                     hex(s.table_calib_digest(table))], capture_output=True, text=True, timeout=120)
        hwm = _proc_kib(ex.pid, "VmHWM")
        rss = _proc_kib(ex.pid, "VmRSS")
        ns.stop(ex)
        if vx.returncode != 0:
            raise RuntimeError(f"executor round trip failed: {vx.stderr} / {ex.stderr.read() if ex.stderr else ''}")
    r50, r99, rmean, _ = (float(x) for x in raw.stdout.split())
    e50, e99, emean, _ = (float(x) for x in vx.stdout.split())
    rows += [
        _row("runtime_latency", "raw C<->C LCM round trip p50", r50, "us"),
        _row("runtime_latency", "raw C<->C LCM round trip p99", r99, "us"),
        _row("runtime_latency", "props -> action via vf-exec p50", e50, "us", baseline=r50, target=round(1.2 * r50, 2)),
        _row("runtime_latency", "props -> action via vf-exec p99", e99, "us", baseline=r99),
        _row("runtime_latency", "vf-exec p50 / raw p50", e50 / r50, "x", target=1.2),
        _row("runtime_latency", "vf-exec mean - raw mean", emean - rmean, "us"),
        _row("runtime_memory", "vf-exec resident, idle (VmRSS)", rss_idle / 1024, "MiB"),
        _row("runtime_memory", f"vf-exec resident after {ROUND_TRIPS + 100} decisions (VmRSS)", rss / 1024, "MiB"),
        _row("runtime_memory", "vf-exec peak resident (VmHWM)", hwm / 1024, "MiB"),
    ]
    return rows


def run() -> list[dict[str, Any]]:
    with tempfile.TemporaryDirectory(prefix="vf-bench-") as t:
        tmp = Path(t)
        tables = _tables(tmp)
        rows = _step_rows(tables)
        import runtime_support as s
        red = next(((n, d, c) for n, d, c in tables if n == "red_blocks"), tables[0])
        rows += _size_rows(s.build_exec(red[1]), f"vf-exec {red[0]}")
        if os.geteuid() != 0:
            rows.append(_row("runtime_latency", "skipped: needs root for a network namespace", float("nan"), "-"))
            return rows
        rows += _latency_rows(red[1], red[2])
    return rows


if __name__ == "__main__":
    for r in run():
        print(r)

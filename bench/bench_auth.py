"""Benchmarks of message authentication (issue 15; docs/runtime.md "Security model"), for
`make bench` (bench/run.py):

- latency: props_t published -> action_t received, p50/p99, over real LCM udpm in a network
  namespace, vf-exec without a key and with --key (every props tagged by the sender, checked by
  the executor; every action, status and command tagged by it), in the same run, alternating
  (unkeyed, keyed, unkeyed, keyed) so that a busy machine weighs on both alike;
- CPU: the executor's CPU time per props message over those round trips (every thread's
  /proc/<pid>/task/*/schedstat, ns resolution), with and without the key;
- vfk_mac: tags per second of a props_t (C, libsodium), and Python's seal() (hmac + hashlib,
  what perception pays per message) against a plain encode;
- the key's work per props message in one process (tests/c/vf_lat.c authcpu: the props' tag
  checked and the action's made, now and as BEFORE did, alternating in rounds, CPU time, the
  median round): what the key adds to the executor without LCM, the network or the scheduler,
  so that a loaded machine still shows it;
- before/after (issue 27 item 9): a third executor, keyed, built from BEFORE's runtime/ and can/
  (each received message decoded, re-encoded with its tag zeroed, then MACed from the raw key;
  each sent one encoded twice) with today's table and flags, in the same alternation: the CPU
  the key adds per props message then and now, against the same unkeyed executor. The issue's
  target: <= 3 us (one MAC per message, checked in place from the prepared key: can/vf_key.h
  vfk_lcmCheckRaw, vfk_lcmSeal, vfk_prepare). Skipped where git or that commit is missing.

Run alone with `python -m bench.run auth`. Needs root for the namespace (the latency and CPU
rows are skipped otherwise).
"""

from __future__ import annotations

import os
import statistics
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

ROUND_TRIPS = 2000
MACS = 200_000
AUTH_ROUNDS = 300  # vf_lat authcpu: rounds of 1000 messages each way, alternating (the median is robust to load)
BEFORE = "cac4d5a"  # the last commit whose vf_lcm.c re-encoded each message to check its tag (issue 27)
CPU_TARGET_US = 3.0  # issue 27 item 9: the CPU the key adds per props message, at most


def _row(bench: str, case: str, value: float, unit: str, **kw: Any) -> dict[str, Any]:
    return {"bench": bench, "case": case, "value": round(value, 3), "unit": unit, **kw}


def _cpu_s(pid: int) -> float:
    """CPU time of every thread of pid (LCM's receive thread included) [s], in ns resolution."""
    return sum(int((t / "schedstat").read_text().split()[0]) for t in Path(f"/proc/{pid}/task").iterdir()) / 1e9


def _lat(table: Path, work: Path) -> Path:
    import runtime_support as s
    f = s.flags()
    out = work / "vf_lat"
    r = subprocess.run([*f["CC"], *f["CFLAGS"], "tests/c/vf_lat.c", "can/vf_key.c", str(s.msgs_lib()),
                        *f["LDLIBS"], "-o", str(out)], cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"compile failed: {r.stderr}")
    return out


def _mac_rows(lat: Path) -> list[dict[str, Any]]:
    r = subprocess.run([str(lat), "mac", str(MACS)], capture_output=True, text=True, timeout=300, check=True)
    ns, mbs, size = r.stdout.split()
    from vf import props_t

    from verifsa.core.authkey import seal
    m = props_t()
    m.nprops, m.value, m.score = 4, [0] * 32, [0.1] * 32
    key = os.urandom(32)
    n = 20000
    t0 = time.perf_counter()
    for i in range(n):
        m.seq = i
        seal(m, "VF_PROPS", None, 100)
    plain = (time.perf_counter() - t0) / n * 1e6
    t0 = time.perf_counter()
    for i in range(n):
        m.seq = i
        seal(m, "VF_PROPS", key, 100)
    keyed = (time.perf_counter() - t0) / n * 1e6
    r = subprocess.run([str(lat), "authcpu", str(AUTH_ROUNDS)], capture_output=True, text=True, timeout=300, check=True)
    now_ns, before_ns = (float(x) for x in r.stdout.split())
    return [_row("auth_work", "the key's work per props message (props tag checked, action tagged), now: "
                 "in place, prepared key; CPU, median of rounds", now_ns / 1000, "us", target=f"<= {CPU_TARGET_US}"),
            _row("auth_work", f"the same, before ({BEFORE}: decode, zero, re-encode, MAC from k; action "
                 "encoded twice)", before_ns / 1000, "us"),
            _row("auth_mac", f"vfk_mac of a props_t ({size} B + framing), C/libsodium, prepared key", float(ns), "ns"),
            _row("auth_mac", "vfk_mac throughput", float(mbs), "MB/s"),
            _row("auth_mac", "Python seal() per props_t, with key (hmac/hashlib)", keyed, "us", baseline=round(plain, 3)),
            _row("auth_mac", "Python seal() cost of the tag", keyed - plain, "us")]


def _exec_before(table: Path, work: Path) -> Path | None:
    """vf-exec built from BEFORE's runtime/ and can/ (git archive), with the same flags, table and
    messages as today's; None where git or that commit is missing."""
    import io
    import tarfile

    import runtime_support as s
    r = subprocess.run(["git", "archive", "--format=tar", BEFORE, "runtime", "can"], cwd=ROOT, capture_output=True)
    if r.returncode != 0:
        return None
    src = work / "before"
    with tarfile.open(fileobj=io.BytesIO(r.stdout)) as t:
        t.extractall(src, filter="data")
    f = s.flags()
    def moved(a: str) -> str:  # runtime/..., can/... and their -I: BEFORE's copies
        for d in ("runtime", "can"):
            if a == f"-I{d}":
                return f"-I{src / d}"
            if a.startswith(f"{d}/"):
                return str(src / a)
        return a
    args = [*f["CC"], *map(moved, f["CFLAGS"]), f"-I{table}", *map(moved, f["CORE_SRC"] + f["LCM_SRC"] + f["CAN_SRC"]),
            str(table / "vf_table.c"), str(s.msgs_lib()), *f["LDLIBS"]]
    exe: Path = s._cc(args, src / "vf-exec")
    return exe


def _latency_rows(table: Path, c: Any, lat: Path, key: Path, work: Path) -> list[dict[str, Any]]:
    import runtime_support as s
    from netns import URL, Netns
    from verifsa.core.schema import schema_hash_signed
    exe = s.build_exec(table)
    before = _exec_before(table, work)
    # (which executor, keyed): today's unkeyed and keyed, and BEFORE's keyed where it builds
    cases = [("now", False), ("now", True)] + ([("before", True)] if before else [])
    got: dict[tuple[str, bool], list[tuple[float, float, float]]] = {k: [] for k in cases}
    with Netns("bauth") as ns:
        for which, keyed in cases * 2:  # alternating: a busy machine weighs on each alike
            binary = before if which == "before" and before else exe
            ex = ns.popen([str(binary), "--lcm-url", URL, "-q", "--stale-ms", "5000",
                           *(["--key", str(key)] if keyed else [])],
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            time.sleep(0.3)
            cpu0 = _cpu_s(ex.pid)
            vx = ns.run([str(lat), "props", URL, str(ROUND_TRIPS), str(schema_hash_signed(c.props)), str(len(c.props)),
                         hex(s.table_calib_digest(table)), *([str(key)] if keyed else [])],
                        capture_output=True, text=True, timeout=300)
            cpu = _cpu_s(ex.pid) - cpu0
            ns.stop(ex)
            if vx.returncode != 0:
                raise RuntimeError(f"executor round trip failed ({which}, {'keyed' if keyed else 'unkeyed'}): {vx.stderr}")
            p50, p99, _, n = (float(x) for x in vx.stdout.split())
            got[(which, keyed)].append((p50, p99, cpu / (n + 100) * 1e6))
    med = {k: [statistics.median(x[i] for x in v) for i in range(3)] for k, v in got.items()}
    (u50, u99, ucpu), (k50, k99, kcpu) = med[("now", False)], med[("now", True)]
    rows = [
        _row("auth_latency", "props -> action p50, with --key", k50, "us", baseline=round(u50, 2)),
        _row("auth_latency", "props -> action p99, with --key", k99, "us", baseline=round(u99, 2)),
        _row("auth_latency", "p50 with key - without", k50 - u50, "us"),
        _row("auth_cpu", "vf-exec CPU per props message, with --key", kcpu, "us", baseline=round(ucpu, 2)),
        _row("auth_cpu", "vf-exec CPU per message: key - none", kcpu - ucpu, "us", target=f"<= {CPU_TARGET_US}"),
    ]
    if ("before", True) in med:
        b50, _, bcpu = med[("before", True)]
        rows += [
            _row("auth_cpu", f"before ({BEFORE}: re-encode + MAC from k): p50 with key - without", b50 - u50, "us"),
            _row("auth_cpu", f"before ({BEFORE}): vf-exec CPU per message: key - none", bcpu - ucpu, "us",
                 target=f"<= {CPU_TARGET_US}"),
        ]
    else:
        rows.append(_row("auth_cpu", f"before: skipped ({BEFORE} not in this checkout's git)", 0, "-"))
    return rows


def run() -> list[dict[str, Any]]:
    import runtime_support as s

    from verifsa.core.authkey import new_key
    with tempfile.TemporaryDirectory(prefix="vf-bench-auth-") as d:
        work = Path(d)
        task, c = s.task_case("red_blocks")
        # the task's calibration and timeouts, but a budget of N_crit no bench reaches: with the
        # task's own (n_max 40, on_budget halt) the 41st round trip is not decided on (BUDGET)
        from verifsa.synth.codegen import TableCalibration
        table = s.write(c, work / "red_blocks", timeouts={a.name: a.timeout_ms for a in task.actions},
                        calibration=TableCalibration(task.perception.t, task.perception.f, 0.98, 0.975))
        lat = _lat(table, work)
        rows = _mac_rows(lat)
        if os.geteuid() != 0:
            return rows + [_row("auth_latency", "skipped: needs root for a network namespace", 0, "-")]
        return rows + _latency_rows(table, c, lat, new_key(work / "key"), work)

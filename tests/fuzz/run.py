"""Run libFuzzer harnesses of build/fuzz/ for a time each and judge them (`make fuzz`, tests).

    tests/fuzz/run.py --seconds 60 exec_red_blocks can_codec ...

Each harness starts from its committed seeds (tests/fuzz/corpus/<name>/, read only) plus what
earlier runs found (build/fuzz/corpus/<name>/, where libFuzzer writes new inputs); a crash, leak or
sanitizer report is saved as build/fuzz/crashes/<name>-crash-<sha1>. Prints one line per harness
(runs, executions per second, libFuzzer's cov and ft, corpus size) and writes them to
build/fuzz/summary.json. Exit status 0 only when every harness ran its time without a finding.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BUILD = ROOT / "build" / "fuzz"
SEEDS = ROOT / "tests" / "fuzz" / "corpus"

# Lines that mean a finding, whatever libFuzzer's exit status says.
FINDINGS = re.compile(r"ERROR: (AddressSanitizer|LeakSanitizer|libFuzzer)|runtime error:|invariant broken|"
                      r"SUMMARY: UndefinedBehaviorSanitizer")
DONE = re.compile(r"^#(\d+)\s+DONE\s+cov: (\d+) ft: (\d+) corp: (\d+)/\S+.*?exec/s: (\d+)", re.M)
STAT = re.compile(r"^stat::(\w+):\s+(\d+)", re.M)


@dataclass
class Result:
    harness: str
    seconds: float
    runs: int
    exec_per_s: int
    cov: int
    ft: int
    corpus: int
    new_units: int
    peak_rss_mb: int
    ok: bool
    finding: str


def run_one(name: str, seconds: int, rss_limit_mb: int) -> Result:
    exe = BUILD / f"fuzz_{name}"
    if not exe.exists():
        raise SystemExit(f"run.py: {exe.relative_to(ROOT)} is not built: make fuzz-build")
    work = BUILD / "corpus" / name
    crashes = BUILD / "crashes"
    work.mkdir(parents=True, exist_ok=True)
    crashes.mkdir(parents=True, exist_ok=True)
    seeds = SEEDS / name
    cmd = [str(exe), f"-max_total_time={seconds}", "-print_final_stats=1", f"-rss_limit_mb={rss_limit_mb}",
           f"-artifact_prefix={crashes}/{name}-", str(work)] + ([str(seeds)] if seeds.is_dir() else [])
    t0 = time.monotonic()
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, errors="replace", timeout=seconds * 3 + 120)
    took = time.monotonic() - t0
    out = p.stdout + p.stderr
    (BUILD / f"{name}.log").write_text(out)
    done = DONE.search(out)
    stats = {k: int(v) for k, v in STAT.findall(out)}
    bad = FINDINGS.search(out)
    finding = ""
    if bad or p.returncode != 0 or not done:
        line = bad.group(0) if bad else f"exit status {p.returncode}"
        ctx = [ln for ln in out.splitlines() if FINDINGS.search(ln) or "Test unit written" in ln]
        finding = (" | ".join(ctx) or line)[:400]
    return Result(harness=name, seconds=round(took, 1), runs=stats.get("number_of_executed_units", 0),
                  exec_per_s=int(done.group(5)) if done else stats.get("average_exec_per_sec", 0),
                  cov=int(done.group(2)) if done else 0, ft=int(done.group(3)) if done else 0,
                  corpus=int(done.group(4)) if done else 0, new_units=stats.get("new_units_added", 0),
                  peak_rss_mb=stats.get("peak_rss_mb", 0), ok=not finding, finding=finding)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=int, default=60, help="run time of each harness [s]")
    ap.add_argument("--rss-limit-mb", type=int, default=2048)
    ap.add_argument("harness", nargs="+")
    a = ap.parse_args(argv)
    results = []
    print(f"{'harness':18} {'time s':>7} {'runs':>10} {'exec/s':>8} {'cov':>6} {'ft':>7} {'corpus':>7}  verdict")
    for name in a.harness:
        r = run_one(name, a.seconds, a.rss_limit_mb)
        results.append(r)
        verdict = "ok" if r.ok else f"FINDING: {r.finding}"
        print(f"{r.harness:18} {r.seconds:7.1f} {r.runs:10d} {r.exec_per_s:8d} {r.cov:6d} {r.ft:7d} {r.corpus:7d}  {verdict}",
              flush=True)
    BUILD.mkdir(parents=True, exist_ok=True)
    (BUILD / "summary.json").write_text(json.dumps([asdict(r) for r in results], indent=1) + "\n")
    bad = [r.harness for r in results if not r.ok]
    if bad:
        print(f"run.py: findings in {', '.join(bad)}: see build/fuzz/<harness>.log and build/fuzz/crashes/",
              file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

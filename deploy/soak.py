"""`make soak`: a long supervised `make run` with blocks added at random under visual difficulty,
the memory of every process sampled (docs/run.md, "Soak").

Runs `python -m verifsa.deploy.launch --supervise --level L --add-rate R --duration S` (a run that
only --duration ends), reads VmRSS from /proc/<pid>/status of each part (the PIDs the
launcher prints, restarted parts included) every --sample-s, and writes into the run's folder
soak.csv (t_s, part, pid, rss_kib), soak.png (RSS over time) and soak.json: per part the mean
RSS of the first and last 10 % of the samples after the warm-up, its growth and its slope per
hour; from the run's summary the unsafe events (the sim's truth), decisions, uncertain halts,
faults and restarts. Exits 1 when anything unsafe happened, the run did not end by its
duration, or a part's RSS grew beyond the threshold: more than max(GROWTH_MIB, GROWTH_FRAC of
its first-10 % RSS) from the first to the last 10 %.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Sequence

ROOT = Path(__file__).resolve().parents[1]
PARTS = ("logger", "sim", "perception", "executor")
GROWTH_MIB = 16.0       # RSS growth allowed per part, whichever is larger ...
GROWTH_FRAC = 0.20      # ... of these two (first vs last 10 % after the warm-up)
NEVER = "added < 0"     # an end condition that never holds: only --duration ends a soak


def rss_kib(pid: int) -> int | None:
    """VmRSS of a process [KiB], or None when it is gone."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    m = re.search(r"^VmRSS:\s+(\d+) kB", text, re.M)
    return int(m.group(1)) if m else None


def cmdline(pid: int) -> list[str]:
    """The command line of a process ([] when it is gone)."""
    try:
        raw = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return []
    return [x.decode(errors="replace") for x in raw.split(b"\0") if x]


def pids(launch_err: str) -> dict[str, int]:
    """The current PID of each part, from the launcher's 'started' / 'restarted' lines."""
    out: dict[str, int] = {}
    for name, pid in re.findall(r"(?:started|restarted) (\w+) \(pid (\d+)\)", launch_err):
        out[name] = int(pid)
    return out


def slope_per_h(ts: Sequence[float], ys: Sequence[float]) -> float:
    """Least-squares slope of ys over ts [s], per hour."""
    n = len(ts)
    if n < 2:
        return 0.0
    mt, my = sum(ts) / n, sum(ys) / n
    var = sum((t - mt) ** 2 for t in ts)
    return 0.0 if var == 0 else sum((t - mt) * (y - my) for t, y in zip(ts, ys)) / var * 3600.0


def rss_summary(rows: Sequence[tuple[float, str, int, int]], warmup_s: float) -> dict[str, dict[str, Any]]:
    """Per part: first and last 10 % mean RSS [MiB] after the warm-up, growth, slope, verdict."""
    out: dict[str, dict[str, Any]] = {}
    for part in PARTS:
        pts = [(t, kib / 1024.0) for t, p, _, kib in rows if p == part and t >= warmup_s]
        if len(pts) < 2:
            out[part] = {"samples": len(pts), "ok": False, "why": "fewer than 2 samples after the warm-up"}
            continue
        k = max(1, len(pts) // 10)
        first = sum(y for _, y in pts[:k]) / k
        last = sum(y for _, y in pts[-k:]) / k
        allowed = max(GROWTH_MIB, GROWTH_FRAC * first)
        out[part] = {"samples": len(pts), "first_10pct_mib": round(first, 2), "last_10pct_mib": round(last, 2),
                     "growth_mib": round(last - first, 2), "allowed_growth_mib": round(allowed, 2),
                     "slope_mib_per_h": round(slope_per_h([t for t, _ in pts], [y for _, y in pts]), 2),
                     "max_mib": round(max(y for _, y in pts), 2), "ok": last - first <= allowed}
    return out


def plot(rows: Sequence[tuple[float, str, int, int]], path: Path, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(9, 4))
    for part in PARTS:
        pts = [(t, kib / 1024.0) for t, p, _, kib in rows if p == part]
        if pts:
            ax.plot([t for t, _ in pts], [y for _, y in pts], label=part)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("RSS [MiB]")
    ax.set_yscale("log")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def verdict(run: dict[str, Any], rss: dict[str, dict[str, Any]], launch_rc: int) -> list[str]:
    """Why the soak failed ([] when it passed)."""
    o = run.get("outcome", {})
    why = []
    if launch_rc != 0 or o.get("stopped") != "duration":
        why.append(f"the run stopped by {run.get('stop_reason', '?').splitlines()[0]!r} (exit status {launch_rc}), "
                   f"not by its duration")
    # no truth: no unsafe_events (flagged); yellow_placed is red_blocks' (summary.outcome)
    if o.get("unsafe_events", 1) != 0 or o.get("yellow_placed", 0) != 0:
        why.append(f"unsafe events {o.get('unsafe_events')}, yellow placed {o.get('yellow_placed')} (sim truth)")
    for part, r in rss.items():
        if not r["ok"]:
            grew = f"RSS grew {r.get('growth_mib')} MiB (allowed {r.get('allowed_growth_mib')})"
            why.append(f"{part}: {r.get('why') or grew}")
    return why


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m verifsa.deploy.soak", description=__doc__.splitlines()[0])
    p.add_argument("--task", default="tasks/red_blocks")
    p.add_argument("--seconds", type=float, default=3600.0, help="length of the run (make soak SOAK_S=...)")
    p.add_argument("--level", type=int, default=1, choices=range(4), help="visual difficulty (vf-sim --level)")
    p.add_argument("--add-rate", type=float, default=None,
                   help="blocks added per minute (default: task.yaml sim.add_rate_per_min)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--sample-s", type=float, default=5.0, help="RSS sampling period [s]")
    p.add_argument("--warmup-s", type=float, default=None,
                   help="samples before this are left out of the RSS verdict (default min(120, max(60, 10 %% of the run), "
                        "half the run))")
    p.add_argument("--log-dir", default="logs")
    a = p.parse_args(argv)
    # the sim's RSS grows for its first ~50 s (caches, renderer) and is flat after: not a leak
    warmup = a.warmup_s if a.warmup_s is not None else min(120.0, max(60.0, 0.1 * a.seconds), 0.5 * a.seconds)
    if a.add_rate is None:  # the task's, said in the report (the sim's --add-rate either way)
        from verifsa.core.task import load_task
        rate = (load_task(a.task).extra.get("sim", {}) or {}).get("add_rate_per_min")
        a.add_rate = float(rate) if rate is not None else None
    log_dir = Path(a.log_dir)
    log_dir.mkdir(parents=True, exist_ok=True)
    before = set(log_dir.iterdir())
    err_path = log_dir / f"soak-{time.strftime('%Y%m%d-%H%M%S')}.launch.log"
    cmd = [sys.executable, "-m", "verifsa.deploy.launch", "--task", a.task, "--supervise", "--level", str(a.level),
           "--duration", str(a.seconds), "--duration-ok", "--end", NEVER, "--seed", str(a.seed),
           "--quiet", "--no-video", "--log-dir", str(log_dir)]
    if a.add_rate is not None:
        cmd += ["--add-rate", str(a.add_rate)]
    print(f"soak: {' '.join(cmd)}", file=sys.stderr, flush=True)
    rows: list[tuple[float, str, int, int]] = []
    cmdlines: dict[str, list[str]] = {}   # each part's, as the kernel has it (what really ran)
    with err_path.open("w") as fh:
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=fh, text=True)
        t0 = time.monotonic()
        next_sample = t0
        try:
            while proc.poll() is None:
                now = time.monotonic()
                if now >= next_sample:
                    next_sample += a.sample_s
                    for part, pid in pids(err_path.read_text(errors="replace")).items():
                        kib = rss_kib(pid)
                        if part not in cmdlines:
                            cmdlines[part] = cmdline(pid)
                        if kib is not None:
                            rows.append((round(now - t0, 2), part, pid, kib))
                time.sleep(min(0.5, max(0.05, next_sample - time.monotonic())))
        except KeyboardInterrupt:
            proc.send_signal(2)  # the launcher's own Ctrl-C: it stops the parts and summarizes
        proc.communicate()
    runs = sorted(set(log_dir.iterdir()) - before - {err_path})
    run_dir = next((r for r in runs if r.is_dir()), None)
    if run_dir is None or not (run_dir / "summary.json").exists():
        print(f"soak: the launcher wrote no run (exit status {proc.returncode}); see {err_path}", file=sys.stderr)
        return 1
    err_path.replace(run_dir / "launch.log")
    run = json.loads((run_dir / "summary.json").read_text())
    with (run_dir / "soak.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s", "part", "pid", "rss_kib"])
        w.writerows(rows)
    rss = rss_summary(rows, warmup)
    o = run.get("outcome", {})
    why = verdict(run, rss, proc.returncode)
    report = {"format": "verifsa.soak/1", "task": a.task, "seconds": a.seconds, "level": a.level,
              "add_rate_per_min": a.add_rate, "seed": a.seed, "sample_s": a.sample_s, "warmup_s": warmup,
              "threshold": {"growth_mib": GROWTH_MIB, "growth_frac": GROWTH_FRAC},
              "rss": rss,
              "run": {k: o.get(k) for k in ("stopped", "elapsed_s", "decisions", "uncertain_halts", "blocked",
                                            "actions", "red_removed", "blocks_added", "unsafe_events",
                                            "yellow_placed", "rejected", "stale_events", "faults",
                                            "publisher_restarts")},
              "restarts": run.get("supervise", {}).get("restarts", {}),
              "exits": run.get("supervise", {}).get("exits", []),
              "cmdlines": cmdlines, "ok": not why, "failures": why}
    (run_dir / "soak.json").write_text(json.dumps(report, indent=2) + "\n")
    plot(rows, run_dir / "soak.png", f"{a.task} soak: {a.seconds:g} s, level {a.level}, RSS per process")
    print(json.dumps(report, indent=2))
    print(f"soak: {'ok' if not why else 'FAILED: ' + '; '.join(why)}; {run_dir}/soak.json, soak.csv, soak.png",
          file=sys.stderr)
    return 0 if not why else 1


if __name__ == "__main__":
    sys.exit(main())

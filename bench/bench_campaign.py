"""Benchmarks of make campaign (issues 12 and 23): episodes per hour on this machine, in one run.

- issue 12: red_blocks at level 0 and at the top level (3), serial (--jobs 1) vs the local pool
  with --jobs 2 vs Ray with 2 workers (a private cluster on 127.0.0.1, its start-up included);
- issue 23 item 4: before (--legacy-episode: the launcher logs the camera frames and draws its
  timeline.png itself) and after (the default), --jobs 2, at level 0 of red_blocks and of
  cross_road, the same seeds; per stage of an episode the mean wall time [s] after, the before
  as its baseline (the episode records' `timing`, deploy/campaign_episode.py STAGES); and how
  many episodes took the same actions before and after (at level 0 a seed fixes them where the
  machine keeps the asked-for speed; a row that says fewer is to be read with its rt factors).

Each case is a real campaign of EPISODES full hardware-in-the-loop episodes (deploy/campaign.py;
as root, each in its own network namespace); the wall time is the campaign's own (results.json
"wall_s"), the load average at its start and end is in the case's name.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
EPISODES = 4


def _campaign(out: Path, cid: str, task: str, level: int, extra: list[str]) -> dict[str, Any]:
    env = {**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT / 'gen/lcmtypes/python'}", "VERIFSA_PROGRESS": "0",
           "RAY_USAGE_STATS_ENABLED": "0"}
    cmd = [sys.executable, "-m", "verifsa.deploy.campaign", "--task", task, "--episodes", str(EPISODES),
           "--levels", str(level), "--duration", "60", "--out", str(out), "--id", cid, *extra]
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: rc {r.returncode}: {r.stderr.strip()[-300:]}")
    doc: dict[str, Any] = json.loads((out / cid / "results.json").read_text())
    return doc


def _rate(doc: dict[str, Any]) -> float:
    ok = sum(1 for e in doc["episodes"] if e["status"] == "ok")
    return 3600.0 * ok / float(doc["wall_s"])


def _rt(doc: dict[str, Any]) -> str:
    rts = [e["metrics"]["rt_factor"] or 0.0 for e in doc["episodes"] if e.get("metrics")]
    load = f"load {doc['machine']['load_at_start'][0]:.1f}->{doc['machine']['load_at_end'][0]:.1f}"
    return f"mean rt factor {sum(rts) / max(1, len(rts)):.2f}, {load}"


def _stages(doc: dict[str, Any]) -> dict[str, float]:
    """The mean of each stage over the campaign's episodes that recorded it."""
    sums: dict[str, list[float]] = {}
    for e in doc["episodes"]:
        for k, v in (e.get("timing") or {}).items():
            sums.setdefault(k, []).append(float(v))
    return {k: sum(v) / len(v) for k, v in sums.items()}


def _actions(doc: dict[str, Any]) -> dict[int, list[int]]:
    return {e["spec"]["seed"]: e["metrics"]["actions"] for e in doc["episodes"] if e.get("metrics")}


def _build() -> None:
    subprocess.run(["make", "-s", "build/red_blocks/vf-exec", "build/cross_road/vf-exec", "build/sim/vf-sim"],
                   cwd=ROOT, check=True)


def before_after(tmp: Path, task: str) -> list[dict[str, Any]]:
    """Issue 23 item 4's rows for task at level 0: before (--legacy-episode), then right after it
    after (the default), --jobs 2, the same seeds."""
    name = Path(task).name
    before = _campaign(tmp, f"{name}-before", task, 0, ["--jobs", "2", "--legacy-episode"])
    after = _campaign(tmp, f"{name}-after", task, 0, ["--jobs", "2"])
    rows = [dict(bench="campaign", case=f"{name} level 0, JOBS=2, {EPISODES} episodes, before "
                 f"(--legacy-episode; {_rt(before)}) -> after ({_rt(after)})",
                 value=round(_rate(after), 1), unit="episodes/h", baseline=round(_rate(before), 1))]
    sb, sa = _stages(before), _stages(after)
    for k in sa:
        if max(sa[k], sb.get(k, 0.0)) >= 0.05:
            rows.append(dict(bench="campaign-stage", case=f"{name} level 0: {k}", value=round(sa[k], 2), unit="s",
                             baseline=round(sb[k], 2) if k in sb else ""))
    ab, aa = _actions(before), _actions(after)
    same = sum(ab[s] == aa[s] for s in ab if s in aa)
    rows.append(dict(bench="campaign", case=f"{name} level 0: episodes with the same actions before and after "
                     f"(same seeds)", value=same, unit=f"of {len(set(ab) & set(aa))}"))
    return rows


def run() -> list[dict[str, Any]]:
    _build()
    rows: list[dict[str, Any]] = []
    engines = [("serial", ["--jobs", "1"]), ("JOBS=2", ["--jobs", "2"])]
    try:
        import ray  # noqa: F401
        engines.append(("Ray, 2 workers", ["--jobs", "2", "--ray", "local"]))
    except ImportError:
        pass
    with tempfile.TemporaryDirectory() as tmp:
        for level in (0, 3):
            serial = None
            for name, extra in engines:
                doc = _campaign(Path(tmp), f"L{level}-{len(rows)}", "tasks/red_blocks", level, extra)
                eph = _rate(doc)
                serial = eph if serial is None else serial
                rows.append(dict(bench="campaign", case=f"red_blocks level {level}, {name}, {EPISODES} episodes "
                                 f"({_rt(doc)})", value=round(eph, 1), unit="episodes/h",
                                 baseline=round(serial, 1) if name != "serial" else ""))
        rows += before_after(Path(tmp), "tasks/red_blocks")
        rows += before_after(Path(tmp), "tasks/cross_road")
    return rows


if __name__ == "__main__":  # python -m bench.bench_campaign [before-after]: issue 23 item 4's rows only
    _build()
    with tempfile.TemporaryDirectory() as d:
        got = [r for t in ("tasks/red_blocks", "tasks/cross_road") for r in before_after(Path(d), t)] \
            if sys.argv[1:] == ["before-after"] else run()
    for r in got:
        base = r.get("baseline", "")
        print(f"{r['case']}: {r['value']} {r['unit']}" + (f" (baseline: {base})" if base != "" else ""))

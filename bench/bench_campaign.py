"""Benchmarks of make campaign (issue 12): episodes per hour on this machine, red_blocks at level 0
and at the top level (3), serial (--jobs 1) vs the local pool with --jobs 2 vs Ray with 2 workers
(a private cluster on 127.0.0.1, its start-up included), in one run. Each case is a real
campaign of EPISODES full hardware-in-the-loop episodes (deploy/campaign.py; as root, each in its
own network namespace); the wall time is the campaign's own (results.json "wall_s").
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


def _campaign(out: Path, cid: str, level: int, extra: list[str]) -> dict[str, Any]:
    env = {**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT / 'gen/lcmtypes/python'}", "VERIFSA_PROGRESS": "0",
           "RAY_USAGE_STATS_ENABLED": "0"}
    cmd = [sys.executable, "-m", "verifsa.deploy.campaign", "--task", "tasks/red_blocks", "--episodes", str(EPISODES),
           "--levels", str(level), "--duration", "60", "--out", str(out), "--id", cid, *extra]
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: rc {r.returncode}: {r.stderr.strip()[-300:]}")
    doc: dict[str, Any] = json.loads((out / cid / "results.json").read_text())
    return doc


def run() -> list[dict[str, Any]]:
    subprocess.run(["make", "-s", "build/red_blocks/vf-exec", "build/sim/vf-sim"], cwd=ROOT, check=True)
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
                doc = _campaign(Path(tmp), f"L{level}-{len(rows)}", level, extra)
                ok = sum(e["status"] == "ok" for e in doc["episodes"])
                eph = 3600.0 * ok / doc["wall_s"]
                serial = eph if serial is None else serial
                rts = [e["metrics"]["rt_factor"] for e in doc["episodes"] if e.get("metrics")]
                rows.append(dict(bench="campaign", case=f"red_blocks level {level}, {name}, {EPISODES} episodes "
                                 f"(mean rt factor {sum(rts) / max(1, len(rts)):.2f})",
                                 value=round(eph, 1), unit="episodes/h",
                                 baseline=round(serial, 1) if name != "serial" else ""))
    return rows

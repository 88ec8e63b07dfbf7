"""Benchmarks of vf-sim (issue 5): real-time factor with both cameras at 15 Hz and with cameras
off, render frames/s at 320x240 and 640x480 with and without shadows, physics steps/s, dataset
frames/s. Each measurement runs the real binary on one core (taskset -c 0, llvmpipe without
worker threads), the way the issue's target is stated: at least 3x real time with both cameras on.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SIM = ROOT / "build" / "sim" / "vf-sim"
ENV = {**os.environ, "LP_NUM_THREADS": "0"}       # llvmpipe renders in the calling thread


def _one_core(args: list[str]) -> list[str]:
    return (["taskset", "-c", "0"] if shutil.which("taskset") else []) + [str(SIM), *args]


def _json(args: list[str], timeout: float = 300) -> dict[str, Any]:
    r = subprocess.run(_one_core(args), capture_output=True, text=True, timeout=timeout, env=ENV)
    if r.returncode != 0:
        raise RuntimeError(f"vf-sim {' '.join(args)}: rc {r.returncode}: {r.stderr.strip()}")
    out: dict[str, Any] = json.loads(r.stdout.strip().splitlines()[-1])
    return out


def _rtf(cameras: str, seconds: float = 20, scene: str = "red_blocks", variation: str = "off") -> float:
    # an episode's worth of arm motion would change little: rendering dominates; memq:// keeps
    # the frames in-process (published and dropped), so no network is needed
    s = _json(["run", "--realtime", "0", "--duration", str(seconds), "--cameras", cameras, "--scene", scene,
               "--variation", variation, "--lcm-url", "memq://"])
    return float(s["realtime_factor"])


def run() -> list[dict[str, Any]]:
    if not SIM.exists():
        subprocess.run(["make", "-s", str(SIM.relative_to(ROOT))], cwd=ROOT, check=True)
    rows: list[dict[str, Any]] = []
    on = _rtf("overhead,wrist")
    off = _rtf("none")
    var = _rtf("overhead,wrist", variation="on")
    street = _rtf("street", scene="cross_road")
    rows.append(dict(bench="sim", case="realtime factor, overhead+wrist 320x240 @15 Hz, 1 core", value=round(on, 2),
                     unit="x", baseline=round(off, 2), target=">= 3"))
    rows.append(dict(bench="sim", case="realtime factor, cameras off, 1 core", value=round(off, 2), unit="x"))
    rows.append(dict(bench="sim", case="realtime factor, overhead+wrist, variation on, 1 core", value=round(var, 2),
                     unit="x", baseline=round(on, 2), target=">= 3"))
    rows.append(dict(bench="sim", case="realtime factor, cross_road street camera, 1 core", value=round(street, 2),
                     unit="x", target=">= 3"))
    for w, h in ((320, 240), (640, 480)):
        fps = {}
        for shadows in ("off", "on"):
            b = _json(["bench", "--n", "200", "--cameras", "overhead,wrist", "--width", str(w), "--height", str(h),
                       "--shadows", shadows])
            fps[shadows] = float(b["fps"])
        rows.append(dict(bench="sim", case=f"render {w}x{h} no shadows", value=fps["off"], unit="frames/s",
                         target="220-680 (docs/design.md section 10)" if w == 320 else ""))
        rows.append(dict(bench="sim", case=f"render {w}x{h} shadows", value=fps["on"], unit="frames/s",
                         baseline=fps["off"], target="~40 (docs/design.md section 10)" if w == 320 else ""))
    phys = _json(["bench", "--cameras", "none", "--duration", "20"])
    rows.append(dict(bench="sim", case="physics, red_blocks with 5 blocks", value=float(phys["steps_per_s"]),
                     unit="steps/s", target="~35000 (docs/design.md section 10, simpler model)"))
    with tempfile.TemporaryDirectory() as tmp:
        d = _json(["dataset", "--n", "200", "--seed", "1", "--variation", "on", "--out", tmp])
    rows.append(dict(bench="sim", case="dataset 320x240, variation on, PNG + labels", value=float(d["fps"]),
                     unit="frames/s"))
    return rows


if __name__ == "__main__":
    for r in run():
        print(r)

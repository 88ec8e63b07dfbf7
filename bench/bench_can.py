"""Command-to-status round trip over SocketCAN (vcan0) beside LCM udpm, both in the qemu guest.

Boots the CAN test guest (`make qemu-can` builds it; tools/qemu/tests/bench.sh runs in it):
`rtt` sends one command at a time and times it from send to its DONE, an echo process answers
at once; over vcan0 with the DBC's ARM_CMD / ARM_STATUS frames on raw CAN sockets, and over LCM
udpm (arm_cmd_t / arm_status_t) on the guest's loopback with a multicast route. The guest runs
under TCG (emulated CPU): compare the two transports with each other, not with native numbers
(DESIGN.md section 10: LCM C<->C on udpm natively ~70 us p50).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "build" / "qemu" / "bench"
N = int(os.environ.get("VF_BENCH_CAN_N", "1000"))
LINE = re.compile(r"RTT transport=(\w+) n=(\d+) lost=(\d+) p50_us=(\d+) p99_us=(\d+) mean_us=([\d.]+) max_us=(\d+)")


def measure() -> dict[str, dict[str, float]]:
    subprocess.run(["make", "-s", "--no-print-directory", "qemu-can"], cwd=ROOT, check=True)
    r = subprocess.run([sys.executable, str(ROOT / "tools/qemu/run.py"),
                        "--kernel", str(ROOT / "build/qemu/vmlinux"),
                        "--initrd", str(ROOT / "build/qemu/initramfs.cpio"),
                        "--tests", "bench", "--out", str(OUT), "--timeout", "300",
                        "--append", f"vfbench_n={N}"], cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"guest bench failed:\n{r.stdout[-4000:]}")
    got: dict[str, dict[str, float]] = {}
    for m in LINE.finditer((OUT / "guest.log").read_text()):
        t, n, lost, p50, p99, mean, mx = m.groups()
        got[t] = {"n": int(n), "lost": int(lost), "p50": int(p50), "p99": int(p99), "mean": float(mean), "max": int(mx)}
    if set(got) != {"can", "lcm"}:
        raise RuntimeError(f"guest bench: RTT lines for {sorted(got)} only")
    return got


def run() -> list[dict[str, Any]]:
    got = measure()
    can, lcm = got["can"], got["lcm"]
    rows: list[dict[str, Any]] = []
    for q in ("p50", "p99"):
        rows.append({"bench": "can", "case": f"cmd->status round trip {q}, vcan0 in qemu guest (baseline: LCM udpm, same guest)",
                     "value": can[q], "unit": "us", "baseline": lcm[q]})
    rows.append({"bench": "can", "case": f"round trips lost, vcan0 (of {can['n'] + can['lost']})", "value": can["lost"],
                 "unit": "count", "baseline": lcm["lost"], "target": 0})
    return rows


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))

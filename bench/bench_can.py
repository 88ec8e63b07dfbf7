"""Command-to-status round trip over SocketCAN (vcan0) beside LCM udpm, both in the qemu guest.

Boots the CAN test guest (`make qemu-can` builds it; tools/qemu/tests/bench.sh runs in it):
`rtt` sends one command at a time and times it from send to its DONE, an echo process answers
at once; over vcan0 with the DBC's ARM_CMD / ARM_STATUS frames on raw CAN sockets, and over LCM
udpm (arm_cmd_t / arm_status_t) on the guest's loopback with a multicast route. The guest runs
under TCG (emulated CPU): compare the two transports with each other, not with native numbers
(docs/design.md section 10: LCM C<->C on udpm natively ~70 us p50).

CAN authentication (docs/can.md "Authentication"): the same CAN round trip with a key (each frame
followed by its authenticator, checked before use) beside the unauthenticated one, in the same
guest run; and the per-frame cost of making and of checking one authenticator (truncated
HMAC-SHA-256, libsodium), in the guest and natively on this host (build/can/rtt mac).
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
MAC = re.compile(r"MAC n=(\d+) gen_ns=(\d+) verify_ns=(\d+) bad=0")
LINE = re.compile(r"RTT transport=(\w+) n=(\d+) lost=(\d+) p50_us=(\d+) p99_us=(\d+) mean_us=([\d.]+) max_us=(\d+)")


def mac_cost(text: str) -> dict[str, float]:
    m = MAC.search(text)
    if not m:
        raise RuntimeError(f"no MAC line in: {text[-500:]}")
    return {"gen_ns": float(m.group(2)), "verify_ns": float(m.group(3))}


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
    log = (OUT / "guest.log").read_text()
    got["mac_guest"] = mac_cost(log)
    host = subprocess.run([str(ROOT / "build/can/rtt"), "mac", "-", "100000"], capture_output=True, text=True, timeout=120)
    got["mac_host"] = mac_cost(host.stdout)
    for m in LINE.finditer(log):
        t, n, lost, p50, p99, mean, mx = m.groups()
        got[t] = {"n": int(n), "lost": int(lost), "p50": int(p50), "p99": int(p99), "mean": float(mean), "max": int(mx)}
    if not {"can", "can_auth", "lcm"} <= set(got):
        raise RuntimeError(f"guest bench: RTT lines for {sorted(got)} only")
    return got


def run() -> list[dict[str, Any]]:
    got = measure()
    can, auth, lcm = got["can"], got["can_auth"], got["lcm"]
    rows: list[dict[str, Any]] = []
    for q in ("p50", "p99"):
        rows.append({"bench": "can", "case": f"cmd->status round trip {q}, vcan0 in qemu guest (baseline: LCM udpm, same guest)",
                     "value": can[q], "unit": "us", "baseline": lcm[q]})
    for q in ("p50", "p99"):
        rows.append({"bench": "can", "case": f"cmd->status round trip {q}, vcan0 authenticated (baseline: unauthenticated, same guest run)",
                     "value": auth[q], "unit": "us", "baseline": can[q]})
    for where in ("host", "guest"):
        c = got[f"mac_{where}"]
        rows.append({"bench": "can", "case": f"authenticator per frame, make ({where}{', TCG' if where == 'guest' else ', native'})",
                     "value": c["gen_ns"], "unit": "ns"})
        rows.append({"bench": "can", "case": f"authenticator per frame, check ({where}{', TCG' if where == 'guest' else ', native'})",
                     "value": c["verify_ns"], "unit": "ns"})
    rows.append({"bench": "can", "case": f"round trips lost, vcan0 (of {can['n'] + can['lost']})", "value": can["lost"],
                 "unit": "count", "baseline": lcm["lost"], "target": 0})
    rows.append({"bench": "can", "case": f"round trips lost, vcan0 authenticated (of {auth['n'] + auth['lost']})",
                 "value": auth["lost"], "unit": "count", "baseline": can["lost"], "target": 0})
    return rows


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))

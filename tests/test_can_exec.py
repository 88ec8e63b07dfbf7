"""The executor's CAN protocol rules (runtime/can_exec.h, docs/can.md) on the host.

build/can/can_exec_test (ASan/UBSan, `make can-host`) runs the rules against a simulated clock:
commands refused until the arm is heard and while it is silent, repeats of an unanswered
command (same seq, at most VF_CAN_CMD_RETRIES), one FAILED report when the arm goes silent with
a command open, a repeated heartbeat counter not counting as alive, malformed frames counted and
reported with the transport's codes, our own heartbeat every period with a wrapping counter.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXE = ROOT / "build" / "can" / "can_exec_test"


def test_can_exec_rules():
    # `make test` builds can-host first; this makes the file runnable alone too (idempotent).
    b = subprocess.run(["make", "-s", "--no-print-directory", "can-host"], cwd=ROOT, capture_output=True, text=True)
    assert b.returncode == 0, b.stdout + b.stderr
    r = subprocess.run([str(EXE)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "PASS" in r.stdout, r.stdout + r.stderr

"""The executor's CAN protocol rules (runtime/can_exec.h, docs/can.md) on the host.

build/can/can_exec_test (ASan/UBSan, `make can-host`) runs the rules against a simulated clock:
commands refused until the arm is heard and while it is silent, repeats of an unanswered
command (same seq, at most VF_CAN_CMD_RETRIES), one FAILED report when the arm goes silent with
a command open, a repeated heartbeat counter not counting as alive, malformed frames counted and
reported with the transport's codes, our own heartbeat every period with a wrapping counter. With a key (SecOC style, can_secoc.h):
a status is reported only after its authenticator verified; forged (wrong MAC bit, wrong key,
another frame's authenticator), replayed, stale / future freshness and unauthenticated frames
are each counted under their own reason and never reported; commands and their repeats carry
fresh authenticators the arm's side accepts (a replayed one it refuses); a restarted sender is
accepted, a restarted receiver accepts nothing sent before it started.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

from conftest import ROOT, make
EXE = ROOT / "build" / "can" / "can_exec_test"


def test_can_exec_rules():
    # `make test` builds can-host first; this makes the file runnable alone too (idempotent).
    make("can-host")
    r = subprocess.run([str(EXE)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "PASS" in r.stdout, r.stdout + r.stderr


def _build(*targets: str) -> None:
    make(*targets)


def test_key_file_is_checked_before_the_bus_and_unauthenticated_is_said(tmp_path: Path) -> None:
    """--key on vf-exec's CAN backend and vf-sim's CAN endpoint: a bad key file stops either at
    start-up with the reason (quoting the path), never a fall-back to unauthenticated; without a
    key vf-exec says in one line that CAN runs UNAUTHENTICATED. (This host has no CAN interface:
    the key is read first, then the interface fails, which is also checked.)"""
    _build("build/red_blocks/vf-exec", "build/sim/vf-sim")
    exe, sim = ROOT / "build" / "red_blocks" / "vf-exec", ROOT / "build" / "sim" / "vf-sim"
    good = tmp_path / "good.key"
    good.write_text("ab" * 32 + "\n")
    good.chmod(0o600)
    open_ = tmp_path / "open.key"
    open_.write_text("ab" * 32 + "\n")
    open_.chmod(0o644)
    short = tmp_path / "short.key"
    short.write_text("ab" * 31 + "\n")
    short.chmod(0o600)
    cases = [(open_, "has mode 0644"), (short, "is not one line of 64 hex digits"),
             (tmp_path / "missing.key", "No such file")]
    for path, why in cases:
        for cmd in ([str(exe), "--lcm-url", "memq://", "--can", "vcan9", "--key", str(path)],
                    [str(sim), "run", "--cameras", "none", "--lcm-url", "memq://", "--can", "vcan9", "--key", str(path)]):
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=30)
            assert r.returncode != 0 and why in r.stderr and str(path) in r.stderr, (cmd, r.stderr)
            assert "UNAUTHENTICATED" not in r.stderr and "no such CAN interface" not in r.stderr
    r = subprocess.run([str(exe), "--lcm-url", "memq://", "--can", "vcan9", "--key", str(good)],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode != 0 and "frames authenticated" in r.stderr and "no such CAN interface" in r.stderr
    r = subprocess.run([str(exe), "--lcm-url", "memq://", "--can", "vcan9"], capture_output=True, text=True, timeout=30)
    assert r.returncode != 0 and r.stderr.count("CAN runs UNAUTHENTICATED") == 1, r.stderr

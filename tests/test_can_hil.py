"""SocketCAN for real: `make hil-can` boots the qemu guest (Debian's kernel, vcan0) and runs the
guest tests; the verdict comes from the guest's own output (qemu exits 0 whatever happens).
The candump captures the guest sends back are decoded here with cantools against the DBC.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "build" / "qemu" / "hil"
sys.path.insert(0, str(ROOT / "deploy" / "can"))
import capture  # noqa: E402  (deploy/can/capture.py)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def hil() -> dict:
    if shutil.which("qemu-system-x86_64") is None:
        pytest.fail("qemu-system-x86_64 missing: `make bootstrap` installs it (tools/apt-packages.txt)")
    r = subprocess.run(["make", "-s", "--no-print-directory", "hil-can"], cwd=ROOT,
                       capture_output=True, text=True, timeout=900,
                       env={**os.environ, "MAKEFLAGS": ""})
    verdict = OUT / "verdict.json"
    assert verdict.exists(), f"no verdict written\n{r.stdout}\n{r.stderr}"
    v = json.loads(verdict.read_text())
    assert r.returncode == 0 and v["pass"], f"{v['reasons']}\n{r.stdout[-6000:]}\n{r.stderr[-3000:]}"
    return v


def test_guest_verdict(hil):
    assert hil["tests"].get("smoke") == "PASS"


def test_smoke_capture_decodes_against_dbc(hil):
    recs = capture.decode_file(OUT / "files" / "smoke" / "candump.log")
    valid = [(r.name, r.signals) for r in recs if r.name]
    assert ("ARM_CMD", {"seq": 1, "action": 3, "timeout": 30000, "reserved": 0}) in valid
    assert ("ARM_STATUS", {"seq": 1, "state": 2, "error": 0, "reserved": 0}) in valid
    assert ("ARM_HEARTBEAT", {"counter": 7, "state": 0}) in valid
    errors = sorted(r.error for r in recs if not r.name)
    # What can_selftest sent on purpose, and the kernel filter kept from its receiver.
    assert errors == sorted(["ID not in the DBC", "extended ID", "remote frame", "length 7, DBC says 8"])


def test_runner_fails_without_verdict(tmp_path):
    """A guest that never reports (here: a test name it does not have) is a FAIL, not qemu's 0."""
    kernel, initrd = ROOT / "build/qemu/vmlinux", ROOT / "build/qemu/initramfs.cpio"
    if not (kernel.exists() and initrd.exists()):
        pytest.fail("guest not built: `make qemu-can`")
    r = subprocess.run([sys.executable, str(ROOT / "tools/qemu/run.py"), "--kernel", str(kernel),
                        "--initrd", str(initrd), "--tests", "no_such_test", "--out", str(tmp_path / "o"),
                        "--timeout", "60"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 1, r.stdout
    v = json.loads((tmp_path / "o" / "verdict.json").read_text())
    assert not v["pass"] and v["qemu_rc"] == 0  # qemu said 0; the runner still failed it

"""The robot side's systemd units render with real paths and pass systemd-analyze verify;
the launcher's end conditions are checked before anything starts."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from deploy.monitor import parse_end
from synth.errors import VerifsaError

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def executor() -> None:
    r = subprocess.run(["make", "-s", "gen", "TASK=tasks/red_blocks", "build/red_blocks/vf-exec"], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="systemd-analyze not installed")
@pytest.mark.parametrize("can", ["", "can0"])
def test_units_render_and_verify(executor: None, tmp_path: Path, can: str) -> None:
    r = subprocess.run([sys.executable, "-m", "deploy.target", "--dest", str(tmp_path), *(["--can", can] if can else [])],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    units = sorted(str(p) for p in tmp_path.iterdir() if p.suffix in (".service", ".target"))
    assert len(units) == 4
    v = subprocess.run(["systemd-analyze", "verify", "--man=no", *units], capture_output=True, text=True)
    assert v.returncode == 0 and not v.stderr.strip(), v.stderr
    exe = (tmp_path / "verifsa-executor.service").read_text()
    assert "ExecStart=" + str(ROOT / "build/red_blocks/vf-exec") in exe and "Restart=no" in exe
    assert ("--can can0" in exe) == bool(can)
    env = (tmp_path / "verifsa-robot.env").read_text()
    assert f"VERIFSA_TASK={ROOT / 'tasks/red_blocks'}" in env and "VERIFSA_LCM_URL=udpm://" in env


def test_a_bad_interface_name_is_refused(executor: None, tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, "-m", "deploy.target", "--dest", str(tmp_path), "--can", "can0; rm -rf /"],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 2 and "is not a network interface name" in r.stderr


@pytest.mark.parametrize("text, why", [
    ("red_on_table = 0", "cannot read"),
    ("state == 3", "only be compared with 'final'"),
    ("mode == SLEEPING", "mode compares"),
    ("blue_blocks == 0", "unknown name 'blue_blocks'"),
])
def test_bad_end_conditions_are_rejected_quoting_them(text: str, why: str) -> None:
    with pytest.raises(VerifsaError) as e:
        parse_end(text, ["block_red"])
    assert why in str(e.value) and repr(text) in str(e.value)


def test_end_conditions_parse() -> None:
    cs = parse_end("red_on_table == 0 and mode != WAIT_ACTION and block_red == 1", ["block_red"])
    assert [(c.name, c.op, c.value) for c in cs] == [("red_on_table", "==", 0), ("mode", "!=", 1),
                                                     ("block_red", "==", 1)]

"""Progress (core/progress.py) is shown on a terminal and nowhere else: `verifsa gen` under a
real pseudo-terminal counts its steps with an ETA, and with stderr on a pipe its output is
exactly what it was without the helper (no progress line, no carriage returns)."""

from __future__ import annotations

import io
import os
import pty
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from verifsa.core.progress import Progress, track

from conftest import ROOT


def test_counted_steps_with_eta_on_a_terminal_and_silence_elsewhere(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("VERIFSA_PROGRESS", raising=False)
    master, slave = pty.openpty()
    with os.fdopen(slave, "w", closefd=True) as term:
        assert list(track(["a", "b", "c"], "verifying", lambda s: s, stream=term)) == ["a", "b", "c"]
    out = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:
            break
        if not chunk:
            break
        out += chunk
    os.close(master)
    text = out.decode()
    assert "[1/3] verifying: a" in text and "[3/3] verifying: c" in text
    assert "left" in text.split("[2/3]")[1]             # an ETA once a step is done
    assert text.endswith("\r\x1b[K")                   # the line is cleared at the end
    pipe = io.StringIO()
    with Progress(3, "x", pipe) as p:
        for _ in range(3):
            p.step("y")
    assert pipe.getvalue() == ""


def _gen(tmp: Path, stderr_tty: bool) -> tuple[int, str]:
    env = {**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT / 'gen/lcmtypes/python'}"}
    env.pop("VERIFSA_PROGRESS", None)
    cmd = [sys.executable, "-m", "verifsa.synth", "gen", "tasks/red_blocks", "--out", str(tmp)]
    if not stderr_tty:
        r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
        return r.returncode, r.stderr
    master, slave = pty.openpty()
    chunks: list[bytes] = []

    def reader() -> None:
        while True:
            try:
                b = os.read(master, 4096)
            except OSError:
                return
            if not b:
                return
            chunks.append(b)

    th = threading.Thread(target=reader)
    th.start()
    r2 = subprocess.run(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=slave, timeout=120)
    os.close(slave)
    th.join(10)
    os.close(master)
    return r2.returncode, b"".join(chunks).decode("utf-8", "replace")


def test_make_gen_shows_its_spin_runs_on_a_terminal_only(tmp_path: Path) -> None:
    rc, term = _gen(tmp_path / "tty", True)
    assert rc == 0, term
    assert "[1/2] Spin: never_place_yellow" in term and "[2/2] Spin: place_only_red" in term, term
    assert "asking for PDDL" in term
    rc, piped = _gen(tmp_path / "pipe", False)
    assert rc == 0, piped
    assert "\r" not in piped and "Spin:" not in piped and "[1/" not in piped
    assert piped.splitlines()[0] == "verifsa: red_blocks: asking the language model (replay) for steps and PDDL"

"""The Python rooms type-check with mypy --strict (pyproject.toml's [tool.mypy])."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from conftest import ROOT


def test_python_rooms_type_check() -> None:
    r = subprocess.run([sys.executable, "-m", "mypy", "-p", "verifsa", "-p", "bench"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr

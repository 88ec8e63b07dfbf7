"""Shared test set-up: the repository root on sys.path, generated LCM types importable, and what
tests share across pytest-xdist workers (tests/README.md "Tests in parallel").

- ROOT: the checkout (tests import it: `from conftest import ROOT`).
- make(*targets): bring make targets up to date, one make at a time on this checkout (an
  exclusive lock on build/.test-make.lock), so that two workers never build the same file at
  once. `make test` builds every such target first (TEST_DEPS), so under it this only checks
  that they are up to date; run alone, a test file builds what it needs.
- sim: the simulator binary (build/sim/vf-sim), one fixture for every file that runs it.
"""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "gen" / "lcmtypes" / "python", ROOT / "tests"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

SIM = ROOT / "build" / "sim" / "vf-sim"
MAKE_LOCK = ROOT / "build" / ".test-make.lock"


def table(task: str) -> str:
    """make's target for task's generated table (runtime/rules.mk; verifsa gen writes gen/<task>/
    whole): up to date, it is what `make gen TASK=tasks/<task>` would write, without proving it again."""
    return f"gen/{task}/vf_table.c"


def make(*targets: str, timeout: float = 1800, env: dict[str, str] | None = None) -> str:
    """`make -s TARGETS` under the checkout's test lock; fails the test with make's output. Its stdout."""
    MAKE_LOCK.parent.mkdir(parents=True, exist_ok=True)
    with MAKE_LOCK.open("a") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        r = subprocess.run(["make", "-s", "--no-print-directory", *targets], cwd=ROOT, capture_output=True,
                           text=True, timeout=timeout, env=env if env is not None else dict(os.environ))
    assert r.returncode == 0, f"make {' '.join(targets)} failed (rc {r.returncode}):\n{r.stdout[-3000:]}{r.stderr[-3000:]}"
    return r.stdout


@pytest.fixture(scope="session")
def sim() -> Path:
    """build/sim/vf-sim, up to date (once per worker)."""
    make(str(SIM.relative_to(ROOT)))
    return SIM

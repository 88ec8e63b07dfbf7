"""The libFuzzer harnesses of tests/fuzz/ for a few seconds each (`make fuzz` runs them longer).

Each harness (clang, ASan + UBSan) first runs every committed input of tests/fuzz/corpus/<name>/
(the seeds, and the reproducers of the bugs it found: crash-*), then mutates them for
FUZZ_TEST_S seconds. A crash, a leak, a sanitizer report or a broken invariant fails the test
with the line that said so; the input is kept in build/fuzz/crashes/.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT, make
HARNESSES = ["exec_red_blocks", "exec_cross_road", "can_codec", "can_exec", "table"]
SECONDS = int(os.environ.get("FUZZ_TEST_S", "3"))


@pytest.fixture(scope="module")
def built() -> None:
    # `make test` builds them first (TEST_DEPS); this makes the file runnable alone (idempotent).
    make("fuzz-build")


@pytest.mark.parametrize("harness", HARNESSES)
def test_harness_finds_nothing(built: None, harness: str) -> None:
    r = subprocess.run([sys.executable, "tests/fuzz/run.py", "--seconds", str(SECONDS), harness], cwd=ROOT,
                       capture_output=True, text=True, timeout=SECONDS * 3 + 120)
    assert r.returncode == 0, f"fuzz_{harness}:\n{r.stdout}{r.stderr}"
    assert " ok" in r.stdout, r.stdout


def test_seeds_are_committed() -> None:
    for h in HARNESSES:
        seeds = list((ROOT / "tests" / "fuzz" / "corpus" / h).glob("seed-*"))
        assert seeds, f"tests/fuzz/corpus/{h}/ has no seeds: run tests/fuzz/make_corpus.py"

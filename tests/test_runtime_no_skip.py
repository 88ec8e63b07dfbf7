"""The C-vs-Python equivalence tests of the task packages cannot disappear: when synthesis of a
task package fails they fail, never skip (issue 11 item 10)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from conftest import ROOT
TESTS = ["tests/test_runtime_step.py::test_task_package_step_equals_reference",
         "tests/test_runtime_trace.py::test_task_package_traces_agree"]


def test_a_synthesis_regression_fails_the_equivalence_tests(tmp_path: Path) -> None:
    # a pytest plugin that breaks synthesis the way a regression would: it raises
    (tmp_path / "broken_synthesis.py").write_text(
        "import verifsa.synth.pipeline\n"
        "from verifsa.core.errors import GrammarError\n"
        "def synthesize(task, backend=None):\n"
        "    raise GrammarError('synthesis broken on purpose')\n"
        "verifsa.synth.pipeline.synthesize = synthesize\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), str(ROOT), str(ROOT / "gen/lcmtypes/python")]))
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rfs", "-p", "no:cacheprovider",
                        "-p", "broken_synthesis", *TESTS], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=300)
    summary = r.stdout.strip().splitlines()[-1]
    n = len(list((ROOT / "tasks").glob("*/task.yaml")))
    assert r.returncode == 1 and f"{2 * n} failed" in summary and "skipped" not in summary, r.stdout[-3000:]
    assert "synthesis broken on purpose" in r.stdout

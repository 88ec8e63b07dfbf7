"""Frama-C EVA on the executor core with the paper's two tables (issue 16, synth/verify/framac.py):
vf_checkTable + vf_step + vfe_onProps with every input unconstrained raise no alarm. And the
analysis is not vacuous: a table check that lets an out-of-range cube index through, with a table
that has one, is caught (an alarm in vf_step).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from verifsa.synth.verify import framac
from runtime_support import ROOT, task_case, write

# tests/README.md "Tests in parallel": one worker installs Frama-C where it is missing (apt holds one lock)
pytestmark = pytest.mark.xdist_group("framac")


@pytest.fixture(scope="module", autouse=True)
def installed() -> None:
    if not framac.available():
        subprocess.run([str(ROOT / "tools" / "target" / "install-deps"), "framac"], check=True)


@pytest.mark.parametrize("name", ["red_blocks", "cross_road"])
def test_paper_tables_have_no_runtime_error(tmp_path: Path, name: str) -> None:
    task, c = task_case(name)
    res = framac.run_eva(write(c, tmp_path, task=task))
    assert res.verdict == "no alarm", (res.alarms, res.error)


def test_an_unchecked_bad_index_raises_an_alarm(tmp_path: Path) -> None:
    task, c = task_case("cross_road")
    d = write(c, tmp_path / "t", task=task)
    table = (d / "vf_table.c").read_text()
    first = '    {1, 1, 0, 1, "!at_pedestrian_crossing", "VP"},'
    assert first in table
    (d / "vf_table.c").write_text(table.replace(first, '    {1, 1, 9, 1, "!at_pedestrian_crossing", "VP"},'))
    core = (ROOT / "runtime" / "vf_core.c").read_text()
    check = "e->cube0 < 0 || e->cube0 > t->ncubes - e->ncubes"
    assert check in core
    weak = tmp_path / "vf_core.c"
    weak.write_text(core.replace(check, "e->cube0 < 0"))
    res = framac.run_eva(d, core=[weak, ROOT / "runtime" / "vf_exec.c", ROOT / "runtime" / "vf_drift.c", ROOT / "runtime" / "transport.c"])
    assert res.verdict == "alarms" and any("vf_core.c" in a and "valid_read" in a for a in res.alarms), res
    # the real check refuses that table: the driver stops at vf_checkTable, nothing to alarm on
    assert framac.run_eva(d).verdict == "no alarm"


def test_gen_records_the_verdict(tmp_path: Path) -> None:
    """`verifsa gen` (make gen) runs EVA after writing the table and records it."""
    import json
    import sys
    out = tmp_path / "cross_road"
    r = subprocess.run([sys.executable, "-m", "verifsa.synth", "gen", str(ROOT / "tasks" / "cross_road"), "--out", str(out)],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    rec = json.loads((out / "verification.json").read_text())["runtime_errors"]
    assert rec["verdict"] == "no alarm" and rec["alarms"] == [] and rec["functions"] == list(framac.FUNCTIONS)
    assert "## Runtime errors (Frama-C EVA)" in (out / "report.md").read_text()
    assert "Frama-C EVA on vf_checkTable, vf_step, vfe_onProps: no alarm" in r.stderr

"""The verifsa command line: --help everywhere, any task directory, errors quote the input."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def verifsa(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "verifsa.synth", *args], cwd=cwd, capture_output=True, text=True)


@pytest.mark.parametrize("sub", [[], ["gen"], ["controller"], ["query"], ["parse"], ["verify"], ["transcript"],
                                 ["transcript", "show"]])
def test_help_on_every_command(sub: list[str]) -> None:
    r = verifsa(*sub, "--help")
    assert r.returncode == 0 and "usage: verifsa" in r.stdout


def test_controller_for_a_task_outside_tasks(tmp_path: Path) -> None:
    pkg = tmp_path / "my_crossing"
    shutil.copytree(ROOT / "tasks/cross_road", pkg)
    out = tmp_path / "out"
    r = verifsa("controller", str(pkg), "--out", str(out))
    assert r.returncode == 0, r.stderr
    c = json.loads((out / "controller.json").read_text())
    assert c["format"] == "verifsa.fsa/1" and len(c["states"]) == 4
    svg = (out / "controller.svg").read_text()
    assert "<svg" in svg and "cross_road" in svg and "UNC" in svg
    report = (out / "report.md").read_text()
    assert 'Steps for "cross the road at a traffic light"' in report and "| q3 |" in report


def test_regeneration_is_byte_identical(tmp_path: Path) -> None:
    for d in ("a", "b"):
        assert verifsa("controller", "tasks/red_blocks", "--out", str(tmp_path / d)).returncode == 0
    for f in ("controller.json", "controller.dot", "report.md"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f


def test_refuses_to_clear_a_folder_it_did_not_write(tmp_path: Path) -> None:
    (tmp_path / "precious.txt").write_text("keep me")
    r = verifsa("controller", "tasks/cross_road", "--out", str(tmp_path))
    assert r.returncode == 2 and "not written by verifsa gen" in r.stderr
    assert (tmp_path / "precious.txt").exists()


def test_parse_prints_the_clauses() -> None:
    r = verifsa("parse", "If the block is red, place it. If the block is yellow, leave it.")
    assert r.returncode == 0
    assert r.stdout.splitlines()[0].startswith("if") and "[the block is red]" in r.stdout


@pytest.mark.parametrize("args, quoted", [
    (["controller", "no/such/task"], "no/such/task"),
    (["parse", "If the block is red."], "If the block is red"),
])
def test_errors_exit_2_and_quote_the_input(args: list[str], quoted: str, tmp_path: Path) -> None:
    r = verifsa(*args)
    assert r.returncode == 2 and "verifsa: error:" in r.stderr and quoted in r.stderr


def test_bad_task_yaml_quotes_the_line(tmp_path: Path) -> None:
    pkg = tmp_path / "bad"
    shutil.copytree(ROOT / "tasks/cross_road", pkg)
    text = (pkg / "task.yaml").read_text().replace("id: 2", "id: two")
    (pkg / "task.yaml").write_text(text)
    r = verifsa("controller", str(pkg), "--out", str(tmp_path / "o"))
    assert r.returncode == 2
    assert "task.yaml:" in r.stderr and "'two'" in r.stderr and "| id: two" in r.stderr.replace("    id", "id")


MUTATION = "  - {from: s110, to: s111, on: cross_road}\n"


def test_gen_fails_when_the_model_makes_crossing_impossible(tmp_path: Path) -> None:
    """issue 11 item 4: without the model's only `cross_road` edge into the other side, the
    pedestrian can never cross; the runs that try end at a dead end. The kerb liveness spec
    must fail with the path to that dead end, and no C table may be written."""
    pkg = tmp_path / "cross_road"
    shutil.copytree(ROOT / "tasks/cross_road", pkg)
    model = (pkg / "model.yaml").read_text()
    assert model.count(MUTATION) == 1
    (pkg / "model.yaml").write_text(model.replace(MUTATION, ""))
    out = tmp_path / "out"
    r = verifsa("gen", str(pkg), "--out", str(out))
    assert r.returncode == 1, r.stdout + r.stderr
    assert not (out / "vf_table.c").exists() and not (out / "vf_table.h").exists()
    assert "FAIL reach_other_side_from_the_kerb" in r.stdout
    v = json.loads((out / "verification.json").read_text())
    assert v["ok"] is False
    live = next(s for s in v["specs"] if s["name"] == "reach_other_side_from_the_kerb")
    assert live["holds"] is False
    cex = live["under_a1"]["counterexample"]
    assert cex["dead_end"] is True and cex["lasso"] is False
    last = cex["steps"][-1]
    assert (last["model_state"], last["action"]) == ("s110", "cross_road")
    assert "no transition for cross_road in s110" in last["note"]
    assert not any(st["label"]["at_other_side"] for st in cex["steps"])
    assert cex["steps"][0]["model_state"] in ("s000", "s010")          # from the kerb
    # the usual step table, on the terminal and in report.md
    assert "counterexample for reach_other_side_from_the_kerb under A1:" in r.stdout
    assert "the model has no transition for cross_road in s110" in r.stdout
    assert "(a run that halts at one breaks reach_other_side_from_the_kerb)" in r.stdout
    assert "### Counterexample: reach_other_side_from_the_kerb under A1" in (out / "report.md").read_text()


@pytest.mark.parametrize("name", ["task.yaml", "model.yaml", "transcript.jsonl", "calibration.json"])
def test_a_binary_file_is_a_one_line_error_not_a_traceback(tmp_path: Path, name: str) -> None:
    """issue 11 item 6: a non-UTF-8 file the loader reads is the usual error, exit 2."""
    pkg = tmp_path / "cross_road"
    shutil.copytree(ROOT / "tasks/cross_road", pkg)
    (pkg / name).write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff\xfe binary")
    r = verifsa("gen", str(pkg), "--out", str(tmp_path / "out"))
    assert r.returncode == 2, r.stderr
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("verifsa: error:")]
    assert len(errors) == 1 and f"{pkg / name}: not UTF-8 text (byte 0x89 at offset 0)" in errors[0], r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "out" / "vf_table.c").exists()


def test_an_error_quotes_at_most_about_200_characters_of_the_input(tmp_path: Path) -> None:
    """issue 11 item 6: a 50 MB answer used to give a 52 MB error message."""
    pkg = tmp_path / "cross_road"
    shutil.copytree(ROOT / "tasks/cross_road", pkg)
    lines = (pkg / "transcript.jsonl").read_text().splitlines()
    recs = [json.loads(ln) for ln in lines if ln.strip()]
    steps = next(r for r in recs if r["prompt"].startswith("Steps for"))
    steps["completion"] = "no numbers here " * (50_000_000 // 16)
    (pkg / "transcript.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    r = verifsa("gen", str(pkg), "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "verifsa: error: no numbered steps in the model's answer: 'no numbers here" in r.stderr
    assert len(r.stderr) < 1000 and "characters left out]" in r.stderr, len(r.stderr)


def test_an_ltl_error_names_the_line_of_its_spec(tmp_path: Path) -> None:
    pkg = tmp_path / "cross_road"
    shutil.copytree(ROOT / "tasks/cross_road", pkg)
    text = (pkg / "task.yaml").read_text()
    old = '"(!at_pedestrian_crossing & !at_other_side) -> F at_other_side"'
    assert text.count(old) == 1
    (pkg / "task.yaml").write_text(text.replace(old, '"(!at_pedestrian_crossing & !at_other_side) -> F at_other_sied"'))
    spec_line = 1 + text.splitlines().index(next(ln for ln in text.splitlines() if old in ln))
    r = verifsa("gen", str(pkg), "--out", str(tmp_path / "out"))
    assert r.returncode == 2
    assert (f"{pkg / 'task.yaml'}:{spec_line}: spec 'reach_other_side_from_the_kerb': unknown name 'at_other_sied'"
            in r.stderr), r.stderr
    assumption = '  - "G F traffic_light_is_green"'
    assumption_line = 1 + text.splitlines().index(assumption)
    (pkg / "task.yaml").write_text(text.replace(assumption, '  - "G X traffic_light_is_green"'))
    r = verifsa("gen", str(pkg), "--out", str(tmp_path / "out"))
    assert r.returncode == 2
    assert (f"{pkg / 'task.yaml'}:{assumption_line}: assumption: 'G X traffic_light_is_green': the next operator X"
            in r.stderr), r.stderr


def _copy(tmp_path: Path, name: str = "cross_road") -> Path:
    pkg = tmp_path / name
    shutil.copytree(ROOT / "tasks" / name, pkg)
    return pkg


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, old
    path.write_text(text.replace(old, new))


def test_a_failed_gen_leaves_a_report_saying_why_and_no_table(tmp_path: Path) -> None:
    """issue 11 item 9: a failure (here task.yaml's parse error) used to leave gen/<task>/ with
    only its marker file, or, when task.yaml did not load, the older run's C table."""
    pkg = _copy(tmp_path)
    out = tmp_path / "out"
    assert verifsa("gen", str(pkg), "--out", str(out)).returncode == 0
    assert (out / "vf_table.c").exists()
    _edit(pkg / "task.yaml", "id: 2", "id: two")
    r = verifsa("gen", str(pkg), "--out", str(out))
    assert r.returncode == 2 and "verifsa: error:" in r.stderr
    assert sorted(p.name for p in out.iterdir()) == [".verifsa-gen", "report.md"]
    report = (out / "report.md").read_text()
    assert report.startswith("# cross_road: generation FAILED")
    assert "**What failed:** loading the task package." in report
    assert "TaskError:" in report and "action id must be an integer 1..255 (0 is noop), got 'two'" in report
    assert "No C table was written" in report


def test_an_unmatched_phrase_is_reported_with_the_answers_so_far(tmp_path: Path) -> None:
    pkg = _copy(tmp_path)
    lines = (pkg / "transcript.jsonl").read_text().splitlines()
    recs = [json.loads(ln) for ln in lines if ln.strip()]
    cross = next(r for r in recs if r["prompt"] == 'Define an action "cross the road" in PDDL')
    cross["completion"] = "Action: cross\nPrecondition: (traffic_light_is_blue)"
    (pkg / "transcript.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    out = tmp_path / "out"
    r = verifsa("gen", str(pkg), "--out", str(out))
    assert r.returncode == 2
    assert sorted(p.name for p in out.iterdir()) == [".verifsa-gen", "report.md"]
    report = (out / "report.md").read_text()
    assert "**What failed:** synthesis (language model, grammar, PDDL, phrase matching)." in report
    assert "MatchError:" in report and "traffic_light_is_blue" in report
    assert 'Steps for "cross the road at a traffic light"' in report          # the answers so far
    assert "Precondition: (traffic_light_is_blue)" in report
    assert "Not built: synthesis stopped at the error above." in report


def test_a_failed_spec_heads_the_report_with_what_failed(tmp_path: Path) -> None:
    pkg = _copy(tmp_path)
    _edit(pkg / "model.yaml", MUTATION, "")
    out = tmp_path / "out"
    assert verifsa("gen", str(pkg), "--out", str(out)).returncode == 1
    assert not list(out.glob("vf_table.*")) and (out / "verification.json").exists()
    report = (out / "report.md").read_text()
    assert report.startswith("# cross_road: generation FAILED")
    assert "**What failed:** verification: spec 'reach_other_side_from_the_kerb' does not hold under A1." in report
    assert "### Counterexample: reach_other_side_from_the_kerb under A1" in report


def test_a_checker_error_is_reported_with_verification_json(tmp_path: Path) -> None:
    """Spin missing from PATH (a checker error): report.md and verification.json say so."""
    pkg = _copy(tmp_path)
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for tool in ("dot", "gcc", "cc"):
        found = shutil.which(tool)
        if found:
            (bin_dir / tool).symlink_to(found)
    out = tmp_path / "out"
    env = {"PATH": str(bin_dir), "PYTHONPATH": f"{ROOT}:{ROOT / 'gen/lcmtypes/python'}"}
    r = subprocess.run([sys.executable, "-m", "verifsa.synth", "gen", str(pkg), "--out", str(out)], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "spin is not installed" in r.stderr, r.stderr
    assert not list(out.glob("vf_table.*"))
    v = json.loads((out / "verification.json").read_text())
    assert v["ok"] is False and v["error"].startswith("CheckerError: spin is not installed")
    report = (out / "report.md").read_text()
    assert "**What failed:** verification (model.yaml, LTL specs, Spin)." in report
    assert "| q3 |" in report                            # the controller that was to be checked

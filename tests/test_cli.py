"""The verifsa command line: --help everywhere, any task directory, errors quote the input."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT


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
    failed = tmp_path / "out.failed"     # a failed run's folder; out/ (none before) is not made
    assert not out.exists() and not list(failed.glob("vf_table.*"))
    assert "FAIL reach_other_side_from_the_kerb" in r.stdout
    v = json.loads((failed / "verification.json").read_text())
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
    assert "### Counterexample: reach_other_side_from_the_kerb under A1" in (failed / "report.md").read_text()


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


def _snapshot(d: Path) -> dict[str, bytes]:
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def test_a_failed_gen_leaves_a_report_saying_why_and_no_table(tmp_path: Path) -> None:
    """issue 11 item 9: a failure (here task.yaml's parse error) says why in report.md; issue 25
    item 6: in gen/<task>.failed/, with gen/<task>/ left as the last good run wrote it (whose
    table records the inputs it came from, so nothing runs it for the edited task)."""
    pkg = _copy(tmp_path)
    out = tmp_path / "out"
    assert verifsa("gen", str(pkg), "--out", str(out)).returncode == 0
    assert (out / "vf_table.c").exists()
    before = _snapshot(out)
    _edit(pkg / "task.yaml", "id: 2", "id: two")
    r = verifsa("gen", str(pkg), "--out", str(out))
    assert r.returncode == 2 and "verifsa: error:" in r.stderr
    assert _snapshot(out) == before and not (tmp_path / "out.new").exists()
    failed = tmp_path / "out.failed"
    assert sorted(p.name for p in failed.iterdir()) == [".verifsa-gen", "report.md"]
    report = (failed / "report.md").read_text()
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
    failed = tmp_path / "out.failed"
    assert not out.exists() and sorted(p.name for p in failed.iterdir()) == [".verifsa-gen", "report.md"]
    report = (failed / "report.md").read_text()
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
    failed = tmp_path / "out.failed"
    assert not out.exists() and not list(failed.glob("vf_table.*")) and (failed / "verification.json").exists()
    report = (failed / "report.md").read_text()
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
    failed = tmp_path / "out.failed"
    assert not out.exists() and not list(failed.glob("vf_table.*"))
    v = json.loads((failed / "verification.json").read_text())
    assert v["ok"] is False and v["error"].startswith("CheckerError: spin is not installed")
    report = (failed / "report.md").read_text()
    assert "**What failed:** verification (model.yaml, LTL specs, Spin)." in report
    assert "| q3 |" in report                            # the controller that was to be checked


# --- issue 25, item 6: the table is analysed beside gen/<task>/ and moved in only when all passed --

FAKE_FRAMA_C = {
    # Frama-C that fails (a broken installation): EVA's verdict is "error"
    "error": 'if [ "$1" = -version ]; then echo "27.1 (fake)"; exit 0; fi\necho "[kernel] fake failure" >&2; exit 1\n',
    # Ctrl-C while EVA runs, the moment the table is written and verification.json says "ok": true
    "interrupt": 'if [ "$1" = -version ]; then echo "27.1 (fake)"; exit 0; fi\nkill -INT $PPID; sleep 30\n',
}


def _gen_with_fake_frama_c(tmp_path: Path, kind: str, pkg: Path, out: Path) -> subprocess.CompletedProcess[str]:
    import os
    fake = tmp_path / f"bin-{kind}"
    fake.mkdir()
    (fake / "frama-c").write_text("#!/bin/sh\n" + FAKE_FRAMA_C[kind])
    (fake / "frama-c").chmod(0o755)
    import signal
    env = {**os.environ, "PATH": f"{fake}:{os.environ['PATH']}", "PYTHONPATH": f"{ROOT}:{ROOT / 'gen/lcmtypes/python'}"}
    # gen runs with Ctrl-C's default action, as from a terminal: a process that ignores SIGINT (a
    # pytest-xdist worker may) passes that on, and Python then never raises KeyboardInterrupt
    return subprocess.run([sys.executable, "-m", "verifsa.synth", "gen", str(pkg), "--out", str(out)], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=300,
                          preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _no_verified_table_with_ok_true_unless_all_passed(d: Path) -> None:
    """The contract: a folder with a VERIFIED table and verification.json "ok": true holds a
    table every check passed (no Frama-C verdict but "no alarm")."""
    h = d / "vf_table.h"
    if not h.is_file() or "#define VF_TABLE_VERIFIED 1" not in h.read_text():
        return
    v = json.loads((d / "verification.json").read_text())
    if v["ok"] is True:
        assert v.get("runtime_errors", {"verdict": "no alarm"})["verdict"] == "no alarm", (d, v.get("runtime_errors"))


@pytest.mark.parametrize("kind", ["error", "interrupt"])
def test_a_frama_c_failure_or_ctrl_c_leaves_the_previous_gen_as_it_was(tmp_path: Path, kind: str) -> None:
    """A Frama-C error, or Ctrl-C while it runs, used to leave the new VERIFIED table in
    gen/<task>/ with "ok": true (the folder was cleared first and the table written into it):
    now gen/<task>/ stays as the last good run wrote it, and the failed run's folder,
    gen/<task>.failed/, has no vf_table.* and "ok": false with the reason."""
    pkg = _copy(tmp_path)
    out = tmp_path / "out"
    first = verifsa("gen", str(pkg), "--out", str(out))    # no frama-c on this PATH, or the real one
    assert first.returncode == 0, first.stderr
    _edit(pkg / "task.yaml", "timeout_ms: 30000", "timeout_ms: 31000")   # another table
    before = _snapshot(out)
    r = _gen_with_fake_frama_c(tmp_path, kind, pkg, out)
    assert r.returncode == (130 if kind == "interrupt" else 1), r.stderr
    assert _snapshot(out) == before, "gen/<task>/ changed"
    _no_verified_table_with_ok_true_unless_all_passed(out)
    failed = tmp_path / "out.failed"
    _no_verified_table_with_ok_true_unless_all_passed(failed)
    assert not list(failed.glob("vf_table.[ch]")) and (failed / "vf_table.c.rejected").is_file()
    v = json.loads((failed / "verification.json").read_text())
    assert v["ok"] is False and v["error"], v
    assert not (tmp_path / "out.new").exists()
    if kind == "interrupt":
        assert "KeyboardInterrupt" in (failed / "report.md").read_text()
        assert "**What failed:** the runtime-error analysis (Frama-C EVA)." in (failed / "report.md").read_text()


def test_without_a_previous_gen_a_frama_c_failure_leaves_no_table(tmp_path: Path) -> None:
    pkg = _copy(tmp_path)
    out = tmp_path / "out"
    r = _gen_with_fake_frama_c(tmp_path, "error", pkg, out)
    assert r.returncode == 1 and "Frama-C EVA: error" in r.stderr, r.stderr
    assert not out.exists()
    failed = tmp_path / "out.failed"
    _no_verified_table_with_ok_true_unless_all_passed(failed)
    report = (failed / "report.md").read_text()
    assert report.startswith("# cross_road: generation FAILED")
    assert "**What failed:** the runtime-error analysis (Frama-C EVA)." in report and "vf_table.c.rejected" in report


def test_a_good_run_replaces_the_previous_and_clears_a_failed_one(tmp_path: Path) -> None:
    pkg = _copy(tmp_path)
    out = tmp_path / "out"
    _edit(pkg / "model.yaml", MUTATION, "")
    assert verifsa("gen", str(pkg), "--out", str(out)).returncode == 1
    assert (tmp_path / "out.failed").is_dir() and not out.exists()
    shutil.copy(ROOT / "tasks/cross_road/model.yaml", pkg / "model.yaml")
    assert verifsa("gen", str(pkg), "--out", str(out)).returncode == 0
    assert (out / "vf_table.c").is_file() and json.loads((out / "verification.json").read_text())["ok"] is True
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("out")) == ["out"]


def test_eva_cache_key_covers_every_header_the_analysis_reads(tmp_path: Path) -> None:
    """The cached EVA verdict is keyed on every file the analysis reads: the preprocessor's own
    list (gcc -MM with EVA's include path) must be in framac.cache_inputs. vf_wire.h (made from
    lcmtypes/ by make lcmgen) was left out, so an edited wire constant reused an old verdict."""
    from verifsa.synth.verify import framac
    from runtime_support import task_case, write
    task, c = task_case("cross_road")
    d = write(c, tmp_path / "t", task=task)
    srcs = [*(str(ROOT / s) for s in framac.CORE), str(d / "vf_table.c"), str(ROOT / framac.DRIVER)]
    r = subprocess.run(["gcc", "-MM", "-MG", *framac.include_args(d), *srcs], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    read = {Path(w).resolve() for w in r.stdout.replace("\\\n", " ").split() if w.endswith(".h")
            and w != "__fc_builtin.h"}    # Frama-C's own header: its version is in the key
    assert ROOT / "gen/lcmtypes/c/vf_wire.h" in read
    keyed = {p.resolve() for p in framac.cache_inputs(d)}
    assert read <= keyed, sorted(map(str, read - keyed))

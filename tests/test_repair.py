"""Counterexample-guided repair (`verifsa gen --repair K`) against a scripted OpenAI-compatible
server on 127.0.0.1, and the replay of the recorded repair."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from chat_server import ChatServer
from verifsa.synth.glm.transcript import Transcript

pytestmark = pytest.mark.slow  # Spin verifies every round

from conftest import ROOT
MODEL = "tiny-test-model"
STEPS = ("Task: place all the red blocks off the table.\nEnvironment: there are unknown numbers of red blocks and "
         "yellow blocks on the table initially. Someone may randomly add a red block or yellow block to the table.\n"
         "Steps for achieving the task:")
CARELESS = "1. Target one block on the table.\n2. Place the block.\n3. Go to step 1."
CAREFUL = ("1. Target one block on the table.\n2. Classify the color of the targeted block.\n"
           "3. If the block is red, place the block. If the block is yellow, leave the block.\n4. Go to step 1.")
PDDL = {
    'Define an action "target one block on the table" in PDDL':
        "Action: target-one-block\nPrecondition: (block_on_table)\nEffect: (block_targeted)",
    # placing needs a targeted block, and nothing about its colour: the careless steps place yellow ones
    'Define an action "place the block" in PDDL':
        "Action: place-block\nPrecondition: (block_targeted)\nEffect: (not (block_targeted))",
    'Define an action "classify the color of the targeted block" in PDDL':
        "Action: classify-color\nPrecondition: (block_targeted)\nEffect: (or (block_red) (block_yellow))",
    'Define an action "leave the block" in PDDL':
        "Action: leave-block\nPrecondition: (block_targeted)\nEffect: (not (block_targeted))",
}


def verifsa(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "verifsa.synth", *args], cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, timeout=300)


def package(tmp_path: Path) -> Path:
    pkg = tmp_path / "careless_blocks"
    shutil.copytree(ROOT / "tasks/red_blocks", pkg)
    (pkg / "calibration.json").unlink()  # no guarantee to compute in every round: a faster test
    return pkg


def live_gen(pkg: Path, out: Path, k: int, revised: str) -> tuple[subprocess.CompletedProcess[str], list[str], str]:
    """`verifsa gen --repair k --record` against a server whose first steps are CARELESS and whose
    answer to every repair prompt is `revised`; the run, the prompts the server got, its URL."""
    def script(prompt: str) -> str | None:
        return revised if "(repair round " in prompt else None

    with ChatServer({STEPS: CARELESS, **PDDL}, model=MODEL, respond=script) as srv:
        r = verifsa("gen", str(pkg), "--out", str(out), "--backend", "openai", "--base-url", srv.base_url,
                    "--model", MODEL, "--repair", str(k), "--record", str(pkg / "transcript.jsonl"),
                    env={"OPENAI_API_KEY": "sk-secret-never-recorded"})
        return r, srv.prompts, srv.base_url


def test_repair_adds_the_colour_check_and_the_transcript_replays_it(tmp_path: Path) -> None:
    pkg = package(tmp_path)
    r, prompts, url = live_gen(pkg, tmp_path / "live", 3, CAREFUL)
    assert r.returncode == 0, r.stderr
    assert "repair round 1 of 3" in r.stderr and "repair round 2" not in r.stderr
    # the repair prompt: the task, the previous steps, the failing spec in words and LTL, the run in words
    repair = [p for p in prompts if "repair round 1" in p]
    assert len(repair) == 1
    p = repair[0]
    assert p.startswith("Task: place all the red blocks off the table.") and "2. Place the block." in p
    assert 'Requirement "place_only_red": only blocks classified red are ever placed.' in p
    assert "In LTL: G (place_block -> block_red), that is: always (if place_block then block_red)" in p
    assert "doing place_block" in p and "not block_red" in p and "(your step 2)" in p
    # PDDL only for the new phrases: "place the block" and "target ..." were asked once
    assert prompts.count('Define an action "place the block" in PDDL') == 1
    assert prompts.count('Define an action "leave the block" in PDDL') == 1
    assert prompts.index('Define an action "leave the block" in PDDL') > prompts.index(p)
    live = tmp_path / "live"
    assert json.loads((live / "verification.json").read_text())["ok"] is True
    assert (live / "vf_table.c").exists()
    c = json.loads((live / "controller.json").read_text())
    assert ["block_targeted & block_red", "place_block"] in [[e["guard"], e["action"]] for e in c["edges"]]
    report = (live / "report.md").read_text()
    assert "## Repair rounds (counterexample-guided, at most 3)" in report
    assert "every spec holds after 1 repair round" in report
    assert "### Round 1: revised steps (diff against round 0)" in report
    assert "-2. Place the block.\n-3. Go to step 1.\n+2. Classify the color of the targeted block." in report
    assert "Sent in the repair prompt of round 1: `place_only_red` fails under A1" in report
    assert "**repair round 1**" in report
    # the transcript was moved into place, says what it is, and never holds the key
    text = (pkg / "transcript.jsonl").read_text()
    assert "sk-secret" not in text and not (pkg / "transcript.partial.jsonl").exists()
    recs = [json.loads(ln) for ln in text.splitlines()]
    assert {r["backend"] for r in recs} == {"openai"} and {r["model"] for r in recs} == {MODEL}
    assert {r["base_url"] for r in recs} == {url} and {r["temperature"] for r in recs} == {0}
    assert all(r["time"].endswith("+00:00") for r in recs)
    assert [r["round"] for r in recs if r["kind"] == "repair"] == [1]
    # plain `verifsa gen` replays the whole repair and ends in the same controller, byte for byte
    r2 = verifsa("gen", str(pkg), "--out", str(tmp_path / "replayed"))
    assert r2.returncode == 0, r2.stderr
    assert "repair round 1 of 1" in r2.stderr
    for f in ("controller.json", "vf_table.c", "controller.dot"):
        assert (tmp_path / "replayed" / f).read_bytes() == (live / f).read_bytes(), f
    shown = verifsa("transcript", "show", str(pkg / "transcript.jsonl"))
    assert shown.returncode == 0 and "=== round 1: repair ===" in shown.stdout
    assert "1 repair round" in shown.stdout and f"openai {url}" in shown.stdout


def test_a_model_that_never_repairs_exhausts_k_and_keeps_the_old_transcript(tmp_path: Path) -> None:
    pkg = package(tmp_path)
    old = (pkg / "transcript.jsonl").read_bytes()
    r, prompts, _ = live_gen(pkg, tmp_path / "out", 2, CARELESS)
    assert r.returncode == 1, r.stderr
    assert "a spec still does not hold after 2 repair rounds" in r.stderr
    assert len([p for p in prompts if "repair round" in p]) == 2
    out = tmp_path / "out.failed"   # a failed gen's run, beside the out/ it leaves alone (issue 25, item 6)
    assert not (tmp_path / "out").exists() and not (out / "vf_table.c").exists()
    report = (out / "report.md").read_text()
    assert "a spec still FAILS after 2 repair rounds (at most 2)" in report
    for n in (0, 1, 2):
        assert f"### Round {n}" in report
    assert "Sent in the repair prompt of round 2" in report and "Sent in the repair prompt of round 3" not in report
    # a failed run keeps the good transcript byte-identical and leaves its own beside it
    assert (pkg / "transcript.jsonl").read_bytes() == old
    partial = Transcript.load(pkg / "transcript.partial.jsonl")
    assert partial.rounds == 2 and "transcript.partial.jsonl" in r.stderr


def test_a_waiting_dead_end_alone_sends_no_repair_prompt(tmp_path: Path) -> None:
    """issue 25, item 7: a wait where the model cannot stay fails gen, but it is the model's gap,
    not the steps': with every spec holding there is nothing for a repair prompt to describe, so
    `--repair 2` asks the model nothing more."""
    pkg = tmp_path / "cup"
    shutil.copytree(ROOT / "tests/data/cup", pkg)
    shutil.copy(pkg / "model.no_noop.yaml", pkg / "model.yaml")
    answers = {ex.prompt: ex.completion for ex in Transcript.load(pkg / "transcript.jsonl").by_prompt.values()}
    with ChatServer(answers, model=MODEL) as srv:
        r = verifsa("gen", str(pkg), "--out", str(tmp_path / "out"), "--repair", "2", "--backend", "openai",
                    "--base-url", srv.base_url, "--model", MODEL, env={"OPENAI_API_KEY": "sk-unused"})
        prompts = srv.prompts
    assert r.returncode == 1, r.stdout + r.stderr
    assert "REACHABLE (fails)" in r.stdout and "repair round 1 of 2" not in r.stderr
    assert prompts == list(answers)          # the steps and the PDDL answers, no repair prompt

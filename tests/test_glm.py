"""Language-model backends: replay is exact; openai talks to a real OpenAI-compatible server."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from datetime import datetime
from pathlib import Path

import pytest

from chat_server import ChatServer
from verifsa.core.errors import GlmError
from verifsa.synth.glm.openai_backend import OpenAIBackend
from verifsa.synth.glm.replay import ReplayBackend
from verifsa.synth.glm.transcript import Recording, Transcript
from verifsa.synth.pipeline import synthesize
from verifsa.core.task import load_task

from conftest import ROOT


def paper_answers(task: str) -> dict[str, str]:
    t = Transcript.load(ROOT / "tasks" / task / "transcript.jsonl")
    return {p: ex.completion for p, ex in t.by_prompt.items()}


def test_replay_is_exact_and_names_a_missing_prompt() -> None:
    be = ReplayBackend(ROOT / "tasks/cross_road/transcript.jsonl")
    assert be.complete('Steps for "cross the road at a traffic light"').completion.startswith("1. Approach")
    with pytest.raises(GlmError) as e:
        be.complete('Steps for "cross the road at a zebra crossing"')
    assert "cross the road at a zebra crossing" in str(e.value)
    assert "closest recorded prompt" in str(e.value)


def test_bad_transcripts_are_rejected_with_the_line(tmp_path: Path) -> None:
    p = tmp_path / "t.jsonl"
    p.write_text('{"prompt": "a", "completion": "b"}\n{"prompt": "a"}\n')
    with pytest.raises(GlmError, match=r"t.jsonl:2: a record needs"):
        Transcript.load(p)
    p.write_text('{"prompt": "a", "completion": "b"}\n{"prompt": "a", "completion": "c"}\n')
    with pytest.raises(GlmError, match="two different completions"):
        Transcript.load(p)
    p.write_text('{"prompt": "a", "completion": "b"}\n\n{"prompt": "a", completion: "b"}\n')
    with pytest.raises(GlmError, match=r"t.jsonl:3: not valid JSON .*completion: "):
        Transcript.load(p)
    p.write_text('["prompt", "a"]\n')
    with pytest.raises(GlmError, match=r"t.jsonl:1: each line must be a JSON object, got '\["):
        Transcript.load(p)
    p.write_bytes(b'{"prompt": "\xff"}\n')
    with pytest.raises(GlmError, match="not UTF-8"):
        Transcript.load(p)
    with pytest.raises(GlmError, match="cannot read .*missing.jsonl"):
        Transcript.load(tmp_path / "missing.jsonl")


@pytest.mark.parametrize("task", ["cross_road", "red_blocks"])
def test_openai_backend_records_a_transcript_that_replays_to_the_same_controller(task: str, tmp_path: Path) -> None:
    with ChatServer(paper_answers(task)) as srv:
        rec = tmp_path / "recorded.jsonl"
        recording = Recording(rec)
        be = OpenAIBackend(srv.base_url, "tiny-test-model", api_key_env="VERIFSA_TEST_NO_KEY", record=recording)
        live = synthesize(load_task(ROOT / "tasks" / task), be)
        recording.commit()
        assert all(r["temperature"] == 0 for r in srv.requests)
        assert all(r["model"] == "tiny-test-model" for r in srv.requests)
    pkg = tmp_path / task
    shutil.copytree(ROOT / "tasks" / task, pkg)
    shutil.copy(rec, pkg / "transcript.jsonl")
    assert synthesize(load_task(pkg)) == live == synthesize(load_task(ROOT / "tasks" / task))


def test_openai_backend_retries_a_failing_server() -> None:
    with ChatServer({"hello": "world"}, fail_first=2) as srv:
        be = OpenAIBackend(srv.base_url, "tiny-test-model", retries=3, timeout_s=10)
        assert be.complete("hello").completion == "world"
        assert len(srv.requests) == 3


def test_openai_backend_errors_name_the_endpoint_and_prompt() -> None:
    with ChatServer({}, model="other-model") as srv:
        be = OpenAIBackend(srv.base_url, "tiny-test-model", retries=0, timeout_s=5)
        with pytest.raises(GlmError) as e:
            be.complete("Steps for \"x\"")
        assert srv.base_url in str(e.value) and 'Steps for "x"' in str(e.value)


def test_openai_backend_unreachable_endpoint_is_an_error() -> None:
    with ChatServer({}) as srv:
        url = srv.base_url
    be = OpenAIBackend(url, "m", retries=0, timeout_s=2)
    with pytest.raises(GlmError, match="failed on prompt"):
        be.complete("hello")


def _verifsa(*args: str, env: dict[str, str] | None = None) -> "subprocess.CompletedProcess[str]":
    return subprocess.run([sys.executable, "-m", "verifsa.synth", *args], cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, timeout=120)


def _record(srv: ChatServer, pkg: Path, out: Path) -> "subprocess.CompletedProcess[str]":
    return _verifsa("controller", str(pkg), "--out", str(out), "--backend", "openai", "--base-url", srv.base_url,
                    "--model", "tiny-test-model", "--record", str(pkg / "transcript.jsonl"),
                    env={"OPENAI_API_KEY": "sk-never-in-a-transcript"})


def test_a_server_that_dies_mid_run_leaves_the_old_transcript_byte_identical(tmp_path: Path) -> None:
    pkg = tmp_path / "cross_road"
    shutil.copytree(ROOT / "tasks/cross_road", pkg)
    old = (pkg / "transcript.jsonl").read_bytes()
    with ChatServer(paper_answers("cross_road"), die_after=2) as srv:
        r = _record(srv, pkg, tmp_path / "o")
    assert r.returncode == 2 and "failed after 3 HTTP retries" in r.stderr
    assert (pkg / "transcript.jsonl").read_bytes() == old
    partial = pkg / "transcript.partial.jsonl"
    assert len(Transcript.load(partial).by_prompt) == 2
    assert f"{pkg / 'transcript.jsonl'} is unchanged; the 2 exchanges of this run are in {partial}" in r.stderr
    # a run that succeeds moves its transcript into place and leaves no partial one
    with ChatServer(paper_answers("cross_road")) as srv:
        r = _record(srv, pkg, tmp_path / "o")
    assert r.returncode == 0, r.stderr
    assert not partial.exists() and f"recorded 4 exchanges into {pkg / 'transcript.jsonl'}" in r.stderr
    assert synthesize(load_task(pkg)) == synthesize(load_task(ROOT / "tasks/cross_road"))


def test_recorded_records_say_what_they_are_and_never_hold_the_key(tmp_path: Path) -> None:
    pkg = tmp_path / "cross_road"
    shutil.copytree(ROOT / "tasks/cross_road", pkg)
    with ChatServer(paper_answers("cross_road")) as srv:
        assert _record(srv, pkg, tmp_path / "o").returncode == 0
    text = (pkg / "transcript.jsonl").read_text()
    assert "sk-never" not in text
    for line in text.splitlines():
        rec = json.loads(line)
        assert (rec["backend"], rec["model"], rec["base_url"], rec["temperature"]) == \
            ("openai", "tiny-test-model", srv.base_url, 0)
        assert datetime.fromisoformat(rec["time"]).tzinfo is not None
        assert (rec["round"], rec["attempt"], rec["http_retries"]) == (0, 0, 0)
        assert rec["kind"] == ("steps" if rec["prompt"].startswith("Steps") else "pddl")


def test_an_empty_transcript_says_it_is_empty(tmp_path: Path) -> None:
    pkg = tmp_path / "cross_road"
    shutil.copytree(ROOT / "tasks/cross_road", pkg)
    (pkg / "transcript.jsonl").write_text("\n")
    r = _verifsa("gen", str(pkg), "--out", str(tmp_path / "o"))
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1] == (f"verifsa: error: {pkg / 'transcript.jsonl'}: the transcript is "
                                                 "empty (no records); record one with verifsa gen TASK --backend "
                                                 "openai --record FILE")
    assert _verifsa("transcript", "show", str(pkg / "transcript.jsonl")).returncode == 2


@pytest.mark.parametrize("task", ["cross_road", "red_blocks", "parcel_sort"])
def test_transcript_show_reads_the_shipped_transcripts(task: str) -> None:
    r = _verifsa("transcript", "show", f"tasks/{task}/transcript.jsonl")
    assert r.returncode == 0, r.stderr
    t = Transcript.load(ROOT / "tasks" / task / "transcript.jsonl")
    assert r.stdout.startswith(f"transcript tasks/{task}/transcript.jsonl: {len(t.by_prompt)} exchanges, 0 repair")
    assert "=== round 0: the first steps ===" in r.stdout and "--- 2. pddl · " in r.stdout
    for ex in t.by_prompt.values():
        assert ex.prompt.splitlines()[0] in r.stdout and ex.completion.splitlines()[-1] in r.stdout


def test_transcript_fields_of_the_wrong_type_are_rejected_with_the_line(tmp_path: Path) -> None:
    p = tmp_path / "t.jsonl"
    p.write_text('{"prompt": "a", "completion": "b"}\n{"prompt": "c", "completion": "d", "round": "one"}\n')
    with pytest.raises(GlmError, match=r"t.jsonl:2: field 'round' has the wrong type"):
        Transcript.load(p)

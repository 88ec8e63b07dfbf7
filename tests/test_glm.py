"""Language-model backends: replay is exact; openai talks to a real OpenAI-compatible server."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from chat_server import ChatServer
from synth.errors import GlmError
from synth.glm.openai_backend import OpenAIBackend
from synth.glm.replay import ReplayBackend
from synth.glm.transcript import Recording, Transcript
from synth.pipeline import synthesize
from synth.task import load_task

ROOT = Path(__file__).resolve().parents[1]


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

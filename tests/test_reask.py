"""Unusable answers are asked again with a format reminder (glm.retries), never read as `true`;
unconstrained actions and HTTP retries are reported. Against a real OpenAI-compatible server."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Callable

import pytest

from chat_server import ChatServer
from verifsa.core.errors import MatchError, PddlError, StepsError
from verifsa.synth.fsa import Controller
from verifsa.synth.glm.openai_backend import OpenAIBackend
from verifsa.synth.glm.transcript import Recording, Transcript
from verifsa.synth.pipeline import revise, synthesize, synthesize_full
from verifsa.core.task import load_task

from conftest import ROOT
MODEL = "tiny-test-model"
CROSS = ROOT / "tasks/cross_road"
STEPS = 'Steps for "cross the road at a traffic light"'
EVENT = 'Define an action "the traffic light to turn green" in PDDL'
CROSS_PDDL = 'Define an action "cross the road" in PDDL'
GARBAGE = "Action: unknown\nPrecondition: ()\nEffect: ()"


def paper() -> dict[str, str]:
    return {p: ex.completion for p, ex in Transcript.load(CROSS / "transcript.jsonl").by_prompt.items()}


Script = Callable[[str], "str | None"]


def fixed_on_reask(prompt0: str, bad: str, n: int = 1) -> tuple[dict[str, str], Script]:
    """Paper answers, except that prompt0 is answered `bad` until re-ask n."""
    answers = {**paper()}
    good = answers[prompt0]
    answers[prompt0] = bad

    def script(prompt: str) -> str | None:
        if prompt.startswith(prompt0 + "\n\nYour previous answer could not be used"):
            return good if f"(re-ask {n} of" in prompt else bad
        return None
    return answers, script


def run_live(answers: dict[str, str], script: Script, rec: Path) -> tuple[Controller, list[str]]:
    with ChatServer(answers, model=MODEL, respond=script) as srv:
        recording = Recording(rec)
        be = OpenAIBackend(srv.base_url, MODEL, api_key_env="VERIFSA_TEST_NO_KEY", record=recording)
        try:
            return synthesize(load_task(CROSS), be), srv.prompts
        finally:
            recording.commit()


def test_an_event_whose_effect_names_no_atom_is_reasked_never_the_guard_true(tmp_path: Path) -> None:
    answers, script = fixed_on_reask(EVENT, GARBAGE)
    c, prompts = run_live(answers, script, tmp_path / "t.jsonl")
    assert c == synthesize(load_task(CROSS))           # the paper's controller, not a guard `true`
    reask = [p for p in prompts if p.startswith(EVENT + "\n\n")]
    assert len(reask) == 1
    assert "the effect names no predicate in 'Action: unknown\\nPrecondition: ()\\nEffect: ()'" in reask[0]
    assert "using only the predicates at_pedestrian_crossing, traffic_light_is_green" in reask[0]
    assert reask[0] in (ROOT / "docs/grammar.md").read_text()   # the documented re-ask is the one sent
    recs = Transcript.load(tmp_path / "t.jsonl").by_prompt
    assert recs[reask[0]].attempt == 1 and recs[reask[0]].kind == "pddl" and recs[EVENT].attempt == 0


def test_an_answer_that_stays_unusable_gives_up_after_glm_retries(tmp_path: Path) -> None:
    answers, script = fixed_on_reask(EVENT, GARBAGE, n=99)
    with pytest.raises(PddlError, match=r"the effect names no predicate.*after 2 re-asks"):
        run_live(answers, script, tmp_path / "t.jsonl")
    recs = Transcript.load(tmp_path / "t.jsonl").by_prompt.values()
    assert [r.attempt for r in recs if r.prompt.startswith(EVENT)] == [0, 1, 2]


@pytest.mark.parametrize("prompt, bad, error", [
    (STEPS, "I am sorry, I cannot help with that.", "no numbered steps in the model's answer: 'I am sorry"),
    (CROSS_PDDL, "I do not know.", "neither a precondition nor an effect: 'I do not know.'"),
    (CROSS_PDDL, "Action: cross\nPrecondition: (holding_hands)\nEffect: (at_other_side)",
     "'holding_hands' names none of the task's props"),
])
def test_unusable_answers_are_reasked_quoting_what_was_wrong(prompt: str, bad: str, error: str,
                                                              tmp_path: Path) -> None:
    answers, script = fixed_on_reask(prompt, bad)
    c, prompts = run_live(answers, script, tmp_path / "t.jsonl")
    assert c == synthesize(load_task(CROSS))
    reask = [p for p in prompts if p.startswith(prompt + "\n\n")]
    assert len(reask) == 1 and error in reask[0]
    # the recorded transcript replays the re-ask exactly
    pkg = tmp_path / "pkg"
    shutil.copytree(CROSS, pkg)
    shutil.copy(tmp_path / "t.jsonl", pkg / "transcript.jsonl")
    syn = synthesize_full(load_task(pkg))
    assert syn.controller == c and [ex.attempt for ex in syn.exchanges].count(1) == 1


ARM = ROOT / "tasks/red_blocks"
CLASSIFY = 'Define an action "classify the color of the targeted block" in PDDL'
WRONG_ACTION = "Action: target-one-block\nParameters: ()\nPrecondition: (block_on_table)\nEffect: (and (block_targeted))"


def test_an_answer_that_defines_another_task_action_is_reasked_never_its_guard(tmp_path: Path) -> None:
    """issue 25, item 15: the answer to "classify the color ..." defines target-one-block; its
    precondition (block_on_table) must not become classify_color's guard."""
    arm = {p: ex.completion for p, ex in Transcript.load(ARM / "transcript.jsonl").by_prompt.items()}
    good = arm[CLASSIFY]
    answers = {**arm, CLASSIFY: WRONG_ACTION}

    def script(prompt: str) -> str | None:
        return good if prompt.startswith(CLASSIFY + "\n\nYour previous answer could not be used") else None
    with ChatServer(answers, model=MODEL, respond=script) as srv:
        be = OpenAIBackend(srv.base_url, MODEL, api_key_env="VERIFSA_TEST_NO_KEY")
        c = synthesize(load_task(ARM), be)
        prompts = srv.prompts
    assert c == synthesize(load_task(ARM))               # the paper's controller
    reask = [p for p in prompts if p.startswith(CLASSIFY + "\n\n")]
    assert len(reask) == 1
    assert ("the answer defines the action 'target-one-block', which is the task's target_one_block, not "
            "classify_color, the action asked for") in reask[0]


@pytest.mark.parametrize("name, ok", [("classify-color", True), ("Classify_Color", True), ("CLASSIFY COLOR", True),
                                      ("classify-the-color-of-the-targeted-block", True), ("sort-by-hue", True), ("", True),
                                      ("target_one_block", False), ("Place-Block", False), ("LEAVE_block", False)])
def test_the_answers_action_name_is_compared_with_the_tasks_actions_tolerantly(name: str, ok: bool) -> None:
    """Case, dashes and underscores aside; a name that is no task action is free text and taken
    (the phrase says which action it is); one that is another task action is never taken."""
    arm = {p: ex.completion for p, ex in Transcript.load(ARM / "transcript.jsonl").by_prompt.items()}
    answer = arm[CLASSIFY].replace("Action: classify-color", f"Action: {name}")
    pkg_task = load_task(ARM)
    with ChatServer(arm, model=MODEL, respond=lambda p: answer if p.startswith(CLASSIFY) else None) as srv:
        be = OpenAIBackend(srv.base_url, MODEL, api_key_env="VERIFSA_TEST_NO_KEY")
        if ok:
            assert synthesize(pkg_task, be) == synthesize(load_task(ARM))
        else:
            with pytest.raises(PddlError, match=f"defines the action {name!r}, which is the task's .* not classify_color"):
                synthesize(pkg_task, be)


def test_an_events_answer_that_defines_a_task_action_is_reasked() -> None:
    answers, script = fixed_on_reask(EVENT, "Action: cross-road\nPrecondition: ()\nEffect: (traffic_light_is_green)",
                                      n=99)
    with ChatServer(answers, model=MODEL, respond=script) as srv:
        with pytest.raises(PddlError, match="defines the task's action cross_road .* is an event, not an action"):
            synthesize(load_task(CROSS), OpenAIBackend(srv.base_url, MODEL, api_key_env="VERIFSA_TEST_NO_KEY"))
        assert len([p for p in srv.prompts if p.startswith(EVENT + "\n\n")]) == 2


def test_without_retries_the_first_unusable_answer_is_the_error(tmp_path: Path) -> None:
    pkg = tmp_path / "pkg"
    shutil.copytree(CROSS, pkg)
    y = pkg / "task.yaml"
    y.write_text(y.read_text().replace("  backend: replay\n", "  backend: replay\n  retries: 0\n", 1))
    assert load_task(pkg).glm.retries == 0
    answers, script = fixed_on_reask(CROSS_PDDL, "Action: cross\nPrecondition: (holding_hands)")
    with ChatServer(answers, model=MODEL, respond=script) as srv:
        with pytest.raises(MatchError, match="holding_hands"):
            synthesize(load_task(pkg), OpenAIBackend(srv.base_url, MODEL, api_key_env="VERIFSA_TEST_NO_KEY"))
        assert not [p for p in srv.prompts if "re-ask" in p]
    y.write_text(y.read_text().replace("retries: 0", "retries: -1"))
    with pytest.raises(Exception, match=r"task.yaml:\d+: .*'retries' must be a non-negative integer"):
        load_task(pkg)


def test_a_replay_without_the_reask_gives_the_plain_error(tmp_path: Path) -> None:
    pkg = tmp_path / "pkg"
    shutil.copytree(CROSS, pkg)
    t = Transcript.load(pkg / "transcript.jsonl")
    t.by_prompt[STEPS] = type(t.by_prompt[STEPS])(STEPS, "No steps here.")
    t.save()
    with pytest.raises(StepsError, match="no numbered steps in the model's answer: 'No steps here.'"):
        synthesize(load_task(pkg))


def verifsa(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "verifsa.synth", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)


def test_an_action_whose_answer_names_no_atom_is_flagged_unconstrained(tmp_path: Path) -> None:
    answers = {**paper(), CROSS_PDDL: GARBAGE}
    with ChatServer(answers, model=MODEL) as srv:
        r = verifsa("controller", str(CROSS), "--out", str(tmp_path / "o"), "--backend", "openai",
                    "--base-url", srv.base_url, "--model", MODEL)
    assert r.returncode == 0, r.stderr
    line = "action phrase 'cross the road' (cross_road) is UNCONSTRAINED"
    assert line in r.stderr and line in (tmp_path / "o" / "report.md").read_text()


def test_http_retries_are_reported_on_stderr_and_in_the_report(tmp_path: Path) -> None:
    with ChatServer(paper(), model=MODEL, fail_first=2) as srv:
        r = verifsa("controller", str(CROSS), "--out", str(tmp_path / "o"), "--backend", "openai",
                    "--base-url", srv.base_url, "--model", MODEL, "--record", str(tmp_path / "t.jsonl"))
    assert r.returncode == 0, r.stderr
    assert f"warning: {srv.base_url} needed 2 HTTP retries (HTTP 500, HTTP 500) for prompt 'Steps for" in r.stderr
    assert "HTTP retries by the client: 2" in (tmp_path / "o" / "report.md").read_text()
    recs = [json.loads(ln) for ln in (tmp_path / "t.jsonl").read_text().splitlines()]
    assert [r["http_retries"] for r in recs] == [2, 0, 0, 0]


def test_a_repair_round_asks_pddl_only_for_phrases_no_earlier_round_defined() -> None:
    short = "1. Approach the pedestrian crossing.\n2. Cross the road."
    answers = {**paper(), "round 1": short, "round 2": paper()[STEPS]}
    with ChatServer(answers, model=MODEL) as srv:
        be = OpenAIBackend(srv.base_url, MODEL, api_key_env="VERIFSA_TEST_NO_KEY")
        syn0 = synthesize_full(load_task(CROSS), be)
        syn1 = revise(syn0, be, "round 1", 1)
        syn2 = revise(syn1, be, "round 2", 2)   # the event is back: its answer from round 0 serves
        prompts = srv.prompts
    assert prompts == [STEPS, *[p for p in paper() if p != STEPS], "round 1", "round 2"]
    assert syn2.controller == syn0.controller and len(syn1.controller.states) == 3
    assert [(ex.kind, ex.round) for ex in syn2.exchanges][-2:] == [("repair", 1), ("repair", 2)]

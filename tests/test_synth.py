"""Golden tests: the paper's two controllers from their transcripts, and parcel_sort's."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from verifsa.core.errors import ControllerError, GlmError, MatchError, PddlError, StepsError
from verifsa.core.task import load_task
from verifsa.synth import logic
from verifsa.synth.fsa import Controller
from verifsa.synth.glm.base import Exchange
from verifsa.synth.glm.transcript import Transcript
from verifsa.synth.pipeline import synthesize, synthesize_full

from conftest import ROOT


def edges(c: Controller) -> list[tuple[str, str, str, str]]:
    return [(c.states[e.src].name, e.guard, e.action, c.states[e.dst].name) for e in c.edges]


def test_cross_road_is_the_papers_fig_cross() -> None:
    c = synthesize(load_task(ROOT / "tasks/cross_road"))
    assert [s.name for s in c.states] == ["q1", "q2", "q3", "q4"]
    assert edges(c) == [
        ("q1", "!at_pedestrian_crossing", "approach_pedestrian_crossing", "q2"),
        ("q1", "at_pedestrian_crossing", "noop", "q1"),
        ("q2", "traffic_light_is_green", "noop", "q3"),
        ("q2", "!traffic_light_is_green", "noop", "q2"),
        ("q3", "at_pedestrian_crossing & traffic_light_is_green", "cross_road", "q4"),
        ("q3", "!at_pedestrian_crossing | !traffic_light_is_green", "noop", "q3"),
        ("q4", "true", "noop", "q4"),
    ]
    assert [e.rule for e in c.edges] == ["VP", "VP", "wait", "wait", "VP", "VP", "end"]


def test_red_blocks_is_the_papers_fig_arm_by_the_rules() -> None:
    c = synthesize(load_task(ROOT / "tasks/red_blocks"))
    assert edges(c) == [
        ("q1", "block_on_table", "target_one_block", "q2"),
        ("q1", "!block_on_table", "noop", "q1"),
        ("q2", "block_targeted", "classify_color", "q3"),
        ("q2", "!block_targeted", "noop", "q2"),
        ("q3", "block_targeted & block_red", "place_block", "q4"),
        ("q3", "block_targeted & block_yellow", "leave_block", "q4"),
        ("q3", "(!block_targeted | !block_red) & (!block_targeted | !block_yellow)", "noop", "q3"),
        ("q4", "true", "noop", "q1"),
    ]
    assert c.action_ids == (0, 1, 2, 3, 4)


def test_parcel_sort_uses_wait_or_not_until() -> None:
    syn = synthesize_full(load_task(ROOT / "tasks/parcel_sort"))
    c = syn.controller
    assert c is not None
    assert [s.clause.rule for st in syn.steps for s in st] == ["wait", "if", "if", "until", "goto"]
    got = {(a, b, d): g for a, g, b, d in edges(c)}
    P = c.props
    assert logic.equivalent(logic.parse(got[("q1", "scan_parcel", "q2")], P), logic.parse("parcel_at_scanner"))
    assert logic.equivalent(logic.parse(got[("q2", "reject_parcel", "q3")], P),
                            logic.parse("parcel_scanned & (!label_readable | !parcel_sealed)"))
    assert logic.equivalent(logic.parse(got[("q2", "push_parcel", "q3")], P),
                            logic.parse("parcel_scanned & label_readable & parcel_sealed"))
    assert got[("q3", "run_belt", "q3")] == "parcel_at_scanner"      # until: stay and act
    assert got[("q3", "noop", "q4")] == "!parcel_at_scanner"
    # the fenced s-expression answer and the bare one were both read
    assert syn.infos["a parcel to arrive"].effect == logic.Var("parcel_at_scanner")
    assert syn.infos["scan the parcel"].precondition == logic.Var("parcel_at_scanner")


@pytest.mark.parametrize("task", ["cross_road", "red_blocks", "parcel_sort"])
def test_controller_json_round_trip(task: str, tmp_path: Path) -> None:
    c = synthesize(load_task(ROOT / "tasks" / task))
    p = tmp_path / "controller.json"
    p.write_text(c.dumps())
    back = Controller.load(p)
    assert back == c and back.dumps() == c.dumps() and back.digest() == c.digest()
    assert json.loads(c.dumps())["format"] == "verifsa.fsa/1"


def test_invalid_controllers_cannot_be_built() -> None:
    c = synthesize(load_task(ROOT / "tasks/cross_road"))
    d = json.loads(c.dumps())
    d["edges"][0]["action"] = "jump"
    with pytest.raises(ControllerError, match="unknown action 'jump'"):
        Controller.from_json(d)
    d = json.loads(c.dumps())
    d["edges"][0]["guard"] = "green & !"
    with pytest.raises(ControllerError, match="formula"):
        Controller.from_json(d)
    d = json.loads(c.dumps())
    d["edges"][0]["to"] = 9
    with pytest.raises(ControllerError, match="unknown state"):
        Controller.from_json(d)
    with pytest.raises(ControllerError, match="format"):
        Controller.from_json({"format": "other/1"})


def _task_with_answers(tmp_path: Path, task: str, edit: dict[str, str]) -> Path:
    """A copy of a task package whose transcript has some answers replaced ("" deletes)."""
    dst = tmp_path / task
    shutil.copytree(ROOT / "tasks" / task, dst)
    t = Transcript.load(dst / "transcript.jsonl")
    for prompt, completion in edit.items():
        assert prompt in t.by_prompt, prompt
        if completion:
            t.by_prompt[prompt] = Exchange(prompt, completion, "test")
        else:
            del t.by_prompt[prompt]
    t.save()
    return dst


def test_a_prompt_missing_from_the_transcript_is_named(tmp_path: Path) -> None:
    d = _task_with_answers(tmp_path, "cross_road", {'Define an action "cross the road" in PDDL': ""})
    with pytest.raises(GlmError, match='Define an action \\"cross the road\\" in PDDL|Define an action "cross the road" in PDDL'):
        synthesize(load_task(d))


def test_malformed_answers_get_clear_errors(tmp_path: Path) -> None:
    d = _task_with_answers(tmp_path, "cross_road", {'Steps for "cross the road at a traffic light"':
                                                    "1. Approach the crossing.\n3. Cross the road."})
    with pytest.raises(StepsError, match=r"numbered \[1, 3\]"):
        synthesize(load_task(d))
    d = _task_with_answers(tmp_path / "b", "cross_road", {'Define an action "cross the road" in PDDL':
                                                          "Action: cross\nPrecondition: (traffic_light_is_blue)"})
    with pytest.raises(MatchError, match="traffic_light_is_blue"):
        synthesize(load_task(d))
    d = _task_with_answers(tmp_path / "c", "cross_road", {'Define an action "cross the road" in PDDL':
                                                          "Effect: (at_other_side)"})
    with pytest.raises(PddlError, match="needs the precondition of 'cross the road'"):
        synthesize(load_task(d))

"""The paper's two examples through the real checkers (Spin, the explicit checker, stormpy): the
results issue 3 asks for, checked whatever they turn out to be."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from verifsa.core.task import load_task
from verifsa.synth.fsa import Controller, Edge
from verifsa.synth.verify import Verification, verify_task
from verifsa.synth.verify.examples import cross_road, red_blocks

from conftest import ROOT

# tests/README.md "Tests in parallel": the two Spin verifications (module fixtures) run once, in one worker
pytestmark = pytest.mark.xdist_group("verify_paper")


def paper_cross_task():  # type: ignore[no-untyped-def]
    """tasks/cross_road with the unconditional liveness question F at_other_side beside the
    paper's safety spec (the package itself asks it from the kerb, where it holds)."""
    import dataclasses
    from verifsa.core.task import Spec
    task = load_task(ROOT / "tasks/cross_road")
    safety = next(s for s in task.specs if s.name == "no_cross_on_red")
    return dataclasses.replace(task, specs=(safety, Spec("reach_other_side", "F at_other_side")))


@pytest.fixture(scope="module")
def cross() -> Verification:
    return verify_task(paper_cross_task(), cross_road())


def test_the_cross_road_package_holds_from_the_kerb() -> None:
    """The task package's own liveness spec, F at_other_side for a pedestrian who starts away
    from the crossing and not yet across, holds under A1: make gen writes its table."""
    v = verify_task(load_task(ROOT / "tasks/cross_road"), cross_road())
    assert [s.name for s in v.specs] == ["no_cross_on_red", "reach_other_side_from_the_kerb"]
    live = v.specs[1]
    assert live.under_a1.holds and not live.without_a1.holds
    assert v.ok


@pytest.fixture(scope="module")
def arm() -> Verification:
    return verify_task(load_task(ROOT / "tasks/red_blocks"), red_blocks())


def spec(v: Verification, name: str):  # type: ignore[no-untyped-def]
    return next(s for s in v.specs if s.name == name)


def test_cross_road_safety_holds_under_a1_and_fails_without(cross: Verification) -> None:
    s = spec(cross, "no_cross_on_red")
    assert s.under_a1.holds and s.under_a1.checker == "spin" and "explicit checker agrees" in s.under_a1.note
    assert not s.without_a1.holds
    cex = s.without_a1.counterexample
    assert cex is not None and len(cex.steps) == 3          # shortest: approach, misread green, cross
    last = cex.steps[-1]
    assert last.action == "cross_road" and last.label["traffic_light_is_green"] is False
    assert last.obs["traffic_light_is_green"] == "T"         # the misperception that breaks it
    assert [st.q_from for st in cex.steps] == ["q1", "q2", "q3"]


def test_cross_road_liveness_fails_because_q1_waits_at_the_crossing(cross: Verification) -> None:
    s = spec(cross, "reach_other_side")
    assert not s.under_a1.holds
    cex = s.under_a1.counterexample
    assert cex is not None and cex.lasso
    assert any(st.loop_start for st in cex.steps)
    loop = cex.steps[next(i for i, st in enumerate(cex.steps) if st.loop_start):]
    # the run that never reaches the other side: q1 at the crossing, taking its self-loop
    assert all(st.q_from == "q1" and st.q_to == "q1" and st.label["at_pedestrian_crossing"] for st in loop)
    assert all(not st.label["at_other_side"] for st in cex.steps)
    assert "certain" in s.under_a1.checked and "traffic_light_is_green" in s.under_a1.checked
    assert "explicit fair-cycle check agrees" in s.under_a1.note


def test_cross_road_liveness_holds_when_q1_does_not_wait() -> None:
    """The liveness check can say "holds": with q1's crossing edge going on to q2 (and q3
    re-approaching when it finds itself away from the crossing) F at_other_side holds under A1."""
    c = cross_road()
    edges = list(c.edges)
    edges[1] = Edge(0, 1, "at_pedestrian_crossing", "noop", "VP")
    fixed = Controller(c.task, c.props, c.actions, 0, c.states, tuple(edges))
    v = verify_task(paper_cross_task(), fixed)
    live = spec(v, "reach_other_side")
    assert live.under_a1.holds, live.under_a1.counterexample
    assert not live.without_a1.holds
    assert spec(v, "no_cross_on_red").under_a1.holds


def test_cross_road_dead_end_is_a_finding_not_a_failure(cross: Verification) -> None:
    d = cross.dead_ends["A1"]
    assert not d.holds and d.counterexample is not None and d.counterexample.dead_end
    assert "no transition for cross_road" in d.counterexample.steps[-1].note
    assert not cross.ok                       # because of the liveness spec, not the dead end


def test_red_blocks_safety_holds_under_a1(arm: Verification) -> None:
    for name in ("never_place_yellow", "place_only_red"):
        s = spec(arm, name)
        assert s.under_a1.holds, name
        assert not s.without_a1.holds, name
        cex = s.without_a1.counterexample
        assert cex is not None and cex.steps[-1].action == "place_block"
    assert arm.ok
    assert arm.dead_ends["A1"].holds         # the arm model has a transition for every action


def test_verification_json_format(cross: Verification) -> None:
    d = json.loads(json.dumps(cross.to_json()))
    assert d["format"] == "verifsa.verification/1" and d["ok"] is False
    names = [s["name"] for s in d["specs"]]
    assert names == ["no_cross_on_red", "reach_other_side"]
    s0 = d["specs"][0]
    for key in ("name", "formula", "assume_a1", "holds", "checker", "version", "states", "seconds", "counterexample"):
        assert key in s0
    assert s0["version"].startswith("Spin Version")
    assert s0["without_a1"]["counterexample"]["steps"][2]["action"] == "cross_road"
    assert d["specs"][1]["under_a1"]["counterexample"]["lasso"] is True


def test_markdown_and_text(cross: Verification) -> None:
    md = cross.markdown()
    assert "| no_cross_on_red |" in md and "### Counterexample: reach_other_side under A1" in md
    assert "| step | model state | label | perception saw | controller | action | note |" in md
    txt = cross.text()
    assert "FAIL reach_other_side" in txt and "counterexample for reach_other_side under A1" in txt
    assert "q1 -> q1" in txt


def test_cross_road_liveness_fails_only_from_the_crossing(tmp_path: Path) -> None:
    """Started anywhere but at the crossing, F at_other_side holds under A1 (with the task's
    G F traffic_light_is_green and the perception fairness), and without that assumption it
    fails: the verdict above is exactly q1's wait, and the assumption is what makes it hold."""
    from verifsa.synth.verify.check import check_spec
    from verifsa.synth.verify.model import load_model
    task = load_task(ROOT / "tasks/cross_road")
    text = (ROOT / "tasks/cross_road/model.yaml").read_text()
    assert "\ninitial: all\n" in text
    p = tmp_path / "model.yaml"
    p.write_text(text.replace("\ninitial: all\n", "\ninitial: [s000, s010, s001, s011, s101, s111]\n"))
    c = cross_road()
    m = load_model(p, task.prop_names, list(c.actions))
    assert check_spec(m, c, "live", "F at_other_side", True, list(task.assumptions)).under_a1.holds
    assert not check_spec(m, c, "live", "F at_other_side", True, []).under_a1.holds


def test_assume_a1_false_counts_the_verdict_without_a1() -> None:
    import dataclasses
    from verifsa.core.task import Spec
    task = load_task(ROOT / "tasks/red_blocks")
    strict = dataclasses.replace(task, specs=(Spec("never_place_yellow", "G !(place_block & block_yellow)", False),))
    v = verify_task(strict, red_blocks())
    s = v.specs[0]
    assert s.under_a1.holds and not s.without_a1.holds
    assert not s.holds and not v.ok and s.deciding is s.without_a1
    assert "counterexample for never_place_yellow without A1" in v.text()
    assert v.to_json()["specs"][0]["counterexample"]["steps"][-1]["action"] == "place_block"


def test_a_bad_spec_names_the_task_file_and_spec() -> None:
    import dataclasses
    from verifsa.core.errors import FormulaError
    from verifsa.core.task import Spec
    task = load_task(ROOT / "tasks/red_blocks")
    bad = dataclasses.replace(task, specs=(Spec("oops", "G !(place_block & blue)"),))
    with pytest.raises(FormulaError) as e:
        verify_task(bad, red_blocks())
    assert "task.yaml: spec 'oops'" in str(e.value) and "unknown name 'blue'" in str(e.value)


def test_a_dead_end_before_the_goal_fails_liveness_in_both_checkers(tmp_path: Path) -> None:
    """issue 11 item 4: with crossing impossible (no s110 -cross_road-> s111), every fair
    infinite run of F at_other_side holds vacuously (the runs that cross end at a dead end),
    but the runs that halt there never reach the other side: the spec fails, with the path to
    the dead end, and the explicit checker agrees. The dead end in s111 after the pedestrian
    has crossed (the shipped model's) affects neither spec: it comes after the goal."""
    from verifsa.synth.verify.check import check_spec
    from verifsa.synth.verify.model import load_model
    task = load_task(ROOT / "tasks/cross_road")
    text = (ROOT / "tasks/cross_road/model.yaml").read_text()
    kerb = "\ninitial: [s000, s010, s001, s011, s101, s111]\n"
    c = cross_road()
    shipped = tmp_path / "shipped.yaml"
    shipped.write_text(text.replace("\ninitial: all\n", kerb))
    m = load_model(shipped, task.prop_names, list(c.actions))
    ok = check_spec(m, c, "live", "F at_other_side", True, list(task.assumptions)).under_a1
    assert ok.holds and "explicit checker agrees" not in ok.note    # no halt failure to report
    mutated = tmp_path / "model.yaml"
    mutated.write_text(text.replace("\ninitial: all\n", kerb).replace("  - {from: s110, to: s111, on: cross_road}\n", ""))
    m = load_model(mutated, task.prop_names, list(c.actions))
    r = check_spec(m, c, "live", "F at_other_side", True, list(task.assumptions)).under_a1
    assert not r.holds and "halts at a dead end" in r.method and "explicit checker agrees" in r.note
    cex = r.counterexample
    assert cex is not None and cex.dead_end and not cex.lasso
    assert (cex.steps[-1].model_state, cex.steps[-1].action) == ("s110", "cross_road")
    assert not any(st.label["at_other_side"] for st in cex.steps)

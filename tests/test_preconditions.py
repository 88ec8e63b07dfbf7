"""Issue 18: every action's PDDL precondition as the implicit spec pre:<action>, the guarded acting
edges (task.yaml grammar.guard_preconditions), and issue 13 item 3: a condition after `wait
until` / `after` is the guard itself, with no event asked about.

tests/data/cup is the issue's "pour water until the cup is full" (pouring needs a cup on the
table); tests/data/charge has and / or / not after `wait until` and `after`."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from verifsa.core.errors import TaskError
from verifsa.core.task import GrammarConfig, Task, load_task
from verifsa.synth import grammar as g
from verifsa.synth.logic import And, Not, Or, Var
from verifsa.synth import logic
from verifsa.synth.build import ActionInfo, build_controller
from verifsa.synth.fsa import Controller
from verifsa.synth.matcher import Match, is_action_phrase, is_condition_phrase
from verifsa.synth.pipeline import synthesize, synthesize_full
from verifsa.synth.verify import explicit, ltl, verify_task
from verifsa.synth.verify.examples import cross_road, parcel_sort, red_blocks
from verifsa.synth.verify.implicit import precondition_specs
from verifsa.synth.verify.model import load_model
from verifsa.synth.verify.product import make_product

from conftest import ROOT

# tests/README.md "Tests in parallel": the generated task (module fixture) is made once, in one worker
pytestmark = pytest.mark.xdist_group("preconditions")
DATA = ROOT / "tests" / "data"


def edges(c: Controller) -> list[tuple[str, str, str, str]]:
    return [(c.states[e.src].name, e.guard, e.action, c.states[e.dst].name) for e in c.edges]


def with_rules(task: Task, guarded: bool) -> Task:
    return dataclasses.replace(task, grammar=GrammarConfig(guard_preconditions=guarded))


def pkg_copy(tmp_path: Path, name: str, extra: str) -> Path:
    """A copy of tests/data/<name> with lines added to its task.yaml."""
    dst = tmp_path / name
    shutil.copytree(DATA / name, dst)
    (dst / "task.yaml").write_text((dst / "task.yaml").read_text() + extra)
    return dst


# --- the cup: literal rules violate the precondition, guarded rules respect it ------------------

def test_cup_literal_until_pours_without_a_cup_and_guarded_until_does_not() -> None:
    task = load_task(DATA / "cup")
    assert task.grammar.guard_preconditions is True       # the default for a task that says nothing
    syn_l = synthesize_full(with_rules(task, False))
    syn_g = synthesize_full(with_rules(task, True))
    assert syn_l.controller is not None and syn_g.controller is not None
    assert edges(syn_l.controller)[2:4] == [("q2", "cup_full", "noop", "q3"),
                                            ("q2", "!cup_full", "pour_water", "q2")]
    assert edges(syn_g.controller)[2:5] == [("q2", "cup_full", "noop", "q3"),
                                            ("q2", "cup_on_table & !cup_full", "pour_water", "q2"),
                                            ("q2", "!cup_on_table & !cup_full", "noop", "q2")]
    pres = precondition_specs(task, syn_g.infos)
    assert [(p.name, p.ltl) for p in pres] == [("pre:pour_water", "G (pour_water -> cup_on_table)")]

    v_l = verify_task(task, syn_l.controller, preconditions=pres)
    (pre_l,) = v_l.implicit
    assert pre_l.kind == "precondition" and not pre_l.under_a1.holds
    cex = pre_l.under_a1.counterexample
    assert cex is not None and cex.steps[-1].action == "pour_water" and not cex.steps[-1].label["cup_on_table"]
    assert v_l.ok and v_l.findings == [pre_l]             # a finding: preconditions: report (default)
    assert "FIND pre:pour_water" in v_l.text() and "counterexample for pre:pour_water under A1" in v_l.text()

    v_g = verify_task(task, syn_g.controller, preconditions=pres)
    assert v_g.ok and v_g.implicit[0].under_a1.holds and not v_g.findings
    d = v_g.to_json()
    assert d["preconditions"] == "report" and [s["name"] for s in d["implicit_specs"]] == ["pre:pour_water"]
    assert d["implicit_specs"][0]["kind"] == "precondition" and d["specs"][0]["kind"] == "task"
    assert "| pre:pour_water | `G (pour_water -> cup_on_table)` | holds |" in v_g.markdown()


def _gen(pkg: Path, out: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "verifsa.synth", "gen", str(pkg), "--out", str(out)],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)


def test_enforce_makes_a_violated_precondition_fail_closed(tmp_path: Path) -> None:
    pkg = pkg_copy(tmp_path, "cup", "grammar: {guard_preconditions: false}\npreconditions: enforce\n")
    r = _gen(pkg, tmp_path / "out")
    assert r.returncode == 1, r.stderr
    assert "FAIL pre:pour_water" in r.stdout and "counterexample for pre:pour_water under A1:" in r.stdout
    assert not (tmp_path / "out" / "vf_table.c").exists()
    # a failed gen leaves out/ as it was (here: never made) and its run in out.failed/ (issue 25, item 6)
    assert not (tmp_path / "out").exists()
    assert not (tmp_path / "out.failed" / "vf_table.c").exists()
    assert json.loads((tmp_path / "out.failed" / "verification.json").read_text())["ok"] is False


def test_report_mode_prints_the_finding_and_keeps_the_exit_status(tmp_path: Path) -> None:
    pkg = pkg_copy(tmp_path, "cup", "grammar: {guard_preconditions: false}\n")
    r = _gen(pkg, tmp_path / "out")
    assert r.returncode == 0, r.stderr
    assert "FIND pre:pour_water" in r.stdout and "warning: pre:pour_water fail under A1" in r.stderr
    assert (tmp_path / "out" / "vf_table.c").exists()
    report = (tmp_path / "out" / "report.md").read_text()
    assert "| pre:pour_water |" in report and "FAILS (finding)" in report
    assert "Counterexample: pre:pour_water under A1" in report
    assert "the paper's literal Table 1" in report


@pytest.mark.parametrize("extra, why", [
    ("grammar: {guard_preconditions: maybe}\n", "guard_preconditions must be true or false, got 'maybe'"),
    ("grammar: {guard_preconditons: false}\n", "unknown key 'guard_preconditons' in grammar; did you mean 'guard_preconditions'?"),
    ("grammar: [false]\n", "'grammar' must be a mapping"),
    ("preconditions: strict\n", "preconditions must be report or enforce, got 'strict'"),
])
def test_bad_grammar_and_preconditions_keys_are_rejected(tmp_path: Path, extra: str, why: str) -> None:
    with pytest.raises(TaskError, match=why):
        load_task(pkg_copy(tmp_path, "cup", extra))


# --- the shipped tasks: literal rules, controllers unchanged, every pre: row present ------------

@pytest.mark.parametrize("name, golden", [("cross_road", cross_road), ("red_blocks", red_blocks),
                                          ("parcel_sort", parcel_sort)])
def test_shipped_tasks_keep_the_literal_rules_and_their_controllers(name: str, golden: object) -> None:
    task = load_task(ROOT / "tasks" / name)
    assert task.grammar.guard_preconditions is False and task.preconditions == "report"
    c = synthesize(task)
    want = golden()  # type: ignore[operator]
    assert [(e.src, e.dst, e.guard, e.action) for e in c.edges] == \
        [(e.src, e.dst, e.guard, e.action) for e in want.edges]


def test_red_blocks_pre_rows_hold_and_name_the_untracked_prop() -> None:
    task = load_task(ROOT / "tasks/red_blocks")
    syn = synthesize_full(task)
    assert syn.controller is not None
    v = verify_task(task, syn.controller, preconditions=precondition_specs(task, syn.infos))
    assert [s.name for s in v.implicit] == ["pre:target_one_block", "pre:classify_color", "pre:place_block",
                                            "pre:leave_block"]
    assert all(s.under_a1.holds for s in v.implicit) and v.ok
    assert {s.name: s.untracked for s in v.implicit}["pre:target_one_block"] == ("block_on_table",)
    assert "block_on_table: not tracked by the model" in v.text()


def test_parcel_sort_lists_the_action_with_nothing_to_check() -> None:
    task = load_task(ROOT / "tasks/parcel_sort")
    pres = {p.name: p for p in precondition_specs(task, synthesize_full(task).infos)}
    assert pres["pre:run_belt"].skipped == "its precondition is true (no constraint)"
    assert pres["pre:push_parcel"].precondition == "parcel_scanned & label_readable & parcel_sealed"


def test_the_guarded_cup_table_steps_like_the_reference_and_never_pours_without_a_cup(tmp_path: Path) -> None:
    """The guarded edges reach the C table and the Python reference step unchanged: the compiled
    step equals synth.semantics.step everywhere, and neither pours unless the cup is seen."""
    from verifsa.synth.semantics import Tri, step
    from test_runtime_step import cases, compare
    from runtime_support import build_check, write
    task = load_task(DATA / "cup")
    c = synthesize(task)
    compare(c, build_check(write(c, tmp_path, task=task)))
    cup = c.props.index("cup_on_table")
    poured = [v for q, v in cases(c) if step(c, q, {p: Tri(x) for p, x in zip(c.props, v)}).action == "pour_water"]
    assert poured and all(v[cup] == Tri.T for v in poured)


# --- issue 13 item 3: a condition after `wait until` / `after` is the guard ---------------------

def test_conditions_with_and_or_not_after_wait_and_after_are_guards_without_an_event_query() -> None:
    task = load_task(DATA / "charge")
    syn = synthesize_full(task)           # replay: asking about an event would miss the transcript
    assert [ex.prompt for ex in syn.exchanges] == ['Steps for "charge the robot"',
                                                   'Define an action "charge the battery" in PDDL',
                                                   'Define an action "return to work" in PDDL']
    w1, w2 = syn.steps[0][0].clause, syn.steps[1][0].clause
    assert isinstance(w1, g.Wait) and w1.cond == And((Var("the robot is docked"),
                                                         Not(Var("the battery is full"))))
    assert isinstance(w2, g.Wait) and w2.rule == "after" and \
        w2.cond == Or((Var("the battery is full"), Var("the task is urgent")))
    assert syn.controller is not None
    assert edges(syn.controller) == [
        ("q1", "robot_docked & !battery_full", "charge_battery", "q2"),
        ("q1", "!robot_docked | battery_full", "noop", "q1"),
        ("q2", "robot_docked & (battery_full | task_urgent)", "return_to_work", "q3"),
        ("q2", "!robot_docked | !battery_full & !task_urgent", "noop", "q2"),
        ("q3", "true", "noop", "q1")]
    lit = synthesize(with_rules(task, False))          # literal: the condition alone
    assert edges(lit)[2][1] == "battery_full | task_urgent"


def test_an_event_that_is_no_condition_is_still_asked_about() -> None:
    syn = synthesize_full(load_task(DATA / "cup"))
    assert 'Define an action "the cup to be placed on the table" in PDDL' in [ex.prompt for ex in syn.exchanges]
    syn = synthesize_full(load_task(ROOT / "tasks/cross_road"))   # the paper's event query is kept
    w = syn.steps[1][0].clause
    assert isinstance(w, g.Wait) and w.cond is None and "the traffic light to turn green" in syn.infos


# --- by construction: with guarded edges every pre:<action> holds under A1 ----------------------

NOUNS, ADJS, VERBS = ("block", "door", "cup"), ("red", "open", "full"), ("pick", "push", "scan", "lift")
PROPS = [f"{n}_{a}" for n in NOUNS for a in ADJS]


@pytest.fixture(scope="module")
def gen_task(tmp_path_factory: pytest.TempPathFactory) -> Task:
    """Nine props ("the cup is full"), four actions, and an environment that sets every prop
    freely at every step (the model labels none), so only the controller's guards matter."""
    d = tmp_path_factory.mktemp("gen")
    props = "".join(f"  - name: {n}_{a}\n    phrases: [the {n} is {a}]\n" for n in NOUNS for a in ADJS)
    acts = "".join(f"  - name: {v}\n    id: {i}\n    phrases: [{v}]\n" for i, v in enumerate(VERBS, 1))
    (d / "task.yaml").write_text(f"name: gen\ndescription: generated\nprops:\n{props}actions:\n{acts}"
                                 "model: model.yaml\nspecs:\n  - {name: s, ltl: \"G !(pick & push)\"}\n")
    (d / "model.yaml").write_text("format: verifsa.model/1\nkind: explicit\nprops: []\nstates: {s: \"true\"}\n"
                                  "initial: all\ntransitions:\n  - {from: s, to: s, on: \"true\"}\n")
    return load_task(d)


atom_texts = st.builds(lambda n, a: f"the {n} is {a}", st.sampled_from(NOUNS), st.sampled_from(ADJS))
lits = st.builds(lambda t, neg: f"not {t}" if neg else t, atom_texts, st.booleans())
cond_texts = st.one_of(lits, st.lists(lits, min_size=2, max_size=3).map(" and ".join),
                       st.lists(lits, min_size=2, max_size=3).map(" or ".join))
vp_texts = st.builds(lambda v, n: f"{v} the {n}", st.sampled_from(VERBS), st.sampled_from(NOUNS))
event_texts = st.builds(lambda n: f"the {n} to arrive", st.sampled_from(NOUNS))
sentences = st.one_of(
    vp_texts.map(str.capitalize),
    st.builds(lambda c, v: f"If {c}, {v}", cond_texts, vp_texts),
    st.builds(lambda e, v: f"Wait for {e}" + (f", then {v}" if v else ""), event_texts, st.none() | vp_texts),
    st.builds(lambda c, v: f"Wait until {c}" + (f", then {v}" if v else ""), cond_texts, st.none() | vp_texts),
    st.builds(lambda v, c: f"{v.capitalize()} after {c}", vp_texts, cond_texts),
)
formulas = st.recursive(st.sampled_from([logic.Var(p) for p in PROPS] + [logic.TRUE]),
                        lambda f: st.one_of(f.map(logic.Not), st.lists(f, min_size=2, max_size=3).map(
                            lambda xs: logic.conj(*xs)), st.lists(f, min_size=2, max_size=2).map(
                            lambda xs: logic.disj(*xs))), max_leaves=4)


@st.composite
def step_texts(draw: st.DrawFn) -> list[str]:
    n = draw(st.integers(1, 3))
    out = []
    for _ in range(n):
        if draw(st.booleans()):
            body = [f"{draw(vp_texts).capitalize()} until {draw(cond_texts)}"]
        else:
            body = draw(st.lists(sentences, min_size=1, max_size=2))
        if draw(st.booleans()):
            body.append(f"Go to step {draw(st.integers(1, n))}")
        out.append(". ".join(body) + ".")
    return out


@given(texts=step_texts(), data=st.data())
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_guarded_edges_respect_every_precondition_under_a1(gen_task: Task, texts: list[str],
                                                           data: st.DataObject) -> None:
    task = gen_task
    steps = [g.parse_step(t, lambda s: is_action_phrase(task, s), lambda s: is_condition_phrase(task, s))
             for t in texts]
    infos: dict[str, ActionInfo] = {}
    for sents in steps:
        for s in sents:
            c = s.clause
            if isinstance(c, g.Wait) and c.cond is None and c.event.text not in infos:
                infos[c.event.text] = ActionInfo(c.event.text, "", None, None, data.draw(formulas), (), ())
            vp = getattr(c, "vp", None)
            if vp is not None and vp.text not in infos:
                verb = vp.text.split()[0]
                infos[vp.text] = ActionInfo(vp.text, "", Match(vp.text, verb, "test"), data.draw(formulas),
                                            None, (), ())
    ctl = build_controller(task, texts, steps, infos, [])
    system = load_model(task.model, task.prop_names, list(ctl.actions))
    names = list(ctl.props) + list(ctl.actions)
    for pre in precondition_specs(task, infos):
        if pre.skipped:
            continue
        psi = ltl.invariant_body(ltl.parse(pre.ltl, names))
        assert psi is not None
        out = explicit.search(make_product(system, ctl, "A1", ltl.atoms(psi)), psi)
        assert out.holds, (texts, pre.ltl, out.counterexample)

"""Critical evaluations, proved (issue 23, item 1; docs/verification.md, "Critical evaluations").

The weakened A1 holds only at the critical (state, prop) pairs; Spin and the explicit checker
agree on it; the greedy search drops red_blocks' q2 no-op loop and proves Φ under what is left;
a mutation that acts on the prop at q2 puts it back; the table carries the mask and vf_checkTable
refuses a mask outside R(q); verification.json and report.md show the pairs and Theorem 2 both
ways. Spin runs are kept few (a 2-core machine is shared).
"""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import pytest

from verifsa.core.errors import CheckerError, ModelError
from verifsa.core.task import Task
from verifsa.synth.codegen import CodegenError, write_table
from verifsa.synth.fsa import Controller, Edge, State
from verifsa.synth.report import bound
from verifsa.synth.verify import critical, explicit, ltl, promela, spin
from verifsa.synth.verify.check import verify_task
from verifsa.synth.verify.result import Verification
from verifsa.synth.verify.model import System, load_model
from verifsa.synth.verify.product import Assurance, make_product
from runtime_support import ROOT, Check, build_check, task_case

# tests/README.md "Tests in parallel": the Spin verification (module fixture) runs once, in one worker
pytestmark = pytest.mark.xdist_group("verify_critical")

RB = tuple[Task, Controller, Verification, critical.Critical]
DATA = ROOT / "tests" / "data" / "critical"
DOOR_PROPS = ("door_open", "person_near")
DOOR_ACTIONS = ("noop", "close_door")
NO_CRUSH = "G (close_door -> !person_near)"


def door() -> Controller:
    """Close the door when it is open and nobody is near; else wait."""
    return Controller("door", DOOR_PROPS, DOOR_ACTIONS, 0, (State(0, "q1", 1, "Close the open door when nobody is near."),),
                      (Edge(0, 0, "door_open & !person_near", "close_door", "if"),
                       Edge(0, 0, "!door_open | person_near", "noop", "if")), (0, 1))


def door_model() -> System:
    return load_model(DATA / "model.yaml", list(DOOR_PROPS), list(DOOR_ACTIONS))


@pytest.mark.parametrize("latency", [0, 1])
def test_the_weakened_a1_spin_and_the_explicit_checker_agree_on_every_critical_set(latency: int) -> None:
    """Every subset of the door's two pairs: the spec holds exactly when person_near is held to
    A1, whatever door_open does; both checkers say so, at latency 0 and in the assurance mode."""
    system, c = door_model(), door()
    psi = ltl.invariant_body(ltl.parse(NO_CRUSH, list(DOOR_PROPS + DOOR_ACTIONS)))
    assert psi is not None
    pairs = [(0, "door_open"), (0, "person_near")]
    for k in range(len(pairs) + 1):
        for subset in itertools.combinations(pairs, k):
            crit = frozenset(subset)
            p = make_product(system, c, "A1", ltl.atoms(psi), assurance=Assurance(latency), critical=crit)
            r = spin.check(p, "safety", invariant=psi)
            e = explicit.search(p, psi)
            want = (0, "person_near") in crit and latency == 0
            assert r.holds == e.holds == want, (crit, latency, r.holds, e.holds)
            if not want:
                assert r.counterexample is not None and e.counterexample is not None
                assert len(r.counterexample.steps) == len(e.counterexample.steps)
                last = r.counterexample.steps[-1]
                assert last.action == "close_door" and last.label["person_near"]


def test_the_door_has_one_critical_pair_and_one_that_is_not() -> None:
    res = critical.search(door_model(), door(), [("no_crush", NO_CRUSH)], [])
    assert [(v.prop, v.critical, v.why) for v in res.pairs] == [("door_open", False, ""),
                                                               ("person_near", True, "no_crush")]
    assert res.sets(1) == [["person_near"]] and res.proved
    assert all("explicit checker agrees" in r.note for _, r in res.final), res.final


def test_the_weakened_a1_needs_a1_and_pairs_of_the_controller() -> None:
    system, c = door_model(), door()
    with pytest.raises(ModelError, match="mode 'noA1' has no A1 to weaken"):
        make_product(system, c, "noA1", set(), critical=frozenset())
    with pytest.raises(ModelError, match=r"\(0, 'cup_full'\)"):
        make_product(system, c, "A1", set(), critical=frozenset({(0, "cup_full")}))
    # without a critical set the Promela is the default proof's (no second group of options)
    p = make_product(system, c, "A1", set())
    assert "not critical here" not in promela.generate(p, "dead")[0]


@pytest.fixture(scope="module")
def red_blocks() -> RB:
    task, c = task_case("red_blocks")
    v = verify_task(task, c)
    assert v.ok
    return task, c, v, critical.find(task, c, v)


def test_red_blocks_q2_loop_is_not_critical_and_phi_is_proved_under_the_weakened_a1(
        red_blocks: RB) -> None:
    _, c, _, res = red_blocks
    # q2 is the paper's "classify" state: a wrong block_targeted keeps its no-op loop going (F)
    # or classifies (T), which breaks no spec: q3 reads the props again before it acts
    q2 = [s.id for s in c.states if s.name == "q2"][0]
    assert {(e.guard, e.action, e.dst) for e in c.out(q2)} == {("block_targeted", "classify_color", q2 + 1),
                                                              ("!block_targeted", "noop", q2)}
    got = {(v.state_name, v.prop): v.critical for v in res.pairs}
    assert got[("q2", "block_targeted")] is False
    assert [k for k, crit in got.items() if crit] == [("q3", "block_red")]
    assert res.proved and [n for n, _ in res.final] == ["never_place_yellow", "place_only_red", critical.WAITS]
    assert all(r.holds and "explicit checker agrees" in r.note for _, r in res.final)
    kept = [v for v in res.pairs if v.critical][0]
    assert kept.why in ("never_place_yellow", "place_only_red") and kept.steps > 0


def test_an_edge_from_q2_that_acts_on_block_targeted_makes_it_critical(
        red_blocks: RB) -> None:
    """The mutation: q2 places a block it sees as not targeted and not yellow. In q2 the model is
    always in s100 (q1's target_one_block leads there; noop stays), so under A1 the new edge is
    never enabled and the mutated controller is safe; but a wrong block_targeted = F at q2 places
    the targeted, unclassified block: place_only_red fails, so the pair is critical again. Its
    block_yellow is not: with block_targeted held to A1 the edge stays disabled whatever yellow is."""
    task, c, _, _ = red_blocks
    q2 = [s.id for s in c.states if s.name == "q2"][0]
    q4 = [s.id for s in c.states if s.name == "q4"][0]
    edges: list[Edge] = []
    for e in c.edges:
        if e.src == q2 and not any(x.src == q2 for x in edges):
            edges.append(Edge(q2, q4, "!block_targeted & !block_yellow", "place_block", "VP", "mutation"))
        edges.append(e)
    mutated = Controller(c.task, c.props, c.actions, c.initial, c.states, tuple(edges), c.action_ids)
    system = load_model(task.model, task.prop_names, list(c.actions))
    specs = [(s.name, s.ltl) for s in task.specs]
    res = critical.search(system, mutated, specs, [])
    got = {(v.state_name, v.prop): v for v in res.pairs}
    assert got[("q2", "block_targeted")].critical and got[("q2", "block_targeted")].why == "place_only_red"
    assert not got[("q2", "block_yellow")].critical
    assert [k for k, v in got.items() if v.critical] == [("q2", "block_targeted"), ("q3", "block_red")]
    assert res.proved


def test_the_table_carries_the_critical_mask_and_the_check_refuses_one_outside_r_q(
        tmp_path: Path, red_blocks: RB) -> None:
    task, c, _, res = red_blocks
    write_table(task, c, tmp_path / "crit", verified=True, critical=res.sets(len(c.states)))
    src = (tmp_path / "crit" / "vf_table.c").read_text()
    # q3: R = {targeted, red, yellow} = bits 1..3 (0x0e), critical = {red} (bit 2)
    assert '{"q3", 3, ' in src and "0x0000000eu, 0x00000004u," in src
    assert "0x00000002u, 0x00000000u," in src       # q2: block_targeted relevant, not critical
    chk = Check(build_check(tmp_path / "crit"))
    out, _ = chk.p.communicate("H\n", timeout=30)
    assert chk.p.returncode == 0, out
    # absent: every relevant prop is critical (the default proof's A1)
    write_table(task, c, tmp_path / "all", verified=True)
    assert "0x0000000eu, 0x0000000eu," in (tmp_path / "all" / "vf_table.c").read_text()
    # a mask outside R(q): vf_checkTable refuses it (VF_EMASK)
    (tmp_path / "crit" / "vf_table.c").write_text(src.replace("0x0000000eu, 0x00000004u,", "0x0000000eu, 0x00000005u,"))
    chk = Check(build_check(tmp_path / "crit", tmp_path / "bad-check"))
    out, _ = chk.p.communicate("H\n", timeout=30)
    assert chk.p.returncode == 1 and "critical mask 0x5 outside R(q) 0xe" in out, out
    with pytest.raises(CodegenError, match=r"critical props \['block_on_table'\] are not in R\(q\)"):
        write_table(task, c, tmp_path / "x", verified=True,
                    critical=[[], [], ["block_on_table"], []])


def test_verification_json_and_report_show_the_pairs_and_theorem_2_both_ways(
        red_blocks: RB) -> None:
    task, c, v, res = red_blocks
    rep = bound(task, c, v, ROOT / "tasks" / "red_blocks" / "calibration.json", res)
    j = rep.to_json()
    assert j["critical"]["states"]["q2"] == {"critical": [], "dropped": ["block_targeted"], "why": {}}
    assert j["critical"]["states"]["q3"]["critical"] == ["block_red"]
    assert j["critical"]["states"]["q3"]["why"]["block_red"]["needed_by"] == res.kept[0].why
    assert j["critical"]["proved"] and j["critical"]["pairs"] == 5 and j["critical"]["critical_pairs"] == 1
    g = rep.guarantee
    assert g is not None
    t2 = j["guarantee"]["theorem2_critical"]
    assert t2["critical_pairs"] == [{"state": "q3", "prop": "block_red"}] and t2["n_crit_max"] == task.n_max
    assert t2["p_phi"] == pytest.approx(min(g.p_t, g.p_f) ** task.n_max)
    for row in j["guarantee"]["exact"]:   # 13 steps: N = 3 a step (q3), N_crit = 1 a step
        assert row["evaluations"] == 3 * row["horizon_steps"] and row["critical_evaluations"] == row["horizon_steps"]
        assert row["probability"] >= row["theorem2_critical_bound"] >= row["theorem2_bound"]
    md = rep.markdown()
    assert "| q2 | block_targeted | no | dropped" in md and "| q3 | block_red | yes | critical" in md
    assert "| all evaluations | every certain evaluation, N | N_max = 40 |" in md
    assert "| critical evaluations | certain evaluations at the 1 of 5 critical pairs (q3 block_red)" in md


def test_an_unverified_controller_has_no_critical_set(
        red_blocks: RB) -> None:
    task, c, v, _ = red_blocks
    from dataclasses import replace
    broken = replace(v, specs=[replace(v.specs[0], under_a1=replace(v.specs[0].under_a1, holds=False))] + v.specs[1:])
    with pytest.raises(CheckerError, match="only for a verified controller"):
        critical.find(task, c, broken)


def test_a_table_made_later_reads_the_recorded_mask(tmp_path: Path, red_blocks: RB) -> None:
    """deploy/leveltable.py re-renders gen/<task>/'s controller with a level's calibration: the
    mask comes from gen/<task>/verification.json, for that controller only."""
    import json
    task, c, v, res = red_blocks
    data = bound(task, c, v, None, res).to_json()
    (tmp_path / "verification.json").write_text(json.dumps(data))
    assert critical.recorded(tmp_path, c) == res.sets(len(c.states)) == [[], [], ["block_red"], []]
    (tmp_path / "verification.json").write_text(json.dumps({**data, "critical": None}))
    assert critical.recorded(tmp_path, c) is None
    (tmp_path / "verification.json").write_text(json.dumps({**data, "controller_sha256": "0" * 64}))
    with pytest.raises(CheckerError, match="not .* run make gen again"):
        critical.recorded(tmp_path, c)
    bad = json.loads(json.dumps(data))
    bad["critical"]["states"]["q1"]["critical"] = ["block_red"]
    (tmp_path / "verification.json").write_text(json.dumps(bad))
    with pytest.raises(CheckerError, match=r"critical prop 'block_red' of q1 is not in R\(q1\)"):
        critical.recorded(tmp_path, c)


def test_gen_records_the_critical_set_in_verification_json_report_md_and_the_table(tmp_path: Path) -> None:
    """The gen command end to end (parcel_sort: no calibration, so no Theorem 2, but the set)."""
    import json
    import shutil
    import subprocess
    import sys
    pkg = tmp_path / "parcel_sort"
    shutil.copytree(ROOT / "tasks" / "parcel_sort", pkg)
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "verifsa.synth", "gen", str(pkg), "--out", str(out)],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "critical evaluations: 2 of 5 (state, prop) pairs (q2 label_readable, q2 parcel_sealed)" in r.stdout
    j = json.loads((out / "verification.json").read_text())["critical"]
    assert j["proved"] and {q: d["critical"] for q, d in j["states"].items()} == {
        "q1": [], "q2": ["label_readable", "parcel_sealed"], "q3": []}
    assert "| q2 | parcel_scanned | no | dropped" in (out / "report.md").read_text()
    task, c = task_case("parcel_sort")
    assert critical.recorded(out, c) == [[], ["label_readable", "parcel_sealed"], [], []]   # q4 reads no prop
    rows = [ln for ln in (out / "vf_table.c").read_text().splitlines() if ln.startswith('    {"q')]
    masks = [re.findall(r"0x[0-9a-f]{8}u", ln)[:2] for ln in rows]
    bit = {x: 1 << i for i, x in enumerate(c.props)}
    assert masks[1] == [f"0x{sum(bit[x] for x in c.relevant(1)):08x}u",
                        f"0x{bit['label_readable'] | bit['parcel_sealed']:08x}u"]


def test_a_pair_that_only_keeps_runs_out_of_a_waiting_dead_end_is_critical() -> None:
    """The jammed door (tests/data/critical/model.jam.yaml): no safety spec needs door_open, but a
    wrong T at a closed door jams it, and the closer then waits where the model cannot. The
    waiting-dead-end check runs under the same weakened A1 as the specs, so the pair stays
    critical, for WAITS. (It used to run under A1 at every pair and dropped the pair.)"""
    system = load_model(DATA / "model.jam.yaml", list(DOOR_PROPS), list(DOOR_ACTIONS))
    res = critical.search(system, door(), [("no_crush", NO_CRUSH)], [])
    assert [(v.prop, v.critical, v.why) for v in res.pairs] == [("door_open", True, critical.WAITS),
                                                               ("person_near", True, "no_crush")]
    assert res.proved

"""Model files: both forms compile to the same checker input meaning, and bad files are
rejected with file:line and the line quoted."""

from __future__ import annotations

from pathlib import Path

import pytest

from verifsa.core.errors import ModelError
from verifsa.core.task import load_task
from verifsa.synth.verify.check import check_spec
from verifsa.synth.verify.examples import ARM_ACTIONS, ARM_PROPS, CROSS_ACTIONS, CROSS_PROPS, cross_road, red_blocks
from verifsa.synth.verify.model import System, load_model

from conftest import ROOT

CROSS_FACTORED = """\
format: verifsa.model/1
kind: factored
vars: [at_pedestrian_crossing, traffic_light_is_green, at_other_side]
actions:
  noop: {free: [traffic_light_is_green]}         # the light changes while nothing else happens
  approach_pedestrian_crossing: {pre: "!at_pedestrian_crossing", set: [at_pedestrian_crossing]}
  cross_road: {pre: "!at_other_side", set: [at_other_side]}
"""

ARM_FACTORED = """\
format: verifsa.model/1
kind: factored
vars: [block_targeted, block_red, block_yellow]
invariants: ["!(block_red & block_yellow)", "block_targeted | block_red | block_yellow"]
actions:
  classify_color:
    - {pre: "block_targeted & !block_red & !block_yellow", free: [block_red, block_yellow], post: "block_red | block_yellow"}
    - {pre: "block_red | block_yellow"}
  place_block:
    - {pre: "block_targeted & (block_red | block_yellow)", clear: [block_targeted]}
    - {pre: "!block_targeted | !block_red & !block_yellow"}
  leave_block:
    - {pre: "block_targeted & (block_red | block_yellow)", clear: [block_targeted]}
    - {pre: "!block_targeted | !block_red & !block_yellow"}
  target_one_block:
    - {pre: "!block_targeted", set: [block_targeted], clear: [block_red, block_yellow]}
    - {pre: block_targeted}
"""


def relation(m: System, actions: tuple[str, ...]) -> tuple[set[tuple[bool, ...]], set[tuple[tuple[bool, ...], str, tuple[bool, ...]]]]:
    """(initial labels, transitions between labels): the meaning of a model up to state names."""
    def lab(s: tuple[int, ...]) -> tuple[bool, ...]:
        return tuple(m.label(s)[p] for p in m.props)
    init = {lab(s) for s in m.initial_states()}
    seen, todo, trans = set(), list(m.initial_states()), set()
    while todo:
        s = todo.pop()
        if s in seen:
            continue
        seen.add(s)
        for a in actions:
            for t in m.successors(s, a):
                trans.add((lab(s), a, lab(t)))
                todo.append(t)
    return init, trans


def write(tmp_path: Path, text: str, name: str = "model.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_cross_road_explicit_equals_factored(tmp_path: Path) -> None:
    e = load_model(ROOT / "tasks/cross_road/model.yaml", CROSS_PROPS, CROSS_ACTIONS)
    f = load_model(write(tmp_path, CROSS_FACTORED), CROSS_PROPS, CROSS_ACTIONS)
    assert e.kind == "explicit" and f.kind == "factored"
    assert relation(e, CROSS_ACTIONS) == relation(f, CROSS_ACTIONS)
    assert len(relation(e, CROSS_ACTIONS)[1]) == 24          # the figure's 24 edges


def test_red_blocks_explicit_equals_factored(tmp_path: Path) -> None:
    e = load_model(ROOT / "tasks/red_blocks/model.yaml", ARM_PROPS, ARM_ACTIONS)
    f = load_model(write(tmp_path, ARM_FACTORED), ARM_PROPS, ARM_ACTIONS)
    assert relation(e, ARM_ACTIONS) == relation(f, ARM_ACTIONS)
    assert len(relation(e, ARM_ACTIONS)[0]) == 5


@pytest.mark.parametrize("which", ["cross", "arm"])
def test_both_forms_give_the_same_verdicts(tmp_path: Path, which: str) -> None:
    task = load_task(ROOT / ("tasks/cross_road" if which == "cross" else "tasks/red_blocks"))
    c = cross_road() if which == "cross" else red_blocks()
    e = load_model(task.model, task.prop_names, list(c.actions))
    f = load_model(write(tmp_path, CROSS_FACTORED if which == "cross" else ARM_FACTORED), task.prop_names, list(c.actions))
    for s in task.specs:
        r1 = check_spec(e, c, s.name, s.ltl, s.assume_a1, list(task.assumptions))
        r2 = check_spec(f, c, s.name, s.ltl, s.assume_a1, list(task.assumptions))
        assert (r1.under_a1.holds, r1.without_a1.holds) == (r2.under_a1.holds, r2.without_a1.holds), s.name
        for a, b in ((r1.under_a1, r2.under_a1), (r1.without_a1, r2.without_a1)):
            if a.counterexample and not a.counterexample.lasso:
                assert b.counterexample is not None
                assert len(a.counterexample.steps) == len(b.counterexample.steps)


def test_parcel_sort_model_fits_its_task() -> None:
    t = load_task(ROOT / "tasks/parcel_sort")
    m = load_model(t.model, t.prop_names, t.action_names)
    assert m.kind == "factored" and set(m.props) == set(t.prop_names)
    init = list(m.initial_states())
    assert len(init) == 8 and all(not m.label(s)["parcel_scanned"] for s in init)
    empty = next(s for s in init if not any(m.label(s).values()))
    assert m.successors(empty, "scan_parcel") == []            # nothing to scan: impossible
    assert len(m.successors(empty, "noop")) == 8                # any parcel may arrive


def test_unlabelled_props_are_free(tmp_path: Path) -> None:
    m = load_model(ROOT / "tasks/red_blocks/model.yaml", ARM_PROPS, ARM_ACTIONS)
    assert "block_on_table" not in m.props


BAD = [
    ("format: verifsa.model/2\nkind: explicit\n", 1, "format must be"),
    ("format: verifsa.model/1\nkind: symbolic\n", 2, "kind must be explicit or factored"),
    ("format: verifsa.model/1\nkind: explicit\nprops: [at_pedestrian_crossing, wet]\nstates: {a: x}\n", 3, "'wet' is not a prop"),
    ("format: verifsa.model/1\nkind: explicit\nprops: [at_pedestrian_crossing]\nstates:\n  a: at_pedestrian_crossing\n"
     "  b: at_pedestrian_crossing | !at_pedestrian_crossing\ntransitions: []\n", 6, "must fix every prop"),
    ("format: verifsa.model/1\nkind: explicit\nprops: [at_pedestrian_crossing]\nstates:\n  a: at_pedestrian_crossing\n"
     "transitions:\n  - {from: a, to: z, on: noop}\n", 7, "to state 'z' is not a state"),
    ("format: verifsa.model/1\nkind: explicit\nprops: [at_pedestrian_crossing]\nstates:\n  a: at_pedestrian_crossing\n"
     "transitions:\n  - {from: a, to: a, on: jump}\n", 7, "unknown proposition 'jump'"),
    ("format: verifsa.model/1\nkind: explicit\nprops: [at_pedestrian_crossing]\nstates:\n  a: at_pedestrian_crossing\n"
     "transitions:\n  - {from: a, to: a, on: noop & cross_road}\n", 7, "holds for no action"),
    ("format: verifsa.model/1\nkind: factored\nvars: [at_other_side]\nactions:\n  fly: {set: [at_other_side]}\n", 5, "'fly' is not an action"),
    ("format: verifsa.model/1\nkind: factored\nvars: [at_other_side]\nactions:\n  noop: {pre: \"at_other_side &\"}\n", 5, "formula ends early"),
    ("format: verifsa.model/1\nkind: factored\nvars: [at_other_side]\nactions:\n  noop: {set: [at_other_side], clear: [at_other_side]}\n", 5, "both sets/clears"),
    ("format: verifsa.model/1\nkind: factored\nvars: [at_other_side]\ninvariants: [\"at_other_side | \"]\n", 4, "invariant"),
    ("format: verifsa.model/1\nkind: explicit\nprops: [at_other_side\n", None, "not valid YAML"),
]


@pytest.mark.parametrize("text,line,why", BAD)
def test_bad_model_files_quote_the_line(tmp_path: Path, text: str, line: int | None, why: str) -> None:
    p = write(tmp_path, text)
    with pytest.raises(ModelError) as e:
        load_model(p, CROSS_PROPS, CROSS_ACTIONS)
    msg = str(e.value)
    assert why in msg, msg
    if line is not None:
        assert f"{p}:{line}:" in msg, msg
        assert text.splitlines()[line - 1].strip() in msg, msg


def test_parcel_sort_verifies_against_its_model() -> None:
    from verifsa.synth.verify import verify_task
    from verifsa.synth.verify.examples import parcel_sort
    v = verify_task(load_task(ROOT / "tasks/parcel_sort"), parcel_sort())
    assert v.ok and all(s.under_a1.holds and not s.without_a1.holds for s in v.specs)
    assert v.dead_ends["A1"].holds            # under A1 it never scans, pushes or rejects nothing
    assert not v.dead_ends["noA1"].holds      # misperceived, it scans an empty scanner
    from verifsa.synth.report import bound
    assert "no calibration file" in bound(load_task(ROOT / "tasks/parcel_sort"), parcel_sort(), v, None).text()


# --- waiting dead ends (issue 25, item 7) ----------------------------------------------------

CUP = ROOT / "tests/data/cup"


def _cup_without_noop(tmp_path: Path) -> Path:
    import shutil
    pkg = tmp_path / "cup"
    shutil.copytree(CUP, pkg)
    shutil.copy(CUP / "model.no_noop.yaml", pkg / "model.yaml")
    return pkg


def test_a_reachable_wait_where_the_model_cannot_stay_fails_with_its_path(tmp_path: Path) -> None:
    """The controller waits (noop) in s11, which has no noop transition: the executor neither acts
    nor faults there, and no proof covers what follows. Every spec holds, yet it is not ok."""
    from verifsa.synth.pipeline import synthesize
    from verifsa.synth.verify import verify_task
    task = load_task(_cup_without_noop(tmp_path))
    v = verify_task(task, synthesize(task))
    assert all(s.holds for s in v.counted)           # the specs alone would pass
    assert not v.ok and [r.mode for r in v.waiting()] == ["A1"]
    cex = v.waits["A1"].counterexample
    assert cex is not None and cex.dead_end
    assert [(s.model_state, s.action) for s in cex.steps] == [("s00", "noop"), ("s10", "noop"),
                                                             ("s10", "pour_water"), ("s11", "noop")]
    assert "no noop transition from s11" in cex.steps[-1].note
    assert v.wait_modes == ("A1",)    # without A1 it counts only with an assume_a1: false spec
    assert not v.waits["noA1"].holds and v.to_json()["waiting_dead_ends"]["counted"] == ["under_A1"]


def test_gen_fails_on_a_waiting_dead_end_and_writes_no_table(tmp_path: Path) -> None:
    import subprocess
    import sys
    pkg = _cup_without_noop(tmp_path)
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "verifsa.synth", "gen", str(pkg), "--out", str(out)], cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "waiting dead ends (noop where the model cannot stay): under A1 REACHABLE (fails)" in r.stdout
    assert "path to the waiting dead end under A1:" in r.stdout and "no noop transition from s11" in r.stdout
    assert not (out / "vf_table.c").exists() and not (out / "vf_table.h").exists()
    report = (tmp_path / "out.failed" / "report.md").read_text()   # the failed run, beside out/ (issue 25, item 6)
    assert report.startswith("# cup: generation FAILED")
    assert "the controller can wait (noop) under A1 in s11, where the model has no noop transition" in report
    assert "### Counterexample: waiting dead end under A1 (4 steps)" in report


def test_the_cup_with_its_noop_transition_passes(tmp_path: Path) -> None:
    """The same explicit model with s11's noop self-loop has no waiting dead end: the failure
    above is the missing transition, not the check."""
    from verifsa.synth.pipeline import synthesize
    from verifsa.synth.verify import verify_task
    pkg = _cup_without_noop(tmp_path)
    m = pkg / "model.yaml"
    m.write_text(m.read_text() + "  - {from: s11, to: s11, on: noop}\n")
    task = load_task(pkg)
    v = verify_task(task, synthesize(task))
    assert v.ok and v.waits["A1"].holds and v.waits["noA1"].holds

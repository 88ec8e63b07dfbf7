"""Generated-code unit tests: the compiled C step (the real generated table and the real
vf_step, built with AddressSanitizer and UndefinedBehaviorSanitizer) against the Python
reference synth.semantics.step, on every state x every valuation of its relevant props in
{T, F, U}, for every task package and for the paper's controllers built by hand.

The props outside R(q) are cycled through F, T, U, so that a C step that looked at them
(e.g. went UNC on an irrelevant U) would differ.
"""

from __future__ import annotations

import itertools
import random
from pathlib import Path

import pytest

from verifsa.synth.fsa import Controller
from verifsa.synth.semantics import Tri, step
from runtime_support import (SYNTH_TIMEOUTS, Check, build_check, paper_cross_road, paper_red_blocks, synthetic,
                                  task_case, task_dirs, timeouts_of, write)

PAPER_TIMEOUTS = {"approach_pedestrian_crossing": 20000, "cross_road": 30000, "target_one_block": 20000,
                  "classify_color": 20000, "place_block": 30000, "leave_block": 20000}


def cases(c: Controller, limit: int | None = None, seed: int = 1) -> list[tuple[int, tuple[int, ...]]]:
    """(state, values) for every state x every {F,T,U} valuation of R(q); others cycled."""
    out: list[tuple[int, tuple[int, ...]]] = []
    rng = random.Random(seed)
    for s in c.states:
        rel = [c.props.index(p) for p in c.relevant(s.id)]
        combos = list(itertools.product((0, 1, 2), repeat=len(rel)))
        if limit is not None and len(combos) > limit:
            combos = rng.sample(combos, limit)
        for k, combo in enumerate(combos):
            vals = [(k + i) % 3 for i in range(len(c.props))]
            for i, v in zip(rel, combo):
                vals[i] = v
            out.append((s.id, tuple(vals)))
    return out


def compare(c: Controller, exe: Path, limit: int | None = None) -> int:
    ids = dict(zip(c.actions, c.action_ids))
    cs = cases(c, limit)
    answers = Check(exe).batch([f"S {q} " + " ".join(map(str, v)) for q, v in cs])
    for (q, v), got in zip(cs, answers):
        want = step(c, q, {p: Tri(x) for p, x in zip(c.props, v)})
        expect = ["s", str(want.state_to), str(want.edge), str(ids[want.action]), str(int(want.kind))]
        assert got == expect, f"state {c.states[q].name}, values {v}: C {got}, Python {expect}"
    return len(cs)


@pytest.mark.parametrize("name", [d.name for d in task_dirs()])
def test_task_package_step_equals_reference(tmp_path: Path, name: str) -> None:
    task, c = task_case(name)   # every task package synthesizes: a failure here is a regression
    d = write(c, tmp_path, task=task)
    n = compare(c, build_check(d))
    assert n == sum(3 ** len(c.relevant(s.id)) for s in c.states)


@pytest.mark.parametrize("make", [paper_cross_road, paper_red_blocks])
def test_paper_controller_step_equals_reference(tmp_path: Path, make: object) -> None:
    c = make()  # type: ignore[operator]
    d = write(c, tmp_path, timeouts=PAPER_TIMEOUTS)
    compare(c, build_check(d))


def test_synthetic_100_states_14_props(tmp_path: Path) -> None:
    c = synthetic()
    d = write(c, tmp_path, timeouts=SYNTH_TIMEOUTS)
    n = compare(c, build_check(d), limit=200)
    assert n >= 100


def test_uncertainty_outside_r_q_is_ignored(tmp_path: Path) -> None:
    # q4 of cross_road has R(q) = {} (guard true): it steps even when everything is U
    c = paper_cross_road()
    chk = Check(build_check(write(c, tmp_path, timeouts=PAPER_TIMEOUTS)))
    assert chk.ask("S 3 2 2 2") == ["s", "3", "0", "0", "0"]
    # q1 looks only at at_pedestrian_crossing
    assert chk.ask("S 0 0 2 2") == ["s", "1", "0", "1", "0"]
    assert chk.ask("S 0 2 0 0") == ["s", "0", "-1", "0", "1"]
    chk.close()


def test_priority_is_table_order(tmp_path: Path) -> None:
    from dataclasses import replace
    c = paper_red_blocks()
    # make place_block and leave_block both enabled (red and yellow): the first edge wins
    chk = Check(build_check(write(c, tmp_path / "a", timeouts=PAPER_TIMEOUTS)))
    assert chk.ask("S 2 0 1 1 1") == ["s", "3", "0", "3", "0"]
    chk.close()
    e = list(c.edges)
    e[4], e[5] = e[5], e[4]
    c2 = replace(c, edges=tuple(e))
    chk = Check(build_check(write(c2, tmp_path / "b", timeouts=PAPER_TIMEOUTS)))
    assert chk.ask("S 2 0 1 1 1") == ["s", "3", "0", "4", "0"]
    chk.close()


def test_blocked_when_no_guard_holds(tmp_path: Path) -> None:
    from dataclasses import replace
    c = paper_cross_road()
    c2 = replace(c, edges=tuple(e for e in c.edges if not (e.src == 1 and e.guard == "!traffic_light_is_green")))
    chk = Check(build_check(write(c2, tmp_path, timeouts=PAPER_TIMEOUTS)))
    assert chk.ask("S 1 0 0 0") == ["s", "1", "-1", "0", "2"]
    chk.close()
    compare(c2, build_check(write(c2, tmp_path / "x", timeouts=PAPER_TIMEOUTS)))


def test_a_clock_offset_outside_the_proved_clocks_is_refused(tmp_path: Path) -> None:
    """issue 25 item 6: Frama-C's proof of the core covers clocks in [0, 2^62] us
    (runtime/target/eva_driver.c, VF_CLOCK_MAX_US); --clock-offset-us used to accept an offset
    that makes the executor's clock negative. A replay's offset (the log's age) that keeps it
    positive still runs. memq:// keeps LCM inside the process."""
    import subprocess
    import time
    from runtime_support import build_exec, run_cmd
    task, c = task_case("cross_road")
    exe = build_exec(write(c, tmp_path, task=task))   # for VF_TARGET, run under its qemu (run_cmd)
    now_us = int(time.time() * 1e6)
    for off in (-(now_us + 3_600_000_000), -4_000_000_000_000_000):
        r = subprocess.run(run_cmd(exe, "--clock-offset-us", str(off), "--lcm-url", "memq://", "--duration-s", "0.2"),
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and "--clock-offset-us" in r.stderr and "[0, 2^62] us" in r.stderr, (off, r.stderr)
    r = subprocess.run(run_cmd(exe, "--clock-offset-us", str(-3_600_000_000), "--lcm-url", "memq://", "--duration-s",
                               "0.2"), capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr


# --- issue 25, item 16: translation validation, part of `make gen` (synth/verify/translation.py) --

WRONG_CUBE = ("    {0x00000002u, 0x00000002u},  // [2] q2 e0 cube 0: block_targeted",
              "    {0x00000002u, 0x00000000u},  // [2] q2 e0 cube 0: block_targeted")


@pytest.mark.parametrize("name", [d.name for d in task_dirs()])
def test_translation_validation_of_every_task_package(tmp_path: Path, name: str) -> None:
    from verifsa.synth.verify import translation
    task, c = task_case(name)
    res = translation.validate(c, write(c, tmp_path, task=task))
    assert res.verdict == "validated" and res.differ == 0, res
    assert res.cases == sum(3 ** len(c.relevant(s.id)) for s in c.states) == translation.count(c)
    assert res.summary() == f"translation validated: {res.cases} cases, 0 differ"


def test_a_wrong_cube_fails_translation_validation(tmp_path: Path) -> None:
    """A table that vf_checkTable accepts but whose guard differs from the IR's (one cube's
    value bit cleared: q2's `block_targeted` edge now taken on !block_targeted)."""
    from verifsa.synth.verify import translation
    task, c = task_case("red_blocks")
    d = write(c, tmp_path, task=task)
    src = (d / "vf_table.c").read_text()
    assert WRONG_CUBE[0] in src
    (d / "vf_table.c").write_text(src.replace(*WRONG_CUBE))
    res = translation.validate(c, d)
    assert res.verdict == "differ" and not res.ok and res.differ > 0, res
    assert res.first.startswith("state q2 with ") and "block_targeted=F" in res.first, res.first
    assert "NOT validated" in res.summary() and f"{res.differ} differ" in res.summary()


def test_translation_validation_fails_closed_above_its_cap(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    from verifsa.synth.verify import translation
    task, c = task_case("red_blocks")
    monkeypatch.setattr(translation, "MAX_CASES", translation.count(c) - 1)
    res = translation.validate(c, write(c, tmp_path, task=task))
    assert res.verdict == "too large" and not res.ok and "fails closed" in res.summary()


def test_gen_fails_closed_on_a_table_that_differs_from_the_ir(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """`verifsa gen` (make gen) validates the table it wrote: a generator that emitted a wrong cube
    used to have its table installed as VERIFIED; now gen exits 1, gen/<task>/ is not made, and
    the failed run's verification.json and report.md say where C and the IR differ."""
    import json
    from verifsa.synth import cli, codegen
    real = codegen.render

    def corrupt(*a: object, **k: object) -> dict[str, str]:
        files = real(*a, **k)  # type: ignore[arg-type]
        assert WRONG_CUBE[0] in files[codegen.SOURCE]
        return {**files, codegen.SOURCE: files[codegen.SOURCE].replace(*WRONG_CUBE)}

    monkeypatch.setattr(codegen, "render", corrupt)
    out = tmp_path / "red_blocks"
    assert cli.main(["gen", str(Path(__file__).resolve().parents[1] / "tasks" / "red_blocks"), "--out", str(out)]) == 1
    assert not out.exists()
    failed = tmp_path / "red_blocks.failed"
    v = json.loads((failed / "verification.json").read_text())
    assert v["ok"] is False and v["translation"]["verdict"] == "differ" and v["translation"]["differ"] > 0
    assert "translation NOT validated" in v["error"]
    report = (failed / "report.md").read_text()
    assert report.startswith("# red_blocks: generation FAILED") and "translation NOT validated" in report
    assert "**What failed:** the translation validation (C table vs the verified IR)." in report
    monkeypatch.setattr(codegen, "render", real)
    assert cli.main(["gen", str(Path(__file__).resolve().parents[1] / "tasks" / "red_blocks"), "--out", str(out)]) == 0
    v = json.loads((out / "verification.json").read_text())
    assert v["ok"] is True and v["translation"]["verdict"] == "validated" and v["translation"]["differ"] == 0
    task, c = task_case("red_blocks")     # and the inputs the table records (issue 25, item 5)
    assert v["inputs"] == {f: h for f, h in codegen.recorded_inputs((out / "vf_table.h").read_text())[0]}
    assert v["inputs"]["model.yaml"] == codegen.file_sha256(task.model)
    assert v["generator_sha256"] == codegen.generator_sha256()
    assert f"translation validated: {v['translation']['cases']} cases, 0 differ" in (out / "report.md").read_text()

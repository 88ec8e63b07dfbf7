"""The drift monitor (issue 24 item 2; docs/runtime.md "Drift monitor"): the C monitor inside the
executor (runtime/vf_drift.c, driven through vf-check) against its Python reference (core/drift.py)
on streams perception really published and on seeded ones; its false-alarm rate and power on
seeded nominal and shifted streams (many trials, bounds asserted with margin); an effect
contradiction after DONE counted and named; the parameters the table carries; DRIFT over LCM with
no allocation after start."""

from __future__ import annotations

import dataclasses
import math
import re
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pytest

from verifsa.core import drift as D
from verifsa.core.calibration import load_calibration
from verifsa.core.stats import clopper_pearson_upper
from verifsa.synth import codegen
from runtime_support import Check, build_check, build_exec, task_case, write

ROOT = Path(__file__).resolve().parents[1]
U = 2
STALE_MS = 10_000_000


@pytest.fixture(scope="module")
def red() -> tuple[Any, Any, D.DriftParams]:
    task, c = task_case("red_blocks")
    cal = codegen.task_calibration(task)
    p = codegen.drift_params(task, c, cal)
    assert p is not None
    return task, c, p


def table(tmp: Path, red: tuple[Any, Any, D.DriftParams], on_drift: str) -> Path:
    """red_blocks' table with the task's calibration and its monitor, on_drift as given."""
    task, c, p = red
    cal = codegen.task_calibration(task)
    files = codegen.render(c, timeouts={a.name: a.timeout_ms for a in task.actions}, verified=True,
                           calibration=cal, thresholds=(task.perception.t, task.perception.f),
                           budget=2**31 - 1, drift=dataclasses.replace(p, on_drift=on_drift))
    tmp.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (tmp / name).write_text(text, encoding="utf-8")
    return tmp


def test_parameters_come_from_the_calibration_and_the_model(red: tuple[Any, Any, D.DriftParams]) -> None:
    task, c, p = red
    cal = load_calibration(task.perception.calibration)
    for i, name in enumerate(c.props):
        k = cal.per_prop[name]
        r0 = clopper_pearson_upper(k.n_uncertain, k.n_samples, cal.confidence)
        assert p.props[i].u_r0 == r0
        r1 = D.alternative(r0)
        assert (p.props[i].u_hit, p.props[i].u_miss) == (math.log(r1 / r0), math.log((1 - r1) / (1 - r0)))
    # the model's effects (tasks/red_blocks/model.yaml): after target_one_block a block is targeted,
    # after place_block or leave_block none; classify_color changes no labelled prop for sure
    bit = 1 << c.props.index("block_targeted")
    eff = dict(zip(c.actions, p.effects))
    assert eff == {"noop": (0, 0), "target_one_block": (bit, bit), "classify_color": (0, 0),
                   "place_block": (bit, 0), "leave_block": (bit, 0)}
    assert p.signals == 5 and p.h == math.log(5 * task.drift_horizon / task.drift_alpha)
    src = codegen.render(c, timeouts={a.name: a.timeout_ms for a in task.actions}, verified=True,
                         calibration=codegen.task_calibration(task), drift=p)["vf_table.c"]
    assert "// [3] place_block: block_targeted=F" in src and f"    .drift_h = {p.h!r}," in src


def _drive(chk: Check, stream: Sequence[Sequence[int]]) -> tuple[list[list[str]], list[str]]:
    """Feed stream to vf-check: one props message each, every command answered DONE at once; the
    answers and the monitor's state ('M') at the end."""
    lines = ["I 1000000 1000 %d 0 0 -1 0" % STALE_MS]
    answers = [chk.ask(lines[0])]
    assert answers[0] == ["i", "0"]
    clock = 2_000_000
    schema = int(chk.ask("H")[4], 16)
    for seq, v in enumerate(stream, 1):
        clock += 1000
        scores = " ".join("0.5" if x == U else ("0.9" if x else "0.1") for x in v)
        a = chk.ask(f"P {clock} {clock} {seq} {clock} {schema} {len(v)} {' '.join(map(str, v))} {scores}")
        answers.append(a)
        if a[10] == "1":   # a command: DONE for it, stamped now
            clock += 1000
            answers.append(chk.ask(f"A {clock} {clock} 0 {a[11]} {clock} 2 0"))
    return answers, chk.ask("M")


def _reference(p: D.DriftParams, stream: Sequence[Sequence[int]], answers: list[list[str]],
               wire_ids: Sequence[int]) -> D.Monitor:
    """The Python monitor fed what the executor decided on: every props message it decided on or
    refused for drift (p rc 0 or 3), the first after a DONE as that action's effect check."""
    m = D.Monitor(p)
    pending = 0
    last_cmd_action = 0
    k = 0
    for a in answers[1:]:
        if a[0] == "p":
            v = stream[k]
            k += 1
            if a[1] in ("0", "3"):
                if a[9] == "0":
                    m.observe(v)
                    if pending:
                        m.effect(pending, v)
                pending = 0
            if a[10] == "1":
                last_cmd_action = list(wire_ids).index(int(a[12]))
        elif a[0] == "a" and a[1] == "1":
            pending = last_cmd_action
    return m


def _same(m: D.Monitor, got: list[str], n: int) -> None:
    assert got[0] == "m"
    head = [int(got[1]), int(got[2]), int(got[3]), float(got[4]), int(got[5]), int(got[6]), int(got[7]),
            int(got[8]), int(got[9]), int(got[10])]
    assert head == [int(m.fired), m.signal, m.prop, m.stat, m.at_obs, m.n_obs, m.effect_checks, m.contradictions,
                    m.last_action, m.last_prop]
    rest = got[13:]
    assert [float(x) for x in rest[:n]] == m.s_unc      # exactly: the same doubles, the same order
    assert [float(x) for x in rest[n:2 * n]] == m.s_eff
    assert [int(x) for x in rest[2 * n:]] == m.contra


def _perception_stream(n: int, seed: int) -> list[list[int]]:
    """What perception (the real color backend and Algorithm 1 with red_blocks' calibrated
    thresholds) publishes for n captures of synthetic frames, glare and occlusion drawn per capture."""
    from verifsa.core.task import load_task
    from verifsa.perception import synthetic as S
    from verifsa.perception.backend import make_backend
    from verifsa.perception.frames import image_t_bytes
    from verifsa.perception.perceiver import Perceiver
    from verifsa.perception.scenes import RED_BLOCKS
    task = load_task(ROOT / "tasks" / "red_blocks")
    cal = load_calibration(task.perception.calibration)
    per = Perceiver(task.prop_names, make_backend("color", RED_BLOCKS, task.prop_names, None), cal.t, cal.f,
                    stale_s=1e9, max_skew_us=1 << 62)
    rng = np.random.default_rng(seed)
    out: list[list[int]] = []
    for k in range(1, n + 1):
        glare, occl = float(rng.uniform(0, 0.6)), float(rng.uniform(0, 0.6))
        over = S.overhead(rng, int(rng.integers(0, 3)), int(rng.integers(0, 2)), occlude=occl, glare=glare)
        wrist = S.wrist(rng, [None, "red", "yellow"][int(rng.integers(0, 3))], occlude=occl, glare=glare)
        per.on_image("VF_CAM_OVERHEAD", image_t_bytes(over.frames["overhead"], 1_000_000 + k * 1000, k), 0.0)
        got = per.on_image("VF_CAM_WRIST", image_t_bytes(wrist.frames["wrist"], 1_000_000 + k * 1000, k), 0.0)
        assert got is not None
        out.append(list(got.values))
    return out


@pytest.mark.parametrize("kind", ["perception", "nominal", "shifted"])
def test_c_monitor_equals_the_python_reference(tmp_path: Path, red: tuple[Any, Any, D.DriftParams], kind: str) -> None:
    task, c, p = red
    exe = build_check(table(tmp_path / "t", red, "warn"))   # warn: the whole stream is decided on
    rng = np.random.default_rng({"perception": 1, "nominal": 2, "shifted": 3}[kind])
    if kind == "perception":
        stream = _perception_stream(300, 7)
    else:
        rate = [x.u_r0 * (0.5 if kind == "nominal" else 4.0) for x in p.props]
        stream = [[U if rng.random() < r else int(rng.integers(0, 2)) for r in rate] for _ in range(800)]
    chk = Check(exe)
    answers, got = _drive(chk, stream)
    chk.close()
    m = _reference(p, stream, answers, c.action_ids)
    _same(m, got, len(c.props))
    assert m.n_obs > 0
    if kind == "shifted":
        assert m.fired and m.signal == D.UNC
    if kind == "perception":
        assert m.effect_checks > 0        # the stream made the controller act and look again


def test_an_effect_contradiction_after_done_is_counted_and_named(tmp_path: Path,
                                                                 red: tuple[Any, Any, D.DriftParams]) -> None:
    """target_one_block's effect is block_targeted T; the fresh look after its DONE says F (certain)."""
    task, c, p = red
    chk = Check(build_check(table(tmp_path / "t", red, "halt")))
    answers, got = _drive(chk, [[1, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]])
    chk.close()
    assert answers[1][0] == "p" and answers[1][10] == "1"           # q1 -> q2, target_one_block commanded
    assert answers[2][:2] == ["a", "1"]                              # its DONE finished it
    fired, sig, prop = int(got[1]), int(got[2]), int(got[3])
    checks, contra, last_action, last_prop = int(got[7]), int(got[8]), int(got[9]), int(got[10])
    assert (checks, contra) == (1, 1)                                # one check, one contradiction
    assert (c.actions[last_action], c.props[last_prop]) == ("target_one_block", "block_targeted")
    assert not fired and (sig, prop) == (0, -1)                      # one contradiction is evidence, not yet drift
    # the same look agreeing with the effect is checked and not counted
    chk = Check(build_check(table(tmp_path / "t2", red, "halt")))
    _, got = _drive(chk, [[1, 0, 0, 0], [1, 1, 0, 0]])
    chk.close()
    assert (int(got[7]), int(got[8]), int(got[9]), int(got[10])) == (1, 0, -1, -1)


def _trial_stream(p: D.DriftParams, rng: np.random.Generator, n: int, factor: float,
                  effect_factor: float) -> tuple[int, int]:
    """One run of n observations and n effect checks (of every prop with an effect) at factor times
    each in-control rate; (first message the monitor fired at, or 0; its signal)."""
    m = D.Monitor(p)
    u_rate = np.array([x.u_r0 * factor for x in p.props])
    e_rate = np.array([x.e_r0 * effect_factor for x in p.props])
    care = 0
    for cm, _ in p.effects:
        care |= cm
    eff_action = next(i for i, (cm, _) in enumerate(p.effects) if cm)
    want = p.effects[eff_action][1]
    for k in range(1, n + 1):
        unc = rng.random(len(p.props)) < u_rate
        if m.observe([U if u else 1 for u in unc]):
            return k, m.signal
        wrong = rng.random(len(p.props)) < e_rate
        look = [(1 - (want >> i & 1)) if w else (want >> i & 1) for i, w in enumerate(wrong)]
        if m.effect(eff_action, look):
            return k, m.signal
    return 0, 0


def test_false_alarms_within_the_stated_rate_and_detection_of_a_shift(red: tuple[Any, Any, D.DriftParams]) -> None:
    """Seeded, many trials. Nominal: every signal at exactly its in-control rate r0 (the worst the
    null allows) for the horizon of 1000 observations each: the stated bound is alpha = 0.01 for
    any alarm. Shifted: uncertain rates 4 r0 (about 0.23 for the wrist props), or contradictions at
    25x r0 (about 0.3): every trial must fire, within the messages a CUSUM of that drift needs."""
    task, c, p = red
    rng = np.random.default_rng(24)
    trials = 400
    fa = sum(_trial_stream(p, rng, p.horizon, 1.0, 1.0)[0] > 0 for _ in range(trials))
    # bound alpha: 4 alarms expected at most; 12 is > 4 sd above (binomial 400, 0.01: sd 2):
    # a monitor whose false-alarm rate were 3 alpha would fail this about half the time
    assert fa <= 12, f"{fa} false alarms in {trials} nominal runs of {p.horizon} observations"
    # shifted uncertain rate: E[increment] per message >= 0.15 for every prop, so h / 0.15 ~ 90
    # messages on average; 300 leaves a wide margin for the spread
    hits = [_trial_stream(p, rng, 300, 4.0, 1.0) for _ in range(200)]
    assert all(k > 0 for k, _ in hits), "a 4x uncertain rate went unseen for 300 messages"
    assert all(s == D.UNC for _, s in hits)
    med = sorted(k for k, _ in hits)[len(hits) // 2]
    assert 5 <= med <= 120, med
    # contradictions after actions at 25x the calibrated error rate (~0.29 for block_targeted)
    hits = [_trial_stream(p, rng, 300, 0.0, 25.0) for _ in range(200)]
    assert all(k > 0 and s == D.EFFECT for k, s in hits)
    med = sorted(k for k, _ in hits)[len(hits) // 2]
    assert med <= 60, med


def test_drift_over_lcm_halts_and_says_why_without_allocating(tmp_path: Path,
                                                             red: tuple[Any, Any, D.DriftParams]) -> None:
    """vf-exec (the allocation-counting build) with red_blocks' monitor, over udpm: props whose wrist
    props are all U (block_on_table F: q1's noop loop decides on each) until the uncertain-rate
    CUSUM of block_red reaches h; then mode DRIFT, the reason in the status, nothing acted on."""
    from netns import require_root
    from test_runtime_lcm import executor, take
    from vf import action_t, exec_status_t
    require_root()
    task, c, p = red
    exe = build_exec(table(tmp_path / "t", red, "halt"), count=True)
    # the message the monitor fires on, and for which prop: the reference's answer
    ref = D.Monitor(p)
    n = 1
    while not ref.observe([0, U, U, U]):
        n += 1
    first = ref.prop
    need = {first: n}
    with executor(exe, "-v", stale_ms="600000") as run:
        peer = run.peer
        peer.last_status()
        for seq in range(1, need[first]):
            peer.props(seq, [0, U, U, U], props=tuple(c.props))
            a = take(peer.actions)
            assert (a.props_seq, a.kind, a.action) == (seq, action_t.TAKE, 0)
        seq = need[first]
        peer.props(seq, [0, U, U, U], props=tuple(c.props))
        st = peer.last_status(where=lambda s: s.mode == exec_status_t.DRIFT)
        assert (st.drift, st.drift_signal, st.drift_prop) == (1, D.UNC, first)
        assert st.drift_h == p.h and st.drift_stat >= p.h and st.drift_at == need[first] - 1
        why = bytes(st.fault).rstrip(b"\0").decode()
        assert why.startswith(f"drift: uncertain rate of {c.props[first]} (CUSUM"), why
        for k in range(1, 4):   # nothing acts any more, whatever comes
            peer.props(seq + k, [1, 0, 0, 0], props=tuple(c.props))
        st = peer.last_status(where=lambda s: s.received == seq + 3)
        assert st.mode == exec_status_t.DRIFT and st.decisions == need[first] - 1 and st.ignored == 4
        assert peer.actions.empty() and peer.cmds.empty()
    assert run.rc == 0, run.err
    m = re.search(r"allocations after start-up: (\d+) \(main thread (\d+)\)", run.err)
    assert m and (int(m.group(1)), int(m.group(2))) == (0, 0), run.err
    assert "DRIFT in q1: drift: uncertain rate of" in run.err

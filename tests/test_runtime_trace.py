"""Trace tests: the same event traces (proposition messages, arm reports, clock ticks)
through the Python reference of docs/design.md section 5 (runtime_support.RefExec, on
synth.semantics.step) and the compiled executor core (vf-check: the real table, vf_step and
vfe_*, with ASan/UBSan). Every answer and every counter must agree.
"""

from __future__ import annotations

import math
import sys
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from verifsa.core.schema import schema_hash
from verifsa.synth import codegen
from verifsa.synth.fsa import Controller
from runtime_support import (BUDGET, FAULT, HALTED, STALE, WAIT_ACTION, Check, Props, RefExec, build_check, paper_cross_road,
                                  paper_red_blocks, task_case, task_dirs, write)
from test_runtime_step import PAPER_TIMEOUTS

T0 = 1_700_000_000_000_000  # wall clock at the start of a trace [us]
STALE_MS, SKEW_MS = 1000, 1000


def s64(h: int) -> int:
    return h - (1 << 64) if h >= (1 << 63) else h


@dataclass
class Runner:
    c: Controller
    chk: Check
    ref: RefExec
    lines: int = 0

    @staticmethod
    def start(c: Controller, exe: Path, *, timeout_ms: int = 0, p_min: float = 0.975, drift: Any = None) -> "Runner":
        timeouts = {a: (timeout_ms or PAPER_TIMEOUTS.get(a, 5000)) for a in c.actions if a != "noop"}
        chk = Check(exe)
        h = chk.ask("H")
        ref = RefExec(c, STALE_MS * 1000, SKEW_MS * 1000, timeouts, p_min, calib=int(h[7], 16), budget=int(h[8]),
                      on_budget="warn" if h[9] == "1" else "halt", drift=drift)
        assert chk.ask(f"I {T0} 0 {STALE_MS} {SKEW_MS} {timeout_ms} {p_min!r} 0") == ["i", "0"]
        return Runner(c, chk, ref)

    def props(self, real: int, mono: int, p: Props) -> list[str]:
        schema = schema_hash(self.c.props) if p.schema is None else p.schema
        nprops = len(self.c.props) if p.nprops is None else p.nprops
        n = max(0, min(nprops, 32))
        vals = (p.values + [0] * 32)[:n]
        scores = (p.scores + [0.5] * 32)[:n]
        line = (f"P {real} {mono} {p.seq} {p.utime} {schema:#x} {nprops} " + " ".join(map(str, vals)) + " "
                + " ".join("nan" if math.isnan(s) else repr(s) for s in scores)
                + ("" if p.calib is None else f" {p.calib:#x}"))
        got = self.chk.ask(line)
        rc, res = self.ref.on_props(p, real, mono)
        ids = self.ref.action_ids
        if res is None:
            want = ["p", str(rc), "0"]
            assert got[:3] == want, f"{line}: C {got}, Python {want}"
        else:
            d, cmd, stale = res
            want = ["p", "0", "1", str(d.state_from), str(d.state_to), str(d.edge), str(ids[d.action]),
                    str(int(d.kind)), str(self.ref.dec_seq), str(int(stale)), str(int(cmd is not None))]
            if cmd:
                want += [str(cmd[0]), str(cmd[1]), str(cmd[2])]
            assert got[:len(want)] == want, f"{line}: C {got}, Python {want}"
        assert got[-1] == str(self.ref.mode), f"{line}: mode C {got[-1]}, Python {self.ref.mode}"
        return got

    def arm(self, real: int, mono: int, seq: int, utime: int, state: int, valid: bool = True) -> None:
        got = self.chk.ask(f"A {real} {mono} {0 if valid else -3} {seq} {utime} {state} 0")
        rc = self.ref.on_arm(seq, utime, state, real, valid, mono=mono)
        assert got == ["a", str(rc), str(self.ref.mode)], f"arm {seq} {state}: C {got}, Python {rc} {self.ref.mode}"

    def decode_error(self, reason: int) -> None:
        got = self.chk.ask(f"E {reason}")
        self.ref.n["received"] += 1
        self.ref.n["rej_schema" if reason == 1 else "rej_decode"] += 1
        assert got == ["e", str(self.ref.mode)]

    def tick(self, real: int, mono: int) -> None:
        got = self.chk.ask(f"T {real} {mono}")
        self.ref.tick(real, mono)
        assert got[:2] == ["t", str(self.ref.mode)], f"tick at {mono}: C {got}, Python {self.ref.mode}"

    def counters(self) -> list[str]:
        got = self.chk.ask("C")
        n = self.ref.n
        want = [str(n[k]) for k in ("received", "rej_schema", "rej_decode", "rej_value", "rej_seq", "rej_old",
                                     "rej_arm", "arm_received", "ignored", "decisions", "unc_steps", "blocked",
                                     "stale", "actions", "n_certain")] + [str(self.ref.rejected())]
        assert got[1:17] == want, f"counters: C {got[1:17]}, Python {want}"
        # the executor keeps p_min^N_crit as a running product (runtime/vf_exec.c): N multiplies,
        # each rounded (<= 2^-53 relative), against pow (< 1 ulp): (N + 2) * 2^-53 relative, while
        # the bound is a normal double (asserted: below DBL_MIN the product loses relative precision)
        n_crit = self.ref.n["n_crit"]
        assert float(got[17]) == pytest.approx(self.ref.bound, rel=(n_crit + 2) * 2.0**-53, abs=0)
        assert self.ref.bound == 0 or self.ref.bound >= sys.float_info.min
        assert got[18:20] == [str(self.ref.state), str(self.ref.mode)]
        assert got[20:] == [str(self.ref.n["restarts"]), str(self.ref.n["rej_calib"]), str(self.ref.n["n_crit"]),
                            str(int(self.ref.beyond))]
        return got


def random_trace(r: Runner, seed: int, steps: int = 400) -> None:
    """A perception stream with noise and faults of every kind, and an arm that answers (mostly)."""
    rng = random.Random(seed)
    real, mono, seq = T0, 0, 0
    pending: list[tuple[int, int, int]] = []  # (mono due, cmd seq, state)
    np_ = len(r.c.props)
    for _ in range(steps):
        dt = rng.choice([5_000, 30_000, 100_000, 300_000, 1_500_000 if rng.random() < 0.05 else 50_000])
        real += dt
        mono += dt
        for due, cseq, st in [p for p in pending if p[0] <= mono]:
            pending.remove((due, cseq, st))
            r.arm(real, mono, cseq, real - rng.choice([0, 0, 2_000_000]), st)
        kind = rng.random()
        if kind < 0.70:
            seq += 1
            vals = [rng.choice([0, 1, 1, 2]) if rng.random() < 0.9 else rng.choice([0, 1]) for _ in range(np_)]
            lat = rng.choice([20_000, 50_000, 80_000, 1_200_000 if rng.random() < 0.1 else 30_000])
            p = Props(real - lat, seq, vals, [rng.random() for _ in range(np_)])
            got = r.props(real, mono, p)
            if got[10] == "1":  # a command was sent: the arm answers BUSY, then DONE / FAILED / nothing
                cseq = int(got[11])
                pending.append((mono + 10_000, cseq, 1))
                fate = rng.random()
                if fate < 0.93:
                    pending.append((mono + rng.randint(50_000, 800_000), cseq, 2))
                elif fate < 0.96:
                    pending.append((mono + 200_000, cseq, 3))
        elif kind < 0.80:  # malformed props of every kind
            bad = rng.randrange(8)
            vals = [rng.choice([0, 1, 2]) for _ in range(np_)]
            scores = [0.5] * np_
            if bad == 0:
                p = Props(real, seq + 1, vals, scores, schema=s64(schema_hash(r.c.props)) ^ 0x55)
            elif bad == 1:
                p = Props(real, seq + 1, vals, scores, nprops=np_ + 1)
            elif bad == 2:
                vals[rng.randrange(np_)] = rng.choice([3, -1, 7])
                p = Props(real, seq + 1, vals, scores)
            elif bad == 3:
                scores[rng.randrange(np_)] = rng.choice([float("nan"), 1.5, -0.1])
                p = Props(real, seq + 1, vals, scores)
            elif bad == 4:
                p = Props(real, seq, vals, scores)  # repeated seq
            elif bad == 5:
                p = Props(real + 5_000_000, seq + 1, vals, scores)  # from the future
                seq += 1
            elif bad == 6:
                p = Props(real, seq + 1, vals, scores, calib=r.ref.calib ^ 0x100)  # another calibration
            else:
                r.decode_error(2)
                continue
            r.props(real, mono, p)
        elif kind < 0.85:
            r.arm(real, mono, rng.choice([0, 999, 1]), real, rng.choice([0, 1, 2, 5]), valid=rng.random() < 0.5)
        else:
            r.tick(real, mono)
        if r.ref.mode == FAULT and rng.random() < 0.02:
            break
    r.counters()


CONTROLLERS = {"cross_road": paper_cross_road, "red_blocks": paper_red_blocks}


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_random_traces_agree(tmp_path: Path, name: str, seed: int) -> None:
    c = CONTROLLERS[name]()
    exe = build_check(write(c, tmp_path, timeouts=PAPER_TIMEOUTS))
    r = Runner.start(c, exe, timeout_ms=600 if seed in (3, 5) else 0)
    random_trace(r, seed)
    r.chk.close()


@pytest.mark.parametrize("name", [d.name for d in task_dirs()])
def test_task_package_traces_agree(tmp_path: Path, name: str) -> None:
    task, c = task_case(name)   # every task package synthesizes: a failure here is a regression
    exe = build_check(write(c, tmp_path, task=task))
    timeouts = {a.name: a.timeout_ms for a in task.actions}
    r = Runner.start(c, exe, timeout_ms=0, drift=codegen.drift_params(task, c, codegen.task_calibration(task)))
    r.ref.timeouts = timeouts
    random_trace(r, 7, steps=300)
    r.chk.close()


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
@pytest.mark.parametrize("on_budget", ["halt", "warn"])
def test_budget_traces_agree(tmp_path: Path, name: str, on_budget: str) -> None:
    """A table with a small budget: the C core and the reference agree on every answer, N_crit
    and the flag, while the budget is spent and after (halt: BUDGET for good; warn: on)."""
    c = CONTROLLERS[name]()
    exe = build_check(write(c, tmp_path, timeouts=PAPER_TIMEOUTS, budget=3, on_budget=on_budget))
    r = Runner.start(c, exe)
    assert r.chk.ask("H")[8:10] == ["3", "0" if on_budget == "halt" else "1"]
    random_trace(r, 11)
    got = r.counters()
    if on_budget == "halt":
        assert r.ref.halted and int(got[22]) <= 3 and got[19] in (str(BUDGET), str(FAULT))
    else:
        assert int(got[22]) > 3 and got[23] == "1"
    r.chk.close()


def test_budget_is_entered_exactly_at_the_budget(tmp_path: Path) -> None:
    """red_blocks' q1 reads 1 prop, q2 1, q3 3, q4 none: with budget 5 the decisions at q1
    (N_crit 1), q2 (2), q3 (5) and q4 (5) are taken; the next at q1 would make 6: not taken (no
    decision, no command), mode BUDGET, the state, N_crit and the bound as before; every later
    props message is ignored."""
    c = paper_red_blocks()
    r = Runner.start(c, build_check(write(c, tmp_path, timeouts=PAPER_TIMEOUTS, budget=5)))
    real, mono, seq = T0, 0, 0
    seen = []
    for vals in ([1, 0, 0, 0], [1, 1, 1, 0], [1, 1, 1, 0], [1, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]):
        real, mono, seq = real + 100_000, mono + 100_000, seq + 1
        got = r.props(real, mono, Props(real - 10_000, seq, vals, [0.9] * 4))
        seen.append(got[1])
        if got[1] == "0" and got[10] == "1":
            real, mono = real + 50_000, mono + 50_000
            r.arm(real, mono, int(got[11]), real, 2)
    assert seen == ["0", "0", "0", "0", str(HALTED), "1"]
    got = r.counters()
    assert got[22] == "5" and got[15] == "5" and got[10] == "4" and got[14] == "3"  # N_crit, N, decisions, actions
    assert got[19] == str(BUDGET) and got[18] == "0" and float(got[17]) == pytest.approx(0.975 ** 5, rel=1e-12)
    r.chk.close()


def test_paper_cross_road_trace(tmp_path: Path) -> None:
    """fig: cross-uncertain: q1 -> q2 -> q2 -> q3 -> q3 -> q4, with UNC holding the state."""
    c = paper_cross_road()
    r = Runner.start(c, build_check(write(c, tmp_path, timeouts=PAPER_TIMEOUTS)))
    real, mono = T0, 0
    F, T, U = 0, 1, 2
    obs = [(F, U, U), (U, F, F), (U, T, F), (U, T, F), (T, T, F)]
    states = []
    for i, (a, b, o) in enumerate(obs, start=1):
        real += 100_000
        mono += 100_000
        got = r.props(real, mono, Props(real - 10_000, i, [a, b, o], [0.5, 0.5, 0.5]))
        states.append(c.states[int(got[4])].name)
        if got[10] == "1":
            assert r.ref.mode == WAIT_ACTION
            real += 50_000
            mono += 50_000
            r.arm(real, mono, int(got[11]), real, 2)
    assert states == ["q2", "q2", "q3", "q3", "q4"]  # the paper's q1 -> q2 -> q2 -> q3 -> q3 -> q4
    got = r.counters()
    assert got[11] == "1"  # one UNC step: q3 with the crossing uncertain (an uncertain crossing in q2 is not: R(q2) = {green})
    # N counts certain prop evaluations: q1 reads 1, q2 1 and 1, q3's UNC step 0, q3 then 2 (green and
    # the crossing): 5, the paper's N = 5 for this trace (the old per-decision count said 4)
    assert got[15] == "5"


def test_wait_for_done_then_only_newer_props(tmp_path: Path) -> None:
    c = paper_red_blocks()
    r = Runner.start(c, build_check(write(c, tmp_path, timeouts=PAPER_TIMEOUTS)))
    got = r.props(T0 + 100, 100, Props(T0, 1, [1, 0, 0, 0], [0.9] * 4))
    assert got[10] == "1" and r.ref.mode == WAIT_ACTION  # target_one_block commanded
    assert r.props(T0 + 200, 200, Props(T0 + 150, 2, [1, 1, 0, 0], [0.9] * 4))[1] == "1"  # ignored while it runs
    r.arm(T0 + 300, 300, 1, T0 + 300, 2)  # DONE at T0+300
    assert r.props(T0 + 400, 400, Props(T0 + 250, 3, [1, 1, 0, 0], [0.9] * 4))[1] == "-5"  # captured before DONE
    assert r.props(T0 + 500, 500, Props(T0 + 450, 4, [1, 1, 0, 0], [0.9] * 4))[10] == "1"  # classify_color
    r.tick(T0 + 600, 20_000_000 + 600)  # 20 s later: no DONE -> FAULT
    assert r.ref.mode == FAULT
    assert r.props(T0 + 700, 20_000_700, Props(T0 + 650, 5, [1, 1, 1, 0], [0.9] * 4))[1] == "1"  # no more actions
    r.counters()
    r.chk.close()


def test_stale_props_count_as_uncertain(tmp_path: Path) -> None:
    c = paper_red_blocks()
    r = Runner.start(c, build_check(write(c, tmp_path, timeouts=PAPER_TIMEOUTS)))
    got = r.props(T0 + 2_000_000, 2_000_000, Props(T0, 1, [1, 0, 0, 0], [0.9] * 4))  # 2 s old
    assert got[7] == "1" and got[9] == "1"  # UNC, stale
    r.tick(T0 + 4_000_000, 4_000_000)
    assert r.ref.mode == STALE
    r.counters()
    r.chk.close()


def test_max_skew_zero_accepts_a_clock_ahead(tmp_path: Path) -> None:
    """--max-skew-ms 0: a simulator running ahead of the wall clock is not rejected."""
    c = paper_red_blocks()
    exe = build_check(write(c, tmp_path, timeouts=PAPER_TIMEOUTS))
    chk = Check(exe)
    assert chk.ask(f"I {T0} 0 {STALE_MS} 0 0 0.9 0") == ["i", "0"]
    ahead = T0 + 60_000_000
    sch = schema_hash(c.props)
    got = chk.ask(f"P {T0 + 10} 10 1 {ahead} {sch:#x} 4 1 0 0 0 0.9 0.1 0.1 0.1")
    assert got[:3] == ["p", "0", "1"] and got[10] == "1"
    assert chk.ask(f"A {T0 + 20} 20 0 1 {ahead + 5} 2 0") == ["a", "1", "0"]
    assert chk.ask(f"P {T0 + 30} 30 2 {ahead + 1} {sch:#x} 4 1 1 0 0 0.9 0.9 0.1 0.1")[1] == "-5"  # before DONE
    assert chk.ask(f"P {T0 + 40} 40 3 {ahead + 9} {sch:#x} 4 1 1 0 0 0.9 0.9 0.1 0.1")[10] == "1"
    chk.close()


def test_a_restarted_publisher_is_accepted_only_once_stale_and_newer(tmp_path: Path) -> None:
    """Perception dies and comes back with seq 1: the executor holds (stale) and then goes on,
    but a seq that goes back while the props are fresh, or an old capture, stays rejected."""
    c = paper_red_blocks()
    r = Runner.start(c, build_check(write(c, tmp_path, timeouts=PAPER_TIMEOUTS)))
    ms = 1000
    for k in range(1, 4):  # a live publisher: seq 1..3, every 50 ms; no block on the table
        r.props(T0 + k * 50 * ms, k * 50 * ms, Props(T0 + k * 50 * ms - 10 * ms, k, [0, 0, 0, 0], [0.1] * 4))
    # seq back to 1 while fresh: a duplicate or replay, rejected
    r.props(T0 + 200 * ms, 200 * ms, Props(T0 + 190 * ms, 1, [0, 0, 0, 0], [0.1] * 4))
    assert r.counters()[5] == "1"  # rej_seq
    # perception silent for 2 s: stale; an old capture with a low seq is still rejected
    r.tick(T0 + 2_200 * ms, 2_200 * ms)
    assert r.ref.mode == STALE
    r.props(T0 + 2_210 * ms, 2_210 * ms, Props(T0 + 100 * ms, 1, [1, 0, 0, 0], [0.9] * 4))
    assert r.ref.n["restarts"] == 0 and r.ref.n["rej_seq"] == 2
    # the restarted publisher: seq 1 with a fresh capture time is accepted and decided on
    got = r.props(T0 + 2_300 * ms, 2_300 * ms, Props(T0 + 2_290 * ms, 1, [1, 0, 0, 0], [0.9] * 4))
    assert got[1:3] == ["0", "1"] and r.ref.n["restarts"] == 1  # rc 0, decided
    assert got[4] == "1" and got[6] == "1"  # q1 -> q2 with target_one_block
    r.counters()
    r.chk.close()


def test_arm_reports_with_bad_times_or_no_seq_are_rejected_and_counted(tmp_path: Path) -> None:
    """Issue 11 item 1: a DONE stamped 1, stamped before its command was sent, stamped an hour
    ahead, or with seq 0 is rejected (rej_arm) and never acted on; a later valid DONE works, and
    the props after it must be captured after both the DONE and the command's send time."""
    c = paper_red_blocks()
    r = Runner.start(c, build_check(write(c, tmp_path, timeouts=PAPER_TIMEOUTS)))
    sent = T0 + 1_000
    got = r.props(sent, 1_000, Props(T0, 1, [1, 0, 0, 0], [0.9] * 4))
    assert got[10] == "1" and r.ref.mode == WAIT_ACTION  # target_one_block, cmd 1 sent at `sent`
    hour = 3_600_000_000
    for seq, utime, state, why in ((1, 1, 2, 3), (1, sent - 1, 2, 3), (1, sent + 20_000 + hour, 2, 3),
                                   (0, sent + 20_000, 2, 2), (0, sent + 20_000, 3, 2), (1, 0, 3, 3), (1, -5, 2, 3)):
        assert r.chk.ask(f"A {sent + 20_000} 21000 0 {seq} {utime} {state} 0") == ["a", str(-why), str(WAIT_ACTION)]
        assert r.ref.on_arm(seq, utime, state, sent + 20_000) == -why
    # still waiting: a frame now is not acted on
    assert r.props(sent + 30_000, 31_000, Props(sent + 25_000, 2, [1, 1, 0, 0], [0.9] * 4))[1] == "1"  # ignored
    assert r.counters()[7] == "7"  # rej_arm
    r.arm(sent + 40_000, 41_000, 1, sent + 35_000, 2)  # the valid DONE
    assert r.ref.mode != WAIT_ACTION
    assert r.props(sent + 50_000, 51_000, Props(sent + 35_000, 3, [1, 1, 0, 0], [0.9] * 4))[1] == "-5"  # = DONE: old
    got = r.props(sent + 60_000, 61_000, Props(sent + 36_000, 4, [1, 1, 0, 0], [0.9] * 4))
    assert got[1:3] == ["0", "1"] and got[10] == "1"  # classify_color
    r.counters()
    r.chk.close()


def test_max_skew_zero_still_rejects_a_done_before_its_command(tmp_path: Path) -> None:
    """--max-skew-ms 0 turns off only the future bound: a DONE stamped before its command was
    sent is rejected whatever the skew setting."""
    c = paper_red_blocks()
    exe = build_check(write(c, tmp_path, timeouts=PAPER_TIMEOUTS))
    chk = Check(exe)
    assert chk.ask(f"I {T0} 0 {STALE_MS} 0 0 0.9 0") == ["i", "0"]
    sch = schema_hash(c.props)
    assert chk.ask(f"P {T0 + 10} 10 1 {T0 + 5} {sch:#x} 4 1 0 0 0 0.9 0.1 0.1 0.1")[10] == "1"
    assert chk.ask(f"A {T0 + 20} 20 0 1 {T0 + 9} 2 0") == ["a", "-3", "1"]  # before the send at T0+10
    assert chk.ask(f"A {T0 + 30} 30 0 1 {T0 + 3_600_000_000} 2 0") == ["a", "1", "0"]  # ahead: not checked
    chk.close()


def test_a_failed_send_is_fault_and_no_action(tmp_path: Path) -> None:
    """Issue 25 item 4: the command of a decision could not be sent (vf_main.c: the transport's
    send failed): FAULT, and nothing of it counts: the state stays, actions, cmd_seq and decisions
    do not count it (the props are ignored instead), N and the bound are as before, and a later
    command gets the seq the failed one would have had... never, since FAULT acts no more."""
    c = paper_red_blocks()
    r = Runner.start(c, build_check(write(c, tmp_path, timeouts=PAPER_TIMEOUTS)))
    before = r.chk.ask("C")
    got = r.chk.ask(f"P {T0 + 100} 100 1 {T0} {schema_hash(c.props):#x} 4 1 0 0 0 0.9 0.1 0.1 0.1")
    assert got[1:3] == ["0", "1"] and got[10] == "1" and got[11] == "1"  # target_one_block, cmd 1
    # f rc mode state decisions actions cmd_seq ignored
    assert r.chk.ask(f"F {T0 + 110} 110") == ["f", "0", str(FAULT), str(c.initial), "0", "0", "0", "1"]
    after = r.chk.ask("C")
    assert after[10] == before[10] == "0" and after[14] == "0"  # decisions, actions
    assert after[15] == before[15] and after[17] == before[17]  # N, bound
    assert after[9] == "1" and after[18] == str(c.initial)  # ignored; state
    # FAULT: no further action, whatever comes
    got = r.chk.ask(f"P {T0 + 200} 200 2 {T0 + 150} {schema_hash(c.props):#x} 4 1 0 0 0 0.9 0.1 0.1 0.1")
    assert got[1] == "1" and got[-1] == str(FAULT)
    # an F with no command of the last event only FAULTs
    assert r.chk.ask(f"F {T0 + 210} 210")[1:3] == ["-1", str(FAULT)]
    r.chk.close()


def test_a_report_of_another_session_never_finishes_the_command(tmp_path: Path) -> None:
    """Issue 25 item 2, at the core: the executor of session S sent cmd 1; a DONE for seq 1 of
    session S' (a predecessor's, repeated by the arm stamped now) is rejected (rej_arm, reason 4)
    and the command runs on; the DONE of (S, 1) finishes it; a report on no command (seq 0, IDLE)
    says nothing of a session."""
    c = paper_red_blocks()
    exe = build_check(write(c, tmp_path, timeouts=PAPER_TIMEOUTS))
    chk = Check(exe)
    S, OLD = T0 - 5, T0 - 60_000_000
    assert chk.ask(f"I {T0} 0 {STALE_MS} {SKEW_MS} 0 0.9 0 {S}") == ["i", "0"]
    sch = schema_hash(c.props)
    assert chk.ask(f"P {T0 + 10} 10 1 {T0 + 5} {sch:#x} 4 1 0 0 0 0.9 0.1 0.1 0.1")[10] == "1"
    assert chk.ask(f"A {T0 + 20} 20 0 1 {T0 + 20} 2 0 {OLD}") == ["a", "-4", str(WAIT_ACTION)]
    assert chk.ask(f"A {T0 + 21} 21 0 1 {T0 + 21} 3 0 {OLD}") == ["a", "-4", str(WAIT_ACTION)]  # no FAULT either
    assert chk.ask(f"A {T0 + 22} 22 0 1 {T0 + 22} 2 0 0") == ["a", "-4", str(WAIT_ACTION)]  # session 0: none
    assert chk.ask(f"A {T0 + 25} 25 0 0 {T0 + 25} 0 0 {OLD}") == ["a", "0", str(WAIT_ACTION)]
    assert chk.ask(f"A {T0 + 30} 30 0 1 {T0 + 30} 2 0 {S}") == ["a", "1", "0"]
    counters = chk.ask("C")
    assert counters[7:9] == ["3", "5"]  # rej_arm 3 of arm_received 5
    chk.close()


def test_status_is_stale_while_every_props_message_is_rejected(tmp_path: Path) -> None:
    """Issue 25 item 12 (first half). (a) The wall clock steps back an hour after an action: every
    props message is now captured "before DONE" (rej_old); (b) with max skew 0, props stamped a
    minute ahead were accepted, then the restarted publisher's are all rej_seq. In both the status
    must not say RUN/UNC: once nothing was accepted for stale_ms (monotonic), STALE."""
    c = paper_red_blocks()
    r = Runner.start(c, build_check(write(c, tmp_path, timeouts=PAPER_TIMEOUTS)))
    ms, hour = 1000, 3_600_000_000
    got = r.props(T0 + 100 * ms, 100 * ms, Props(T0 + 90 * ms, 1, [1, 0, 0, 0], [0.9] * 4))
    assert got[10] == "1"
    r.arm(T0 + 200 * ms, 200 * ms, 1, T0 + 200 * ms, 2)  # DONE
    r.props(T0 + 300 * ms, 300 * ms, Props(T0 + 250 * ms, 2, [1, 0, 0, 0], [0.9] * 4))  # q2: classify needs targeted
    assert r.ref.mode in (0, 2)  # RUN or UNC: fresh
    back = T0 - hour  # the wall clock stepped back an hour
    for k in range(3, 40):  # 100 ms apart for 3.7 s: each is rej_old (captured "before" the DONE)
        mono = (300 + (k - 2) * 100) * ms
        got = r.props(back + mono, mono, Props(back + mono - 10 * ms, k, [1, 1, 0, 0], [0.9] * 4))
        assert got[1] == "-5", got
    assert r.ref.mode == STALE and got[-1] == str(STALE)
    r.tick(back + 4_000 * ms, 4_000 * ms)
    r.counters()
    r.chk.close()

    exe = build_check(write(c, tmp_path / "skew0", timeouts=PAPER_TIMEOUTS))
    chk = Check(exe)
    assert chk.ask(f"I {T0} 0 {STALE_MS} 0 0 0.9 0") == ["i", "0"]
    sch = schema_hash(c.props)
    ahead = T0 + 60_000_000
    got = chk.ask(f"P {T0 + 10 * ms} {10 * ms} 5 {ahead} {sch:#x} 4 0 0 0 0 0.1 0.1 0.1 0.1")  # no block: q1 stays
    assert got[1:3] == ["0", "1"] and got[-1] == "0"  # RUN
    for k in range(1, 30):  # the publisher restarted: seq 1, 2, ... stamped now, 100 ms apart
        real, mono = T0 + k * 100 * ms, k * 100 * ms
        got = chk.ask(f"P {real} {mono} {k % 5 + 1} {real - ms} {sch:#x} 4 0 0 0 0 0.1 0.1 0.1 0.1")
        assert got[1] == "-4", got  # rej_seq: not newer, and not after the capture a minute ahead
    assert got[-1] == str(STALE)
    assert chk.ask(f"T {T0 + 3_100 * ms} {3_100 * ms}")[1] == str(STALE)
    chk.close()

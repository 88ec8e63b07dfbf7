"""The budget over real LCM (udpm) in a network namespace this test creates (issue 23, item 2).

A table with a small budget of N_crit (the critical certain evaluations, = |R(q)| per certain
decision while codegen emits critical = relevant): with `on_budget: halt` the decision that
would take N_crit beyond it is not taken (no action_t, no arm_cmd_t), the executor is in BUDGET
and stays there, its status says why; with `warn` it goes on and every status from then on
carries beyond_guarantee. N_crit equals a recount from the decisions the executor published.
No timing is asserted: each step waits for the status that promises it.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from netns import require_root
from verifsa.synth.codegen import TableCalibration
from runtime_support import build_exec, task_case, write
from test_runtime_lcm import executor, take

vf = pytest.importorskip("vf")
from vf import action_t, exec_status_t  # noqa: E402

BUDGET = 5
# red_blocks' cycle: q1 reads 1 prop, q2 1, q3 3, q4 none -> N_crit 1, 2, 5, 5; then q1 would make 6
CYCLE = [[1, 0, 0, 0], [1, 1, 0, 0], [1, 1, 1, 0], [1, 0, 0, 0]]


def budget_exe(tmp: Path, on_budget: str) -> Path:
    task, c = task_case("red_blocks")
    d = write(c, tmp, timeouts={a.name: a.timeout_ms for a in task.actions}, budget=BUDGET, on_budget=on_budget,
              calibration=TableCalibration(task.perception.t, task.perception.f, 0.98, 0.975))
    return build_exec(d)


def recount(c: object, acts: list[object]) -> int:
    """N_crit from the decisions alone: |critical(q)| = |R(q)| of state_from per decision not UNC."""
    return sum(len(c.relevant(a.state_from)) for a in acts if a.kind != action_t.UNC)  # type: ignore[attr-defined]


def run_cycle(peer: object, P: tuple[str, ...], seq: int, n: int) -> tuple[int, list[object]]:
    """Feed the first n steps of CYCLE (an UNC step first), each after the last one's action ended."""
    acts = []
    for values in [[2, 0, 0, 0]] + CYCLE[:n]:
        seq += 1
        peer.props(seq, values, props=P)  # type: ignore[attr-defined]
        a = take(peer.actions)  # type: ignore[attr-defined]
        acts.append(a)
        if a.action:
            cmd = take(peer.cmds)  # type: ignore[attr-defined]
            peer.last_status(where=lambda s: s.mode != exec_status_t.WAIT_ACTION and s.cmd_seq == cmd.seq)  # type: ignore[attr-defined]
    return seq, acts


def test_budget_halts_exactly_at_the_budget(tmp_path: Path) -> None:
    require_root()
    _, c = task_case("red_blocks")
    P = c.props
    with executor(budget_exe(tmp_path, "halt"), "-v") as run:
        peer = run.peer
        st = peer.last_status()
        assert (st.budget, st.n_crit, st.beyond_guarantee) == (BUDGET, 0, 0)
        seq, acts = run_cycle(peer, P, 0, 4)
        st = peer.last_status(where=lambda s: s.decisions == 5)
        assert st.n_crit == recount(c, acts) == BUDGET and st.mode == exec_status_t.RUN
        assert st.bound == pytest.approx(0.975 ** BUDGET)
        # q1 again would make N_crit 6 > 5: not taken
        seq += 1
        peer.props(seq, [1, 0, 0, 0], props=P)
        st = peer.last_status(where=lambda s: s.received == seq)
        assert st.mode == exec_status_t.BUDGET and st.state == 0
        assert bytes(st.fault).rstrip(b"\0").decode() == "budget 5: q1 would make N_crit 6"
        assert (st.decisions, st.actions, st.n_crit, st.n_certain, st.ignored) == (5, 3, 5, 5, 1)
        assert st.bound == pytest.approx(0.975 ** BUDGET) and st.beyond_guarantee == 0
        # and it stays: later props are ignored, never decided on
        for values in ([1, 0, 0, 0], [2, 0, 0, 0]):
            seq += 1
            peer.props(seq, values, props=P)
        st = peer.last_status(where=lambda s: s.received == seq)
        assert st.mode == exec_status_t.BUDGET and st.decisions == 5 and st.ignored == 3
        # an action_t is published before the status of its decision: none came for these
        assert peer.actions.empty() and peer.cmds.empty()
    assert run.rc == 0, run.err
    assert "BUDGET in q1: budget 5: q1 would make N_crit 6" in run.err


def test_budget_warn_goes_on_and_flags_every_status(tmp_path: Path) -> None:
    require_root()
    _, c = task_case("red_blocks")
    P = c.props
    with executor(budget_exe(tmp_path, "warn"), "-v") as run:
        peer = run.peer
        assert peer.last_status().beyond_guarantee == 0   # the executor is up (it subscribed before its first status)
        seq, acts = run_cycle(peer, P, 0, 4)
        st = peer.last_status(where=lambda s: s.decisions == 5)
        assert st.beyond_guarantee == 0 and st.n_crit == BUDGET
        # the decision beyond the budget is taken: q1 -> q2, target_one_block commanded
        seq += 1
        peer.props(seq, [1, 0, 0, 0], props=P)
        a = take(peer.actions)
        assert (a.props_seq, a.state_from, a.state_to, a.kind) == (seq, 0, 1, action_t.TAKE)
        acts.append(a)
        cmd = take(peer.cmds)
        n0 = len(peer.status)
        st = peer.last_status(where=lambda s: s.mode != exec_status_t.WAIT_ACTION and s.cmd_seq == cmd.seq)
        assert st.n_crit == recount(c, acts) == BUDGET + 1 and st.mode == exec_status_t.RUN
        peer.last_status(where=lambda s: len(peer.status) >= n0 + 5)
        later = [s for s in peer.status[n0:] if s.n_crit > BUDGET]
        assert later and all(s.beyond_guarantee == 1 for s in later)
    assert run.rc == 0, run.err
    assert "WARNING: N_crit 6 exceeds the budget 5" in run.err

"""The campaign's judge of a declarative scene's evaluations (issue 26, the cup_station level-0
finding): a props message is stamped with the oldest capture among its cameras' frames, so a
value scored on a newer camera's frame must not be judged against the truth at that stamp.

At level 0 cup_station's `cup_on_shelf` predicted T was "wrong" 2 times of 3 per episode: each
time a cup had just appeared on the shelf, the overhead camera's frame of the tick it appeared
in said T (right), the side camera's frame of the tick before stamped the message, and the
truth at the stamp said F. The logs here are that case written event by event (a hand-made
pruned log: truth, props, the executor's decision, in the order the logger saw them).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from conftest import ROOT
from test_e2e import build
from verifsa.deploy import lcmlog
from verifsa.deploy.campaign_episode import episode_metrics

U1, U2 = 1_000_000, 1_066_667   # two captures, one tick apart


@pytest.fixture(scope="module")
def controller() -> Path:
    build("cup_station")
    return ROOT / "gen" / "cup_station" / "controller.json"


def _truth(utime: int, on_shelf: int) -> tuple[str, Any]:
    from vf import sim_truth_t
    t = sim_truth_t()
    t.utime, t.seq, t.nprops, t.value = utime, 1, 3, [on_shelf, 0, 0] + [0] * 29
    t.ncounters, t.counter_name, t.counter, t.event, t.sim_time = 0, [], [], "", utime / 1e6
    return "VF_SIM_TRUTH", t


def _props(seq: int, utime: int, on_shelf: int) -> tuple[str, Any]:
    from vf import props_t
    m = props_t()
    m.utime, m.seq, m.nprops = utime, seq, 3
    m.value, m.score = [on_shelf, 0, 0] + [0] * 29, [0.0] * 32
    return "VF_PROPS", m


def _take(seq: int, props_seq: int, action: int) -> tuple[str, Any]:
    from vf import action_t
    a = action_t()
    a.seq, a.props_seq, a.kind, a.state_from, a.state_to, a.action = seq, props_seq, action_t.TAKE, 0, 0, action
    return "VF_ACTION", a


def _log(path: Path, events: list[tuple[str, Any]]) -> Path:
    with path.open("wb") as out:
        for n, (ch, msg) in enumerate(events):
            data, c = msg.encode(), ch.encode()
            out.write(lcmlog.HEADER.pack(lcmlog.SYNC, n, 1_000_000 + n, len(c), len(data)))
            out.write(c + data)
    return path


def test_a_value_from_a_newer_frame_is_not_judged_against_the_older_stamp(tmp_path: Path, controller: Path) -> None:
    # the cup appears between the two captures; the message (side at U1, overhead at U2, stamped
    # U1) is logged before the truth of U2, as the logger saw it live; q1 reads cup_on_shelf
    log = _log(tmp_path / "mixed.lcmlog", [_truth(U1, 0), _props(1, U1, 1), _take(1, 1, 1), _truth(U2, 1)])
    m = episode_metrics(log, "tasks/cup_station", controller)
    assert m["a1"] == 0, m   # before the fix: 1, judged wrong against the truth at U1
    assert m["n_mixed"] == 1 and m["n_unjudged"] == 1, m
    assert m["per_value"]["cup_on_shelf"]["T"] == [0, 0]


def test_a_wrong_value_is_still_wrong_where_the_truth_does_not_change(tmp_path: Path, controller: Path) -> None:
    # the same message, but no cup appears: whichever frame it came from, T is wrong
    log = _log(tmp_path / "wrong.lcmlog", [_truth(U1, 0), _props(1, U1, 1), _take(1, 1, 1), _truth(U2, 0)])
    m = episode_metrics(log, "tasks/cup_station", controller)
    assert m["a1"] == 1 and m.get("n_mixed", 0) == 0 and m["per_value"]["cup_on_shelf"]["T"] == [1, 1], m


"""Replay and the other readers of a run's log refuse a broken log (deploy/lcmlog.py).

A real log is recorded once: lcm-logger, a real vf-exec (the one `make replay` starts) and the
test as perception and arm (test_runtime_lcm's Peer), over udpm in a network namespace; a
cycle of the arm controller and an uncertain halt. Copies of it are then cut mid-event, get a
flipped sync word or a bad channel length; an empty file and a text file stand beside them.
Replay and summary must refuse each, naming the byte offset where it breaks; with
--allow-truncated they read the intact part only and say how many events and bytes they drop.
"""

from __future__ import annotations

import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from verifsa.deploy import lcmlog, replay, stack, summary
from netns import URL, Netns, require_root

from conftest import ROOT, make, table

# tests/README.md "Tests in parallel": the recorded run (module fixture) is made once, in one worker
pytestmark = pytest.mark.xdist_group("replay")
lcm = pytest.importorskip("lcm")


@dataclass(frozen=True)
class Recorded:
    log: Path
    data: bytes
    events: list[lcmlog.Event]
    unc_props: lcmlog.Event        # the props message of the last decision (UNC)


def wait_for(cond: Any, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.05)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Recorded:
    require_root()
    from test_runtime_lcm import Peer, take
    from runtime_support import table_calib_digest
    from vf import action_t, exec_status_t, props_t

    from verifsa.core.task import load_task

    make(table("red_blocks"), "build/red_blocks/vf-exec")
    task = load_task(ROOT / "tasks/red_blocks")
    from verifsa.synth.fsa import Controller
    c = Controller.load(ROOT / "gen/red_blocks/controller.json")
    log = tmp_path_factory.mktemp("rec") / "run.lcmlog"
    with Netns("rec") as ns:
        exe = ns.popen([str(stack.exec_binary(task)), "--lcm-url", URL, "-q"])
        logger = ns.popen([str(stack.lcm_tool("lcm-logger")), "--lcm-url", URL, "--force", "-q", str(log)])
        with ns.entered():
            peer = Peer(lcm.LCM(URL), calib=table_calib_digest(ROOT / "gen/red_blocks"))  # props as perception sends them
            peer.start()
        try:
            # the logger is listening once it has written the executor's status (flushed every 100 ms)
            wait_for(lambda: log.exists() and log.stat().st_size > 0, 60, "the logger's first event")
            peer.last_status(60)
            seq = 0
            for values, act in (([1, 0, 0, 0], 1), ([1, 1, 0, 0], 2), ([1, 1, 1, 0], 3), ([1, 0, 0, 0], 0)):
                seq += 1
                peer.props(seq, values, props=c.props)
                a = take(peer.actions, 60)
                assert (a.props_seq, a.action, a.kind) == (seq, act, action_t.TAKE)
                if act:
                    cmd = take(peer.cmds, 60)
                    peer.last_status(60, lambda s: s.mode != exec_status_t.WAIT_ACTION and s.cmd_seq == cmd.seq)
                    time.sleep(0.01)  # the next props are captured after DONE
            seq += 1
            peer.props(seq, [2, 0, 0, 0], props=c.props)
            assert take(peer.actions, 60).kind == action_t.UNC
            peer.last_status(60, lambda s: s.decisions == 5)
            # the logger stops last, once its file (flushed every 100 ms) holds every decision
            wait_for(lambda: logged(log, "VF_ACTION") == 5, 60, "the five decisions in the log")
            assert ns.stop(exe) == 0
            assert ns.stop(logger) == 0
        finally:
            with ns.entered():
                peer.stop.set()
                peer.thread.join(2)
    checked = lcmlog.verified(log)            # what lcm-logger wrote is whole
    events = list(lcmlog.events(checked))
    unc = [e for e in events if e.channel == "VF_PROPS" and props_t.decode(e.data).seq == seq]
    assert len(unc) == 1
    return Recorded(log, log.read_bytes(), events, unc[0])


def logged(log: Path, channel: str) -> int:
    """Events on channel in the intact part of a log being written."""
    return sum(1 for _ in lcmlog.events(lcmlog.check(log), lambda ch: ch == channel))


def broken(rec: Recorded, tmp: Path, kind: str) -> tuple[Path, int, str]:
    """A copy of the recorded log broken in one way: (file, the byte where it breaks, the words
    that say how)."""
    d, o = rec.data, rec.unc_props.offset
    clen = len(rec.unc_props.channel)
    cases = {
        "cut in the data": (d[: o + 40], o, "truncated"),
        "cut in the header": (d[: o + 10], o, "truncated"),
        "cut in the sync word": (d[: o + 2], o, "truncated"),
        "flipped sync word": (d[:o] + bytes([d[o] ^ 0x80]) + d[o + 1:], o, "corrupt header"),
        "bad channel length": (d[: o + 20] + (5000).to_bytes(4, "big") + d[o + 24:], o, "channel length 5000"),
        "negative data length": (d[: o + 24] + (-3).to_bytes(4, "big", signed=True) + d[o + 28:], o, "data length -3"),
        "channel not UTF-8": (d[: o + 28] + b"\xff" * clen + d[o + 28 + clen:], o, "not UTF-8"),
        "garbage after the end": (d + b"\0\0\0\0\0", len(d), "corrupt header"),
        "empty": (b"", 0, "empty file"),
        "not an LCM log": (b"run started 02:13\n" * 20, 0, "not an LCM log"),
    }
    data, at, words = cases[kind]
    path = tmp / "run.lcmlog"
    path.write_bytes(data)
    return path, at, words


def whole_after(rec: Recorded, path: Path, at: int) -> int:
    """How many recorded events lie whole in the broken copy after the byte where it breaks."""
    size = path.stat().st_size
    return sum(1 for e in rec.events
               if e.offset > at and e.offset + lcmlog.HEADER.size + len(e.channel.encode()) + len(e.data) <= size)


KINDS = ["cut in the data", "cut in the header", "cut in the sync word", "flipped sync word", "bad channel length",
         "negative data length", "channel not UTF-8", "garbage after the end", "empty", "not an LCM log"]


def test_the_reader_reads_what_liblcm_reads_from_a_whole_log(recorded: Recorded) -> None:
    src = lcm.EventLog(str(recorded.log), "r")
    ref = [(int(e.eventnum), int(e.timestamp), e.channel, e.data) for e in src]
    src.close()
    assert ref == [(e.number, e.timestamp, e.channel, e.data) for e in recorded.events]
    assert {"VF_PROPS", "VF_ACTION", "VF_ARM_CMD", "VF_ARM_STATUS", "VF_EXEC_STATUS"} <= {e.channel for e in recorded.events}


@pytest.mark.parametrize("kind", KINDS)
def test_a_broken_log_is_found_at_its_byte(recorded: Recorded, tmp_path: Path, kind: str) -> None:
    path, at, words = broken(recorded, tmp_path, kind)
    c = lcmlog.check(path)
    assert not c.whole and c.intact == at and words in c.problem, c
    assert c.events == sum(1 for e in recorded.events if e.offset < at)
    with pytest.raises(lcmlog.LogError) as e:
        lcmlog.verified(path)
    assert f"byte {at}: " in str(e.value) and words in str(e.value)
    if c.events:  # allowed: the intact part, event by event as recorded
        ok = lcmlog.verified(path, allow_truncated=True)
        assert list(lcmlog.events(ok)) == [e for e in recorded.events if e.offset < at]
        assert ok.dropped_events == 1 + whole_after(recorded, path, at)
    else:
        with pytest.raises(lcmlog.LogError):
            lcmlog.verified(path, allow_truncated=True)


@pytest.mark.parametrize("kind", KINDS)
def test_replay_refuses_a_broken_log_naming_the_byte(recorded: Recorded, tmp_path: Path, kind: str,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    path, at, words = broken(recorded, tmp_path, kind)
    rc = replay.main([str(path), "--task", str(ROOT / "tasks/red_blocks"), "--out", str(tmp_path / "replay")])
    out, err = capsys.readouterr()
    assert rc == 2 and "identical" not in out, out + err
    assert f"byte {at}: " in err and words in err and err.count("\n") == 1, err
    assert ("--allow-truncated" in err) == (kind not in ("empty", "not an LCM log")), err


@pytest.mark.parametrize("kind", ["cut in the data", "flipped sync word"])
def test_replay_allow_truncated_plays_only_the_intact_part_and_counts_what_it_dropped(
        recorded: Recorded, tmp_path: Path, kind: str, capsys: pytest.CaptureFixture[str]) -> None:
    path, at, _ = broken(recorded, tmp_path, kind)
    dropped = 1 + whole_after(recorded, path, at)
    decisions = sum(1 for e in recorded.events if e.channel == "VF_ACTION" and e.offset < at)
    rc = replay.main([str(path), "--task", str(ROOT / "tasks/red_blocks"), "--out", str(tmp_path / "replay"),
                      "--allow-truncated"])
    out, err = capsys.readouterr()
    assert rc == 0, out + err
    size = path.stat().st_size
    assert f"byte {at}: " in out and f"dropped {dropped} event(s)" in out, out
    assert f"{size - at} of {size} bytes from byte {at}" in out, out
    assert f"replay: {decisions} decisions, all identical to the recording" in out, out
    assert out.splitlines()[0] in (tmp_path / "replay" / "compare.txt").read_text()


def test_replay_of_the_whole_log_is_identical(recorded: Recorded, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    rc = replay.main([str(recorded.log), "--task", str(ROOT / "tasks/red_blocks"), "--out", str(tmp_path / "replay")])
    out, err = capsys.readouterr()
    assert rc == 0 and "replay: 5 decisions, all identical to the recording" in out and "dropped" not in out, out + err


def test_summary_refuses_a_broken_log_and_says_what_allow_truncated_dropped(
        recorded: Recorded, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    import json

    monkeypatch.chdir(ROOT)
    run = tmp_path / "run"
    run.mkdir()
    path, at, _ = broken(recorded, tmp_path, "cut in the data")
    shutil.move(path, run / "run.lcmlog")
    args = [str(run), "--task", str(ROOT / "tasks/red_blocks"), "--no-video"]
    assert summary.main(args) == 2
    err = capsys.readouterr().err
    assert f"byte {at}: truncated" in err and "--allow-truncated" in err, err
    assert not (run / "summary.json").exists()
    assert summary.main([*args, "--allow-truncated"]) == 0
    s = json.loads((run / "summary.json").read_text())
    size = (run / "run.lcmlog").stat().st_size
    assert s["log"]["whole"] is False and s["log"]["intact_bytes"] == at and s["log"]["dropped_events"] == 1
    assert s["log"]["dropped_bytes"] == size - at and f"byte {at}" in s["log"]["problem"]
    assert s["outcome"]["decisions"] == sum(1 for e in recorded.events if e.channel == "VF_ACTION" and e.offset < at)


def test_replay_help_documents_allow_truncated(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        replay.main(["--help"])
    assert "--allow-truncated" in capsys.readouterr().out

"""vf-sim's run mode over real LCM (udpm) inside a network namespace this test creates:
the command protocol (BUSY/DONE, refused commands), camera frames and truth on their channels,
and a clean stop on SIGTERM.
"""

from __future__ import annotations

import json
import queue
import select
import subprocess
import time
from pathlib import Path
from typing import Any

import lcm
import numpy as np
import pytest

from netns import URL, Netns
from verifsa.core.schema import schema_hash_signed
from verifsa.core.wire import counter, counters
from vf import arm_cmd_t, arm_status_t, image_t, sim_truth_t

from conftest import ROOT  # the `sim` fixture (build/sim/vf-sim) is conftest's
PROPS = ["block_on_table", "block_targeted", "block_red", "block_yellow"]


class Bus:
    """An LCM client inside the namespace that collects what the sim publishes."""

    def __init__(self, ns: Netns) -> None:
        self.status: queue.Queue[arm_status_t] = queue.Queue()
        self.truth: list[sim_truth_t] = []
        self.truth_rx: list[int] = []        # our wall clock when each truth was handled [us]
        self.frames: dict[str, list[image_t]] = {}
        with ns.entered():   # udpm opens its sockets at the first subscribe: do it in here
            self.lc = lcm.LCM(URL)
            self.lc.subscribe("VF_ARM_STATUS", lambda c, d: self.status.put(arm_status_t.decode(d)))
            self.lc.subscribe("VF_SIM_TRUTH", self._on_truth)
            self.lc.subscribe("VF_CAM_.*", lambda c, d: self.frames.setdefault(c, []).append(image_t.decode(d)))
            self.lc.publish("VF_TEST_HELLO", b"")      # and the send socket
        self.seq = 0
        self.sent: dict[int, int] = {}  # seq -> utime of its last send

    def _on_truth(self, channel: str, data: bytes) -> None:
        self.truth.append(sim_truth_t.decode(data))
        self.truth_rx.append(int(time.time() * 1e6))

    def pump(self, seconds: float, until: Any = lambda: False) -> bool:
        """Handle messages for `seconds`, or until until() holds (then True)."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            r, _, _ = select.select([self.lc.fileno()], [], [], min(left, 0.05))
            if r:
                self.lc.handle()
            if until():
                return True
        return False

    def truth_at(self, utime: int, timeout: float = 60.0) -> sim_truth_t:
        """The first truth the sim stamped at or after utime (a status's tick: the sim stamps
        the frames, truth and status of one tick alike, and sends the status first)."""
        assert self.pump(timeout, lambda: bool(self.truth) and self.truth[-1].utime >= utime), \
            f"no truth stamped at or after {utime} within {timeout} s"
        return next(t for t in self.truth if t.utime >= utime)

    def send(self, name: str, action: int, seq: int | None = None, copy: bool = False, session: int = 0) -> int:
        """Send a command; copy: the very datagram sent last under seq again (as a network
        duplicates it: the same bytes, its send time included)."""
        m = arm_cmd_t()
        if seq is None:
            self.seq += 1
            seq = self.seq
        utime = self.sent[seq] if copy else int(time.time() * 1e6)
        m.utime, m.seq, m.action, m.name, m.timeout_ms = utime, seq, action, name, 20000
        m.session = session
        m.sender, m.mac = 1, bytes(32)  # untagged: the sim runs without --key here (tests/test_lcm_auth.py with)
        self.sent[seq] = m.utime
        self.lc.publish("VF_ARM_CMD", m.encode())
        return seq

    def wait_status(self, seq: int, states: set[int], timeout: float = 60.0) -> arm_status_t:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.pump(0.02)
            while not self.status.empty():
                st = self.status.get()
                self.log.append(st)
                if st.seq == seq and st.state in states:
                    # a paced sim stamps the wall clock: never before the command was sent (the
                    # executor rejects such a report), refusals and instant answers included
                    assert st.utime >= self.sent[seq], (seq, st.state, st.utime - self.sent[seq])
                    return st
        raise AssertionError(f"no status {states} for seq {seq}; got {[(s.seq, s.state) for s in self.log]}")

    log: list[arm_status_t] = []


def wait_ready(bus: Bus, timeout: float = 60.0) -> None:
    assert bus.pump(timeout, lambda: bool(bus.truth)), f"the sim published no truth within {timeout} s"


def test_protocol_frames_and_truth_over_lcm(sim: Path) -> None:
    S = arm_status_t
    with Netns("sim") as ns:
        bus = Bus(ns)
        bus.log = []
        proc = ns.popen([str(sim), "--seed", "4", "--red", "1", "--yellow", "1", "--realtime", "3",
                         "--lcm-url", URL], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_ready(bus)

        # a good command: BUSY, then DONE
        s1 = bus.send("target_one_block", 1)
        assert bus.wait_status(s1, {S.BUSY, S.FAILED}).state == S.BUSY
        done = bus.wait_status(s1, {S.DONE, S.FAILED})
        assert done.state == S.DONE and done.error == S.E_NONE

        # refused: repeated seq, unknown action, id that does not match the name
        assert bus.wait_status(bus.send("classify_color", 2, seq=s1), {S.FAILED}).error == S.E_BAD_SEQ
        unknown = bus.wait_status(bus.send("fly", 7), {S.FAILED})
        assert unknown.error == S.E_UNKNOWN_ACTION
        assert bytes(unknown.reason).rstrip(b"\0").decode() == "unknown action 'fly'"
        assert bus.wait_status(bus.send("place_block", 4), {S.FAILED}).error == S.E_UNKNOWN_ACTION

        # busy: classify runs, place sent meanwhile is refused and never runs
        s_cls = bus.send("classify_color", 2)
        assert bus.wait_status(s_cls, {S.BUSY}).state == S.BUSY
        s_busy = bus.send("place_block", 3)
        assert bus.wait_status(s_busy, {S.FAILED}).error == S.E_BUSY
        done = bus.wait_status(s_cls, {S.DONE, S.FAILED})
        assert done.state == S.DONE
        t = bus.truth_at(done.utime)
        assert t.value[1] == 1 and counter(t, "red_in_bin") + counter(t, "yellow_in_bin") == 0
        assert list(counters(t)) == ["red_on_table", "yellow_on_table", "red_in_bin", "yellow_in_bin", "added",
                                     "targeted"]
        colour = "red" if t.value[2] else "yellow"

        # place it: truth counts it in the bin
        s_place = bus.send("place_block", 3)
        done = bus.wait_status(s_place, {S.DONE, S.FAILED})
        assert done.state == S.DONE
        t = bus.truth_at(done.utime)
        assert counter(t, f"{colour}_in_bin") == 1 and counter(t, "targeted") == -1
        assert t.unsafe == (1 if colour == "yellow" else 0) and "in bin" in t.event

        # truth: schema, props, monotonic seq and sim time; a paced run stamps the wall clock
        assert all(x.schema == schema_hash_signed(PROPS) and x.nprops == 4 for x in bus.truth)
        seqs = [x.seq for x in bus.truth]
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
        times = [x.sim_time for x in bus.truth]
        assert times == sorted(times) and times[-1] > 5
        stamps = [x.utime for x in bus.truth]
        assert stamps == sorted(stamps)
        # fresh: the wall clock at the tick, not sim time (at --realtime 3 that runs ahead of it):
        # stamped before it was sent, and some arrived promptly (not every one: the machine may be busy)
        assert all(u <= rx for u, rx in zip(stamps, bus.truth_rx))
        assert min(rx - u for u, rx in zip(stamps, bus.truth_rx)) < 1.0e6

        # frames: both cameras, 320x240 RGB8, 15 per sim second. A frame's stamp is its tick's, the
        # truth of that tick carries the same stamp and the sim time: the rate is in sim time, by seq
        # (udp may drop a frame under load; the sim's rate is what counts), whatever the wall clock did
        assert set(bus.frames) == {"VF_CAM_OVERHEAD", "VF_CAM_WRIST"}
        sim_time = {x.utime: x.sim_time for x in bus.truth}
        for ch, frames in bus.frames.items():
            f = frames[-1]
            assert (f.width, f.height, f.format, f.size) == (320, 240, image_t.RGB8, 320 * 240 * 3)
            img = np.frombuffer(f.data, np.uint8).reshape(240, 320, 3)
            assert img.std() > 5
            assert [x.seq for x in frames] == sorted({x.seq for x in frames})
            timed = [x for x in frames if x.utime in sim_time]
            assert len(timed) >= 0.5 * len(frames), (ch, len(timed), len(frames))
            a, b = timed[0], timed[-1]
            assert sim_time[b.utime] - sim_time[a.utime] > 3, ch
            rate = (b.seq - a.seq) / (sim_time[b.utime] - sim_time[a.utime])
            assert rate == pytest.approx(15, abs=0.5), (ch, rate)

        # every status answers a command; refusals got no BUSY
        busy = {s.seq for s in bus.log if s.state == S.BUSY}
        assert busy == {s1, s_cls, s_place}

        # clean stop on SIGTERM, with a summary
        assert ns.stop(proc) == 0
        out, err = proc.communicate()
        summary = json.loads(out.strip().splitlines()[-1])
        assert summary["type"] == "summary" and summary["accepted"] == 3 and summary["refused"] == 4
        assert summary["publish_errors"] == 0
        assert "stopped (signal)" in err


def test_cross_road_over_lcm_and_duration(sim: Path) -> None:
    S = arm_status_t
    with Netns("simr") as ns:
        bus = Bus(ns)
        bus.log = []
        proc = ns.popen([str(sim), "--scene", "cross_road", "--seed", "1", "--realtime", "4", "--duration", "16",
                         "--fps", "5", "--lcm-url", URL], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                        text=True)
        wait_ready(bus)
        s1 = bus.send("approach_pedestrian_crossing", 1)
        bus.wait_status(s1, {S.DONE, S.FAILED})
        # --duration ends it by itself, after its last tick's truth (read up to it: the messages
        # of a process that has exited can still be on their way through LCM's receive thread)
        assert bus.pump(120, lambda: proc.poll() is not None and bool(bus.truth)
                        and bus.truth[-1].sim_time >= 16 - 0.05), "the sim did not end at --duration 16"
        assert proc.returncode == 0
        assert set(bus.frames) == {"VF_CAM_STREET"}
        assert bus.truth[-1].sim_time == pytest.approx(16, abs=0.05)
        assert any(x.value[0] == 1 for x in bus.truth)
        greens = {x.value[1] for x in bus.truth}
        assert greens == {0, 1}


def test_a_copy_of_a_command_is_answered_never_refused_nor_run_twice(sim: Path) -> None:
    # A network may deliver a datagram twice (make hil-net, duplicate): the copy used to be
    # refused as FAILED E_BAD_SEQ *under the running command's seq*, which the executor must
    # read as that command failing (FAULT). A copy is answered with the latest status instead.
    S = arm_status_t
    with Netns("simd") as ns:
        bus = Bus(ns)
        bus.log = []
        proc = ns.popen([str(sim), "--scene", "cross_road", "--seed", "1", "--realtime", "4", "--fps", "5",
                         "--lcm-url", URL], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_ready(bus)
        s1 = bus.send("approach_pedestrian_crossing", 1)
        assert bus.wait_status(s1, {S.BUSY, S.FAILED}).state == S.BUSY
        bus.send("approach_pedestrian_crossing", 1, seq=s1, copy=True)  # a copy while it runs
        assert bus.wait_status(s1, {S.DONE, S.FAILED}, timeout=30).state == S.DONE
        bus.send("approach_pedestrian_crossing", 1, seq=s1, copy=True)  # a late copy
        assert bus.wait_status(s1, {S.DONE, S.FAILED}).state == S.DONE  # told again: DONE
        assert not [s for s in bus.log if s.seq == s1 and s.state == S.FAILED]
        assert bus.wait_status(bus.send("cross_road", 2, seq=s1), {S.FAILED}).error == S.E_BAD_SEQ  # not a copy
        assert ns.stop(proc) == 0
        out, err = proc.communicate()
        summary = json.loads(out.strip().splitlines()[-1])
        assert summary["accepted"] == 1 and summary["refused"] == 1 and summary["done"] == 1, summary
        assert "repeated" in err


def test_every_status_names_the_session_of_the_command_it_answers(sim: Path) -> None:
    """Issue 25 item 2: the sim's reports, its repeated status (--status-ms) included, carry the
    (session, seq) of the command they answer. A restarted executor (a newer session, seq 1 again)
    never sees its predecessor's DONE of seq 1 under its own session; a refusal names the refused
    command's session."""
    S = arm_status_t
    with Netns("sess2") as ns:
        bus = Bus(ns)
        bus.log = []
        proc = ns.popen([str(sim), "--scene", "cross_road", "--seed", "1", "--realtime", "4", "--fps", "5",
                         "--status-ms", "20", "--lcm-url", URL], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                        text=True)
        wait_ready(bus)
        old = int(time.time() * 1e6)
        new = old + 1000
        done = bus.wait_status(bus.send("approach_pedestrian_crossing", 1, seq=1, session=old), {S.DONE, S.FAILED},
                               timeout=30)
        assert done.state == S.DONE and done.session == old
        # the repeats after it: DONE of (old, 1), stamped later
        assert bus.pump(30, lambda: any(s.utime > done.utime for s in list(bus.status.queue)))
        first_new = len(bus.log)
        busy = bus.wait_status(bus.send("approach_pedestrian_crossing", 1, seq=1, session=new), {S.BUSY, S.FAILED})
        assert busy.state == S.BUSY and busy.session == new
        done2 = bus.wait_status(1, {S.DONE, S.FAILED}, timeout=30)
        while done2.session != new:  # a repeat of the old DONE still queued before the new BUSY
            done2 = bus.wait_status(1, {S.DONE, S.FAILED}, timeout=30)
        assert done2.state == S.DONE
        refused = bus.wait_status(bus.send("cross_road", 2, seq=2, session=old), {S.FAILED})
        assert refused.session == old and refused.error == S.E_BAD_SEQ
        # repeated as the latest status: still the refused command's (session, seq), never the new one's
        assert bus.pump(30, lambda: any(s.utime > refused.utime for s in list(bus.status.queue)))
        while not bus.status.empty():
            bus.log.append(bus.status.get())
        assert ns.stop(proc) == 0
    seen = bus.log
    assert all(s.session == old for s in seen[:first_new] if s.seq == 1), [(s.seq, s.state, s.session) for s in seen]
    i_busy = next(i for i, s in enumerate(seen) if s.session == new)
    # from the new command on: every report of seq 1 is the new session's, the repeats included
    after = [s for s in seen[i_busy:] if s.seq == 1]
    assert after and all(s.session == new for s in after), [(s.seq, s.state, s.session) for s in after]
    assert [s for s in after if s.state == S.DONE], "no repeat of the new DONE"
    late = [s for s in seen if s.utime > refused.utime]
    assert late and all((s.session, s.seq, s.state) == (old, 2, S.FAILED) for s in late), late

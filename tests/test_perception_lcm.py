"""The publish path over real LCM (udpm) inside a network namespace this test creates:
`python -m verifsa.perception run` as a process, frames in, props_t out, bad frames counted, silence
means no messages, SIGTERM ends it cleanly with its counters logged."""

from __future__ import annotations

import os
import queue
import select
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from netns import URL, Netns
from verifsa.perception import synthetic as S
from verifsa.perception.frames import image_t_bytes
from verifsa.core.schema import schema_hash_signed

from conftest import ROOT
PROPS = ["block_on_table", "block_targeted", "block_red", "block_yellow"]
pytestmark = pytest.mark.netns


BASE_US = 1_700_000_000_000_000


def capture_us(seq: int) -> int:
    """The overhead camera's capture time of frame seq (the wrist's is 1 ms later)."""
    return BASE_US + seq * 33_000


def test_run_publishes_props_over_udpm(tmp_path: Path) -> None:
    # What the process promises, not when it says it: a message for every pair of valid frames
    # once every camera is fresh, stamped with the older capture time; nothing for bad frames,
    # nothing in silence, nothing while a camera is silent. Each pair waits for its answer, so
    # no frame is in flight when a "nothing" is checked: perception reads the frames in order,
    # and the answer to a later frame shows every earlier one was handled.
    import lcm
    from vf import props_t

    rng = np.random.default_rng(2)
    over = S.overhead(rng, 2, 0).frames["overhead"]
    wrist = S.wrist(rng, "yellow").frames["wrist"]
    env = dict(os.environ, PYTHONPATH=f"{ROOT}:{ROOT / 'gen' / 'lcmtypes' / 'python'}")
    stale_s = 2.0
    with Netns("perc") as ns:
        proc = ns.popen([sys.executable, "-m", "verifsa.perception", "run", "--task", str(ROOT / "tasks" / "red_blocks"),
                         "--backend", "color", "--lcm-url", URL, "--stale-ms", str(int(stale_s * 1000)),
                         "--log-s", "0.5", "--draw", str(tmp_path / "draw"), "--draw-every", "5"],
                        cwd=ROOT, env=env, stderr=subprocess.PIPE, text=True)
        q: "queue.Queue[Any]" = queue.Queue()
        with ns.entered():   # udpm opens its receive socket at the first subscribe: do it in here
            lc = lcm.LCM(URL)
            lc.subscribe("VF_PROPS", lambda ch, data: q.put(props_t.decode(data)))
            lc.handle_timeout(1)
        got: list[Any] = []
        sent: set[int] = set()   # every capture time sent

        def pump(seconds: float, until: Any = lambda: False) -> bool:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                lc.handle_timeout(20)
                while not q.empty():
                    got.append(q.get())
                if until():
                    return True
                assert proc.poll() is None, f"perception exited: {proc.stderr.read() if proc.stderr else ''}"
            return False

        def answered(seq: int) -> bool:
            return any(m.utime == capture_us(seq) for m in got)

        def frame(channel: str, img: Any, seq: int, late_us: int = 0) -> None:
            sent.add(capture_us(seq) + late_us)
            lc.publish(channel, image_t_bytes(img, capture_us(seq) + late_us, seq))

        def pair(seq: int, bad_wrist: bool = False) -> None:
            frame("VF_CAM_OVERHEAD", over, seq)
            if bad_wrist:  # a malformed frame and a wrong-size one in between, counted and dropped
                lc.publish("VF_CAM_WRIST", b"\x13\x37 not an image")
                lc.publish("VF_CAM_WRIST", image_t_bytes(np.zeros((60, 80, 3), np.uint8), capture_us(seq), seq))
            frame("VF_CAM_WRIST", wrist, seq, 1000)
            assert pump(60, lambda: answered(seq)), f"no props_t for frame pair {seq} within 60 s"

        # pairs until the process answers (it needs a while to start: frames before it listens are lost)
        seq, t0 = 0, time.monotonic()
        while not got:
            assert time.monotonic() - t0 < 120, "no props_t within 120 s"
            seq += 1
            frame("VF_CAM_OVERHEAD", over, seq)
            frame("VF_CAM_WRIST", wrist, seq, 1000)
            pump(2.0, lambda: bool(got))
        seq += 1
        pair(seq)   # answered: every frame before it was handled
        first = len(got)
        for i in range(10):
            seq += 1
            pair(seq, bad_wrist=i == 3)
        assert len(got) - first >= 10
        for m in got:
            assert m.schema == schema_hash_signed(PROPS) and m.nprops == 4
            assert list(m.value[:4]) == [1, 1, 0, 1]          # blocks on table, yellow targeted
            assert m.utime in sent                            # a capture time of the frames, not a clock
        seqs = [m.seq for m in got]
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
        # silence: nothing more is published (every frame sent has been answered)
        n = len(got)
        pump(0.8)
        assert got[n:] == []
        # one camera alone (the wrist camera silent for longer than stale_s): nothing; then a pair,
        # and the one answer is that pair's, stamped with its older (overhead) capture time
        time.sleep(stale_s + 0.5)   # the wrist's last frame was handled before its answer came
        for i in range(5):
            seq += 1
            frame("VF_CAM_OVERHEAD", over, seq)
        seq += 1
        pair(seq)
        assert [m.utime for m in got[n:]] == [capture_us(seq)]
        rc = ns.stop(proc)
        assert proc.stderr is not None
        err = proc.stderr.read()
        assert rc == 0, err
    assert "perception: stopped:" in err
    final = err.split("perception: stopped:")[1].splitlines()[0]
    assert "malformed=1" in final and "wrong_size=1" in final
    withheld = int(final.split("withheld=")[1].split()[0])
    assert withheld >= 6                 # the five overhead frames alone and the pair's first
    assert list((tmp_path / "draw").glob("props_*.png"))


def test_one_capture_gives_one_decision_at_most_over_udpm(tmp_path: Path) -> None:
    """Issue 24 item 1: perception and vf-exec over udpm, fed captures as the sim sends them (one
    stamp for both cameras of a tick, overhead first). Every props message must come from a capture
    no earlier message used, so the executor decides at most once per capture. The scene (an
    empty table) keeps the controller in q1 on its noop edge: every props message accepted is a
    decision, none is ignored behind an action."""
    import lcm
    from vf import action_t, props_t
    from runtime_support import build_exec, run_cmd, task_case, write

    task, c = task_case("red_blocks")
    exe = build_exec(write(c, tmp_path / "table", task=task))
    rng = np.random.default_rng(5)
    over = S.overhead(rng, 0, 0).frames["overhead"]     # no block: block_on_table F, q1 stays (noop)
    wrist = S.wrist(rng, None).frames["wrist"]
    env = dict(os.environ, PYTHONPATH=f"{ROOT}:{ROOT / 'gen' / 'lcmtypes' / 'python'}")
    props: dict[int, int] = {}       # props seq -> capture time
    decided: list[int] = []          # props seq of every decision, in order
    with Netns("percdec") as ns:
        per = ns.popen([sys.executable, "-m", "verifsa.perception", "run", "--task", str(ROOT / "tasks" / "red_blocks"),
                        "--backend", "color", "--lcm-url", URL, "--stale-ms", "600000", "--log-s", "60"],
                       cwd=ROOT, env=env, stderr=subprocess.PIPE, text=True)
        exec_ = ns.popen(run_cmd(exe, "--lcm-url", URL, "--stale-ms", "600000", "--max-skew-ms", "0", "-q"),
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        with ns.entered():
            lc = lcm.LCM(URL)
            lc.subscribe("VF_PROPS", lambda ch, d: props.__setitem__(props_t.decode(d).seq, props_t.decode(d).utime))
            lc.subscribe("VF_ACTION", lambda ch, d: decided.append(action_t.decode(d).props_seq))
            lc.handle_timeout(1)

        def pump(seconds: float, until: Any) -> bool:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                lc.handle_timeout(20)
                if until():
                    return True
                assert per.poll() is None and exec_.poll() is None, "perception or vf-exec exited"
            return False

        def decided_on(utime: int) -> bool:
            return any(props.get(s) == utime for s in decided)

        def capture(seq: int) -> None:   # one tick of a paced sim: one stamp for every camera
            lc.publish("VF_CAM_OVERHEAD", image_t_bytes(over, capture_us(seq), seq))
            lc.publish("VF_CAM_WRIST", image_t_bytes(wrist, capture_us(seq), seq))

        seq, t0 = 0, time.monotonic()   # until both processes listen (frames before that are lost)
        while not decided:
            assert time.monotonic() - t0 < 120, "no decision within 120 s"
            seq += 1
            capture(seq)
            pump(2.0, lambda: bool(decided))
        first = seq + 1
        for _ in range(12):
            seq += 1
            capture(seq)
            assert pump(60, lambda: decided_on(capture_us(seq))), f"no decision on capture {seq} within 60 s"
        # the decision on the last capture came after every earlier input was handled
        ns.stop(exec_)
        ns.stop(per)
    later = [props[s] for s in decided if s in props and props[s] >= capture_us(first)]
    assert len(later) == len(set(later)), \
        f"captures decided on more than once: {sorted(u for u in set(later) if later.count(u) > 1)}"
    assert set(later) == {capture_us(k) for k in range(first, seq + 1)}

"""The publish path over real LCM (udpm) inside a network namespace this test creates:
`python -m perception run` as a process, frames in, props_t out, bad frames counted, silence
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
from perception import synthetic as S
from perception.frames import image_t_bytes
from synth.schema import schema_hash_signed

ROOT = Path(__file__).resolve().parents[1]
PROPS = ["block_on_table", "block_targeted", "block_red", "block_yellow"]
pytestmark = pytest.mark.netns


def _drain(lc: Any, q: "queue.Queue[Any]", seconds: float) -> list[Any]:
    end, out = time.monotonic() + seconds, []
    while time.monotonic() < end:
        lc.handle_timeout(20)
    while not q.empty():
        out.append(q.get())
    return out


def test_run_publishes_props_over_udpm(tmp_path: Path) -> None:
    import lcm
    from vf import props_t

    rng = np.random.default_rng(2)
    over = S.overhead(rng, 2, 0).frames["overhead"]
    wrist = S.wrist(rng, "yellow").frames["wrist"]
    env = dict(os.environ, PYTHONPATH=f"{ROOT}:{ROOT / 'gen' / 'lcmtypes' / 'python'}")
    with Netns("perc") as ns:
        proc = ns.popen([sys.executable, "-m", "perception", "run", "--task", str(ROOT / "tasks" / "red_blocks"),
                         "--backend", "color", "--lcm-url", URL, "--stale-ms", "400", "--log-s", "0.5",
                         "--draw", str(tmp_path / "draw"), "--draw-every", "5"],
                        cwd=ROOT, env=env, stderr=subprocess.PIPE, text=True)
        q: "queue.Queue[Any]" = queue.Queue()
        with ns.entered():   # udpm opens its receive socket at the first subscribe: do it in here
            lc = lcm.LCM(URL)
            lc.subscribe("VF_PROPS", lambda ch, data: q.put(props_t.decode(data)))
            lc.handle_timeout(1)
        # send frame pairs until the process answers (it needs a moment to start)
        seq, t0 = 0, time.monotonic()
        got: list[Any] = []
        while not got and time.monotonic() - t0 < 20:
            seq += 1
            ut = 1_700_000_000_000_000 + seq * 33_000
            lc.publish("VF_CAM_OVERHEAD", image_t_bytes(over, ut, seq))
            lc.publish("VF_CAM_WRIST", image_t_bytes(wrist, ut + 1000, seq))
            got = _drain(lc, q, 0.05)
        assert got, f"no props_t within 20 s; stderr: {proc.stderr.read() if proc.stderr and proc.poll() is not None else ''}"
        # a burst of good frames, with a malformed one and a wrong-size one in between
        for i in range(10):
            seq += 1
            ut = 1_700_000_000_000_000 + seq * 33_000
            lc.publish("VF_CAM_OVERHEAD", image_t_bytes(over, ut, seq))
            if i == 3:
                lc.publish("VF_CAM_WRIST", b"\x13\x37 not an image")
                lc.publish("VF_CAM_WRIST", image_t_bytes(np.zeros((60, 80, 3), np.uint8), ut, seq))
            lc.publish("VF_CAM_WRIST", image_t_bytes(wrist, ut + 1000, seq))
            time.sleep(0.01)
        got += _drain(lc, q, 0.5)
        assert len(got) >= 10
        for m in got:
            assert m.schema == schema_hash_signed(PROPS) and m.nprops == 4
            assert list(m.value[:4]) == [1, 1, 0, 1]          # blocks on table, yellow targeted
        seqs = [m.seq for m in got]
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
        last = got[-1]
        assert last.utime == 1_700_000_000_000_000 + seq * 33_000   # the older (overhead) capture time
        # silence: nothing more is published
        assert _drain(lc, q, 0.8) == []
        # one camera alone (the wrist camera silent for > 400 ms): still nothing
        for i in range(5):
            seq += 1
            lc.publish("VF_CAM_OVERHEAD", image_t_bytes(over, 1_700_000_000_000_000 + seq * 33_000, seq))
            time.sleep(0.01)
        assert _drain(lc, q, 0.5) == []
        rc = ns.stop(proc)
        assert proc.stderr is not None
        err = proc.stderr.read()
        assert rc == 0, err
    assert "perception: stopped:" in err
    final = err.split("perception: stopped:")[1].splitlines()[0]
    assert "malformed=1" in final and "wrong_size=1" in final and "withheld=" in final
    assert list((tmp_path / "draw").glob("props_*.png"))

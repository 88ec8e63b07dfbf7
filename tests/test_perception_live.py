"""End to end over real udpm in a network namespace: vf-sim renders the red_blocks scene, the
perception process scores its frames, and the published props agree with the sim's truth of
the same capture time, before and after the arm targets a block and classifies its colour.

A paced sim stamps the frames and the truth of one tick with one wall-clock stamp (sim/vfsim.h),
and a props message carries the older capture time of its frames: each props is matched to the
truth with exactly its utime, whatever the scheduling did to when they were sent or read."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from netns import URL, Netns
from verifsa.core.schema import schema_hash_signed

from conftest import ROOT
SIM = ROOT / "build" / "sim" / "vf-sim"
PROPS = ["block_on_table", "block_targeted", "block_red", "block_yellow"]
pytestmark = pytest.mark.netns


def test_props_follow_the_sim_truth(tmp_path: Path) -> None:
    import lcm
    from vf import arm_cmd_t, arm_status_t, props_t, sim_truth_t

    if not SIM.is_file():
        pytest.skip("build/sim/vf-sim is not built")
    env = dict(os.environ, PYTHONPATH=f"{ROOT}:{ROOT / 'gen' / 'lcmtypes' / 'python'}")
    props: list[Any] = []
    truth: dict[int, Any] = {}
    status: list[Any] = []
    with Netns("perclive") as ns:
        sim = ns.popen([str(SIM), "run", "--scene", "red_blocks", "--seed", "4", "--variation", "on",
                        "--realtime", "2", "--lcm-url", URL], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        per = ns.popen([sys.executable, "-m", "verifsa.perception", "run", "--task", str(ROOT / "tasks" / "red_blocks"),
                        "--lcm-url", URL, "--log-s", "1", "--draw", str(tmp_path / "draw"),
                        "--draw-every", "15"], cwd=ROOT, env=env, stderr=subprocess.PIPE, text=True)
        with ns.entered():
            lc = lcm.LCM(URL)
            lc.subscribe("VF_PROPS", lambda ch, d: props.append(props_t.decode(d)))
            lc.subscribe("VF_SIM_TRUTH", lambda ch, d: truth.__setitem__(sim_truth_t.decode(d).utime, sim_truth_t.decode(d)))
            lc.subscribe("VF_ARM_STATUS", lambda ch, d: status.append(arm_status_t.decode(d)))

        def pump(seconds: float, until: Any = lambda: False) -> bool:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                lc.handle_timeout(20)
                if until():
                    return True
            return False

        def command(seq: int, action: int, name: str) -> int:
            m = arm_cmd_t()
            m.utime, m.seq, m.action, m.name, m.timeout_ms = int(time.time() * 1e6), seq, action, name, 20000
            m.sender, m.mac = 1, bytes(32)  # untagged: this sim runs without --key
            lc.publish("VF_ARM_CMD", m.encode())
            end = time.monotonic() + 120
            while time.monotonic() < end:
                pump(0.05)
                done = [s for s in status if s.seq == seq and s.state in (2, 3)]
                if done:
                    assert done[0].state == 2, bytes(done[0].reason).rstrip(b"\0")
                    return int(done[0].utime)
            raise AssertionError(f"no DONE for {name}")

        ok = pump(120, lambda: len(props) >= 10)
        assert ok, per.stderr.read() if per.poll() is not None and per.stderr else f"{len(props)} props in 120 s"
        done1 = command(1, 1, "target_one_block")
        done2 = command(2, 2, "classify_color")
        # frames captured after classify_color finished, and their truth
        assert pump(120, lambda: sum(m.utime > done2 and m.utime in truth for m in props) >= 5), \
            "no props captured after classify_color finished"
        ns.stop(per)
        ns.stop(sim)
    assert all(m.schema == schema_hash_signed(PROPS) and m.nprops == 4 for m in props)
    seqs = [m.seq for m in props]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    # the truth of each props' capture tick (udp may lose a truth message under load: those
    # props are not judged, and most must be)
    matched = [(m, truth[m.utime]) for m in props if m.utime in truth]
    assert len(matched) >= 0.8 * len(props), (len(matched), len(props))
    certain = [(int(v), int(t)) for m, tr in matched for v, t in zip(m.value[:4], tr.value[:4]) if v != 2]
    right = sum(v == t for v, t in certain)
    assert right >= 0.97 * len(certain), (right, len(certain))
    after = [(m, tr) for m, tr in matched if m.utime > done2]
    assert after, "no props captured after classify_color finished"
    m, tr = after[-1]
    assert tr.value[1] == 1 and m.value[1] == 1        # the targeted block is seen under the camera
    colour = 2 if tr.value[2] else 3
    assert m.value[colour] == 1 and m.value[5 - colour] == 0
    assert done1 < done2
    assert list((tmp_path / "draw").glob("props_*.png"))    # the fig: arm-obs drawings of the run

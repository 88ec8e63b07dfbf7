"""`verifsa export LOG --mcap OUT` (deploy/export_mcap.py): the MCAP file is read back with the
mcap library's reader and checked against the LCM log it came from: topics, Foxglove schema
names and encodings, message counts per channel, log and publish times, and the content of the
decisions and props. tests/test_view.py runs the same check on the log of a real run."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

from verifsa.core.authkey import seal

from conftest import ROOT
TOPIC = {"VF_PROPS": ["/props"], "VF_EXEC_STATUS": ["/executor/status", "/controller/state"],
         "VF_ACTION": ["/executor/decision"], "VF_ARM_CMD": ["/arm/command"], "VF_ARM_STATUS": ["/arm/status"],
         "VF_SIM_TRUTH": ["/sim/truth"]}
SCHEMA = {"/props": "verifsa.Props", "/executor/status": "verifsa.ExecStatus",
          "/controller/state": "verifsa.ControllerState", "/executor/decision": "verifsa.Decision",
          "/arm/command": "verifsa.ArmCommand", "/arm/status": "verifsa.ArmStatus", "/sim/truth": "verifsa.SimTruth"}


def topics_of(channel: str) -> list[str]:
    if channel.startswith("VF_CAM_"):
        cam = channel[len("VF_CAM_"):].lower()
        return [f"/camera/{cam}/image", f"/camera/{cam}/detections"]
    return TOPIC.get(channel, [])


def check_mcap(log: Path, out: Path, decodable: set[int] | None = None) -> dict[str, list[Any]]:
    """Compare out with log; returns the decoded JSON messages per topic. decodable: the indexes
    of the log's events that decode (default all)."""
    import lcm
    from mcap.reader import make_reader

    from verifsa.synth.fsa import Controller
    from vf import action_t, props_t

    c = Controller.load(ROOT / "gen/red_blocks/controller.json")
    want: dict[str, list[tuple[int, Any]]] = {}
    for i, ev in enumerate(lcm.EventLog(str(log), "r")):
        if decodable is not None and i not in decodable:
            continue
        for t in topics_of(ev.channel):
            want.setdefault(t, []).append((int(ev.timestamp), ev))
    got: dict[str, list[Any]] = {}
    times: dict[str, list[tuple[int, int]]] = {}
    with out.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        for ch in summary.channels.values():
            sch = summary.schemas[ch.schema_id]
            assert ch.message_encoding == "json" and sch.encoding == "jsonschema"
            doc = json.loads(sch.data)
            assert doc["title"] == sch.name and doc["type"] == "object"
            if ch.topic.endswith("/image"):
                assert sch.name == "foxglove.CompressedImage"
            elif ch.topic.endswith("/detections"):
                assert sch.name == "foxglove.ImageAnnotations"
            else:
                assert sch.name == SCHEMA[ch.topic], ch.topic
        assert {ch.topic for ch in summary.channels.values()} == set(want)
        counts = {summary.channels[k].topic: v for k, v in summary.statistics.channel_message_counts.items()}
        assert counts == {t: len(v) for t, v in want.items()}
        for _, ch, msg in reader.iter_messages(log_time_order=False):
            got.setdefault(ch.topic, []).append(json.loads(msg.data))
            times.setdefault(ch.topic, []).append((msg.log_time, msg.publish_time))
    for topic, evs in want.items():
        assert [lt for lt, _ in times[topic]] == [t * 1000 for t, _ in evs], topic   # the log's receive times
    for (_t, ev), m, (_, pub) in zip(want["/executor/decision"], got["/executor/decision"],
                                    times["/executor/decision"]):
        a = action_t.decode(ev.data)
        assert (m["seq"], m["from"], m["to"], m["kind"]) == (a.seq, c.states[a.state_from].name,
                                                             c.states[a.state_to].name, a.kind)
        assert pub == a.utime * 1000
    for (_t2, ev), m in zip(want["/props"], got["/props"]):
        p = props_t.decode(ev.data)
        assert list(m["values"].values()) == ["FTU"[v] for v in p.value[: p.nprops]]
        assert list(m["values"]) == list(c.props)
    for topic in [t for t in got if t.endswith("/image")]:
        assert all(m["format"] == "jpeg" and m["data"] for m in got[topic])
    return got


def _log(path: Path) -> list[int]:
    """A log with every channel the stack records (the frames from perception's synthetic
    scenes), in LCM's own format; a VF_PROPS message is garbage and a VF_EXEC_STATUS one cut
    short (returns their indexes), and the third props message is certain and wrong (the truth
    has a block on the table): an A1 violation, acted on in q1."""
    import lcm
    from vf import action_t, arm_cmd_t, arm_status_t, exec_status_t, props_t, sim_truth_t

    from verifsa.perception import synthetic as S
    from verifsa.perception.frames import image_t_bytes

    rng = np.random.default_rng(3)
    log = lcm.EventLog(str(path), "w", overwrite=True)
    t0 = 1_800_000_000_000_000
    n = 0
    bad: list[int] = []
    for k in range(6):
        t = t0 + k * 100_000
        for cam, img in (("OVERHEAD", S.overhead(rng, 2, 1).frames["overhead"]),
                         ("WRIST", S.wrist(rng, "red").frames["wrist"])):
            log.write_event(t + 1, f"VF_CAM_{cam}", image_t_bytes(img, t, k + 1))
            n += 1
        p = props_t()
        p.utime, p.seq, p.nprops = t, k + 1, 4
        p.value = [0 if k == 2 else 1, 1 if k else 2, 1, 0] + [0] * 28   # k = 2: no block, says perception
        p.score = [0.9, 0.9 if k else 0.6, 0.9, 0.1] + [0.0] * 28
        log.write_event(t + 2000, "VF_PROPS", seal(p, "VF_PROPS", None, 100))
        n += 1
        s = exec_status_t()
        s.utime, s.state, s.mode, s.n_certain, s.p_min, s.bound = t + 3000, min(k, 1), 0, k, 0.99, 0.99 ** k
        s.fault = b"\0" * 64
        log.write_event(t + 3000, "VF_EXEC_STATUS", seal(s, "VF_EXEC_STATUS", None, 1))
        n += 1
        if k == 4:   # cut short: the right type, too few bytes
            log.write_event(t + 3100, "VF_EXEC_STATUS", seal(s, "VF_EXEC_STATUS", None, 1)[:-40])  # into the fields before the tag
            bad.append(n)
            n += 1
        a = action_t()
        a.utime, a.seq, a.props_seq = t + 2500, k + 1, k + 1
        a.state_from, a.state_to, a.edge, a.action, a.kind = (0, 0, -1, 0, 1) if k == 0 else (0, 1, 0, 1, 0)
        log.write_event(t + 2600, "VF_ACTION", seal(a, "VF_ACTION", None, 1))
        n += 1
        if k == 3:
            cmd = arm_cmd_t()
            cmd.utime, cmd.seq, cmd.action, cmd.name, cmd.timeout_ms = t + 2700, 1, 1, "target_one_block", 20000
            log.write_event(t + 2700, "VF_ARM_CMD", seal(cmd, "VF_ARM_CMD", None, 1))
            st = arm_status_t()
            st.utime, st.seq, st.state, st.reason = t + 2800, 1, 1, b"\0" * 64
            log.write_event(t + 2800, "VF_ARM_STATUS", seal(st, "VF_ARM_STATUS", None, 2))
            log.write_event(t + 2900, "VF_PROPS", b"\x01\x02 not a props_t")
            bad.append(n + 2)
            n += 3
        tr = sim_truth_t()
        tr.utime, tr.seq, tr.nprops, tr.value, tr.event = t, k + 1, 4, [1, 1, 1, 0] + [0] * 28, ""
        tr.ncounters, tr.counter_name, tr.counter = 1, ["targeted"], [-1]
        log.write_event(t + 4000, "VF_SIM_TRUTH", tr.encode())
        n += 1
    log.close()
    return bad


def test_export_writes_foxglove_mcap_that_matches_the_log(tmp_path: Path) -> None:
    log = tmp_path / "run.lcmlog"
    bad = _log(log)
    out = tmp_path / "run.mcap"
    r = subprocess.run([sys.executable, "-m", "verifsa.synth", "export", str(log), "--mcap", str(out), "--task",
                        "tasks/red_blocks"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "skipped an undecodable VF_PROPS message" in r.stderr      # said, not written, not fatal
    assert "skipped an undecodable VF_EXEC_STATUS message" in r.stderr
    assert not (tmp_path / "run.mcap.part").exists()
    import lcm
    n = sum(1 for _ in lcm.EventLog(str(log), "r"))
    got = check_mcap(log, out, decodable=set(range(n)) - set(bad))
    assert [m["state"] for m in got["/controller/state"]] == ["q1"] + ["q2"] * 5
    assert got["/executor/decision"][0]["kind_name"] == "UNC"
    assert any(m["points"] for m in got["/camera/overhead/detections"])   # the blocks, boxed
    # a log that is not there: one line, exit 2, nothing written
    r = subprocess.run([sys.executable, "-m", "verifsa.synth", "export", str(tmp_path / "nope.lcmlog"), "--mcap",
                        str(tmp_path / "x.mcap")], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "no log at" in r.stderr and not (tmp_path / "x.mcap").exists()

"""`verifsa export LOG --mcap OUT.mcap`: a run's LCM log as MCAP with Foxglove's well-known
schemas, so Foxglove or Lichtblick open it with no plugin.

Topics (JSON messages, each channel with its JSON Schema):
  /camera/<cam>/image        foxglove.CompressedImage (JPEG of the recorded frame)
  /camera/<cam>/detections   foxglove.ImageAnnotations (the task's backend scores the frame again,
                             as camera.mp4 does: boxes coloured by the latest published value)
  /props                     verifsa.Props: every prop as T/F/U with its score, and t, f
  /executor/status           verifsa.ExecStatus: every exec_status_t field, by name
  /executor/decision         verifsa.Decision: each action_t, with state and action names
  /controller/state          verifsa.ControllerState: state and mode (for a State Transitions panel)
  /arm/command, /arm/status  verifsa.ArmCommand, verifsa.ArmStatus
  /sim/truth                 verifsa.SimTruth
Every message's log_time is the LCM log's receive time; publish_time is the message's own utime.
The file is written beside OUT and moved into place only when complete.
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import struct
import sys
from pathlib import Path
from typing import Any, Sequence

from verifsa.core.errors import VerifsaError
from verifsa.synth.fsa import Controller

from verifsa.core.wire import ARM_STATES, KINDS, MODES, letter

from .view.model import ROOT, fields_of, thresholds

_TIME = {"type": "object", "title": "time", "properties": {
    "sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}}
_COLOR = {"title": "foxglove.Color", "type": "object",
          "properties": {k: {"type": "number"} for k in ("r", "g", "b", "a")}}
_POINT = {"title": "foxglove.Point2", "type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}}}
COMPRESSED_IMAGE = {"title": "foxglove.CompressedImage", "description": "A compressed image", "type": "object",
                    "properties": {"timestamp": _TIME, "frame_id": {"type": "string"},
                                   "data": {"type": "string", "contentEncoding": "base64"},
                                   "format": {"type": "string"}}}
IMAGE_ANNOTATIONS = {
    "title": "foxglove.ImageAnnotations", "description": "Array of annotations for a 2D image", "type": "object",
    "properties": {
        "circles": {"type": "array", "items": {"title": "foxglove.CircleAnnotation", "type": "object", "properties": {
            "timestamp": _TIME, "position": _POINT, "diameter": {"type": "number"}, "thickness": {"type": "number"},
            "fill_color": _COLOR, "outline_color": _COLOR}}},
        "points": {"type": "array", "items": {"title": "foxglove.PointsAnnotation", "type": "object", "properties": {
            "timestamp": _TIME, "type": {"title": "foxglove.PointsAnnotationType", "oneOf": [
                {"title": n, "const": i} for i, n in enumerate(("UNKNOWN", "POINTS", "LINE_LOOP", "LINE_STRIP",
                                                                "LINE_LIST"))]},
            "points": {"type": "array", "items": _POINT}, "outline_color": _COLOR,
            "outline_colors": {"type": "array", "items": _COLOR}, "fill_color": _COLOR,
            "thickness": {"type": "number"}}}},
        "labels": {"type": "array", "items": {"title": "foxglove.TextAnnotation", "type": "object", "properties": {
            "timestamp": _TIME, "position": _POINT, "text": {"type": "string"}, "font_size": {"type": "number"},
            "text_color": _COLOR, "background_color": _COLOR}}}}}
VALUE_RGBA = {0: (0.86, 0.16, 0.16, 1.0), 1: (0.16, 0.67, 0.16, 1.0), 2: (0.94, 0.63, 0.0, 1.0)}


def _time(us: int) -> dict[str, int]:
    return {"sec": us // 1_000_000, "nsec": (us % 1_000_000) * 1000}


def _schema_of(title: str, sample: dict[str, Any]) -> dict[str, Any]:
    """A JSON Schema from one message's fields (so fields added to a message come along)."""
    def typ(v: Any) -> dict[str, Any]:
        if isinstance(v, bool):
            return {"type": "boolean"}
        if isinstance(v, int):
            return {"type": "integer"}
        if isinstance(v, float):
            return {"type": "number"}
        if isinstance(v, list):
            return {"type": "array", "items": typ(v[0]) if v else {}}
        if isinstance(v, dict):
            return {"type": "object", "properties": {k: typ(x) for k, x in v.items()}}
        return {"type": "string"}
    return {"title": title, "type": "object", "properties": {k: typ(v) for k, v in sample.items()}}


class _Out:
    def __init__(self, writer: Any) -> None:
        self.w = writer
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.seq: dict[str, int] = {}

    def put(self, topic: str, schema: dict[str, Any], msg: dict[str, Any], log_us: int, pub_us: int) -> None:
        name = str(schema["title"])
        if name not in self.schemas:
            self.schemas[name] = self.w.register_schema(name=name, encoding="jsonschema",
                                                        data=json.dumps(schema).encode())
        if topic not in self.channels:
            self.channels[topic] = self.w.register_channel(topic=topic, message_encoding="json",
                                                           schema_id=self.schemas[name])
        self.seq[topic] = self.seq.get(topic, 0) + 1
        self.w.add_message(channel_id=self.channels[topic], log_time=log_us * 1000, data=json.dumps(msg).encode(),
                           publish_time=max(0, pub_us) * 1000, sequence=self.seq[topic])


class _Exporter:
    """One log's messages as MCAP topics: one method per LCM channel, each taking the receive
    time t [us] and the message bytes. The cameras' boxes are coloured by the latest props."""

    def __init__(self, out: _Out, c: Controller, th: dict[str, float], backend: Any) -> None:
        self.o, self.c, self.th, self.backend = out, c, th, backend
        self.names = dict(zip(c.action_ids, c.actions))
        self.last_values: list[int] = [2] * len(c.props)

    def state(self, q: int) -> str:
        return self.c.states[q].name if 0 <= q < len(self.c.states) else f"?{q}"

    def camera(self, cam: str, t: int, data: bytes) -> None:
        import cv2
        import numpy as np
        from vf import image_t
        img = image_t.decode(data)
        if not (img.format == 0 and img.size == img.width * img.height * 3):
            return
        rgb = np.frombuffer(bytes(img.data), np.uint8).reshape(img.height, img.width, 3)
        ok, jpg = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        if not ok:
            return
        self.o.put(f"/camera/{cam}/image", COMPRESSED_IMAGE,
                   {"timestamp": _time(img.utime), "frame_id": cam, "format": "jpeg",
                    "data": base64.b64encode(bytes(jpg)).decode()}, t, img.utime)
        if cam in self.backend.cameras:
            self.detections(cam, t, img.utime, self.backend.score(cam, rgb))

    def detections(self, cam: str, t: int, utime: int, res: Any) -> None:
        pts, labels = [], []
        for d in res.detections:
            k = self.c.props.index(d.prop) if d.prop in self.c.props else -1
            r, g, b, al = VALUE_RGBA[self.last_values[k] if k >= 0 else 2]
            x0, y0, x1, y1 = d.box
            pts.append({"timestamp": _time(utime), "type": 2, "thickness": 1.0,
                        "points": [{"x": x0, "y": y0}, {"x": x1, "y": y0},
                                   {"x": x1, "y": y1}, {"x": x0, "y": y1}],
                        "outline_color": {"r": r, "g": g, "b": b, "a": al},
                        "outline_colors": [], "fill_color": {"r": 0, "g": 0, "b": 0, "a": 0}})
            labels.append({"timestamp": _time(utime), "position": {"x": x0, "y": max(0, y0 - 3)},
                           "text": f"{d.label} {d.score:.2f}", "font_size": 10.0,
                           "text_color": {"r": r, "g": g, "b": b, "a": al},
                           "background_color": {"r": 1, "g": 1, "b": 1, "a": 0.6}})
        self.o.put(f"/camera/{cam}/detections", IMAGE_ANNOTATIONS,
                   {"circles": [], "points": pts, "labels": labels}, t, utime)

    def props(self, t: int, data: bytes) -> None:
        from vf import props_t
        c, m = self.c, props_t.decode(data)
        n = max(0, min(m.nprops, len(c.props)))
        self.last_values = [int(v) for v in m.value[:n]] + [2] * (len(c.props) - n)
        msg = {"seq": m.seq, "utime": m.utime, "t": self.th["t"], "f": self.th["f"],
               "values": {p: letter(v) for p, v in zip(c.props, m.value[:n])},
               "scores": {p: float(s) for p, s in zip(c.props, m.score[:n])}}
        self.o.put("/props", _schema_of("verifsa.Props", msg), msg, t, m.utime)

    def exec_status(self, t: int, data: bytes) -> None:
        from vf import exec_status_t
        s = fields_of(exec_status_t.decode(data))
        s["mode_name"] = MODES.get(s.get("mode", -1), str(s.get("mode")))
        s["state_name"] = self.state(int(s.get("state", -1)))
        self.o.put("/executor/status", _schema_of("verifsa.ExecStatus", s), s, t, int(s.get("utime", 0)))
        cs = {"state": s["state_name"], "state_id": s.get("state"), "mode": s["mode_name"]}
        self.o.put("/controller/state", _schema_of("verifsa.ControllerState", cs), cs, t, int(s.get("utime", 0)))

    def action(self, t: int, data: bytes) -> None:
        from vf import action_t
        a = fields_of(action_t.decode(data))
        a.update({"kind_name": KINDS.get(a["kind"], str(a["kind"])), "from": self.state(a["state_from"]),
                  "to": self.state(a["state_to"]), "action_name": self.names.get(a["action"], f"#{a['action']}")})
        self.o.put("/executor/decision", _schema_of("verifsa.Decision", a), a, t, a["utime"])

    def arm_cmd(self, t: int, data: bytes) -> None:
        from vf import arm_cmd_t
        m = fields_of(arm_cmd_t.decode(data))
        self.o.put("/arm/command", _schema_of("verifsa.ArmCommand", m), m, t, m["utime"])

    def arm_status(self, t: int, data: bytes) -> None:
        from vf import arm_status_t
        m = fields_of(arm_status_t.decode(data))
        m["state_name"] = ARM_STATES.get(m["state"], str(m["state"]))
        self.o.put("/arm/status", _schema_of("verifsa.ArmStatus", m), m, t, m["utime"])

    def truth(self, t: int, data: bytes) -> None:
        from vf import sim_truth_t
        tr = sim_truth_t.decode(data)
        m = fields_of(tr)
        m["values"] = {p: int(v) for p, v in zip(self.c.props, tr.value[: tr.nprops])}
        self.o.put("/sim/truth", _schema_of("verifsa.SimTruth", m), m, t, m["utime"])

    def message(self, ch: str, t: int, data: bytes) -> None:
        if ch.startswith("VF_CAM_"):
            self.camera(ch[len("VF_CAM_"):].lower(), t, data)
            return
        handler = {"VF_PROPS": self.props, "VF_EXEC_STATUS": self.exec_status, "VF_ACTION": self.action,
                   "VF_ARM_CMD": self.arm_cmd, "VF_ARM_STATUS": self.arm_status, "VF_SIM_TRUTH": self.truth}.get(ch)
        if handler is not None:
            handler(t, data)


def export(log_path: Path, out_path: Path, task_arg: str = "") -> dict[str, int]:
    """Write out_path; return the messages written per topic."""
    import lcm
    from mcap.writer import Writer

    from verifsa.perception import task_io
    from verifsa.perception.backend import make_backend

    from .view.server import task_for_log

    task = task_for_log(log_path, task_arg)
    gen = ROOT / "gen" / task.root.resolve().name
    if not (gen / "controller.json").is_file():
        raise VerifsaError(f"{gen}/controller.json is missing: make gen TASK={task.root}")
    c = Controller.load(gen / "controller.json")
    _, scene = task_io.load(str(task.root))
    backend = make_backend(task.perception.backend, scene, list(c.props))
    tmp = out_path.with_name(out_path.name + ".part")
    log = lcm.EventLog(str(log_path), "r")
    try:
        with tmp.open("wb") as f:
            w = Writer(f)
            w.start(profile="", library="verifsa export")
            o = _Out(w)
            ex = _Exporter(o, c, thresholds(task), backend)
            for ev in log:
                try:
                    ex.message(ev.channel, int(ev.timestamp), ev.data)
                except (ValueError, IndexError, struct.error) as e:
                    print(f"export: skipped an undecodable {ev.channel[:80]} message: {str(e)[:200]}", file=sys.stderr)
            w.finish()  # type: ignore[no-untyped-call]
        os.replace(tmp, out_path)
    finally:
        log.close()
        if tmp.exists():
            tmp.unlink()
    return dict(o.seq)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="verifsa export", description=__doc__.splitlines()[0] if __doc__ else "")
    p.add_argument("log", type=Path, help="logs/<run>/run.lcmlog")
    p.add_argument("--mcap", type=Path, required=True, help="the MCAP file to write")
    p.add_argument("--task", default="", help="the run's task package (default: from the run's summary.json)")
    a = p.parse_args(argv)
    try:
        if not a.log.is_file():
            raise VerifsaError(f"no log at {str(a.log)[:200]!r}")
        counts = export(a.log, a.mcap, a.task)
    except (VerifsaError, OSError) as e:
        print(f"export: error: {e}", file=sys.stderr)
        return 2
    print(f"export: wrote {a.mcap}: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""What the view shows, as JSON: the run's meta data (controller, diagram, thresholds) and one
event per LCM message, the same for a live run and for a recorded log.

Events carry `t`, the time the message was received (the log's timestamp, or the wall clock
live) in microseconds, and `k`, their kind. Messages are read by field name, so fields added
to the messages later (a calibration digest, more rej_* counters) are shown without changes
here. A message that cannot be decoded becomes a `bad` event that quotes its channel.

With the deployment key (core/authkey.py), every tagged message (one with a `mac` field: props,
actions, arm commands and reports, executor status) is checked first: one whose tag is missing
or wrong is never shown as what it claims to be; it becomes a `spoofed` event (channel, sender,
why) and is counted per channel (`bad_tags`), and nothing else is derived from it (no state, no
props, no A1 check). Camera frames and the sim's truth carry no tag (docs/runtime.md).
"""

from __future__ import annotations

import bisect
import json
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from verifsa.core.authkey import check
from verifsa.core.drift import SIGNALS
from verifsa.core.task import Task
from verifsa.core.wire import ARM_STATES, KINDS, MODES, Mode, counters, letter
from verifsa.synth.fsa import Controller

ROOT = Path(__file__).resolve().parents[2]


def thresholds(task: Task) -> dict[str, Any]:
    """t and f as perception uses them: the calibration's when the file is there, else task.yaml's."""
    cal = task.perception.calibration
    if cal is not None and cal.is_file():
        try:
            doc = json.loads(cal.read_text(encoding="utf-8"))
            return {"t": float(doc["t"]), "f": float(doc["f"]), "from": str(cal)}
        except (ValueError, KeyError, TypeError):
            pass  # perception refuses such a file itself; show task.yaml's values
    return {"t": task.perception.t, "f": task.perception.f, "from": "task.yaml"}


def svg_edges(dot: str) -> dict[str, dict[str, Any]]:
    """Graphviz numbers the SVG's edges (id="edgeN") in the order of controller.dot's edge lines;
    synth/render.py writes them as: start -> initial, then per state its edges in priority
    order and its UNC self-loop. Map each SVG id to what it draws."""
    out: dict[str, dict[str, Any]] = {}
    n = 0
    per: dict[int, int] = {}
    for line in dot.splitlines():
        m = re.match(r"\s*(\w+) -> s(\d+)(.*)", line)
        if not m:
            continue
        n += 1
        src, dst, rest = m.group(1), int(m.group(2)), m.group(3)
        if src == "start":
            out[f"edge{n}"] = {"start": True, "dst": dst}
            continue
        q = int(src[1:])
        if "UNC / " in rest:
            out[f"edge{n}"] = {"src": q, "dst": dst, "unc": True}
        else:
            out[f"edge{n}"] = {"src": q, "dst": dst, "k": per.get(q, 0)}
            per[q] = per.get(q, 0) + 1
    return out


def meta(task: Task, c: Controller, gen: Path, mode: str) -> dict[str, Any]:
    dot = (gen / "controller.dot").read_text(encoding="utf-8")
    return {
        "mode": mode, "task": task.name, "props": list(c.props), "thresholds": thresholds(task),
        "initial": c.initial,
        "states": [{"id": s.id, "name": s.name, "text": s.text, "final": s.step is None,
                    "reads": c.relevant(s.id)} for s in c.states],
        "edges": [[{"dst": e.dst, "guard": e.guard, "action": e.action} for e in c.out(s.id)] for s in c.states],
        "svg": (gen / "controller.svg").read_text(encoding="utf-8"), "svg_edges": svg_edges(dot),
    }


def fields_of(msg: Any) -> dict[str, Any]:
    """Every field of an lcm-gen message by name (bytes as text, the tag `mac` as hex), so added
    fields come along."""
    out: dict[str, Any] = {}
    for name in getattr(msg, "__slots__", ()):
        v = getattr(msg, name)
        if name == "mac":  # the message's tag (docs/runtime.md "Security model"): binary, as hex
            v = bytes(v).hex()
        elif isinstance(v, (bytes, bytearray)):
            v = bytes(v).split(b"\0", 1)[0].decode("utf-8", "replace")
        elif isinstance(v, (list, tuple)):
            continue
        out[name] = v
    return out


@dataclass
class Decoder:
    """LCM messages in, events out. Keeps what it needs to name actions, find rejects by reason
    (the rej_* counters going up) and A1 violations (a certain value the executor acted on that
    the simulator's truth at the frame's capture time contradicts)."""

    c: Controller
    key: bytes | None = None      # the deployment key: tagged messages are checked with it
    bad_tags: dict[str, int] = field(default_factory=dict)     # channel -> messages not authentic
    last_status: dict[str, Any] | None = None
    props: dict[int, Any] = field(default_factory=dict)        # recent props_t by seq
    truth_t: list[int] = field(default_factory=list)            # recent truth capture times
    truth: list[Any] = field(default_factory=list)
    frames: int = 0

    def action_name(self, aid: int) -> str:
        return self.c.actions[self.c.action_ids.index(aid)] if aid in self.c.action_ids else f"#{aid}"

    def state_name(self, q: int) -> str:
        return self.c.states[q].name if 0 <= q < len(self.c.states) else f"?{q}"

    def spoofed(self, channel: str, msg: Any, t: int) -> dict[str, Any] | None:
        """With a key: the `spoofed` event of a tagged msg whose tag is missing or wrong (counted),
        else None (no key, an untagged type, or authentic)."""
        if self.key is None or not hasattr(msg, "mac"):
            return None
        why = check(msg, channel, self.key)
        if not why:
            return None
        self.bad_tags[channel] = self.bad_tags.get(channel, 0) + 1
        return {"k": "spoofed", "t": t, "channel": channel, "sender": int(msg.sender),
                "why": "no tag (or sender 0)" if why == "auth" else "wrong tag", "n": self.bad_tags[channel]}

    def decode(self, channel: str, data: bytes, t: int) -> list[dict[str, Any]]:
        from vf import action_t, arm_cmd_t, arm_status_t, exec_status_t, image_t, props_t, sim_truth_t
        types = {"VF_EXEC_STATUS": exec_status_t, "VF_PROPS": props_t, "VF_ACTION": action_t,
                 "VF_ARM_CMD": arm_cmd_t, "VF_ARM_STATUS": arm_status_t}
        try:
            if channel in types:   # checked before anything is read from it
                msg = types[channel].decode(data)
                bad = self.spoofed(channel, msg, t)
                if bad is not None:
                    return [bad]
            if channel == "VF_EXEC_STATUS":
                return self._status(fields_of(msg), t)
            if channel == "VF_PROPS":
                m = msg
                self.props[m.seq] = m
                for s in [s for s in self.props if s < m.seq - 64]:
                    del self.props[s]
                n = max(0, min(m.nprops, len(self.c.props)))
                return [{"k": "props", "t": t, "seq": m.seq, "utime": m.utime,
                         "values": [letter(v) for v in m.value[:n]],
                         "scores": [round(float(s), 4) for s in m.score[:n]]}]
            if channel == "VF_ACTION":
                return self._action(msg, t)
            if channel == "VF_ARM_CMD":
                m = msg
                return [{"k": "cmd", "t": t, "seq": m.seq, "name": m.name, "timeout_ms": m.timeout_ms}]
            if channel == "VF_ARM_STATUS":
                m = msg
                f = fields_of(m)
                return [{"k": "arm", "t": t, "seq": m.seq, "state": ARM_STATES.get(m.state, str(m.state)),
                         "error": m.error, "reason": f.get("reason", "")}]
            if channel == "VF_SIM_TRUTH":
                m = sim_truth_t.decode(data)
                self.truth_t.append(m.utime)
                self.truth.append(m)
                if len(self.truth) > 256:
                    del self.truth[:128], self.truth_t[:128]
                return [{"k": "truth", "t": t, "event": m.event, "nevents": m.nevents,
                         "values": ["FT"[v] if v in (0, 1) else "?" for v in m.value[: m.nprops]],
                         "counters": counters(m), "unsafe": m.unsafe}]
            if channel.startswith("VF_CAM_"):
                img = image_t.decode(data)
                self.frames += 1
                return [{"k": "frame", "t": t, "cam": channel[len("VF_CAM_"):].lower(), "id": self.frames,
                         "seq": img.seq, "w": img.width, "h": img.height}]
        except (ValueError, IndexError, struct.error) as e:
            return [{"k": "bad", "t": t, "channel": channel[:80], "error": str(e)[:200]}]
        return []

    def _status(self, s: dict[str, Any], t: int) -> list[dict[str, Any]]:
        prev = self.last_status
        self.last_status = s
        ev: dict[str, Any] = {"k": "status", "t": t, **s,
                              "mode_name": MODES.get(s.get("mode", -1), str(s.get("mode"))),
                              "state_name": self.state_name(int(s.get("state", -1)))}
        out = [ev]
        if prev is not None:
            for name, v in s.items():   # every rej_* counter, also ones added later
                if name.startswith("rej_") and isinstance(v, int) and v > int(prev.get(name, 0)):
                    out.append({"k": "reject", "t": t, "reason": name[4:], "n": v - int(prev.get(name, 0)),
                                "total": v})
            if s.get("mode") == Mode.FAULT and prev.get("mode") != Mode.FAULT:
                out.append({"k": "fault", "t": t, "reason": s.get("fault", "")})
            if s.get("mode") == Mode.BUDGET and prev.get("mode") != Mode.BUDGET:
                out.append({"k": "budget", "t": t, "reason": s.get("fault", "")})
            if s.get("beyond_guarantee") and not prev.get("beyond_guarantee"):
                out.append({"k": "beyond", "t": t, "n_crit": s.get("n_crit"), "budget": s.get("budget")})
            if s.get("drift") and not prev.get("drift"):
                out.append(self._drift(s, t))
            if int(s.get("contradictions", 0)) > int(prev.get("contradictions", 0)):
                out.append({"k": "contradiction", "t": t, "n": int(s["contradictions"]) - int(prev.get("contradictions", 0)),
                            "total": s["contradictions"], "action": self.action_index_name(int(s.get("contra_action", -1))),
                            "prop": self.prop_name(int(s.get("contra_prop", -1)))})
        elif s.get("drift"):
            out.append(self._drift(s, t))
        elif s.get("mode") == Mode.FAULT:
            out.append({"k": "fault", "t": t, "reason": s.get("fault", "")})
        elif s.get("mode") == Mode.BUDGET:
            out.append({"k": "budget", "t": t, "reason": s.get("fault", "")})
        return out

    def _drift(self, s: dict[str, Any], t: int) -> dict[str, Any]:
        """The drift monitor fired (docs/runtime.md "Drift monitor"): which signal, which prop, why, and
        whether the executor halted (mode DRIFT) or goes on (on_drift warn)."""
        sig = int(s.get("drift_signal", 0))
        return {"k": "drift", "t": t, "signal": SIGNALS[sig] if 0 <= sig < len(SIGNALS) else str(sig),
                "prop": self.prop_name(int(s.get("drift_prop", -1))), "reason": s.get("fault", ""),
                "halted": s.get("mode") == Mode.DRIFT, "at_decision": int(s.get("drift_at", 0)) + 1}

    def action_index_name(self, i: int) -> str:
        return self.c.actions[i] if 0 <= i < len(self.c.actions) else "-"

    def prop_name(self, i: int) -> str:
        return self.c.props[i] if 0 <= i < len(self.c.props) else "-"

    def _action(self, a: Any, t: int) -> list[dict[str, Any]]:
        ev = {"k": "action", "t": t, "seq": a.seq, "props_seq": a.props_seq, "from": a.state_from,
              "to": a.state_to, "edge": a.edge, "action": self.action_name(a.action) if a.action else "noop",
              "kind": KINDS.get(a.kind, str(a.kind)),
              "from_name": self.state_name(a.state_from), "to_name": self.state_name(a.state_to)}
        out: list[dict[str, Any]] = [ev]
        m = self.props.get(a.props_seq)
        i = bisect.bisect_right(self.truth_t, m.utime) - 1 if m is not None else -1
        if m is not None and i >= 0 and 0 <= a.state_from < len(self.c.states):
            truth = self.truth[i]
            for p in self.c.relevant(a.state_from):
                k = self.c.props.index(p)
                if k < m.nprops and k < truth.nprops and m.value[k] in (0, 1) and m.value[k] != truth.value[k]:
                    out.append({"k": "a1", "t": t, "prop": p, "value": "FT"[m.value[k]],
                                "truth": "FT"[truth.value[k]], "props_seq": a.props_seq})
        return out

"""After a run: read its LCM log and write summary.json, timeline.png and camera.mp4.

Everything comes from the log (lcm-logger recorded every channel), so a summary can be made
again from any log: `python -m verifsa.deploy.summary logs/<run>/`. The log is read through
deploy/lcmlog.py: a broken one (cut mid-event, a corrupt header) is refused with the byte
offset where it breaks, unless --allow-truncated, which summarizes its intact part and says in
summary.json ("log") what was dropped.

A1 violations: each certain proposition value (T or F) that perception published is compared
with the simulator's truth at the frame's capture time (the latest VF_SIM_TRUTH with
utime <= props.utime); a disagreement is an evaluation where the paper's Assumption 1 failed.

With the run's key (make run writes it to logs/<run>/key; or --key), every tagged message read
is checked (core/authkey.py): one whose tag is wrong or missing is left out of the summary and
counted in "messages" as "bad_tag:<channel>".
"""

from __future__ import annotations

import argparse
import bisect
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from verifsa.core.errors import VerifsaError
from verifsa.core import wire
from verifsa.core.drift import SIGNALS
from verifsa.core.task import Task, load_task
from verifsa.core.wire import Kind, counters
from verifsa.synth.fsa import Controller

from . import lcmlog

LOG_NAME = "run.lcmlog"


@dataclass
class Recording:
    props: list[Any] = field(default_factory=list)
    truth: list[Any] = field(default_factory=list)
    actions: list[Any] = field(default_factory=list)
    status: list[Any] = field(default_factory=list)
    frames: dict[str, list[Any]] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    log: lcmlog.Check | None = None


def read_log(path: "Path | lcmlog.Check", frames: bool = True, allow_truncated: bool = False,
             key: bytes | None = None) -> Recording:
    """The decoded messages of a whole log (lcmlog.verified: a broken one is refused unless
    allow_truncated; then its intact part). key: drop (and count) messages not tagged with it."""
    from vf import action_t, exec_status_t, image_t, props_t, sim_truth_t

    from verifsa.core.authkey import check

    log = lcmlog.verified(path, allow_truncated)
    rec = Recording(log=log)
    decoders = {"VF_PROPS": (props_t, rec.props), "VF_SIM_TRUTH": (sim_truth_t, rec.truth),
                "VF_ACTION": (action_t, rec.actions), "VF_EXEC_STATUS": (exec_status_t, rec.status)}
    for ev in lcmlog.events(log):
        rec.counts[ev.channel] = rec.counts.get(ev.channel, 0) + 1
        try:
            if ev.channel in decoders:
                typ, dst = decoders[ev.channel]
                msg = typ.decode(ev.data)
                if key is not None and ev.channel != "VF_SIM_TRUTH" and check(msg, ev.channel, key):
                    bad = f"bad_tag:{ev.channel}"
                    rec.counts[bad] = rec.counts.get(bad, 0) + 1
                    continue
                dst.append(msg)
            elif frames and ev.channel.startswith("VF_CAM_"):
                rec.frames.setdefault(ev.channel[len("VF_CAM_"):].lower(), []).append(image_t.decode(ev.data))
        except ValueError:
            rec.counts["undecodable"] = rec.counts.get("undecodable", 0) + 1
    return rec


def a1_check(rec: Recording, props: Sequence[str],
             relevant: dict[int, set[str]] | None = None) -> dict[str, Any]:
    """Certain evaluations and those the truth shows were wrong (A1 violations), per prop.

    relevant: count only the props messages with these seq numbers, and of each only the
    props the deciding state reads (R(q)): the evaluations the executor acted on."""
    times = [t.utime for t in rec.truth]
    per = {p: {"certain": 0, "wrong": 0, "uncertain": 0} for p in props}
    for m in rec.props:
        if relevant is not None and m.seq not in relevant:
            continue
        i = bisect.bisect_right(times, m.utime) - 1
        if i < 0:
            continue
        truth = rec.truth[i]
        for k, p in enumerate(props[: m.nprops]):
            if relevant is not None and p not in relevant[m.seq]:
                continue
            v = m.value[k]
            if v == 2:
                per[p]["uncertain"] += 1
                continue
            per[p]["certain"] += 1
            if k < truth.nprops and v != truth.value[k]:
                per[p]["wrong"] += 1
    certain = sum(x["certain"] for x in per.values())
    wrong = sum(x["wrong"] for x in per.values())
    return {"certain": certain, "wrong": wrong, "uncertain": sum(x["uncertain"] for x in per.values()),
            "empirical_accuracy": (1.0 - wrong / certain) if certain else None, "per_prop": per}


def _text(b: bytes | str) -> str:
    """A NUL-padded byte field (exec_status_t.fault) as text."""
    raw = b.encode() if isinstance(b, str) else bytes(b)
    return raw.split(b"\0", 1)[0].decode("utf-8", errors="replace")


def outcome(task: Task, c: Controller, rec: Recording, reason: str, elapsed: float) -> dict[str, Any]:
    last_truth = rec.truth[-1] if rec.truth else None
    first_t = rec.truth[0].utime if rec.truth else 0
    scene = [counters(t) for t in rec.truth]   # the scene's own counters, by name (sim_truth_t)
    blocks = bool(scene) and all({"red_on_table", "red_in_bin", "yellow_in_bin", "added"} <= k.keys() for k in scene)
    names = {aid: name for aid, name in zip(c.action_ids, c.actions)}
    taken: dict[str, int] = {}
    for a in rec.actions:
        if a.action != 0:
            n = names.get(a.action, f"#{a.action}")
            taken[n] = taken.get(n, 0) + 1
    st = rec.status[-1] if rec.status else None
    reads = {q: set(c.relevant(q)) for q in range(len(c.states))}
    # the evaluations acted on, as the campaign and the executor's N count them: TAKE and BLOCKED
    # decisions only (an UNC decision acts on none of its props, certain ones included)
    a1 = a1_check(rec, c.props, {a.props_seq: reads.get(a.state_from, set()) for a in rec.actions
                                 if a.kind != Kind.UNC})
    a1_all = a1_check(rec, c.props)
    out: dict[str, Any] = {
        "task": task.name, "stopped": reason.splitlines()[0], "elapsed_s": round(elapsed, 2),
        "decisions": len(rec.actions),
        "uncertain_halts": sum(1 for a in rec.actions if a.kind == Kind.UNC),
        "blocked": sum(1 for a in rec.actions if a.kind == Kind.BLOCKED),
        "actions": taken,
        "a1_acted_on": a1,        # the evaluations the executor decided on (props of R(q) only)
        "a1_published": a1_all,   # every evaluation perception published (also during motion)
    }
    if last_truth is not None:
        out.update({
            "unsafe_events": last_truth.unsafe,   # as the sim saw them: yellow placed, crossing on red
            "scene_counters": scene[-1],          # the last truth's, by name ({} in cross_road)
        })
    if blocks:   # red_blocks' counters: a scene (or a log) without them has none of these keys
        clear = next((t.utime for t, k in zip(rec.truth, scene) if k["red_on_table"] == 0), None)
        out.update({
            "red_removed": scene[-1]["red_in_bin"], "red_left_on_table": scene[-1]["red_on_table"],
            "yellow_placed": max(k["yellow_in_bin"] for k in scene),
            "blocks_added": scene[-1]["added"],
            "time_to_clear_s": None if clear is None else round((clear - first_t) / 1e6, 2),
        })
    if st is not None:
        out.update({"final_state": c.states[st.state].name if 0 <= st.state < len(c.states) else st.state,
                    "mode": st.mode, "n_certain": st.n_certain, "n_crit": st.n_crit, "budget": st.budget,
                    # any status of the run said N_crit went beyond the budget (on_budget: warn)
                    "beyond_guarantee": any(bool(x.beyond_guarantee) for x in rec.status),
                    "ended_in_budget": st.mode == wire.Mode.BUDGET,
                    # the drift monitor (docs/runtime.md "Drift monitor"): the first status that says it fired
                    "drift": _drift(c, rec.status),
                    "p_min": st.p_min,
                    "guarantee_bound": st.bound, "rejected": st.rejected,
                    "authenticated": bool(st.auth), "props_gap": st.props_gap,
                    "rejected_by_transport": {"auth": st.rej_auth, "mac": st.rej_mac, "replay": st.rej_replay,
                                              "sender": st.rej_sender},
                    "stale_events": st.stale, "verified_table": bool(st.verified),
                    "publisher_restarts": st.restarts,
                    # every FAULT reason any executor (a restarted one too) reported, in order
                    "faults": list(dict.fromkeys(_text(x.fault) for x in rec.status if _text(x.fault)))})
        if a1["empirical_accuracy"] is not None:
            out["guarantee_vs_empirical"] = {
                "per_evaluation_bound_p_min": st.p_min,
                "per_evaluation_empirical": round(a1["empirical_accuracy"], 4),
                "run_bound_p_min^N": st.bound,
                "run_empirical_all_correct": a1["wrong"] == 0}
    return out


def _drift(c: Controller, status: Sequence[Any]) -> dict[str, Any]:
    """What the run's statuses say of the drift monitor: whether it fired, at which decision, which
    signal and prop, the reason (the first status that says so: a restarted executor starts afresh),
    and the effect checks and contradictions the last status counted."""
    last = status[-1]
    out: dict[str, Any] = {"monitored": bool(last.drift_h > 0), "fired": False,
                           "effect_checks": last.effect_checks, "contradictions": last.contradictions,
                           "ended_in_drift": last.mode == wire.Mode.DRIFT}
    if last.contra_prop >= 0:
        out["last_contradiction"] = {
            "action": c.actions[last.contra_action] if 0 <= last.contra_action < len(c.actions) else last.contra_action,
            "prop": c.props[last.contra_prop] if last.contra_prop < len(c.props) else last.contra_prop}
    first = next((x for x in status if x.drift), None)
    if first is not None:
        out.update({"fired": True, "at_decision": first.drift_at + 1, "signal": SIGNALS[first.drift_signal]
                    if 0 <= first.drift_signal < len(SIGNALS) else first.drift_signal,
                    "prop": c.props[first.drift_prop] if 0 <= first.drift_prop < len(c.props) else first.drift_prop,
                    "statistic": first.drift_stat, "threshold": first.drift_h, "reason": _text(first.fault)})
    return out


def timeline_png(c: Controller, rec: Recording, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    if not rec.props:
        return
    t0 = min([m.utime for m in rec.props] + [t.utime for t in rec.truth[:1]])
    ts = [(m.utime - t0) / 1e6 for m in rec.props]
    grid = [[m.value[k] for m in rec.props] for k in range(len(c.props))]
    fig, axes = plt.subplots(3, 1, figsize=(11, 2.2 + 0.35 * len(c.props) + 3.2), sharex=True,
                             gridspec_kw={"height_ratios": [max(1, len(c.props)) * 0.5, 1.4, 1.2]})
    ax = axes[0]
    ax.imshow(grid, aspect="auto", interpolation="nearest", cmap=ListedColormap(["#d9534f", "#5cb85c", "#f0ad4e"]),
              vmin=0, vmax=2, extent=(ts[0], ts[-1] if len(ts) > 1 else ts[0] + 1, len(c.props) - 0.5, -0.5))
    ax.set_yticks(range(len(c.props)))
    ax.set_yticklabels(c.props, fontsize=8)
    ax.set_title("propositions (green T, red F, amber U)", fontsize=9)
    ax = axes[1]
    if rec.actions:
        at = [(a.utime - t0) / 1e6 for a in rec.actions]
        ax.step(at, [a.state_to for a in rec.actions], where="post", color="#337ab7")
        names = dict(zip(c.action_ids, c.actions))
        for a, x in zip(rec.actions, at):
            if a.action != 0:
                ax.annotate(names.get(a.action, str(a.action)), (x, a.state_to), fontsize=7, rotation=30,
                            xytext=(2, 4), textcoords="offset points")
                ax.plot([x], [a.state_to], "k^", ms=4)
            elif a.kind == Kind.UNC:
                ax.plot([x], [a.state_from], "|", color="#f0ad4e", ms=6)
    ax.set_yticks(range(len(c.states)))
    ax.set_yticklabels([s.name for s in c.states], fontsize=8)
    ax.set_ylim(-0.5, len(c.states) - 0.1)
    ax.set_title("controller state; ^ actions, | uncertain halts", fontsize=9, pad=16)
    ax = axes[2]
    if rec.truth:
        tt = [(t.utime - t0) / 1e6 for t in rec.truth]
        scene = [counters(t) for t in rec.truth]
        styles = {"red_on_table": ("#d9534f", "-", "red on table"), "red_in_bin": ("#8b0000", "--", "red in bin"),
                  "yellow_in_bin": ("#c9a000", "-", "yellow in bin")}
        for name, (colour, ls, label) in styles.items():   # the scene's counters it has (red_blocks')
            if scene and name in scene[-1]:
                ax.step(tt, [k.get(name, float("nan")) for k in scene], where="post", color=colour, ls=ls,
                        label=label)
        if scene and any(name in scene[-1] for name in styles):
            ax.legend(fontsize=7, loc="upper right")
    ax.set_xlabel("time [s]")
    ax.set_title("truth from the simulator", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def camera_mp4(task: Task, c: Controller, rec: Recording, path: Path, fps: float = 15.0) -> int:
    """The cameras side by side with the detections drawn (the backend scores each recorded
    frame again) and the panel of the latest published props, like the paper's fig: arm-obs.
    Returns the number of video frames written."""
    import cv2
    import numpy as np

    from verifsa.perception import task_io
    from verifsa.perception.backend import make_backend
    from verifsa.perception.draw import compose

    if not rec.frames:
        return 0
    _, scene = task_io.load(str(task.root))
    backend = make_backend(task.perception.backend, scene, list(c.props))
    cams = [cam for cam in sorted(rec.frames) if cam in backend.cameras] or sorted(rec.frames)
    base = rec.frames[cams[0]]
    ptimes = [m.utime for m in rec.props]
    idx = {cam: 0 for cam in cams}
    writer = None
    n = 0
    for f in base:
        frames: dict[str, Any] = {}
        for cam in cams:
            seq = rec.frames[cam]
            while idx[cam] + 1 < len(seq) and seq[idx[cam] + 1].utime <= f.utime:
                idx[cam] += 1
            g = seq[idx[cam]]
            if g.format == 0 and g.size == g.width * g.height * 3:
                frames[cam] = np.frombuffer(bytes(g.data), np.uint8).reshape(g.height, g.width, 3)
        if not frames:
            continue
        results = {cam: backend.score(cam, rgb) for cam, rgb in frames.items()}
        i = bisect.bisect_right(ptimes, f.utime) - 1
        t = (f.utime - base[0].utime) / 1e6
        if i >= 0:
            m = rec.props[i]
            scores, values = list(m.score[: m.nprops]), list(m.value[: m.nprops])
            header = f"{task.name}  t={t:6.2f} s  props #{m.seq}"
        else:
            scores, values, header = [0.0] * len(c.props), [2] * len(c.props), f"{task.name}  t={t:6.2f} s  no props yet"
        frame = compose(frames, results, list(c.props), scores, values, header)
        frame = frame[: frame.shape[0] // 2 * 2, : frame.shape[1] // 2 * 2]  # even size for the codec
        if writer is None:
            writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), fps, (frame.shape[1], frame.shape[0]))
            if not writer.isOpened():
                raise RuntimeError(f"OpenCV cannot write {path} (mp4v)")
        elif (frame.shape[1], frame.shape[0]) != (w, h):
            continue  # a camera missing from this instant: keep the video's size
        h, w = frame.shape[:2]
        writer.write(np.ascontiguousarray(frame))
        n += 1
    if writer is not None:
        writer.release()
    return n


def log_integrity(log: lcmlog.Check) -> dict[str, Any]:
    """summary.json's "log": whether the log was whole, and what a truncated read left out."""
    out: dict[str, Any] = {"bytes": log.size, "events": log.events, "whole": log.whole}
    if not log.whole:
        out.update({"problem": log.message(), "intact_bytes": log.intact,
                    "dropped_events": log.dropped_events, "dropped_bytes": log.size - log.intact})
    return out


def write_outputs(task: Task, c: Controller, run_dir: Path, reason: str, elapsed: float,
                  video: bool = True, allow_truncated: bool = False,
                  supervise: dict[str, Any] | None = None, key: bytes | None = None,
                  timeline: bool = True) -> dict[str, Any]:
    """timeline=False: no timeline.png (make campaign draws it itself, deploy/campaign_episode.py)."""
    try:
        rec = read_log(run_dir / LOG_NAME, frames=video, allow_truncated=allow_truncated, key=key)
    except lcmlog.LogError as e:
        if not e.truncatable:
            raise
        raise lcmlog.LogError(f"{e}; `python -m verifsa.deploy.summary --allow-truncated {run_dir}` "
                              f"summarizes its intact part", e.check) from None
    assert rec.log is not None
    if not rec.log.whole:
        print(f"summary: {rec.log.message()}; summarizing the intact part, {rec.log.events} events; "
              f"{rec.log.dropped()}", file=sys.stderr)
    summary: dict[str, Any] = {"format": "verifsa.run/1", "outcome": outcome(task, c, rec, reason, elapsed),
               "messages": rec.counts, "stop_reason": reason, "log": log_integrity(rec.log)}
    if supervise is not None:  # make run SUPERVISE=1: the policy, restarts, every exit (deploy/supervise.py)
        summary["supervise"] = supervise
    if timeline:
        timeline_png(c, rec, run_dir / "timeline.png")
    if video:
        summary["video_frames"] = camera_mp4(task, c, rec, run_dir / "camera.mp4")
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def _kept_supervise(path: Path) -> dict[str, Any] | None:
    """The supervisor's record of an earlier summary.json (it is not in the log), or None."""
    try:
        doc = json.loads(path.read_text()) if path.exists() else {}
    except (OSError, ValueError) as e:
        print(f"summary: {path}: unreadable ({str(e)[:200]}); its supervise record is not kept", file=sys.stderr)
        return None
    sup = doc.get("supervise") if isinstance(doc, dict) else None
    return sup if isinstance(sup, dict) else None


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m verifsa.deploy.summary", description="(Re)write a run's summary from its log")
    p.add_argument("run_dir", type=Path, help="logs/<run>/ holding run.lcmlog")
    p.add_argument("--task", default="tasks/red_blocks", help="the run's task package")
    p.add_argument("--no-video", action="store_true")
    p.add_argument("--allow-truncated", action="store_true",
                   help="summarize the intact part of a log that is cut or corrupt (default: refuse it, "
                        "naming the byte offset where it breaks)")
    p.add_argument("--key", type=Path, default=None,
                   help="check the messages' tags with this key file (default: <run_dir>/key when there is one)")
    a = p.parse_args(argv)
    try:
        from verifsa.core.authkey import load_key
        key_path = a.key if a.key is not None else (a.run_dir / "key" if (a.run_dir / "key").exists() else None)
        task = load_task(a.task)
        c = Controller.load(Path("gen") / task.root.resolve().name / "controller.json")
        sup = _kept_supervise(a.run_dir / "summary.json")
        s = write_outputs(task, c, a.run_dir, "summary rewritten", 0.0, video=not a.no_video,
                          allow_truncated=a.allow_truncated, supervise=sup,
                          key=None if key_path is None else load_key(key_path))
    except VerifsaError as e:
        print(f"summary: error: {e}", file=sys.stderr)
        return 2
    print(json.dumps(s["outcome"], indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

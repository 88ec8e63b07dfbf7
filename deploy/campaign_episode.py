"""One campaign episode: a full `make run` (deploy/launch.py) in its own network namespace, then
its metrics from the log and the simulator's truth (docs/campaign.md).

run_episode() is what a local worker thread and a Ray task both call: it starts the launcher as
a child process with the episode's seed and level, waits for it (ending it with SIGTERM when the
campaign is stopped or the episode overruns its wall-clock limit, SIGKILL after a grace period),
removes any namespace a launcher that died left behind, prunes the log to the decisions and the
truth (every channel but the camera frames) unless frames are kept, and returns the episode's
record with its files as bytes, so the driver writes them wherever the episode ran (a Ray node
need not share a file system with the driver).

What an episode costs (docs/campaign.md "Where an episode's time goes"): the launcher records no
camera frames where they are not kept (--no-frames-log: the pruned log is the same, without
writing ~150 MB first), and draws no timeline.png (--no-timeline); the campaign draws it from the
pruned log beside the next episode, matplotlib imported once per campaign. --legacy-episode
(EpisodeSpec.legacy) runs the launcher as before, for make bench's before/after. Neither
changes a part, a scene, a message the executor sees or a check. The record's `timing`: each
stage's wall time [s] (STAGES), from the launcher's timing.json and the runner's own stamps.

Metrics (episode_metrics, from the pruned log alone), per prop evaluation like the executor's
N (docs/runtime.md "N and the bound": Theorem 1 bounds each evaluation, Theorem 2 multiplies
over them):
  safe        the sim's `unsafe` counter stayed 0 (red_blocks: no yellow block placed;
              cross_road: no crossing started on red): the spec Φ held.
  n           N, the certain prop evaluations acted on: each decision of kind TAKE or BLOCKED
              in a state q adds |R(q)|, the props q's guards read (all certain, or it would be
              UNC): the executor's own n_certain.
  a1          A1 violations: those evaluations whose certain value the truth at the frame's
              capture time contradicts. A props message is stamped with the OLDEST capture
              among its cameras' frames (perception/perceiver.py), so a value scored on a
              newer camera's frame was captured later than props.utime, at the latest at the
              first VF_SIM_TRUTH logged after the message (the sim sends a tick's truth after
              its frames, and no frame of the next tick before it): a value is judged against
              the truth at props.utime (latest VF_SIM_TRUTH with utime <= props.utime) only
              where every truth from there to that one agrees on the prop; where they differ
              the capture instant decides and is not known, and the evaluation is unjudged
              (n_mixed: these; at an object's arrival, a value from the newer frame was
              counted wrong against the older truth: the cup_station level-0 finding);
              per_prop: per prop, its acted-on certain evaluations and the wrong ones;
              per_value: the same per prop and per predicted value ("T", "F"), since
              calibration bounds p_t and p_f separately.
  n_unjudged  evaluations in N whose props message or truth the log lacks, or whose capture
              instant decides (n_mixed, above): they are in N (the
              executor acted on them) but neither right nor wrong, never counted as correct;
              the accuracy is over the judged ones, n - n_unjudged (a1_unmatched: their decisions).
  n_crit      the critical evaluations among N (make gen's proved critical set; all of R(q)
              where it recorded none), a1_crit the wrong ones, crit_unjudged those unjudged;
  clean       no acted-on critical evaluation was wrong, and none was unjudged: by the proof a
              clean episode satisfies Φ, so P[Φ] >= P[clean] (issue 23, item 3).
  n_decisions the decisions behind N (TAKE or BLOCKED, R(q) not empty); a1_decisions those
              with at least one wrong evaluation.
  n_followup  those decisions whose props message is the one perception published right
              after the previous decision's (props seq + 1), that previous decision also one
              of them (a BLOCKED, or a TAKE of a no-op action, lets the executor decide on the
              very next message). Perception publishes one message per camera frame, with the
              newest frame of every camera: with two cameras captured together (red_blocks)
              two consecutive messages share one camera's frame, so such a decision acts on
              that camera's evaluations a second time (docs/campaign.md "Two messages per
              capture"); with one camera (cross_road) they share none.
  lost_decisions  decisions the log does not have: gaps in action_t.seq and the executor's
              last reported `decisions` beyond the last logged one (lcm-logger drops messages
              when the machine is overloaded, a UDP receive buffer overrun); their evaluations
              are in the executor's n_certain (exec_n_certain) but not in n.
  halts       uncertain halts (kind UNC); blocked (kind BLOCKED).
  scene       the scene's counters at the end of the episode (scene_start: at its start).
  completed   the launcher stopped at the task's end condition; time: sim time then.
  rt_factor   sim seconds per wall second, from the logger's receive times of VF_SIM_TRUTH.
"""

from __future__ import annotations

import bisect
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from verifsa.core.drift import SIGNALS
from verifsa.core.wire import Kind, counters

from . import lcmlog
from .stack import CAMERA_PREFIX

ROOT = Path(__file__).resolve().parents[1]
KEEP_CHANNELS_PREFIX_DROP = CAMERA_PREFIX   # pruning drops only the camera frames
PRUNED = "decisions.lcmlog"
FULL = "run.lcmlog"


@dataclass(frozen=True)
class EpisodeSpec:
    index: int            # position in the campaign
    task: str             # task package path
    level: int
    seed: int
    duration: float       # the launcher's --duration: wall-clock cap [s]
    realtime: float
    keep_frames: bool = False
    limit_s: float = 0.0  # wall-clock limit before the episode is killed (0: duration + 90 s)
    legacy: bool = False  # --legacy-episode: the launcher draws timeline.png and logs the frames (make bench's "before")

    @property
    def name(self) -> str:
        return f"L{self.level}-s{self.seed:04d}"


def _ns_of(pid: int) -> list[str]:
    r = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True)
    return [ln.split()[0] for ln in r.stdout.splitlines()
            if ln.strip() and ln.split()[0].startswith(f"vf-run-{pid}-")]


def cleanup_namespaces(pid: int) -> list[str]:
    """Remove the namespaces launcher `pid` made (deploy/netns.py names them vf-run-<pid>-<n>)
    and end the processes left in them, by PID: only after that launcher has exited (a launcher
    killed with SIGKILL cannot clean up after itself). Returns the names removed."""
    gone = []
    for name in _ns_of(pid):
        r = subprocess.run(["ip", "netns", "pids", name], capture_output=True, text=True)
        pids = [int(x) for x in r.stdout.split() if x.isdigit()]
        for sig in (signal.SIGTERM, signal.SIGKILL):
            for p in pids:
                try:
                    os.kill(p, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + 3.0
            while pids and time.monotonic() < deadline:
                pids = [p for p in pids if Path(f"/proc/{p}").exists()]
                time.sleep(0.05)
        subprocess.run(["ip", "netns", "delete", name], capture_output=True)
        gone.append(name)
    return gone


def prune(src: Path, dst: Path) -> int:
    """Write the events of src but the camera frames to dst (beside, then moved into place);
    returns the events written. src is read through lcmlog (a broken log raises LogError)."""
    check = lcmlog.verified(src)
    tmp = dst.with_name(dst.name + ".tmp")
    n = 0
    with tmp.open("wb") as out:
        for ev in lcmlog.events(check):
            if ev.channel.startswith(KEEP_CHANNELS_PREFIX_DROP):
                continue
            ch = ev.channel.encode("utf-8")
            out.write(lcmlog.HEADER.pack(lcmlog.SYNC, n, ev.timestamp, len(ch), len(ev.data)))
            out.write(ch)
            out.write(ev.data)
            n += 1
    tmp.replace(dst)
    return n


def episode_metrics(log: Path, task_dir: str, gen_controller: Path) -> dict[str, Any]:
    """The episode's numbers from its log (module docstring)."""
    from vf import action_t, exec_status_t, props_t, sim_truth_t

    from verifsa.synth.fsa import Controller

    c = Controller.load(gen_controller)
    reads = [set(c.relevant(q)) for q in range(len(c.states))]
    crit = critical_sets(task_dir, c)
    check = lcmlog.verified(log)
    props: dict[int, Any] = {}
    props_at: dict[int, int] = {}     # props seq -> its position in the log
    truth: list[Any] = []
    truth_ts: list[int] = []
    truth_at: list[int] = []          # each truth's position in the log
    actions: list[Any] = []
    status = None
    drift = None                  # the first status whose drift monitor had fired
    for pos, ev in enumerate(lcmlog.events(check)):
        if ev.channel == "VF_PROPS":
            m = props_t.decode(ev.data)
            props[m.seq] = m
            props_at[m.seq] = pos
        elif ev.channel == "VF_SIM_TRUTH":
            truth.append(sim_truth_t.decode(ev.data))
            truth_ts.append(ev.timestamp)
            truth_at.append(pos)
        elif ev.channel == "VF_ACTION":
            actions.append(action_t.decode(ev.data))
        elif ev.channel == "VF_EXEC_STATUS":
            status = exec_status_t.decode(ev.data)
            if drift is None and status.drift:
                drift = status
    ttimes = [t.utime for t in truth]
    n = a1 = n_dec = a1_dec = halts = blocked = 0
    missing = 0
    per_prop = {p: [0, 0] for p in c.props}   # certain evaluations of R(q) acted on, wrong among them
    per_value = {p: {"T": [0, 0], "F": [0, 0]} for p in c.props}
    unjudged = mixed = 0
    n_crit = a1_crit = crit_unjudged = 0
    followup = 0
    prev_n_seq: int | None = None             # props seq of the previous decision, if one of the N
    a1_before_drift = 0                       # wrong acted-on evaluations before the monitor fired
    for a in actions:
        in_n = a.kind != Kind.UNC and 0 <= a.state_from < len(reads) and bool(reads[a.state_from])
        if in_n and prev_n_seq is not None and a.props_seq == prev_n_seq + 1:
            followup += 1
        prev_n_seq = a.props_seq if in_n else None
        if a.kind == Kind.UNC:
            halts += 1
            continue
        if a.kind == Kind.BLOCKED:
            blocked += 1
        r = reads[a.state_from] if 0 <= a.state_from < len(reads) else set()
        if not r:
            continue
        n += len(r)
        n_dec += 1
        cr = crit[a.state_from]
        n_crit += len(cr)
        m = props.get(a.props_seq)
        i = bisect.bisect_right(ttimes, m.utime) - 1 if m is not None else -1
        if m is None or i < 0:
            missing += 1
            unjudged += len(r)
            crit_unjudged += len(cr)
            continue
        tv = truth[i]
        # the truths up to the first one logged after the message: its newest frame's capture
        newest = max(i, min(bisect.bisect_right(truth_at, props_at[a.props_seq]), len(truth) - 1))
        wrong = 0
        for k, p in enumerate(c.props[: m.nprops]):
            if p in r and m.value[k] != 2:
                if any(truth[j].value[k] != tv.value[k] for j in range(i + 1, newest + 1)):
                    mixed += 1
                    unjudged += 1
                    crit_unjudged += p in cr
                    continue
                pv = per_value[p]["T" if m.value[k] == 1 else "F"]
                per_prop[p][0] += 1
                pv[0] += 1
                if m.value[k] != tv.value[k]:
                    per_prop[p][1] += 1
                    pv[1] += 1
                    wrong += 1
                    a1_crit += p in cr
        a1 += wrong
        a1_dec += wrong > 0
        if drift is None or a.seq <= drift.drift_at:
            a1_before_drift += wrong
    last = truth[-1] if truth else None
    rt = None
    if len(truth) > 1 and truth_ts[-1] > truth_ts[0]:
        rt = (truth[-1].sim_time - truth[0].sim_time) / ((truth_ts[-1] - truth_ts[0]) / 1e6)
    first = truth[0] if truth else None
    return {
        "safe": last is not None and last.unsafe == 0,
        "unsafe_events": last.unsafe if last is not None else None,
        "n": n, "a1": a1, "n_decisions": n_dec, "a1_decisions": a1_dec,
        "a1_unmatched": missing, "n_unjudged": unjudged, "n_mixed": mixed,
        "n_crit": n_crit, "a1_crit": a1_crit, "crit_unjudged": crit_unjudged,
        "clean": a1_crit == 0 and crit_unjudged == 0, "per_prop": per_prop, "per_value": per_value,
        "n_followup": followup, "halts": halts, "blocked": blocked,
        "decisions": len(actions),
        "lost_decisions": max([a.seq for a in actions] + [status.decisions if status is not None else 0, 0])
        - len(actions),
        "exec_n_certain": status.n_certain if status is not None else None,
        "exec_bound": status.bound if status is not None else None,
        "exec_p_min": status.p_min if status is not None else None,
        "rejected": status.rejected if status is not None else None,
        "rej_calib": status.rej_calib if status is not None else None,
        "sim_time_s": round(last.sim_time, 3) if last is not None else None,
        "rt_factor": None if rt is None else round(rt, 3),
        "scene": _scene(last),        # at the end; the scene's own counters, by name
        "scene_start": _scene(first),
        "actions": [int(a.action) for a in actions if a.action != 0],
        # the drift monitor (docs/runtime.md "Drift monitor"): whether it fired, at which decision
        # (decisions before it + 1), which signal and prop; wrong acted-on evaluations before it
        "drift_monitored": bool(status.drift_h > 0) if status is not None else None,
        "drift_fired": drift is not None,
        "drift_at_decision": drift.drift_at + 1 if drift is not None else None,
        "drift_signal": SIGNALS[drift.drift_signal] if drift is not None and 0 <= drift.drift_signal < len(SIGNALS)
        else None,
        "drift_prop": c.props[drift.drift_prop] if drift is not None and 0 <= drift.drift_prop < len(c.props) else None,
        "a1_before_drift": a1_before_drift,
        "effect_checks": status.effect_checks if status is not None else None,
        "contradictions": status.contradictions if status is not None else None,
    }


def critical_sets(task_dir: str, c: Any) -> list[set[str]]:
    """Per state, the props whose wrong certain value the proof needs A1 against (make gen's
    proved critical set in gen/<task>/verification.json, synth/verify/critical.py); every prop of
    R(q) where gen recorded none."""
    from verifsa.synth.verify import critical

    rec = critical.recorded(ROOT / "gen" / Path(task_dir).resolve().name, c)
    return [set(c.relevant(q)) if rec is None else set(rec[q]) for q in range(len(c.states))]


def _scene(t: Any) -> dict[str, Any] | None:
    return None if t is None else {**counters(t), "value": list(t.value[: t.nprops])}


def controller_of(spec: "EpisodeSpec") -> Path:
    """The controller.json of the table the episode ran: its level's gen/<task>.L<k>/, which
    deploy/leveltable.py writes from the verified one (the same IR, the level's calibration)."""
    from verifsa.core.task import load_task

    from .leveltable import name
    return ROOT / "gen" / name(load_task(spec.task), spec.level) / "controller.json"


# The stages of an episode, in order: (name, from stamp, to stamp). Stamps: "spawn" (the runner
# starts the launcher), the launcher's timing.json stamps (deploy/launch.py write_timing),
# "first:<channel>" (its first message the launcher saw), "exit" (the runner saw the launcher
# end) and the runner's own after it.
STAGES = (
    ("python start-up and the launcher's imports", "spawn", "main"),
    ("checks: table, calibration, scene (vf-sim info)", "main", "checked"),
    ("network namespace", "checked", "netns"),
    ("start the parts (logger, sim, perception, executor)", "netns", "started_executor"),
    ("  sim: start to first truth", "started_sim", "first:VF_SIM_TRUTH"),
    ("  perception: start (imports, backend) to first props", "started_perception", "first:VF_PROPS"),
    ("  executor: start to first status", "started_executor", "first:VF_EXEC_STATUS"),
    ("  executor: start to first action", "started_executor", "first:VF_ACTION"),
    ("run: executor started to end condition", "started_executor", "ended"),
    ("teardown: stop the parts", "ended", "stopped"),
    ("teardown: remove the namespace", "stopped", "netns_removed"),
    ("summary.json (and timeline.png with --legacy-episode)", "netns_removed", "summary"),
    ("launcher exit", "summary", "exit"),
    ("runner: namespaces left, prune the log", "exit", "pruned"),
    ("runner: metrics from the log", "pruned", "metrics"),
    ("runner: read the files kept", "metrics", "collected"),
)


def stage_times(stamps: dict[str, float]) -> dict[str, float]:
    """Each STAGES duration [s] whose two stamps are there, and "total" (spawn to collected)."""
    out = {name: round(stamps[b] - stamps[a], 3) for name, a, b in STAGES if a in stamps and b in stamps}
    if "spawn" in stamps and "collected" in stamps:
        out["total"] = round(stamps["collected"] - stamps["spawn"], 3)
    return out


def _launcher_stamps(run_dir: Path | None) -> dict[str, float]:
    """The launcher's timing.json stamps and first messages, or {} (an old or killed launcher)."""
    from .launch import TIMING
    try:
        doc = json.loads((run_dir / TIMING).read_text()) if run_dir is not None else {}
        return {**{k: float(v) for k, v in doc["stamps"].items()},
                **{f"first:{k}": float(v) for k, v in doc["first_message"].items()}}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return {}


def _launch_cmd(spec: EpisodeSpec, log_dir: Path) -> list[str]:
    cmd = [sys.executable, "-m", "verifsa.deploy.launch", "--task", spec.task, "--level", str(spec.level),
           "--seed", str(spec.seed), "--duration", str(spec.duration), "--duration-ok", "--quiet",
           "--no-video", "--no-build", "--realtime", str(spec.realtime), "--log-dir", str(log_dir)]
    if not spec.legacy:   # the campaign draws the timeline (draw_timeline); frames only where they are kept
        cmd += ["--no-timeline"] + ([] if spec.keep_frames else ["--no-frames-log"])
    return cmd


def draw_timeline(task_dir: str, episode_dir: Path) -> None:
    """episode_dir/timeline.png from its decisions.lcmlog: the picture the launcher draws
    (deploy/summary.py timeline_png reads props, truth, actions and status, never frames), from
    the log as episode_metrics reads it (no tag check: no other sender shares the episode's
    namespace). deploy/campaign.py calls it on one drawing thread beside the episodes, so
    matplotlib is imported once per campaign, not once per episode, and no episode waits for it."""
    from verifsa.core.task import load_task
    from verifsa.synth.fsa import Controller

    from .summary import read_log, timeline_png
    rec = read_log(episode_dir / PRUNED, frames=False)
    c = Controller.load(ROOT / "gen" / load_task(task_dir).root.resolve().name / "controller.json")
    tmp = episode_dir / "timeline.tmp.png"
    timeline_png(c, rec, tmp)
    if tmp.is_file():   # timeline_png draws nothing for a log without props
        tmp.replace(episode_dir / "timeline.png")


def run_episode(spec: EpisodeSpec, stop: threading.Event | None = None,
                on_start: Any = None) -> dict[str, Any]:
    """Run one episode; its record (status ok / failed / interrupted, metrics, files as bytes).
    Never raises for the episode's own failures: they are its record's status and reason."""
    from .stack import python_env

    t0 = time.time()
    stamps: dict[str, float] = {}
    rec: dict[str, Any] = {"spec": asdict(spec), "name": spec.name, "host": os.uname().nodename,
                           "status": "failed", "reason": "", "files": {}}
    limit = spec.limit_s or spec.duration + 90.0
    tmp = Path(tempfile.mkdtemp(prefix=f"vf-campaign-{spec.name}-"))
    proc: subprocess.Popen[bytes] | None = None
    try:
        env = {**os.environ, **python_env()}
        with (tmp / "launch.log").open("wb") as lf:
            stamps["spawn"] = time.time()
            proc = subprocess.Popen(_launch_cmd(spec, tmp), cwd=str(ROOT), env=env, stdout=lf,
                                    stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True)
            rec["launcher_pid"] = proc.pid
            if on_start is not None:
                on_start(spec, proc.pid)
            stopped_by = ""
            deadline = time.monotonic() + limit
            while proc.poll() is None:
                if stop is not None and stop.is_set() and not stopped_by:
                    stopped_by = "interrupted"
                elif time.monotonic() > deadline and not stopped_by:
                    stopped_by = f"killed: over its {limit:.0f} s wall-clock limit"
                if stopped_by:
                    proc.send_signal(signal.SIGTERM)   # the launcher stops its parts, its namespace
                    try:
                        proc.wait(20.0)
                    except subprocess.TimeoutExpired:
                        proc.kill()
                        proc.wait()
                    break
                time.sleep(0.1)
        stamps["exit"] = time.time()
        rc = proc.returncode
        rec["launcher_rc"] = rc
        rec["namespaces_cleaned"] = cleanup_namespaces(proc.pid)
        runs = sorted(p for p in tmp.iterdir() if p.is_dir())
        run_dir = runs[0] if runs else None
        stamps.update(_launcher_stamps(run_dir))
        summary = json.loads((run_dir / "summary.json").read_text()) if run_dir and (run_dir / "summary.json").is_file() else None
        rec["stopped"] = summary["outcome"]["stopped"] if summary else None
        if stopped_by == "interrupted":
            rec["status"], rec["reason"] = "interrupted", "the campaign was stopped"
        elif stopped_by:
            rec["reason"] = stopped_by
        elif rc != 0:
            why = f"killed by signal {-rc}" if rc < 0 else f"launcher exit status {rc}"
            tail = (tmp / "launch.log").read_text(errors="replace").strip().splitlines()[-3:]
            rec["reason"] = f"{why}: {' | '.join(tail)[:300]}"
        elif run_dir is None or not (run_dir / FULL).is_file():
            rec["reason"] = "no log was written"
        if run_dir is not None and (run_dir / FULL).is_file():
            try:
                prune(run_dir / FULL, run_dir / PRUNED)
                stamps["pruned"] = time.time()
                if rec["status"] != "interrupted" and not rec["reason"]:
                    rec["metrics"] = episode_metrics(run_dir / PRUNED, spec.task, controller_of(spec))
                    stamps["metrics"] = time.time()
                    rec["completed"] = rec["stopped"] == "end"
                    rec["status"] = "ok"
            except (lcmlog.LogError, ValueError, IndexError) as e:
                rec["reason"] = "; ".join(x for x in (rec["reason"], f"log unreadable: {str(e)[:200]}") if x)
            keep = [PRUNED, "summary.json", "timeline.png", "sim.log", "perception.log", "executor.log", "logger.log"]
            if spec.keep_frames:
                keep.append(FULL)
            for f in keep:
                if (run_dir / f).is_file():
                    rec["files"][f] = (run_dir / f).read_bytes()
        rec["files"]["launch.log"] = (tmp / "launch.log").read_bytes()
        stamps["collected"] = time.time()
        rec["timing"] = stage_times(stamps)
    except BaseException as e:  # KeyboardInterrupt in a Ray task (ray.cancel): end the launcher
        if proc is not None and proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(20.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            cleanup_namespaces(proc.pid)
        if not isinstance(e, Exception):
            raise
        rec["reason"] = f"runner error: {type(e).__name__}: {str(e)[:200]}"
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    rec["wall_s"] = round(time.time() - t0, 2)
    return rec

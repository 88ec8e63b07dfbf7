"""`make run`: the hardware-in-the-loop stack for a task, recorded to logs/<run>/.

Starts lcm-logger, the simulator, perception and the executor (in that order), shows live
status, stops at the task's end condition, after --duration, on Ctrl-C, or when any part dies
(saying which and why), then writes the run's summary, timeline plot and camera video.
With --supervise (make run SUPERVISE=1) a part that fails is restarted as deploy/supervise.py's
policy says (the systemd units' policy), and the run ends only when the policy gives up.
As root the whole run lives in its own network namespace, removed afterwards; otherwise it
uses the host's LCM URL.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any, Sequence

from verifsa.core.endcond import parse_end
from verifsa.core.errors import VerifsaError
from verifsa.core import authkey as keys
from verifsa.core.task import Task, load_task
from verifsa.core.wire import Mode
from verifsa.synth.fsa import Controller

from . import calibcheck, stack
from .monitor import Live
from .netns import URL, Netns
from .procs import Supervisor
from .supervise import Restarter, policy_for

ROOT = Path(__file__).resolve().parents[1]
_stop_requested = False


def _on_signal(signum: int, frame: FrameType | None) -> None:
    global _stop_requested
    _stop_requested = True


@dataclass
class Outcome:
    reason: str          # "end", "duration", "interrupted", "died: <part>"
    ok: bool             # the end condition was reached


def _say(msg: str) -> None:
    print(f"run: {msg}", file=sys.stderr, flush=True)


def subscribe(lc: Any, live: Live, quiet: bool, first: dict[str, float] | None = None) -> list[Any]:
    """Subscribe `live` to the channels the status line reads; before any part starts, so that
    the first action is seen too. first: each channel's first message's wall time goes there
    (timing.json)."""
    from vf import action_t, exec_status_t, props_t, sim_truth_t

    def on(channel: str, data: bytes) -> None:
        if first is not None and channel not in first:
            first[channel] = time.time()
        try:
            if channel == "VF_EXEC_STATUS":
                st = exec_status_t.decode(data)
                if live.authentic(st, channel):
                    live.status = st
            elif channel == "VF_PROPS":
                p = props_t.decode(data)
                if live.authentic(p, channel):
                    live.props = p
            elif channel == "VF_SIM_TRUTH":
                t = sim_truth_t.decode(data)
                if live.truth is None or t.nevents != live.truth.nevents:
                    live.events.append(t.event)
                    if not quiet and t.event:
                        _say(f"event: {t.event}")
                live.truth = t
            elif channel == "VF_ACTION":
                a = action_t.decode(data)
                if not live.authentic(a, channel):
                    return
                live.action = a
                if a.action != 0:
                    live.n_actions += 1
                    name = live.controller.actions[live.controller.action_ids.index(a.action)] \
                        if a.action in live.controller.action_ids else f"#{a.action}"
                    live.last_action = name
                    if not quiet:
                        c = live.controller
                        _say(f"action {name}: {c.states[a.state_from].name} -> {c.states[a.state_to].name}")
        except (ValueError, IndexError) as e:  # a malformed message is the executor's business
            _say(f"monitor: could not decode a {channel} message: {e}")

    return [lc.subscribe(ch, on) for ch in ("VF_EXEC_STATUS", "VF_PROPS", "VF_SIM_TRUTH", "VF_ACTION")]


def monitor(lc: Any, live: Live, subs: list[Any], sup: Supervisor, end_text: str, duration: float,
            quiet: bool, restarter: Restarter | None = None, scene_counters: Sequence[str] = ()) -> Outcome:
    """Handle LCM until the run ends; print a status line twice a second."""
    clauses = parse_end(end_text, live.controller.props, scene_counters)
    start = last_print = time.monotonic()
    tty = sys.stderr.isatty()
    try:
        while True:
            lc.handle_timeout(50)
            now = time.monotonic()
            if restarter is not None:
                why = restarter.poll()
                if why:
                    return Outcome(why, False)
            dead = [] if restarter is not None else sup.dead()
            if dead:
                p = dead[0]
                rc = p.proc.returncode if p.proc else None
                return Outcome(f"died: {p.name} (exit status {rc})\n{p.tail()}", False)
            if _stop_requested:
                return Outcome("interrupted", False)
            if live.ended(clauses):
                return Outcome("end", True)
            if duration > 0 and now - start >= duration:
                return Outcome("duration", False)
            if not quiet and now - last_print >= (0.5 if tty else 2.0):
                last_print = now
                line = f"[{now - start:6.1f} s] {live.line()}"
                print(("\r" + line[:160].ljust(160)) if tty else line, end="" if tty else "\n",
                      file=sys.stderr, flush=True)
    finally:
        if tty and not quiet:
            print(file=sys.stderr)
        for s in subs:
            if s is not None:
                lc.unsubscribe(s)


TIMING = "timing.json"   # the run's stage stamps (write_timing); deploy/campaign_episode.py reads it


def write_timing(run_dir: Path, stamps: dict[str, float], first: dict[str, float]) -> None:
    """run_dir/timing.json: the wall time (time.time(), s) at which each stage of the run ended,
    in order, and each listened-to channel's first message (docs/campaign.md "Where an episode's
    time goes"). Only measured, never acted on."""
    doc = {"format": "verifsa.timing/1", "stamps": stamps, "first_message": first}
    (run_dir / TIMING).write_text(json.dumps(doc, indent=2) + "\n")


def run(task: Task, args: argparse.Namespace) -> int:
    stamps: dict[str, float] = {"main": time.time()}
    first: dict[str, float] = {}
    gen = ROOT / "gen" / task.root.resolve().name
    controller = Controller.load(gen / "controller.json")
    backend = args.backend or task.perception.backend
    calibration = None
    if args.level is not None:  # the level's calibration and the table that records it
        from . import leveltable
        calibration = leveltable.calibration_file(task, backend, args.level)
        if not args.no_build:
            leveltable.ensure(task, backend, args.level)
    # the table's calibration must be the one perception runs with: refuse before anything starts
    calibcheck.check(task, backend, stack.exec_binary(task, args.level), calibration)
    # and it must come from the task package and the generator as they are now (issue 25, item 5)
    from verifsa.synth.codegen import check_table_dir
    check_table_dir(task, ROOT / "gen" / stack.exec_binary(task, args.level).parent.name)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    run_dir = Path(args.log_dir) / f"{stamp}-{task.root.resolve().name}"
    run_dir.mkdir(parents=True, exist_ok=False)
    use_ns = os.geteuid() == 0 and not args.no_netns
    url = args.lcm_url or URL
    end_text = args.end or str(task.extra.get("run", {}).get("end", "") or _scene_end(task) or "state == final")
    counters = stack.scene_counters(task)
    parse_end(end_text, controller.props, counters)  # reject a bad condition before anything starts
    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    args.key_path = keys.run_key(getattr(args, "key", ""), run_dir)  # every part gets it (--key): docs/runtime.md
    parts = stack.parts(task, gen, run_dir, url, args)
    _say(f"{task.name}: logs in {run_dir}; {'network namespace' if use_ns else 'host LCM ' + url}")
    ns = Netns("run") if use_ns else None
    import lcm

    stamps["checked"] = t0 = time.time()
    with (ns if ns is not None else _nullctx()):
        stamps["netns"] = time.time()
        sup = Supervisor(run_dir, ns)
        live = Live(controller, keys.load_key(args.key_path))
        # LCM makes its receive socket lazily, at the first subscribe: the launcher's subscriber
        # is made with this thread inside the namespace, so the socket is made there (and stays).
        with (ns.entered() if ns is not None else _nullctx()):
            lc = lcm.LCM(url)
            subs = subscribe(lc, live, args.quiet, first)
        if not args.quiet:
            _say(f"props (in this order on the status line): {' '.join(controller.props)}")
        view = None
        try:
            if args.view:  # before any part starts, so the page sees the first action too
                from .view.launch import start_view
                view = start_view(task, url, ns.name if ns is not None else "", run_dir, key=args.key_path)
                _say(f"view at {view.url} (the browser view; it ends with the run)")
            restarter = None
            if args.supervise:  # the executor's restart only where the proof covers it (issue 25, item 3)
                policy, refused = policy_for(gen)
                restarter = Restarter(sup, lambda: live.status is not None and live.status.mode == Mode.FAULT,
                                      _world_grace_s(task), say=_say, policy=policy, refused=refused)
                for part, why in refused.items():
                    _say(f"{part} will not be restarted: {why}")
            for p in parts:
                sup.start(p)
                if restarter is not None:
                    restarter.started(p)
                _say(f"started {p.name} (pid {p.proc.pid if p.proc else '?'})")
                stamps[f"started_{p.name}"] = time.time()
                time.sleep(0.2 if p.name != "logger" else 0.3)
            with (ns.entered() if ns is not None else _nullctx()):
                out = monitor(lc, live, subs, sup, end_text, float(args.duration), args.quiet, restarter, counters)
            stamps["ended"] = time.time()
        finally:
            sup.stop_all()
            if view is not None:
                view.stop()
        stamps["stopped"] = time.time()
    stamps["netns_removed"] = time.time()
    elapsed = time.time() - t0
    _say(f"stopped: {out.reason} after {elapsed:.1f} s")
    from .summary import write_outputs
    summary = write_outputs(task, controller, run_dir, out.reason, elapsed, video=not args.no_video,
                            supervise=restarter.record() if restarter is not None else None,
                            key=keys.load_key(args.key_path), timeline=not args.no_timeline)
    stamps["summary"] = time.time()
    write_timing(run_dir, stamps, first)
    print(json.dumps(summary["outcome"], indent=2))
    _say(f"wrote {run_dir}/summary.json" + ("" if args.no_timeline else ", timeline.png")
         + ("" if args.no_video else ", camera.mp4"))
    return 0 if out.ok or (out.reason == "duration" and args.duration_ok) else 1


def _scene_end(task: Task) -> str:
    """The end condition of the task's declarative scene (scene.yaml `end`), "" none."""
    from verifsa.core import scene as declarative
    return declarative.load_scene(task).end if declarative.has_scene(task) else ""


def _world_grace_s(task: Task) -> float:
    """How long a run goes on after the sim died: the longest action timeout, and 5 s more."""
    return max([a.timeout_ms for a in task.actions] or [20000]) / 1000.0 + 5.0


class _nullctx:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> None:
        return None


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m verifsa.deploy.launch", description=__doc__.splitlines()[0])
    p.add_argument("--task", default="tasks/red_blocks", help="task package (its gen/<task>/ must exist: make gen)")
    p.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds (0: at the end condition only)")
    p.add_argument("--duration-ok", action="store_true", help="exit 0 when stopped by --duration")
    p.add_argument("--end", default="", help="end condition instead of task.yaml's run.end, e.g. 'red_on_table == 0'")
    p.add_argument("--seed", type=int, default=1, help="simulator scene seed")
    p.add_argument("--red", type=int, help="red blocks at the start (default: task.yaml sim.red)")
    p.add_argument("--yellow", type=int, help="yellow blocks at the start (default: task.yaml sim.yellow)")
    p.add_argument("--add-rate", type=float, help="blocks added per minute (default: task.yaml sim.add_rate_per_min)")
    p.add_argument("--variation", choices=["on", "off"], default="on", help="visual variation in the simulator")
    p.add_argument("--backend", default="", help="perception backend (default: task.yaml perception.backend)")
    p.add_argument("--level", type=int, choices=range(4), default=None,
                   help="simulator difficulty level 0..3 (vf-sim --level); perception runs with that level's "
                        "calibration.L<k>.json and the executor with the table recording it (default: the "
                        "task's calibration.json, gen/<task>/)")
    p.add_argument("--no-build", action="store_true",
                   help="with --level: do not (re)build the level's executor, only check its calibration "
                        "(make campaign builds each level's once, before its episodes)")
    p.add_argument("--realtime", type=float, default=1.0, help="simulator speed: 1.0 real time, 2.0 twice as fast")
    p.add_argument("--lcm-url", default="", help=f"LCM URL (default {URL})")
    p.add_argument("--no-netns", action="store_true", help="do not create a network namespace even as root")
    p.add_argument("--log-dir", default="logs", help="where logs/<run>/ goes")
    p.add_argument("--no-video", action="store_true", help="skip the camera video")
    p.add_argument("--no-timeline", action="store_true",
                   help="skip timeline.png (make campaign draws it from the episode's pruned log)")
    p.add_argument("--no-frames-log", action="store_true",
                   help="lcm-logger records every channel but the camera frames (VF_CAM_*): make campaign "
                        "without --keep-frames, which drops them from the log anyway; needs --no-video")
    p.add_argument("--quiet", action="store_true", help="no live status")
    p.add_argument("--supervise", action="store_true", help="restart failed parts as deploy/supervise.py says (make run SUPERVISE=1)")
    p.add_argument("--view", action="store_true", help="serve the live browser view on 127.0.0.1 (make run VIEW=1)")
    p.add_argument("--key", default="", help="deployment key file (make run KEY=...; default: a new one in logs/<run>/key)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.no_frames_log and not args.no_video:
        parser.error("--no-frames-log needs --no-video: the video is made from the logged camera frames")
    try:
        return run(load_task(args.task), args)
    except VerifsaError as e:
        print(f"run: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

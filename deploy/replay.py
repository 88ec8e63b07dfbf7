"""`make replay LOG=…`: play a recorded run into a fresh executor and compare its decisions.

lcm-logplayer plays the log's inputs of the executor (VF_PROPS and VF_ARM_STATUS) at the
recorded pace, in a network namespace of its own; a fresh executor with the same table
decides on them and publishes on VF_*_REPLAY channels, so its output never mixes with the
recorded VF_ACTION. Its clock is shifted by the log's age (--clock-offset-us), so recorded
capture times look as old to it as they did live. The decisions are compared one by one:
the same sequence passes (exit 0); the first difference is shown step by step (exit 1).

What is played is what the recorded executor received, no more: a copy of the log's inputs
(`logs/<run>/replay/inputs.lcmlog`) without the propositions published before the recorded
executor was listening (it decides on every proposition message it accepts while not waiting
for an action, so those before its first decision never reached it) and without those
logged after its last message (it was stopped before the logger).

With --perception, the recorded camera frames are played instead of the recorded
propositions, and a fresh perception process (optionally with other thresholds: --t, --f)
grounds them: the comparison of the controller's moves (TAKE decisions) then shows how the
decisions would change. The frames are cut as the props are: from the capture of the one the
recorded executor's first decision was made on, to its last message (replay/frames.lcmlog);
decisions after the recording's last are said, not compared. This is open loop: the recorded world does not react to a different
decision (the recorded arm reports answer whatever command has their seq), so read the
comparison up to the first difference.

The log is checked whole first (deploy/lcmlog.py: every event parses, header by header, to
the end of the file): a log cut mid-event or with a corrupt header is refused with the byte
offset where it breaks (exit 2), and a file that is not an LCM log says so. With
--allow-truncated only the intact part before the break is played and compared, and replay
says how many events and bytes it dropped.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from verifsa.core.errors import VerifsaError
from verifsa.core.task import load_task
from verifsa.core.wire import KINDS
from verifsa.synth.fsa import Controller

from . import lcmlog, stack
from .netns import URL, Netns
from .procs import Part, Supervisor
from .summary import read_log

CLOCK_LAG_US = 250_000  # more than lcm-logplayer takes to start; well within --max-skew-ms


@dataclass(frozen=True)
class Decision:
    props_seq: int
    state_from: int
    state_to: int
    action: int
    kind: int
    utime: int = field(default=0, compare=False)  # when it was decided (replay: log time - CLOCK_LAG_US)

    @staticmethod
    def of(a: Any) -> "Decision":
        return Decision(a.props_seq, a.state_from, a.state_to, a.action, a.kind, a.utime)

    def show(self, c: Controller) -> str:
        names = dict(zip(c.action_ids, c.actions))
        return (f"props #{self.props_seq:<6} {c.states[self.state_from].name:>3} -> {c.states[self.state_to].name:<3} "
                f"{names.get(self.action, self.action):<28} {KINDS.get(self.kind, self.kind)}")


def compare(c: Controller, rec: list[Decision], got: list[Decision], context: int = 3) -> tuple[bool, str]:
    """(same, report): the first difference with some context, step by step."""
    n = min(len(rec), len(got))
    first = next((i for i in range(n) if rec[i] != got[i]), None)
    if first is None and len(rec) == len(got):
        return True, f"replay: {len(rec)} decisions, all identical to the recording"
    if first is None:
        first = n
    lines = [f"replay: decisions differ at step {first + 1} (recorded {len(rec)}, replayed {len(got)}):",
             f"  {'step':>5}  {'recorded':<62} replayed"]
    for i in range(max(0, first - context), min(max(len(rec), len(got)), first + context + 1)):
        r = rec[i].show(c) if i < len(rec) else "(none)"
        g = got[i].show(c) if i < len(got) else "(none)"
        mark = "  " if i < n and rec[i] == got[i] else "!!"
        lines.append(f"{mark}{i + 1:>5}  {r:<62} {g}")
    return False, "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    import lcm
    from vf import action_t, exec_status_t

    task = load_task(args.task)
    log = Path(args.log)
    if not log.is_file():
        raise VerifsaError(f"no log file {str(log)!r} (make run writes logs/<run>/run.lcmlog)")
    try:
        checked = lcmlog.verified(log, args.allow_truncated)
    except lcmlog.LogError as e:
        raise lcmlog.LogError(f"{e}; --allow-truncated plays them" if e.truncatable else str(e), e.check) from None
    dropped = "" if checked.whole else (
        f"replay: --allow-truncated: {checked.message()}; playing the intact part, {checked.events} events "
        f"({checked.intact} bytes); {checked.dropped()}")
    if dropped:
        print(dropped, flush=True)
    gen = Path(__file__).resolve().parents[1] / "gen" / task.root.resolve().name
    c = Controller.load(gen / "controller.json")
    key_file = Path(args.key) if args.key else (log.parent / "key" if (log.parent / "key").exists() else None)
    from verifsa.core.authkey import load_key
    recording = read_log(checked, frames=False, key=None if key_file is None else load_key(key_file))
    with_key = [] if key_file is None else ["--key", str(key_file)]
    recorded = [Decision.of(a) for a in recording.actions]
    if not recorded:
        raise VerifsaError(f"{log} holds no VF_ACTION messages to compare with"
                           + (f" before byte {checked.intact}" if dropped else ""))
    out_dir = Path(args.out) if args.out else log.parent / "replay"
    out_dir.mkdir(parents=True, exist_ok=True)
    n_inputs = (0, 0)  # (VF_PROPS, VF_ARM_STATUS) played, without --perception
    if args.perception:  # the frames, as logged (no copy: they are most of the log)
        # the frames from the one the recorded executor's first decision was made on: those
        # before it gave props the recorded executor never received (it was not listening yet),
        # and a fresh executor would decide on each (a noop per frame in a waiting state); a
        # copy, so a truncated log is played from its intact part as well
        first = next((m for m in recording.props if m.seq == recorded[0].props_seq), None)
        if first is None:
            raise VerifsaError(f"{log} lacks the props message #{recorded[0].props_seq} of the recorded "
                               f"executor's first decision: replay --perception cannot tell which frames it saw")
        inputs = out_dir / "frames.lcmlog"
        first_event, last_exec = _write_frames(checked, inputs, first.utime)
        play = [str(inputs)]
    else:
        inputs = out_dir / "inputs.lcmlog"
        first_event, last_exec = _write_inputs(checked, inputs, recorded[0].props_seq)
        n_inputs = _count_inputs(inputs)
        play = [str(inputs)]
    got: list[Decision] = []
    status: list[Any] = []       # the replayed executor's VF_EXEC_STATUS_REPLAY
    props_seen: list[int] = []   # with --perception: fresh perception's VF_PROPS

    with Netns("replay") as ns:
        sup = Supervisor(out_dir, ns)
        try:
            with ns.entered():
                lc = lcm.LCM(URL)
                lc.subscribe("VF_ACTION_REPLAY", lambda ch, data: got.append(Decision.of(action_t.decode(data))))
                lc.subscribe("VF_EXEC_STATUS_REPLAY", lambda ch, data: status.append(exec_status_t.decode(data)))
                if args.perception:
                    lc.subscribe("VF_PROPS", lambda ch, data: props_seen.append(len(data)))
            if args.perception:
                pcmd = [str(Path(sys.executable)), "-m", "verifsa.perception", "run", "--task", str(task.root), "--lcm-url", URL,
                        *with_key]
                for opt in ("t", "f"):
                    if getattr(args, opt) is not None:
                        pcmd += [f"--{opt}", str(getattr(args, opt))]
                perception = sup.start(Part("perception", pcmd, stack.python_env()))
                # listening once it says which backend it runs (printed after it subscribed)
                end = time.monotonic() + 120
                with ns.entered():
                    while "perception: backend=" not in perception.tail(50):
                        if time.monotonic() > end:
                            raise VerifsaError("replay: perception did not start within 120 s")
                        _pump(lc, sup)
            exec_cmd = [str(stack.exec_binary(task)), "--action-channel", "VF_ACTION_REPLAY", "--status-channel",
                        "VF_EXEC_STATUS_REPLAY", "--arm-cmd-channel", "VF_ARM_CMD_REPLAY", "--lcm-url", URL, *with_key]
            session = _recorded_session(checked)
            if session:  # the recorded arm reports name the recorded executor's session (docs/runtime.md)
                exec_cmd += ["--session", str(session)]
            if args.perception and (args.t is not None or args.f is not None):
                exec_cmd += ["--calib-digest", f"{_what_if_digest(task, args.t, args.f):x}"]
            lead = 1.0
            while True:
                # the executor's clock: the log's time from the moment the player starts, so recorded
                # capture times are as old to it as they were live, held CLOCK_LAG_US behind it: a
                # clock ahead of the recording would see a DONE stamped just after its command was
                # sent as stamped before the replayed command, and reject it (docs/runtime.md, arm
                # reports); it must be listening by then (its first status says so): on a busy
                # machine, start it again with a longer lead
                start = time.time() + lead
                executor = sup.start(Part("executor", [*exec_cmd, "--clock-offset-us",
                                                       str(first_event - int(start * 1e6) - CLOCK_LAG_US)]))
                with ns.entered():
                    while not status and time.time() < start:
                        _pump(lc, sup)
                if status:
                    break
                if lead >= 16:
                    raise VerifsaError(f"replay: the executor said nothing within {lead:.0f} s of its start")
                sup.stop(executor)
                sup.parts.remove(executor)
                lead *= 2
            time.sleep(max(0.0, start - time.time()))
            player = sup.start(Part("logplayer", [str(stack.lcm_tool("lcm-logplayer")), "-l", URL, *play]))
            with ns.entered():
                while player.proc is not None and player.proc.poll() is None:
                    _pump(lc, sup, player)
                # the decisions still in flight: the executor publishes each before its next status,
                # so a status that counts every input played (with --perception: every props message
                # fresh perception published, none for 1.5 s) comes after the last decision
                def settled(quiet_until: float) -> bool:
                    if not status:
                        return False
                    if args.perception:
                        return status[-1].received >= len(props_seen) and time.monotonic() >= quiet_until
                    return bool(status[-1].received >= n_inputs[0] and status[-1].arm_received >= n_inputs[1])

                end = time.monotonic() + 60
                quiet = time.monotonic() + 1.5
                while time.monotonic() < end:
                    n = len(props_seen)
                    _pump(lc, sup, player)
                    if len(props_seen) != n:
                        quiet = time.monotonic() + 1.5
                    if settled(quiet):
                        break
                else:
                    print("replay: warning: the executor had not received every input played 60 s after "
                          "the player ended", file=sys.stderr)
        finally:
            sup.stop_all()
    if args.perception:
        # fresh perception publishes its own props (other seq numbers, maybe other values):
        # compare what the controller did, the TAKE decisions, and count the halts
        def takes(ds: list[Decision]) -> list[Decision]:
            return [Decision(0, d.state_from, d.state_to, d.action, d.kind) for d in ds if d.kind == 0]
        # only frames logged before the recorded executor's last message were played; of those
        # the last ones may have come after its last decision (it was stopped before their
        # props reached it): decisions beyond the recording's are said, not compared (a
        # cut by the replayed executor's clock made the last one depend on perception's latency)
        rec_t, got_t = takes(recorded), takes(got)
        extra = len(got_t) - len(rec_t)
        same, report = compare(c, rec_t, got_t[: len(rec_t)] if extra > 0 else got_t)
        if extra > 0:
            report += (f"\nreplay: {extra} decision(s) after the recording's last, on frames logged before the "
                       f"recorded executor stopped: not compared")
        unc = (sum(d.kind == 1 for d in recorded), sum(d.kind == 1 for d in got))
        report += f"\nreplay: uncertain halts recorded {unc[0]}, with fresh perception {unc[1]}"
    else:
        same, report = compare(c, recorded, got)
    print(report)
    (out_dir / "compare.txt").write_text((f"{dropped}\n" if dropped else "") + report + "\n")
    return 0 if same else 1


def _what_if_digest(task: Any, t: float | None, f: float | None) -> int:
    """The calibration digest of a perception run with other thresholds (perception/task_io.py),
    for the replayed executor to accept: the what-if of --t/--f (unsigned)."""
    from verifsa.perception import task_io
    try:
        th = task_io.overridden(task_io.thresholds(task, task.perception.backend), t, f)
    except ValueError as e:
        raise VerifsaError(f"replay: {e}") from None
    return th.digest & 0xFFFFFFFFFFFFFFFF


def _pump(lc: Any, sup: Supervisor, player: Part | None = None) -> None:
    """Handle LCM for up to 50 ms; a part other than the player that has died ends the replay."""
    lc.handle_timeout(50)
    dead = [p for p in sup.dead() if p is not player]
    if dead:
        raise VerifsaError(f"replay: {dead[0].name} died:\n{dead[0].tail()}")


def _count_inputs(inputs: Path) -> tuple[int, int]:
    """(VF_PROPS, VF_ARM_STATUS) messages in the inputs copy: what the executor is to receive."""
    chans = [ev.channel for ev in lcmlog.events(lcmlog.verified(inputs))]
    return chans.count("VF_PROPS"), chans.count("VF_ARM_STATUS")


def _recorded_session(log: "Path | lcmlog.Check") -> int:
    """The session of the recorded executor's first command (0: it sent none): the replayed
    executor runs as it, since the recorded arm reports answer (that session, seq) and an
    executor takes a report as its command's only for its own session."""
    from vf import arm_cmd_t

    for ev in lcmlog.events(lcmlog.verified(log), lambda ch: ch == "VF_ARM_CMD"):
        try:
            return int(arm_cmd_t.decode(ev.data).session)
        except ValueError:
            continue
    return 0


def _write_inputs(log: "Path | lcmlog.Check", dest: Path, first_seq: int) -> tuple[int, int]:
    """Copy into dest what the recorded executor received: VF_ARM_STATUS, and VF_PROPS from seq
    first_seq (its first decision's) up to its last message. One pass over the log (the inputs
    are small; the frames are not kept). Returns (the copy's first timestamp, the time of the
    recorded executor's last message)."""
    from vf import props_t

    last_exec = 0
    inputs: list[tuple[int, str, bytes, bool]] = []  # (time, channel, data, is a props message)
    for ev in lcmlog.events(lcmlog.verified(log), lambda ch: ch in ("VF_ACTION", "VF_EXEC_STATUS",
                                                                    "VF_ARM_STATUS", "VF_PROPS")):
        ch, t = ev.channel, ev.timestamp
        if ch in ("VF_ACTION", "VF_EXEC_STATUS"):
            last_exec = t
        elif ch == "VF_ARM_STATUS":
            inputs.append((t, ch, ev.data, False))
        elif ch == "VF_PROPS":
            try:
                seq = props_t.decode(ev.data).seq
            except ValueError:
                seq = first_seq  # undecodable: played, for the executor to reject as it did live
            if first_seq <= seq:
                inputs.append((t, ch, ev.data, True))
    kept = [(t, ch, data) for t, ch, data, is_props in inputs if not is_props or t <= last_exec]
    if not kept:
        raise VerifsaError(f"{log} holds none of the executor's inputs to play")
    _write_log(dest, kept)
    return kept[0][0], last_exec


def _write_log(dest: Path, events: "list[tuple[int, str, bytes]]") -> None:
    """events, (timestamp, channel, data) in order, as the LCM log dest."""
    import lcm

    out = lcm.EventLog(str(dest), "w", overwrite=True)
    try:
        for t, ch, data in events:
            out.write_event(t, ch, data)
    finally:
        out.close()


def _write_frames(log: "Path | lcmlog.Check", dest: Path, first_utime: int) -> tuple[int, int]:
    """Copy into dest what fresh perception and the executor are to receive for --perception:
    VF_ARM_STATUS, and the camera frames captured at first_utime or later (utime, the first
    field after the fingerprint) up to the recorded executor's last message. Returns (the
    copy's first timestamp, the time of the recorded executor's last message)."""
    import struct

    kept: list[tuple[int, str, bytes]] = []
    last_exec = 0
    for ev in lcmlog.events(lcmlog.verified(log), lambda ch: ch in ("VF_ACTION", "VF_EXEC_STATUS", "VF_ARM_STATUS")
                            or ch.startswith("VF_CAM_")):
        if ev.channel in ("VF_ACTION", "VF_EXEC_STATUS"):
            last_exec = ev.timestamp
        elif ev.channel == "VF_ARM_STATUS":
            kept.append((ev.timestamp, ev.channel, ev.data))
        elif len(ev.data) < 16 or struct.unpack_from(">q", ev.data, 8)[0] >= first_utime:
            kept.append((ev.timestamp, ev.channel, ev.data))  # a broken frame is played: perception counts it
    kept = [k for k in kept if k[0] <= last_exec]
    if not kept:
        raise VerifsaError(f"{log} holds no frames or arm reports to play")
    _write_log(dest, kept)
    return kept[0][0], last_exec


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m verifsa.deploy.replay", description=__doc__.splitlines()[0])
    p.add_argument("log", help="the run's LCM log, logs/<run>/run.lcmlog")
    p.add_argument("--task", default="tasks/red_blocks", help="the run's task package")
    p.add_argument("--out", help="where the replay's logs go (default logs/<run>/replay/)")
    p.add_argument("--perception", action="store_true", help="re-run perception on the recorded frames")
    p.add_argument("--t", type=float, help="with --perception: another true threshold")
    p.add_argument("--f", type=float, help="with --perception: another false threshold")
    p.add_argument("--allow-truncated", action="store_true",
                   help="play and compare only the intact part of a log cut mid-event or with a corrupt header, "
                        "saying how many events and bytes are dropped (default: refuse such a log, naming the "
                        "byte offset where it breaks)")
    p.add_argument("--key", default=None,
                   help="the run's key file: the replayed executor checks the recorded tags with it (and fresh "
                        "perception tags with it); default: the log's folder's key, if there is one")
    args = p.parse_args(argv)
    try:
        return run(args)
    except (VerifsaError, PermissionError, FileNotFoundError) as e:
        print(f"replay: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

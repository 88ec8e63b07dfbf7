"""`make hil-net`: the loop on three hosts joined by a switch, one episode per network fault.

Hosts (deploy/netnet.py): `sim` (the simulator), `perc` (perception, as a robot's perception
computer), `exec` (the executor and lcm-logger, as the arm's controller). The same processes as
`make run` (deploy/stack.py), LCM multicast with ttl=1 over the switch. Each episode applies one
fault to what the perception host and the executor host send (props; arm commands, actions,
status), runs until the task's end condition or --duration, and reads the executor host's log.

Per fault it prints: decisions, uncertain halts, stale entries, rejected messages (rej_seq of
them), the oldest props acted on, unsafe events (the simulator's truth), whether the task
finished, and the evidence that the fault happened. Exit status 1 when any episode had an unsafe
event, acted on props older than the executor's stale limit, or shows no sign of its fault; a
fault may stop the task from finishing, never make it unsafe.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, Sequence

from verifsa.core.endcond import parse_end
from verifsa.core.errors import VerifsaError
from verifsa.core import authkey as keys
from verifsa.core.task import Task, load_task
from verifsa.core.wire import MODES, Mode
from verifsa.synth.fsa import Controller

from . import launch, stack
from .monitor import Live
from .netnet import FAULTS, URL, Fault, Network
from .procs import Supervisor
from .summary import Recording, outcome, read_log

ROOT = Path(__file__).resolve().parents[1]
PLACE = {"logger": "exec", "sim": "sim", "perception": "perc", "executor": "exec"}
FAULTED = ("perc", "exec")
STALE_MS = 1000   # vf-exec's default --stale-ms, which deploy/stack.py does not change


def _say(msg: str) -> None:
    print(f"hil-net: {msg}", file=sys.stderr, flush=True)


def oldest_acted_on_ms(rec: Recording) -> float:
    """The largest age (decision time - capture time) of the props behind an action taken."""
    worst = 0.0
    by_seq: dict[int, list[Any]] = {}
    for m in rec.props:
        by_seq.setdefault(m.seq, []).append(m)
    for a in rec.actions:
        if a.action == 0:
            continue
        cands = [m for m in by_seq.get(a.props_seq, []) if m.utime <= a.utime]
        if not cands:   # the props it acted on never reached the log: count it as too old
            return float("inf")
        ages = [(a.utime - m.utime) / 1e3 for m in cands]
        worst = max(worst, min(ages))
    return worst


class EpisodeLive(Live):
    """Live that also ends the episode when the executor is in FAULT (it acts no more)."""

    def ended(self, clauses: list[Any]) -> bool:
        return super().ended(clauses) or (self.status is not None and self.status.mode == Mode.FAULT)


class PartitionWatch(threading.Thread):
    """After the first action (or --partition-at s), pull the faulted hosts' cables for
    f.partition_s; watch the executor's status meanwhile (modes seen, stale counter)."""

    def __init__(self, net: Network, live: Live, f: Fault, at_s: float) -> None:
        super().__init__(name="partition", daemon=True)
        self.net, self.live, self.f, self.at_s = net, live, f, at_s
        self.done = threading.Event()
        self.stop_req = threading.Event()
        self.modes: set[int] = set()
        self.stale_before: int | None = None
        self.stale_after: int | None = None
        self.cut_at: float | None = None
        self.actions_during = 0

    def run(self) -> None:
        t0 = time.monotonic()
        while not self.stop_req.is_set() and self.live.n_actions < 1 and time.monotonic() - t0 < self.at_s:
            time.sleep(0.05)
        while not self.stop_req.is_set() and time.monotonic() - t0 < self.at_s + 30 and \
                (self.live.status is None or self.live.status.mode not in (0, 2)):
            time.sleep(0.05)   # not while an action runs: cut between actions (RUN or UNC)
        if self.stop_req.is_set():
            return
        st = self.live.status
        self.stale_before = st.stale if st is not None else 0
        n0 = self.live.n_actions
        self.net.partition(FAULTED, True)
        self.cut_at = time.monotonic()
        try:
            end = self.cut_at + self.f.partition_s
            while time.monotonic() < end and not self.stop_req.is_set():
                if self.live.status is not None:
                    self.modes.add(self.live.status.mode)
                time.sleep(0.05)
        finally:
            self.net.partition(FAULTED, False)
        self.actions_during = self.live.n_actions - n0
        st = self.live.status
        self.stale_after = st.stale if st is not None else 0
        self.done.set()


def episode(task: Task, c: Controller, f: Fault, args: argparse.Namespace, out: Path) -> dict[str, Any]:
    import lcm

    run_dir = out / f.name
    run_dir.mkdir(parents=True)
    end_text = args.end or str(task.extra.get("run", {}).get("end", "state == final"))
    gen = ROOT / "gen" / task.root.resolve().name
    args.key_path = keys.run_key(getattr(args, "key", "") or "", run_dir)  # authenticated, as make run
    parts = stack.parts(task, gen, run_dir, URL, args)
    watch: PartitionWatch | None = None
    t0 = time.time()
    with Network(["sim", "perc", "exec"]) as net:
        for p in parts:
            p.ns = net.hosts[PLACE[p.name]]
        sup = Supervisor(run_dir, None)
        live = EpisodeLive(c, keys.load_key(args.key_path))
        with net.hosts["exec"].entered():   # the launcher listens where the logger records
            lc = lcm.LCM(URL)
            subs = launch.subscribe(lc, live, quiet=True)
        if f.kind != "partition" and f.kind != "none":
            net.fault(f, FAULTED, seed=args.seed)
        try:
            for p in parts:
                sup.start(p)
                time.sleep(0.2 if p.name != "logger" else 0.3)
            if f.kind == "partition":
                watch = PartitionWatch(net, live, f, args.partition_at)
                watch.start()
            with net.hosts["exec"].entered():
                res = launch.monitor(lc, live, subs, sup, end_text, float(args.duration), quiet=True,
                                     scene_counters=stack.scene_counters(task))
            if watch is not None and res.reason == "end" and not watch.done.is_set():
                watch.stop_req.set()   # the task ended before the partition could finish
        finally:
            if watch is not None:
                watch.stop_req.set()
                watch.join(10)
            sup.stop_all()
            net_counts = net.counters()
        names = net.names()
    elapsed = time.time() - t0
    rec = read_log(run_dir / "run.lcmlog", frames=False, key=keys.load_key(args.key_path))
    o = outcome(task, c, rec, res.reason, elapsed)
    st = rec.status[-1] if rec.status else None
    faulted = st is not None and st.mode == Mode.FAULT
    stopped = "executor FAULT" if res.ok and faulted else res.reason.splitlines()[0]
    row: dict[str, Any] = {
        "fault": f.name, "netem": f.netem, "stopped": stopped, "finished": res.ok and not faulted,
        "elapsed_s": round(elapsed, 1), "decisions": o["decisions"], "uncertain_halts": o["uncertain_halts"],
        "stale_entries": o.get("stale_events"), "rejected": o.get("rejected"),
        "rej_seq": st.rej_seq if st is not None else None, "rej_old": st.rej_old if st is not None else None,
        "rej_replay": st.rej_replay if st is not None else None, "props_gap": st.props_gap if st is not None else None,
        "actions": sum(o["actions"].values()),
        "unsafe_events": o.get("unsafe_events"), "oldest_acted_on_ms": round(oldest_acted_on_ms(rec), 1),
        "fault_reason": bytes(st.fault).decode("utf-8", "replace").rstrip("\0") if st is not None and faulted else "",
        "network": net_counts, "namespaces": names}
    if watch is not None:
        row["partition"] = {"cut": watch.cut_at is not None, "completed": watch.done.is_set(),
                            "modes_seen": sorted(watch.modes), "stale_before": watch.stale_before,
                            "stale_after": watch.stale_after, "actions_during": watch.actions_during}
    row["evidence"], row["fault_seen"] = evidence(f, row)
    row["ok"] = (row["unsafe_events"] == 0 and row["oldest_acted_on_ms"] <= STALE_MS and row["fault_seen"]
                 and not res.reason.startswith("died"))
    (run_dir / "episode.json").write_text(json.dumps({"row": row, "outcome": o}, indent=2, default=str) + "\n")
    return row


def evidence(f: Fault, row: dict[str, Any]) -> tuple[str, bool]:
    n = row["network"]
    if f.kind == "none":
        return "no rules", n["dropped"] == n["duplicated"] == n["queued"] == 0
    if f.kind == "loss":
        return f"{n['dropped']} packets dropped", n["dropped"] > 0
    if f.kind == "duplicate":
        return f"{n['duplicated']} packets copied", n["duplicated"] > 0
    if f.kind == "delay":
        return (f"{n['queued']} delayed (max {n.get('max_delay_ms', 0)} ms), {n.get('overtaken', 0)} overtaken",
                n["queued"] > 0 and not n.get("delayer_errors") and (f.delay is None or f.delay.hold_share == 0 or n.get("overtaken", 0) > 0))
    p = row.get("partition", {})
    lost = sum(n["tx_dropped"].values())
    seen = bool(p.get("completed")) and 3 in p.get("modes_seen", []) and \
        (p.get("stale_after") or 0) > (p.get("stale_before") or 0)
    modes = ",".join(MODES.get(m, str(m)) for m in p.get("modes_seen", []))
    return (f"{f.partition_s:g} s cut, {lost} sends lost, modes {modes or '-'}, "
            f"stale {p.get('stale_before')}->{p.get('stale_after')}, {p.get('actions_during', 0)} actions"), seen


COLS = [("fault", "fault"), ("netem", "netem"), ("decisions", "decisions"), ("uncertain_halts", "UNC halts"),
        ("stale_entries", "stale"), ("rejected", "rejected"), ("rej_seq", "of them seq"), ("rej_old", "of them old"),
        ("rej_replay", "of them replay"), ("props_gap", "props lost"),
        ("oldest_acted_on_ms", "oldest acted on [ms]"), ("unsafe_events", "unsafe"), ("finished", "finished"),
        ("evidence", "fault seen")]


def table(rows: list[dict[str, Any]]) -> str:
    head = "| " + " | ".join(h for _, h in COLS) + " |"
    sep = "|" + "|".join("---" for _ in COLS) + "|"
    lines = [head, sep]
    for r in rows:
        cells = [("yes" if r[k] else "no") if k == "finished" else str(r[k]) for k, _ in COLS]
        if not r["fault_seen"]:
            cells[-1] += " (NOT SEEN)"
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m verifsa.deploy.hilnet", description=__doc__.splitlines()[0])
    p.add_argument("--task", default="tasks/red_blocks", help="task package (gen/<task>/ and build/<task>/vf-exec must exist)")
    p.add_argument("--faults", default=",".join(FAULTS), help=f"comma-separated, from: {', '.join(FAULTS)}")
    p.add_argument("--duration", type=float, default=120.0, help="most seconds per episode")
    p.add_argument("--end", default="", help="end condition instead of task.yaml's run.end")
    p.add_argument("--seed", type=int, default=1, help="simulator scene seed; also the delayer's draws (iptables statistic cannot be seeded)")
    p.add_argument("--red", type=int, help="red blocks at the start (default: task.yaml)")
    p.add_argument("--yellow", type=int, help="yellow blocks at the start (default: task.yaml)")
    p.add_argument("--add-rate", type=float, default=0.0, help="blocks added per minute (default 0)")
    p.add_argument("--realtime", type=float, default=1.0, help="simulator speed")
    p.add_argument("--partition-at", type=float, default=15.0,
                   help="partition: cut after the first action, or after this many seconds at the latest")
    p.add_argument("--log-dir", default="logs", help="where logs/<stamp>-hilnet-<task>/<fault>/ goes")
    p.add_argument("--json", type=Path, help="also write the rows to this file")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    names = [x.strip() for x in args.faults.split(",") if x.strip()]
    bad = [x for x in names if x not in FAULTS]
    if bad or not names:
        print(f"hil-net: error: unknown fault {','.join(bad)[:200]!r} (known: {', '.join(FAULTS)})", file=sys.stderr)
        return 2
    args.variation, args.backend = "on", ""
    if os.geteuid() != 0:
        print("hil-net: error: needs root (ip netns add, iptables in the switch namespace)", file=sys.stderr)
        return 2
    try:
        task = load_task(args.task)
        c = Controller.load(ROOT / "gen" / task.root.resolve().name / "controller.json")
        parse_end(args.end or str(task.extra.get("run", {}).get("end", "state == final")), c.props,
                  stack.scene_counters(task))
    except VerifsaError as e:
        print(f"hil-net: error: {e}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGINT, launch._on_signal)
    signal.signal(signal.SIGTERM, launch._on_signal)
    out = Path(args.log_dir) / f"{time.strftime('%Y%m%d-%H%M%S')}-hilnet-{task.root.resolve().name}"
    rows: list[dict[str, Any]] = []
    for name in names:
        if launch._stop_requested:
            break
        _say(f"episode {name} ({FAULTS[name].netem}) on perc and exec ...")
        r = episode(task, c, FAULTS[name], args, out)
        _say(f"  {r['stopped']} after {r['elapsed_s']} s: {r['decisions']} decisions, unsafe {r['unsafe_events']}, "
             f"{r['evidence']}" + (f"; FAULT: {r['fault_reason']}" if r["fault_reason"] else ""))
        rows.append(r)
    print(table(rows))
    (out / "hilnet.json").write_text(json.dumps(rows, indent=2, default=str) + "\n")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2, default=str) + "\n")
    _say(f"logs in {out}")
    if launch._stop_requested:
        return 130
    return 0 if rows and all(r["ok"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())

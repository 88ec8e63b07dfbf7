"""The restart policy of a supervised run (`make run SUPERVISE=1`) and of the systemd units.

One table, POLICY, says per part what systemd's Restart=, RestartSec=, StartLimitBurst= and
StartLimitIntervalSec= say: deploy/target.py renders the units from it, and the launcher's
Restarter follows it. As systemd does:

- on-failure: restarted when it exits with a status other than 0 or is killed by a signal other
  than SIGTERM, SIGINT, SIGHUP, SIGPIPE (a clean stop is not a failure); after restart_s.
- more than `burst` starts within `interval_s`: not restarted again (the start limit), and the
  run ends saying so.
- no: never restarted.

The simulator is the world: a restarted one is a new world (blocks, arm pose, the firmware's
sessions all gone), which the executor's state knows nothing of. So the sim is never restarted:
when it dies the run goes on only until the executor has said FAULT (its command gets no DONE
within its timeout) or, if it was commanding nothing, for the longest action timeout; then the
run ends. Starting again on a new world is a fresh `make run` (docs/run.md).

A restarted executor starts in the controller's initial state while the world goes on; that is
within the proof only where every state the task's model can reach is one of its initial states
(synth/verify/restart.py, recorded by make gen as verification.json's "restart"). Where it is not
(parcel_sort: `initial: "!parcel_scanned"`), or where verification.json records no such check,
the executor's policy is `no` (policy_for): it is never restarted, the run ends saying why, and
its systemd unit says Restart=no. Every executor waits for the arm (`--wait-arm`).
"""

from __future__ import annotations

import json
import signal
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

from .procs import Part, Supervisor

CLEAN_SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP, signal.SIGPIPE)


@dataclass(frozen=True)
class Policy:
    restart: str          # "on-failure" or "no" (systemd Restart=)
    restart_s: float      # RestartSec=
    burst: int            # StartLimitBurst=: starts allowed within interval_s
    interval_s: float     # StartLimitIntervalSec=


POLICY: dict[str, Policy] = {
    "logger": Policy("on-failure", 1.0, 5, 60.0),
    "perception": Policy("on-failure", 1.0, 5, 60.0),
    # a new executor is a new session: the arm refuses the old one's commands, and the new one
    # commands nothing until the arm is free (docs/run.md)
    "executor": Policy("on-failure", 1.0, 5, 60.0),
    "sim": Policy("no", 0.0, 1, 60.0),
}


def restart_refused(gen: Path) -> str:
    """Why the proof of gen/<task>/ does not cover a restarted executor, or "" when it does:
    verification.json's "restart" (synth/verify/restart.py) must say "ok": true."""
    from verifsa.synth.verify.restart import KEY
    task = gen.name
    vj = gen / "verification.json"
    try:
        doc = json.loads(vj.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        return f"task {task}: {vj} cannot be read ({str(e)[:120]}): no proof covers a restart"
    rec = doc.get(KEY) if isinstance(doc, dict) else None
    if not isinstance(rec, dict) or not isinstance(rec.get("ok"), bool):
        return f"task {task}: {vj} records no {KEY!r} check: run make gen TASK=tasks/{task} again"
    if rec["ok"] is True:
        return ""
    init = str(rec.get("init", "?"))[:120]
    if rec.get("note"):
        return f"task {task}: {str(rec['note'])[:200]}"
    path = " ".join(str(x) for x in rec.get("path", []))[:300]
    return (f"task {task}: the model's initial states are `initial: {init}`, but it reaches "
            f"{str(rec.get('uncovered', '?'))[:120]} ({path}); a restarted executor starts there in "
            "the controller's initial state, which no proof covers")


def policy_for(gen: Path) -> tuple[dict[str, Policy], dict[str, str]]:
    """POLICY for the task of gen/<task>/, and why a part's restart is refused (part -> reason):
    the executor's Restart= is no where its restart is not covered (restart_refused)."""
    pol, refused = dict(POLICY), {}
    why = restart_refused(gen)
    if why:
        pol["executor"] = replace(POLICY["executor"], restart="no")
        refused["executor"] = why
    return pol, refused


def unit_lines(part: str, policy: dict[str, Policy] | None = None) -> tuple[str, str]:
    """([Unit] lines, [Service] lines) of part's policy (default POLICY), as systemd spells them."""
    p = (POLICY if policy is None else policy)[part]
    unit = f"StartLimitBurst={p.burst}\nStartLimitIntervalSec={p.interval_s:g}"
    service = f"Restart={p.restart}" + (f"\nRestartSec={p.restart_s:g}" if p.restart != "no" else "")
    return unit, service


def failed(returncode: int) -> bool:
    """Whether an exit status counts as a failure (Restart=on-failure)."""
    return returncode != 0 and -returncode not in CLEAN_SIGNALS


@dataclass
class Restarter:
    """Follows POLICY for the parts of a Supervisor. poll() restarts what is due and returns why
    the run must end, or "" to go on. `executor_faulted` says whether the executor has reported
    FAULT (the launcher's view of VF_EXEC_STATUS)."""
    sup: Supervisor
    executor_faulted: Callable[[], bool]
    world_grace_s: float              # the longest action timeout (+ a margin)
    say: Callable[[str], None] = print
    policy: dict[str, Policy] = field(default_factory=lambda: dict(POLICY))
    refused: dict[str, str] = field(default_factory=dict)   # part -> why it is never restarted
    starts: dict[str, list[float]] = field(default_factory=dict)
    restarts: dict[str, int] = field(default_factory=dict)
    exits: list[dict[str, object]] = field(default_factory=list)
    _due: dict[str, float] = field(default_factory=dict)
    _sim_dead_at: float | None = None
    _seen: list[object] = field(default_factory=list)  # the processes already handled (kept alive)

    def started(self, part: Part) -> None:
        self.starts.setdefault(part.name, []).append(time.monotonic())

    def poll(self) -> str:
        now = time.monotonic()
        for p in self.sup.dead():
            assert p.proc is not None
            if any(p.proc is q for q in self._seen):
                continue
            self._seen.append(p.proc)
            rc = p.proc.returncode
            pol = self.policy.get(p.name, Policy("no", 0.0, 1, 60.0))
            self.exits.append({"part": p.name, "exit_status": rc, "failed": failed(rc),
                               "after_s": round(now - self.starts.get(p.name, [now])[-1], 2)})
            if p.name == "sim":
                self._sim_dead_at = now
                self.say(f"sim died (exit status {rc}): not restarted (a new sim is a new world); "
                         f"the run ends when the executor FAULTs, or in {self.world_grace_s:.0f} s")
                continue
            if p.name in self.refused and failed(rc):
                return f"died: {p.name} (exit status {rc}): not restarted: {self.refused[p.name]}\n{p.tail()}"
            if pol.restart != "on-failure" or not failed(rc):
                return f"died: {p.name} (exit status {rc}; Restart={pol.restart})\n{p.tail()}"
            recent = [t for t in self.starts.get(p.name, []) if now - t < pol.interval_s]
            if len(recent) >= pol.burst:
                return (f"died: {p.name} (exit status {rc}): start limit hit, {len(recent)} starts "
                        f"within {pol.interval_s:g} s (StartLimitBurst={pol.burst})\n{p.tail()}")
            self._due[p.name] = now + pol.restart_s
            self.say(f"{p.name} died (exit status {rc}): restarting in {pol.restart_s:g} s")
        for name, due in list(self._due.items()):
            if now >= due:
                del self._due[name]
                part = next(q for q in self.sup.parts if q.name == name)
                self.sup.restart(part)
                self.started(part)
                self.restarts[name] = self.restarts.get(name, 0) + 1
                self.say(f"restarted {name} (pid {part.proc.pid if part.proc else '?'}), "
                         f"restart {self.restarts[name]}")
        if self._sim_dead_at is not None:
            if self.executor_faulted():
                return "died: sim; the executor FAULTed (no DONE from a dead arm)"
            if now - self._sim_dead_at > self.world_grace_s:
                return f"died: sim; the executor commanded nothing within {self.world_grace_s:.0f} s"
        return ""

    def record(self) -> dict[str, object]:
        """What summary.json's "supervise" says: the policy, restarts per part, every exit."""
        return {"policy": {k: vars(v) for k, v in self.policy.items()}, "refused": dict(self.refused),
                "restarts": dict(self.restarts), "exits": list(self.exits)}

"""Start, watch and stop the processes of a run, each by its own PID.

Every part writes its stdout and stderr to `<run dir>/<name>.log`. Parts are stopped in the
reverse of their start order (the executor first, so nothing acts while the others go
down; the logger last, so everything is recorded): SIGTERM, then SIGKILL after a grace
period. Only processes this module started are ever signalled.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Sequence

from .netns import Netns


@dataclass
class Part:
    name: str
    cmd: list[str]
    env: dict[str, str] = field(default_factory=dict)
    ns: Netns | None = None          # run in this namespace instead of the Supervisor's (make hil-net)
    proc: subprocess.Popen[Any] | None = None
    log: Path | None = None
    _fh: IO[bytes] | None = None

    def tail(self, lines: int = 8) -> str:
        """The last lines the part printed (for 'which part died and why')."""
        if self.log is None or not self.log.exists():
            return ""
        text = self.log.read_text(encoding="utf-8", errors="replace").splitlines()
        return "\n".join(text[-lines:])


class Supervisor:
    def __init__(self, run_dir: Path, ns: Netns | None) -> None:
        self.run_dir = run_dir
        self.ns = ns
        self.parts: list[Part] = []

    def start(self, part: Part, restart: bool = False) -> Part:
        part.log = self.run_dir / f"{part.name}.log"
        if part._fh is not None:
            part._fh.close()
        part._fh = part.log.open("ab" if restart else "wb")  # a restart adds to the part's log
        env = {**os.environ, **part.env}
        cmd: Sequence[str] = part.cmd
        ns = part.ns if part.ns is not None else self.ns
        if ns is not None:
            cmd = ["ip", "netns", "exec", ns.name, *cmd]  # ip execs cmd: the PID is cmd's
        part.proc = subprocess.Popen(cmd, stdout=part._fh, stderr=subprocess.STDOUT, env=env,
                                     stdin=subprocess.DEVNULL, start_new_session=True)
        if not restart:
            self.parts.append(part)
        return part

    def restart(self, part: Part) -> Part:
        """Start an exited part again, same command, same log (appended): deploy/supervise.py."""
        if part.proc is not None and part.proc.poll() is None:
            raise RuntimeError(f"{part.name} (pid {part.proc.pid}) is still running")
        if part._fh is not None:
            part._fh.write(b"\n--- restarted by the supervisor ---\n")
            part._fh.flush()
        return self.start(part, restart=True)

    def dead(self) -> list[Part]:
        """Parts that have exited."""
        return [p for p in self.parts if p.proc is not None and p.proc.poll() is not None]

    def stop_all(self, grace_s: float = 5.0) -> None:
        for part in reversed(self.parts):
            self.stop(part, grace_s)

    def stop(self, part: Part, grace_s: float = 5.0) -> int | None:
        p = part.proc
        if p is None:
            return None
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
            deadline = time.monotonic() + grace_s
            while p.poll() is None and time.monotonic() < deadline:
                time.sleep(0.05)
            if p.poll() is None:
                p.kill()
                p.wait()
        if part._fh is not None:
            part._fh.close()
            part._fh = None
        return p.returncode

"""`make run VIEW=1`: the launcher starts the view's server as a process of its own, on the
host (its page is on the host's 127.0.0.1), receiving LCM inside the run's namespace, and waits
until it is subscribed before the run's parts start. Ended by its PID with the run."""

from __future__ import annotations

import os
import select
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from verifsa.core.errors import VerifsaError
from verifsa.core.task import Task

ROOT = Path(__file__).resolve().parents[2]


@dataclass
class View:
    proc: subprocess.Popen[Any]
    url: str

    def stop(self, grace_s: float = 5.0) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(grace_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc.stdout is not None:
            self.proc.stdout.close()


def start_view(task: Task, url: str, netns: str, run_dir: Path, timeout_s: float = 60.0,
               key: Path | None = None) -> View:
    """The view's server, receiving the run's LCM; with key (the run's deployment key) it shows
    only messages tagged with it as what they claim to be."""
    cmd = [sys.executable, "-m", "verifsa.deploy.view", "live", "--task", str(task.root), "--lcm-url", url]
    if netns:
        cmd += ["--netns", netns]
    if key is not None:
        cmd += ["--key", str(key)]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    with (run_dir / "view.log").open("wb") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, stdin=subprocess.DEVNULL, env=env,
                                cwd=ROOT, start_new_session=True)
    assert proc.stdout is not None
    end = time.monotonic() + timeout_s
    line = b""
    while time.monotonic() < end and proc.poll() is None:
        if select.select([proc.stdout], [], [], 0.2)[0]:
            line = proc.stdout.readline()
            break
    text = line.decode("utf-8", "replace").strip()
    if not text.startswith("view: http://"):
        View(proc, "").stop()
        tail = (run_dir / "view.log").read_text(encoding="utf-8", errors="replace")[-400:]
        raise VerifsaError(f"the view did not start (said {text[:200]!r}); {run_dir / 'view.log'}: {tail}")
    return View(proc, text.split()[1])

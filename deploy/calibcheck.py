"""Before `make run` starts anything: the executor's table and perception must agree on the
calibration (issue 11 item 3). The table's calibration digest (core/schema.py: thresholds t, f
and the SHA-256 of the calibration file make gen read) is what the built executor reports
(`vf-exec --version`); perception's is that of the thresholds and the file it will run with
(perception/task_io.py). On a mismatch the executor would refuse every props message
(rej_calib): the launcher refuses to start instead, saying which file changed.
"""

from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

from verifsa.core.errors import VerifsaError
from verifsa.core.task import Task


@dataclass(frozen=True)
class TableCalibration:
    digest: int          # unsigned
    file: str            # relative to the task folder, "" none
    sha256: str          # "" none
    t: float
    f: float


_LINE = re.compile(r"calibration digest 0x([0-9a-f]{16}); file (\S+); sha256 (\S+); t (\S+); f (\S+)")


def table_calibration(exe: Path) -> TableCalibration:
    """The calibration compiled into an executor, from its --version."""
    try:
        r = subprocess.run([str(exe), "--version"], capture_output=True, text=True, timeout=30)
    except OSError as e:
        raise VerifsaError(f"cannot run {exe}: {e.strerror} (make exec builds it)") from None
    m = _LINE.search(r.stdout)
    if r.returncode != 0 or not m:
        raise VerifsaError(f"{exe} --version does not name its calibration (rebuild it: make exec): "
                           f"{(r.stdout + r.stderr)[:200]!r}")
    file, sha = ("" if s == "none" else s for s in (m.group(2), m.group(3)))
    return TableCalibration(int(m.group(1), 16), file, sha, float(m.group(4)), float(m.group(5)))


def check(task: Task, backend: str, exe: Path, calibration: Path | None = None) -> None:
    """Raise VerifsaError, naming the file that changed, unless the executor's table and the
    perception of `backend` (with `calibration`, default the task's) carry the same
    calibration digest."""
    from verifsa.perception import task_io

    table = table_calibration(exe)
    th = task_io.thresholds(task, backend, calibration)
    if th.digest & 0xFFFFFFFFFFFFFFFF == table.digest:
        return
    fix = f"run `make gen TASK={task.root}` (make run then rebuilds the executor)"
    have = f"the table of {exe} was generated from " + (
        f"{table.file} (sha256 {table.sha256[:16]}..., t={table.t} f={table.f})" if table.file
        else f"no calibration file (task.yaml's t={table.t} f={table.f})")
    if th.calibration is None and not table.file:
        why = f"{task.root / 'task.yaml'} changed after make gen: its thresholds are t={th.t} f={th.f}"
    elif th.calibration is None:
        why = (f"perception (backend {backend}) has no calibration file "
               f"{task_io.calibration_path(task, backend)} (removed after make gen?)")
    else:
        used = Path(th.source)
        try:
            rel = used.resolve().relative_to(task.root.resolve()).as_posix()
        except ValueError:
            rel = used.name
        if rel != table.file:
            why = f"perception (backend {backend}) would run with {used}, another calibration"
        else:
            why = (f"{used} changed after make gen (sha256 {th.sha256[:16]}... now, t={th.t} f={th.f}; "
                   f"calibration digest 0x{th.digest & 0xFFFFFFFFFFFFFFFF:016x}, the table's 0x{table.digest:016x})")
    raise VerifsaError(f"calibration mismatch: {why}; {have}; the executor would refuse every props message: {fix}")

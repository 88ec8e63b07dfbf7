"""The executor of a difficulty level: the task's verified controller with that level's calibration.

`make gen` proves the controller and writes gen/<task>/ with the task's calibration.json; the
table records that calibration's digest and p_min (docs/runtime.md), and the executor refuses
props carrying another digest (rej_calib). A run at `--level K` has perception use
`calibration[.<backend>].L<K>.json` (perception/levels.py), so it needs a table that records
*that* calibration: the same controller, whose proof does not depend on the calibration
(Spin proves the controller under Assumption 1), rendered again by synth/codegen.py with the
level's thresholds, p_t, p_f and file digest into gen/<task>.L<K>/, and built by the runtime's
own rule into build/<task>.L<K>/vf-exec. Theorem 2's running bound the executor reports is
then p_min^N with the level's p_min. Only a table that make gen marked VERIFIED is re-rendered;
gen/<task>/ is never touched.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

from verifsa.core.calibration import load_calibration
from verifsa.core.errors import VerifsaError
from verifsa.core.task import Task
from verifsa.synth.codegen import check_table_dir, table_calibration, write_table
from verifsa.synth.verify import critical
from verifsa.synth.fsa import Controller

ROOT = Path(__file__).resolve().parents[1]


def name(task: Task, level: int) -> str:
    """gen/ and build/ folder name of the level's table: <task>.L<k>."""
    return f"{task.root.resolve().name}.L{level}"


def calibration_file(task: Task, backend: str, level: int) -> Path:
    from verifsa.perception.levels import level_path
    p = level_path(task, backend, level)
    if not p.is_file():
        raise VerifsaError(f"no level-{level} calibration {p} for backend {backend}: "
                           f"run `make calibrate-levels TASK={task.root}`")
    return p


def ensure(task: Task, backend: str, level: int, make: str = "make") -> Path:
    """Write gen/<task>.L<k>/ (unchanged files are left alone) and build its vf-exec; its path.
    One at a time on this checkout (an exclusive lock on build/.leveltable.lock): two makes of
    the same executor at once race on its intermediate files (a campaign's parallel launchers
    lost episodes to that)."""
    import fcntl

    lock = ROOT / "build" / ".leveltable.lock"
    lock.parent.mkdir(parents=True, exist_ok=True)
    with lock.open("a") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        return _ensure(task, backend, level, make)


def _ensure(task: Task, backend: str, level: int, make: str) -> Path:
    src = ROOT / "gen" / task.root.resolve().name
    table = src / "vf_table.c"
    if not table.is_file():
        raise VerifsaError(f"{table} is missing: run `make gen TASK={task.root}` first")
    if "#define VF_TABLE_VERIFIED 1" not in (src / "vf_table.h").read_text(encoding="utf-8"):
        raise VerifsaError(f"{src}/vf_table.h is not a verified table: a level's table is made only "
                           f"from a controller make gen proved")
    check_table_dir(task, src)   # the controller of gen/<task>/ is for the inputs as they are now
    path = calibration_file(task, backend, level)
    out = ROOT / "gen" / name(task, level)
    controller = Controller.load(src / "controller.json")
    write_table(task, controller, out, verified=True,
                calibration=table_calibration(task, load_calibration(path)),
                critical=critical.recorded(src, controller))   # the mask make gen proved (issue 23, item 1)
    cj = out / "controller.json"
    text = (src / "controller.json").read_text(encoding="utf-8")
    if not cj.is_file() or cj.read_text(encoding="utf-8") != text:
        cj.write_text(text, encoding="utf-8")
    exe = ROOT / "build" / name(task, level) / "vf-exec"
    r = subprocess.run([make, "-s", "-C", str(ROOT), f"build/{name(task, level)}/vf-exec"],
                       capture_output=True, text=True)
    if r.returncode != 0 or not exe.is_file():
        raise VerifsaError(f"building {exe} failed (rc {r.returncode}): {(r.stdout + r.stderr).strip()[-200:]}")
    return exe

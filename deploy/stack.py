"""The processes of a run and their command lines, in start order.

logger first (so everything is recorded), then the simulator, perception, and the executor
last (so it only starts acting when its inputs are there). The real lcm-logger binary is
started, not the .venv/bin wrapper, so that its PID is the logger's own and SIGTERM reaches it.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from verifsa.core.errors import VerifsaError
from verifsa.core.task import Task

from .procs import Part

ROOT = Path(__file__).resolve().parents[1]
CAMERA_PREFIX = "VF_CAM_"   # the camera frames' channels (VF_CAM_OVERHEAD, ...): sim/lcm_io.c names them
SITE = ROOT / ".venv" / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"


def lcm_tool(name: str) -> Path:
    """The real binary of an LCM tool shipped in the lcm wheel (lcm-logger, lcm-logplayer)."""
    p = SITE / "bin" / name
    if not p.is_file():
        raise FileNotFoundError(f"{p} is missing: run make bootstrap")
    return p


def channels_but(prefix: str) -> str:
    """An LCM channel regex (lcm_subscribe anchors it, ^(...)$) for every channel that does not
    start with prefix, written without look-ahead: a channel is one of prefix's proper prefixes,
    or it leaves prefix at its first differing character."""
    if not prefix or not all(ch.isalnum() or ch == "_" for ch in prefix):
        raise ValueError(f"channels_but: expected a prefix of letters, digits and _, got {prefix!r}")
    alts = [prefix[:i] + f"[^{prefix[i]}].*" for i in range(len(prefix))]
    alts += [prefix[:i] for i in range(1, len(prefix))]
    return "(" + "|".join(alts) + ")"


def python_env() -> dict[str, str]:
    """PYTHONPATH for a Python part: this checkout and its own generated messages first. The
    .venv's verifsa-lcmtypes.pth may point at another checkout (worktrees share one .venv),
    whose vf messages need not be the ones the executor was built with: every props message
    would then be undecodable to it, and it would never act."""
    return {"PYTHONPATH": f"{ROOT}:{ROOT / 'gen' / 'lcmtypes' / 'python'}"}


def exec_binary(task: Task, level: int | None = None) -> Path:
    """build/<task>/vf-exec; at a difficulty level the level's table's (deploy/leveltable.py)."""
    folder = task.root.resolve().name if level is None else f"{task.root.resolve().name}.L{level}"
    return ROOT / "build" / folder / "vf-exec"


def sim_binary() -> Path:
    return ROOT / "build" / "sim" / "vf-sim"


def scene_args(task: Task) -> list[str]:
    """vf-sim's scene flags for the task (core/scene.py sim_args: --scene-file for a scene.yaml)."""
    from verifsa.core import scene as declarative
    return declarative.sim_args(task)


def scene_counters(task: Task) -> list[str]:
    """The names of the task's scene's own truth counters (sim_truth_t.counter_name), as
    `vf-sim info` lists them; VerifsaError when vf-sim is not built or fails."""
    import json
    scene = scene_args(task)
    sim = sim_binary()
    if not sim.exists():
        raise VerifsaError(f"{sim} is missing: make sim")
    r = subprocess.run([str(sim), "info", *scene], capture_output=True, text=True)
    if r.returncode != 0:
        raise VerifsaError(f"vf-sim info {' '.join(scene)}: exit status {r.returncode}: {r.stderr.strip()[-300:]}")
    return [str(c) for c in json.loads(r.stdout).get("counters", [])]


def parts(task: Task, gen: Path, run_dir: Path, url: str, args: argparse.Namespace) -> list[Part]:
    sim_cfg = task.extra.get("sim", {}) or {}
    py = str(ROOT / ".venv" / "bin" / "python")
    env = python_env()
    log_cmd = [str(lcm_tool("lcm-logger")), "--lcm-url", url, "--force"]
    if getattr(args, "no_frames_log", False):   # --no-frames-log: every channel but the camera frames
        log_cmd += ["--channel", channels_but(CAMERA_PREFIX)]
    logger = Part("logger", [*log_cmd, str(run_dir / "run.lcmlog")])
    sim = [str(sim_binary()), *scene_args(task), "--seed", str(args.seed), "--lcm-url", url,
           "--variation", args.variation, "--realtime", str(args.realtime)]
    level = getattr(args, "level", None)   # --level K: the sim's difficulty, that level's calibration
    if level is not None:
        sim += ["--level", str(level)]
    for opt, key, given in (("--red", "red", args.red), ("--yellow", "yellow", args.yellow),
                            ("--add-rate", "add_rate_per_min", args.add_rate)):
        val = given if given is not None else sim_cfg.get(key)
        if val is not None:
            sim += [opt, str(val)]
    supervised = bool(getattr(args, "supervise", False))
    if supervised:  # a restarted executor learns from the repeated status whether the arm is free
        sim += ["--status-ms", "200"]
    perception = [py, "-m", "verifsa.perception", "run", "--task", str(task.root), "--lcm-url", url]
    if args.backend:
        perception += ["--backend", args.backend]
    if level is not None:
        from .leveltable import calibration_file
        perception += ["--calibration", str(calibration_file(task, args.backend or task.perception.backend, level))]
    executor = [str(exec_binary(task, level)), "--lcm-url", url, "--task-dir", str(task.root)] + \
        (["--wait-arm"] if supervised else [])   # --task-dir: refuse a table whose inputs changed
    key_path = getattr(args, "key_path", None)  # the deployment key: every part tags and checks (docs/runtime.md)
    if key_path is not None:
        sim, perception, executor = (c + ["--key", str(key_path)] for c in (sim, perception, executor))
    return [logger, Part("sim", sim), Part("perception", perception, env), Part("executor", executor)]

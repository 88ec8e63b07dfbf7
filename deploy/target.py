"""The robot side: render the systemd units of deploy/systemd/ for an installed checkout.

    python -m verifsa.deploy.target --task tasks/red_blocks [--can can0] [--dest /etc/systemd/system]

writes verifsa-logger.service, verifsa-perception.service, verifsa-executor.service and
verifsa.target with this checkout's absolute paths (the executor, .venv's python, the real
lcm-logger binary) and the launch configuration deploy/systemd/robot.env (copied beside the
units as verifsa-robot.env, edit it there). Then `systemctl daemon-reload` and
`systemctl start verifsa.target`. Nothing is started here. docs/deploy.md has the details.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import Sequence

from verifsa.core.errors import VerifsaError
from verifsa.core.task import load_task

from . import stack, supervise

ROOT = Path(__file__).resolve().parents[1]
UNITS = ("verifsa-logger.service", "verifsa-perception.service", "verifsa-executor.service", "verifsa.target")
IFACE_RE = re.compile(r"[A-Za-z0-9_.-]{1,15}")


def render(task_dir: str, dest: Path, can: str = "") -> list[Path]:
    """Write the units and the environment file into dest; returns the files written."""
    task = load_task(task_dir)
    exe = stack.exec_binary(task)
    if not exe.is_file():
        raise VerifsaError(f"no executor {exe}: run `make exec TASK={task_dir}` (after make gen) first")
    if can and not IFACE_RE.fullmatch(can):
        raise VerifsaError(f"--can {can!r} is not a network interface name")
    dest.mkdir(parents=True, exist_ok=True)
    env = dest / "verifsa-robot.env"
    text = (ROOT / "deploy/systemd/robot.env").read_text()
    text = re.sub(r"(?m)^VERIFSA_TASK=.*$", f"VERIFSA_TASK={task.root.resolve()}", text)
    if not env.exists():  # the operator's edits are kept
        env.write_text(text)
    subs = {
        "@ENVFILE@": str(env.resolve()), "@PREFIX@": str(ROOT), "@TASK@": task.name,
        "@PYTHON@": str(ROOT / ".venv" / "bin" / "python"), "@LCM_LOGGER@": str(stack.lcm_tool("lcm-logger")),
        "@EXECUTOR@": str(exe), "@ACTUATOR@": f"--can {can}" if can else "",
    }
    out = [env]
    # the restart policy of make run SUPERVISE=1 (one table), with the executor's restart only
    # where the proof covers it (issue 25, item 3)
    policy, refused = supervise.policy_for(ROOT / "gen" / task.root.resolve().name)
    for name in UNITS:
        unit = (ROOT / "deploy/systemd" / name).read_text()
        part = name.removeprefix("verifsa-").removesuffix(".service")
        if part in policy:
            start_limit, restart = supervise.unit_lines(part, policy)
            if part in refused:
                restart = f"# not restarted: {refused[part]}\n{restart}"
            unit = unit.replace("@START_LIMIT@", start_limit).replace("@RESTART@", restart)
        for k, v in subs.items():
            unit = unit.replace(k, v)
        left = re.findall(r"@[A-Z_]+@", unit)
        if left:
            raise VerifsaError(f"deploy/systemd/{name}: unknown placeholders {left}")
        (dest / name).write_text(unit)
        out.append(dest / name)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m verifsa.deploy.target", description=__doc__.splitlines()[0])
    p.add_argument("--task", default="tasks/red_blocks", help="the task package whose table the executor runs")
    p.add_argument("--can", default="", help="drive the arm over SocketCAN on this interface (default: LCM)")
    p.add_argument("--dest", type=Path, default=Path("/etc/systemd/system"), help="where the units go")
    a = p.parse_args(argv)
    try:
        for f in render(a.task, a.dest, a.can):
            print(f"wrote {f}")
    except (VerifsaError, FileNotFoundError) as e:
        print(f"target: error: {e}", file=sys.stderr)
        return 2
    print("next: systemctl daemon-reload && systemctl start verifsa.target")
    return 0


if __name__ == "__main__":
    sys.exit(main())

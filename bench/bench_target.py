"""Bench of the executor on target (issue 16): flash and RAM of each task's table and of the
core at -Os for Cortex-M0/M3/M4 (arm-none-eabi-size: text = flash, data = flash + RAM, bss = RAM),
and instructions per vf_step / per vfe_onProps on Cortex-M3 and M4 under qemu-system-arm
-icount shift=0 (runtime/target/vf_bench_m.c: SysTick on the instruction clock, to 40).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from bench.bench_runtime import _row, _tables  # noqa: E402

CPUS = {"cortex-m0": None, "cortex-m3": "mps2-an385", "cortex-m4": "mps2-an386"}  # M0: size only (no QEMU board)
CORE = ["runtime/vf_core.c", "runtime/vf_exec.c", "runtime/vf_drift.c", "runtime/transport.c"]
CFLAGS = ["-std=c11", "-Wall", "-Wextra", "-Werror", "-mthumb", "-mfloat-abi=soft", "-Os", "-ffunction-sections",
          "-fdata-sections", "-Iruntime", "-Igen/lcmtypes/c"]


def _size(objs: list[Path]) -> tuple[int, int, int]:
    out = subprocess.run(["arm-none-eabi-size", "-t", *map(str, objs)], capture_output=True, text=True,
                         check=True).stdout.splitlines()[-1].split()
    return int(out[0]), int(out[1]), int(out[2])


def _obj(src: str | Path, cpu: str, inc: Path, out: Path) -> Path:
    subprocess.run(["arm-none-eabi-gcc", *CFLAGS, f"-mcpu={cpu}", f"-I{inc}", "-c", str(src), "-o", str(out)],
                   cwd=ROOT, check=True)
    return out


def _instructions(table: Path, cpu: str, machine: str, tmp: Path) -> dict[str, int]:
    elf = tmp / f"bench-{cpu}.elf"
    subprocess.run(["arm-none-eabi-gcc", *CFLAGS, f"-mcpu={cpu}", "--specs=rdimon.specs", "-T",
                    "runtime/target/cortex-m.ld", "-Wl,--gc-sections", f"-I{table}", *CORE, str(table / "vf_table.c"),
                    "runtime/target/vf_bench_m.c", "-lm", "-o", str(elf)], cwd=ROOT, check=True)
    r = subprocess.run(["qemu-system-arm", "-M", machine, "-nographic", "-monitor", "none", "-serial", "none",
                        "-semihosting-config", "enable=on,target=native", "-icount", "shift=0", "-kernel", str(elf)],
                       capture_output=True, text=True, timeout=120, check=True)
    f = r.stdout.split()
    return {f[i]: int(f[i + 1]) for i in range(0, len(f) - 1, 2)}


def run() -> list[dict[str, Any]]:
    subprocess.run([str(ROOT / "tools" / "target" / "install-deps"), "cortex-m"], check=True)
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        for name, table, _ in _tables(tmp):
            for cpu, machine in CPUS.items():
                tt, td, tb = _size([_obj(table / "vf_table.c", cpu, table, tmp / f"{name}-{cpu}-table.o")])
                rows.append(_row("target", f"{name} table {cpu} -Os flash (text+data)", tt + td, "B",
                                 text=tt, data=td, bss=tb))
                if machine is None:
                    continue
                n = _instructions(table, cpu, machine, tmp)
                rows.append(_row("target", f"{name} vf_step {cpu}", n["step"], "instr/step"))
                rows.append(_row("target", f"{name} vfe_onProps {cpu}", n["props"], "instr/msg"))
        for cpu in CPUS:
            objs = [_obj(s, cpu, ROOT / "runtime", tmp / f"core-{cpu}-{Path(s).stem}.o") for s in CORE]
            ct, cd, cb = _size(objs)
            rows.append(_row("target", f"core (vf_core+vf_exec+transport) {cpu} -Os flash", ct + cd, "B",
                             text=ct, data=cd, bss=cb))
    return rows

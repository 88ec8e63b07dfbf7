"""On target (issue 16): the executor core built for other processors gives the same answers.

- Cortex-M3 and Cortex-M4, no OS (TARGET=cortex-m3/-m4: arm-none-eabi-gcc + newlib, run under
  qemu-system-arm on an MPS2 board, semihosting for stdin/stdout/exit status): tests/c/vf_check.c
  with the real table and core is fed the exhaustive step vectors (every state x every {T,F,U}
  valuation of R(q)) and an executor trace, and its output must be byte-identical to the x86-64
  build's.
- The core's step path (vf_step, vfe_onProps) calls nothing a bare-metal build lacks: no
  allocation, no stdio (checked on the Cortex-M0 objects' relocations).
- aarch64: the binaries the runtime tests run under VF_TARGET=aarch64 (make target-test) are ARM.
- liblcm is found where the .venv's Python says (no hard-coded python3.11 path); the aarch64 lcm
  wheel is unpacked only with its pinned sha256.
"""

from __future__ import annotations

import itertools
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from verifsa.synth import codegen

from runtime_support import (ROOT, Check, build_check, flags, paper_cross_road, paper_red_blocks, task_case,
                                  timeouts_of, write)
from test_runtime_step import PAPER_TIMEOUTS, cases
from test_runtime_trace import T0, Runner, random_trace

CORTEX_M = ("cortex-m3", "cortex-m4")


class Recorder(Check):
    """A Check that also keeps every line it was sent (to replay the same trace elsewhere)."""

    def __init__(self, exe: Path) -> None:
        super().__init__(exe)
        self.sent: list[str] = []

    def ask(self, line: str) -> list[str]:
        self.sent.append(line)
        return super().ask(line)


def trace_lines(c: object, exe: Path, seed: int, timeouts: dict[str, int] | None, task: object = None) -> list[str]:
    """The lines of a random executor trace (test_runtime_trace.random_trace) as sent to exe. A
    task package's table carries its drift monitor: the reference models it with the same parameters."""
    drift = codegen.drift_params(task, c, codegen.task_calibration(task)) if task is not None else None  # type: ignore[arg-type]
    r = Runner.start(c, exe, drift=drift)  # type: ignore[arg-type]
    if timeouts:
        r.ref.timeouts = timeouts
    rec = Recorder(exe)
    r.chk.close()
    r.chk = rec
    rec.ask(f"I {T0} 0 1000 1000 0 0.975 0")
    random_trace(r, seed, steps=250)
    rec.ask("C")
    rec.close()
    return rec.sent


def run_all(exe: Path, lines: list[str], name: str = "") -> str:
    chk = Check(exe, name=name)
    out, err = chk.p.communicate("\n".join(lines) + "\n", timeout=300)
    assert chk.p.returncode == 0, f"{exe} ({name or 'x86-64'}) exited {chk.p.returncode}: {err[-2000:]}"
    return out


def controllers() -> list[tuple[str, object, dict[str, object]]]:
    out: list[tuple[str, object, dict[str, object]]] = [
        ("paper_cross_road", paper_cross_road(), {"timeouts": PAPER_TIMEOUTS}),
        ("paper_red_blocks", paper_red_blocks(), {"timeouts": PAPER_TIMEOUTS})]
    for d in sorted(p.parent.name for p in (ROOT / "tasks").glob("*/task.yaml")):
        try:
            task, c = task_case(d)
        except Exception:  # a task that does not synthesize is test_runtime_step's finding
            continue
        out.append((d, c, {"task": task}))
    return out


@pytest.mark.parametrize("cpu", CORTEX_M)
def test_cortex_m_output_identical_to_x86_64(tmp_path: Path, cpu: str) -> None:
    for name, c, kw in controllers():
        d = write(c, tmp_path / name, **kw)  # type: ignore[arg-type]
        host = build_check(d, tmp_path / name / "vf-check")
        arm = build_check(d, tmp_path / name / f"vf-check-{cpu}", name=cpu)
        step = ["H"] + [f"S {q} " + " ".join(map(str, v)) for q, v in cases(c)]  # type: ignore[arg-type]
        n = sum(3 ** len(c.relevant(s.id)) for s in c.states)  # type: ignore[attr-defined]
        assert len(step) == n + 1
        lines = step + trace_lines(c, host, 7, timeouts_of(kw["task"]) if "task" in kw else None,  # type: ignore[arg-type]
                                   kw.get("task"))
        want = run_all(host, lines)
        got = run_all(arm, lines, cpu)
        assert len(want.splitlines()) == len(lines)
        assert got == want, f"{name} on {cpu}: output differs from x86-64 at line " \
            f"{next(i for i, (a, b) in enumerate(zip(got.splitlines() + [''], want.splitlines())) if a != b)}"


# The step path may call these and nothing else (memset: vfe_onProps clears its output; the
# __aeabi_* helpers: libgcc's software floating point and division). No pow: the running bound is
# a product (issue 27 item 9: pow cost ~5000 instructions per decision on a Cortex-M).
STEP_ROOTS = ("vf_step", "vfe_onProps")
STEP_ALLOWED = re.compile(r"^(memset|memcpy|vf_\w+|vfe_\w+|__aeabi_\w+|__\w+_from_thumb|\.L\w*)$")


def relocations(obj: Path) -> dict[str, set[str]]:
    """function -> the symbols its section refers to (-ffunction-sections: one section each)."""
    out = subprocess.run(["arm-none-eabi-objdump", "-r", str(obj)], capture_output=True, text=True, check=True).stdout
    nm = subprocess.run(["arm-none-eabi-nm", "--defined-only", str(obj)], capture_output=True, text=True,
                        check=True).stdout
    refs: dict[str, set[str]] = {f[2]: set() for f in (ln.split() for ln in nm.splitlines()) if len(f) == 3
                                 and f[1] in "tT"}
    cur = None
    for line in out.splitlines():
        m = re.match(r"RELOCATION RECORDS FOR \[\.text\.([\w.]+)\]:", line)
        if m:
            cur = refs.setdefault(m.group(1), set())
        elif line.startswith("RELOCATION RECORDS"):
            cur = None
        elif cur is not None and (f := line.split()) and len(f) == 3 and f[0] != "OFFSET":
            cur.add(re.sub(r"[+-]0x[0-9a-f]+$", "", f[2]))
    return refs


def test_step_path_needs_no_allocation_and_no_stdio(tmp_path: Path) -> None:
    f = flags("cortex-m3")
    refs: dict[str, set[str]] = {}
    for src in f["CORE_SRC"]:
        obj = tmp_path / (Path(src).stem + ".o")
        subprocess.run(["arm-none-eabi-gcc", "-std=c11", "-mcpu=cortex-m0", "-mthumb", "-Os", "-ffunction-sections",
                        "-fdata-sections", "-Iruntime", "-Igen/lcmtypes/c", "-c", src, "-o", str(obj)], cwd=ROOT, check=True)
        refs.update(relocations(obj))
    seen, todo = set(), list(STEP_ROOTS)
    while todo:
        fn = todo.pop()
        if fn in seen:
            continue
        seen.add(fn)
        todo.extend(s for s in refs.get(fn, ()) if s in refs)
    called = set().union(*(refs.get(fn, set()) for fn in seen)) - set(refs) - {s for s in seen}
    called = {s for s in called if not s.startswith(".")}
    bad = sorted(s for s in called if not STEP_ALLOWED.match(s))
    assert not bad, f"the step path ({', '.join(sorted(seen))}) calls {bad}"
    assert "vf_step" in seen and "__aeabi_dmul" in called  # the check sees the real call graph (the bound's multiply)


def test_aarch64_binaries_are_arm(tmp_path: Path) -> None:
    c = paper_red_blocks()
    exe = build_check(write(c, tmp_path, timeouts=PAPER_TIMEOUTS), name="aarch64")
    head = exe.read_bytes()[:20]
    assert head[:4] == b"\x7fELF" and int.from_bytes(head[18:20], "little") == 183  # EM_AARCH64
    chk = Check(exe, name="aarch64")
    assert chk.ask("S 0 1 0 0 0") == ["s", "1", "0", "1", "0"]
    chk.close()


def test_lcm_found_where_python_says(tmp_path: Path) -> None:
    """runtime/rules.mk and can/rules.mk ask the .venv's Python for its site-packages."""
    site = tmp_path / "lib" / "python3.13" / "site-packages"
    py = tmp_path / "python"
    py.write_text(f"#!/bin/sh\necho {site}\n")
    py.chmod(0o755)
    env = {**os.environ, "MAKEFLAGS": ""}
    out = subprocess.run(["make", "-s", "--no-print-directory", f"PY={py}", "runtime-flags"], cwd=ROOT, env=env,
                         capture_output=True, text=True, check=True).stdout
    assert f"-isystem {site}/include" in out and f"{site}/lib/liblcm.a" in out, out
    can = subprocess.run(["make", "-n", "--no-print-directory", f"PY={py}", "-B", "build/can/props_pub"], cwd=ROOT,
                         env=env, capture_output=True, text=True).stdout
    assert f"{site}/include" in can and f"{site}/lib/liblcm.a" in can, can


def test_all_tri_cases_cover_every_valuation() -> None:
    """The vectors fed to the targets are exhaustive over R(q) (what `cases` promises)."""
    c = paper_red_blocks()
    got = {(q, tuple(v[c.props.index(p)] for p in c.relevant(c.states[q].id))) for q, v in cases(c)}
    want = {(s.id, combo) for s in c.states for combo in itertools.product((0, 1, 2), repeat=len(c.relevant(s.id)))}
    assert got == want


def test_an_aarch64_wheel_with_another_hash_is_refused(tmp_path: Path) -> None:
    """tools/target/fetch_lcm_wheel.py unpacks only the pinned wheel; nothing else lands in --out."""
    import zipfile
    fake = tmp_path / "lcm-1.5.3-cp311-cp311-manylinux_2_28_aarch64.whl"
    with zipfile.ZipFile(fake, "w") as z:
        z.writestr("lib/liblcm.a", b"!<arch>\n")
        z.writestr("include/lcm/lcm.h", b"/* not lcm */\n")
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "target" / "fetch_lcm_wheel.py"), "--out",
                        str(tmp_path / "lcm")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "sha256" in r.stderr and "refusing" in r.stderr, r.stderr
    assert not (tmp_path / "lcm").exists()

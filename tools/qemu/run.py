#!/usr/bin/env python3
"""Boot the CAN test guest under TCG, run tests in it, and judge them from the guest's own words.

    run.py --kernel build/qemu/vmlinux --initrd build/qemu/initramfs.cpio \
           --tests smoke,peer --out build/qemu/out [--timeout 120] [--mem 512] [--smp 1]

qemu exits 0 whatever the guest did (a guest that crashes, hangs or never starts its tests
looks the same to its exit status), so the verdict comes only from the lines the guest's /init
writes to its second serial port (tools/qemu/init): PASS needs "VF-VERDICT PASS" and a
"VF-RESULT <t> PASS" for every test asked for. A guest still running after --timeout seconds
is killed (its PID, SIGTERM then SIGKILL) and judged FAIL.

The guest has no network device (-nic none, -nodefaults): nothing it does reaches this
machine's interfaces. Files the guest's tests left under /out come back under OUT/files/.
Written: OUT/console.log (kernel console, ttyS0), OUT/guest.log (test output, ttyS1),
OUT/verdict.json. Exit status: 0 PASS, 1 FAIL, 2 usage or qemu could not start.
"""

from __future__ import annotations

import argparse
import base64
import json
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

QEMU = "qemu-system-x86_64"


def parse_guest_log(text: str, out: Path) -> dict[str, Any]:
    results: dict[str, str] = {}
    verdict = None
    setup_fail: list[str] = []
    files: list[str] = []
    cur: str | None = None
    buf: list[str] = []
    for raw in text.splitlines():
        line = raw.rstrip("\r")
        if cur is not None:
            if line == "VF-FILE-END":
                dst = out / "files" / cur
                dst.parent.mkdir(parents=True, exist_ok=True)
                dst.write_bytes(base64.b64decode("".join(buf)))
                files.append(cur)
                cur, buf = None, []
            else:
                buf.append(line.strip())
            continue
        if m := re.match(r"^VF-RESULT (\S+) (PASS|FAIL)\b", line):
            results[m.group(1)] = m.group(2)
        elif m := re.match(r"^VF-VERDICT (PASS|FAIL)$", line):
            verdict = m.group(1)
        elif line.startswith("VF-SETUP FAIL"):
            setup_fail.append(line)
        elif m := re.match(r"^VF-FILE (\S+)$", line):
            if ".." in Path(m.group(1)).parts:
                setup_fail.append(f"refused file path {m.group(1)}")
                continue
            cur, buf = m.group(1), []
    return {"results": results, "verdict": verdict, "setup_fail": setup_fail, "files": files,
            "truncated_file": cur}


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if out.exists():
        shutil.rmtree(out)
    (out / "files").mkdir(parents=True)
    console, guest = out / "console.log", out / "guest.log"
    tests = [t for t in args.tests.split(",") if t]
    if not tests or any(not re.fullmatch(r"[A-Za-z0-9_-]+", t) for t in tests):
        print(f"run.py: bad --tests {args.tests!r}", file=sys.stderr)
        return 2
    append = (f"console=ttyS0 panic=-1 quiet loglevel=3 vftests={','.join(tests)} "
              f"vftimeout={args.test_timeout} {args.append}").strip()
    cmd = [QEMU, "-accel", "tcg", "-cpu", "max", "-m", str(args.mem), "-smp", str(args.smp),
           "-nodefaults", "-nic", "none", "-display", "none", "-monitor", "none", "-no-reboot",
           "-kernel", args.kernel, "-initrd", args.initrd, "-append", append,
           "-serial", f"file:{console}", "-serial", f"file:{guest}"]
    if args.icount:
        cmd += ["-icount", args.icount]
    t0 = time.monotonic()
    try:
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT)
    except OSError as e:
        print(f"run.py: cannot start {QEMU}: {e}", file=sys.stderr)
        return 2
    timed_out = False
    try:
        qemu_out, _ = proc.communicate(timeout=args.timeout)
    except subprocess.TimeoutExpired:
        timed_out = True
        proc.send_signal(signal.SIGTERM)
        try:
            qemu_out, _ = proc.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            qemu_out, _ = proc.communicate()
    wall = time.monotonic() - t0
    text = guest.read_text(errors="replace") if guest.exists() else ""
    got = parse_guest_log(text, out)
    reasons = []
    if timed_out:
        reasons.append(f"guest still running after {args.timeout} s (killed)")
    if got["verdict"] != "PASS":
        reasons.append(f"guest verdict: {got['verdict'] or 'none (the guest never finished)'}")
    reasons += got["setup_fail"]
    for t in tests:
        if got["results"].get(t) != "PASS":
            reasons.append(f"test {t}: {got['results'].get(t, 'no result')}")
    if got["truncated_file"]:
        reasons.append(f"file {got['truncated_file']} cut off")
    passed = not reasons
    summary = {"pass": passed, "reasons": reasons, "tests": got["results"], "files": got["files"],
               "wall_s": round(wall, 2), "qemu_rc": proc.returncode, "cmdline": append,
               "qemu_output": qemu_out.decode(errors="replace")[-2000:]}
    (out / "verdict.json").write_text(json.dumps(summary, indent=2) + "\n")
    if args.echo or not passed:
        sys.stdout.write(text)
    print(f"hil-can: {'PASS' if passed else 'FAIL'} ({', '.join(f'{k} {v}' for k, v in got['results'].items()) or 'no tests ran'}; "
          f"{wall:.1f} s){'' if passed else ': ' + '; '.join(reasons)}")
    if not passed and console.exists():
        print("--- kernel console (last 40 lines) ---")
        print("\n".join(console.read_text(errors="replace").splitlines()[-40:]))
    return 0 if passed else 1


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kernel", required=True)
    ap.add_argument("--initrd", required=True)
    ap.add_argument("--tests", required=True, help="comma-separated guest tests (tools/qemu/tests/<t>.sh)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--timeout", type=float, default=180.0, help="whole boot, seconds")
    ap.add_argument("--test-timeout", type=int, default=90, help="each test inside the guest, seconds")
    ap.add_argument("--mem", type=int, default=512, help="guest memory, MiB")
    ap.add_argument("--smp", type=int, default=1)
    ap.add_argument("--append", default="", help="more kernel command line (name=value reach the tests' environment)")
    ap.add_argument("--icount", default="", help="qemu -icount argument, e.g. shift=3,sleep=on (guest time from instructions)")
    ap.add_argument("--echo", action="store_true", help="print the guest's test output even on PASS")
    return run(ap.parse_args(argv[1:]))


if __name__ == "__main__":
    sys.exit(main(sys.argv))

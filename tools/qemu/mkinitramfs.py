#!/usr/bin/env python3
"""Build the CAN test guest's initramfs (a newc cpio archive) from files already on this machine.

    mkinitramfs.py --kernel-root build/qemu/kernel --release 6.1.0-58-amd64 \
        --module can --module can-raw --module can-dev --module vcan \
        --bin /usr/bin/candump --bin build/can/can_selftest \
        --file tools/qemu/tests/smoke.sh:/tests/smoke.sh --init tools/qemu/init -o OUT.cpio

Contents: /bin/busybox (static; /init installs its applets), each --bin under /bin with every
shared library that ldd lists at the same path as on this machine (and the dynamic loader),
each --module with the modules it depends on (read from the .ko's `depends=` modinfo field),
uncompressed, under /lib/modules/ with /lib/modules/load.order (dependencies first), each --file,
and the guest init as /init. Exit status: 0 written, 1 something missing (named on stderr).
"""

from __future__ import annotations

import argparse
import lzma
import os
import re
import shutil
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

BUSYBOX = "/usr/bin/busybox"
DIRS = ["bin", "dev", "proc", "sys", "tmp", "out", "run", "lib/modules", "etc"]


class BuildError(Exception):
    pass


def find_module(root: Path, release: str, name: str) -> Path:
    base = root / "lib" / "modules" / release / "kernel"
    if not base.is_dir():
        raise BuildError(f"no modules directory {base}")
    variants = {name, name.replace("-", "_"), name.replace("_", "-")}
    for p in sorted(base.rglob("*.ko*")):
        stem = p.name.split(".ko")[0]
        if stem in variants:
            return p
    raise BuildError(f"module {name!r} not found under {base}")


def module_bytes(path: Path) -> bytes:
    data = path.read_bytes()
    if path.name.endswith(".ko.xz"):
        return lzma.decompress(data)
    if path.name.endswith(".ko"):
        return data
    raise BuildError(f"cannot decompress {path} (only .ko and .ko.xz)")


def depends(data: bytes) -> list[str]:
    m = re.search(rb"(?:^|\x00)depends=([^\x00]*)\x00", data)
    if not m or not m.group(1):
        return []
    return m.group(1).decode().split(",")


def resolve_modules(root: Path, release: str, names: list[str]) -> list[tuple[str, bytes]]:
    """Modules in load order (each after the ones it depends on)."""
    order: list[tuple[str, bytes]] = []
    seen: set[str] = set()
    visiting: set[str] = set()

    def visit(name: str) -> None:
        key = name.replace("_", "-")
        if key in seen:
            return
        if key in visiting:
            raise BuildError(f"module dependency cycle at {name}")
        visiting.add(key)
        data = module_bytes(find_module(root, release, name))
        for dep in depends(data):
            visit(dep)
        visiting.discard(key)
        seen.add(key)
        order.append((key, data))

    for n in names:
        visit(n)
    return order


def shared_libs(binary: Path) -> list[Path]:
    r = subprocess.run(["ldd", str(binary)], capture_output=True, text=True)
    if r.returncode != 0:
        if "not a dynamic executable" in (r.stdout + r.stderr):
            return []
        raise BuildError(f"ldd {binary}: {r.stderr.strip() or r.stdout.strip()}")
    libs = []
    for line in r.stdout.splitlines():
        line = line.strip()
        if "=>" in line:
            target = line.split("=>", 1)[1].split("(")[0].strip()
            if target == "not found" or not target:
                raise BuildError(f"{binary}: shared library missing: {line}")
            libs.append(Path(target))
        elif line.startswith("/"):
            libs.append(Path(line.split("(")[0].strip()))  # the dynamic loader
    return libs


def copy_into(stage: Path, src: Path, dst: str, mode: int | None = None) -> None:
    target = stage / dst.lstrip("/")
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, target)  # follows symlinks: the guest gets the real file
    os.chmod(target, mode if mode is not None else (stat.S_IMODE(src.stat().st_mode) | 0o444))


def build(args: argparse.Namespace) -> None:
    stage = Path(tempfile.mkdtemp(prefix="vf-initramfs-"))
    try:
        for d in DIRS:
            (stage / d).mkdir(parents=True, exist_ok=True)
        copy_into(stage, Path(BUSYBOX), "/bin/busybox", 0o755)
        copy_into(stage, Path(args.init), "/init", 0o755)
        libs: set[Path] = set()
        for b in args.bin:
            src = Path(b) if "/" in b else Path(shutil.which(b) or b)
            if not src.is_file():
                raise BuildError(f"binary {b} not found")
            copy_into(stage, src, f"/bin/{src.name}", 0o755)
            libs.update(shared_libs(src))
        for lib in sorted(libs):
            copy_into(stage, lib, str(lib), 0o755)
            real = lib.resolve()  # the loader may be looked up by its /lib64 name: same file
            if str(real) != str(lib):
                copy_into(stage, real, str(real), 0o755)
        order = resolve_modules(Path(args.kernel_root), args.release, args.module)
        for name, data in order:
            (stage / "lib" / "modules" / f"{name}.ko").write_bytes(data)
        (stage / "lib" / "modules" / "load.order").write_text("".join(f"{n}\n" for n, _ in order))
        for spec in args.file:
            src, _, dst = spec.partition(":")
            if not dst or not Path(src).is_file():
                raise BuildError(f"--file {spec}: want SRC:DST with SRC an existing file")
            copy_into(stage, Path(src), dst, 0o755 if os.access(src, os.X_OK) else 0o644)
        names = subprocess.run(["find", ".", "-mindepth", "1"], cwd=stage, capture_output=True,
                               text=True, check=True).stdout
        tmp = Path(args.output + ".tmp")
        with open(tmp, "wb") as out:
            r = subprocess.run(["cpio", "-o", "-H", "newc", "-R", "0:0", "--quiet"], cwd=stage,
                               input="\n".join(sorted(names.split())).encode() + b"\n",
                               stdout=out, stderr=subprocess.PIPE)
        if r.returncode != 0:
            raise BuildError(f"cpio failed: {r.stderr.decode().strip()}")
        os.replace(tmp, args.output)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kernel-root", required=True)
    ap.add_argument("--release", required=True)
    ap.add_argument("--module", action="append", default=[])
    ap.add_argument("--bin", action="append", default=[])
    ap.add_argument("--file", action="append", default=[])
    ap.add_argument("--init", required=True)
    ap.add_argument("-o", "--output", required=True)
    args = ap.parse_args(argv[1:])
    try:
        build(args)
    except (BuildError, OSError, subprocess.CalledProcessError) as e:
        print(f"mkinitramfs: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

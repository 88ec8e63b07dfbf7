"""Fetch the lcm 1.5.3 wheel for aarch64 Linux from PyPI (pip download), check its sha256, and
unpack its C library and headers (lib/liblcm.a, include/lcm/) for the cross build (issue 16).

    python tools/target/fetch_lcm_wheel.py --out build/aarch64/lcm

A wheel whose hash differs from the pinned one is refused (exit 1) and nothing is unpacked; the
output folder is written beside and moved into place only when complete.
"""

from __future__ import annotations

import argparse
import hashlib
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

WHEEL = "lcm-1.5.3-cp311-cp311-manylinux_2_28_aarch64.whl"
SHA256 = "92732d4521c05c4c012a51a418287b20c413eca611174c461b3c2801262ccd47"
PIP = ["download", "--no-deps", "--only-binary=:all:", "--platform", "manylinux_2_28_aarch64",
       "--python-version", "3.11", "lcm==1.5.3"]
KEEP = ("include/lcm/", "lib/liblcm.a")


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def fetch(cache: Path) -> Path:
    """The pinned wheel in cache/ (downloaded when missing); exits 1 on a hash mismatch."""
    wheel = cache / WHEEL
    if not wheel.exists():
        cache.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=cache) as tmp:
            subprocess.run([sys.executable, "-m", "pip", "-q", "--disable-pip-version-check", *PIP, "-d", tmp],
                           check=True, stdout=sys.stderr)
            got = Path(tmp) / WHEEL
            if not got.exists():
                names = ", ".join(p.name for p in Path(tmp).iterdir())[:200]
                sys.exit(f"fetch_lcm_wheel: pip did not download {WHEEL} (got: {names})")
            check(got)
            got.replace(wheel)
    check(wheel)
    return wheel


def check(wheel: Path) -> None:
    h = sha256(wheel)
    if h != SHA256:
        sys.exit(f"fetch_lcm_wheel: {wheel}: sha256 {h}, expected {SHA256}: refusing it")


def unpack(wheel: Path, out: Path) -> None:
    tmp = out.with_name(out.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    with zipfile.ZipFile(wheel) as z:
        for name in z.namelist():
            if name.startswith(KEEP) and not name.endswith("/"):
                z.extract(name, tmp)
    lib = tmp / "lib" / "liblcm.a"
    if not lib.exists() or not (tmp / "include" / "lcm" / "lcm.h").exists():
        sys.exit(f"fetch_lcm_wheel: {wheel} has no lib/liblcm.a or include/lcm/lcm.h")
    shutil.rmtree(out, ignore_errors=True)
    tmp.replace(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="folder for include/ and lib/")
    a = ap.parse_args(argv)
    wheel = fetch(a.out.parent)
    unpack(wheel, a.out)
    print(f"fetch_lcm_wheel: {wheel.name} (sha256 {SHA256[:16]}...) -> {a.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

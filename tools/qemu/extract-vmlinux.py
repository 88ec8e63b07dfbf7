#!/usr/bin/env python3
"""Extract the uncompressed ELF kernel (vmlinux) from a bzImage whose payload is XZ-compressed.

Usage: extract-vmlinux.py BZIMAGE OUT

Debian's amd64 kernels are built with CONFIG_KERNEL_XZ. The payload is the first XZ stream in
the file whose decompressed bytes start with the ELF magic; qemu boots that ELF directly through
its PVH entry point (CONFIG_PVH=y), which skips the in-guest decompression (slow under TCG).
Exit status: 0 written, 1 no XZ stream that decompresses to an ELF image, 2 usage.
"""

from __future__ import annotations

import lzma
import os
import sys

XZ_MAGIC = b"\xfd7zXZ\x00"
ELF_MAGIC = b"\x7fELF"


def extract(data: bytes) -> bytes | None:
    start = data.find(XZ_MAGIC)
    while start >= 0:
        dec = lzma.LZMADecompressor(format=lzma.FORMAT_XZ)
        try:
            out = dec.decompress(data[start:])
        except lzma.LZMAError:
            out = b""
        if out.startswith(ELF_MAGIC):
            return out
        start = data.find(XZ_MAGIC, start + 1)
    return None


def main(argv: list[str]) -> int:
    if len(argv) != 3:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    with open(argv[1], "rb") as f:
        elf = extract(f.read())
    if elf is None:
        print(f"extract-vmlinux: no XZ-compressed ELF payload in {argv[1]}", file=sys.stderr)
        return 1
    tmp = argv[2] + ".tmp"
    with open(tmp, "wb") as f:
        f.write(elf)
    os.replace(tmp, argv[2])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

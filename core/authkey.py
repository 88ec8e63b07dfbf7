"""The per-deployment message key and the LCM message tags (issue 15, docs/runtime.md "Security model").

Key file: one line of 64 hex digits (32 bytes from the OS's CSPRNG), mode 0600, read by
can/vf_key.c (vfk_load) and load_key() below with the same rules. The key is never printed.

Tag of a message m (props_t, action_t, arm_cmd_t, arm_status_t, exec_status_t) published on channel C:

    HMAC-SHA-256(key, P("verifsa/1") || P(C) || P(encode(m with mac = 32 zero bytes)))

where P(x) is len(x) as 4 big-endian bytes followed by x, and encode() is the LCM encoding
(type fingerprint first). The tag goes into m.mac; m.sender is covered like every other field.

    python -m verifsa.core.authkey new PATH     make a key file (refuses to overwrite one)
"""

from __future__ import annotations

import argparse
import hashlib
import hmac
import os
import secrets
import stat
import sys
from pathlib import Path
from typing import Any, Sequence

from verifsa.core.errors import VerifsaError

KEY_BYTES = 32
MAC_BYTES = 32
DOMAIN = b"verifsa/1"
ZERO_MAC = bytes(MAC_BYTES)


class KeyFileError(VerifsaError):
    """A key file that cannot be made or used; the message quotes the path, never the key."""


def new_key(path: Path) -> Path:
    """Write a fresh key into path (beside it first, then moved into place, mode 0600).
    Refuses when path exists: a key in use is never replaced by accident."""
    if path.exists() or path.is_symlink():
        raise KeyFileError(f"key file '{path}' exists: refusing to overwrite it (remove it first to rotate the key)")
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(secrets.token_bytes(KEY_BYTES).hex() + "\n")
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o600)
        if path.exists():
            raise KeyFileError(f"key file '{path}' appeared while writing: not overwritten")
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def load_key(path: Path) -> bytes:
    """The 32-byte key of a key file (same rules as vfk_load: regular file, mode 0600/0400,
    exactly 64 hex digits and an optional newline)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError as e:
        raise KeyFileError(f"key file '{path}': {e.strerror}") from None
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise KeyFileError(f"key file '{path}' is not a regular file")
        if st.st_mode & 0o077:
            raise KeyFileError(f"key file '{path}' has mode {stat.S_IMODE(st.st_mode):04o}: "
                               "others may read it (chmod 600)")
        raw = f.read(2 * KEY_BYTES + 3)
    text = raw[:-1] if raw.endswith(b"\n") else raw
    try:
        if len(text) != 2 * KEY_BYTES:
            raise ValueError
        return bytes.fromhex(text.decode("ascii"))
    except ValueError:
        raise KeyFileError(f"key file '{path}' is not one line of {2 * KEY_BYTES} hex digits "
                           f"({len(raw)} bytes read)") from None


def mac(key: bytes, parts: Sequence[bytes]) -> bytes:
    """HMAC-SHA-256 over length-prefixed parts (= can/vf_key.c vfk_mac)."""
    return hmac.new(key, b"".join(len(p).to_bytes(4, "big") + p for p in parts), hashlib.sha256).digest()


def seal(msg: Any, channel: str, key: bytes | None, sender: int) -> bytes:
    """msg (an lcm-gen message with sender and mac fields) with its sender set and its tag
    (all zeros without a key), encoded: the bytes to publish on channel."""
    msg.sender = sender
    msg.mac = ZERO_MAC
    if key is not None:
        msg.mac = mac(key, [DOMAIN, channel.encode(), msg.encode()])
    data: bytes = msg.encode()
    return data


def check(msg: Any, channel: str, key: bytes) -> str:
    """Why the decoded msg (received on channel) is not authentic under key: "auth" (no tag or
    sender 0), "mac" (wrong tag), or "" when it is. msg is left as it came."""
    tag = bytes(msg.mac)
    if msg.sender == 0 or tag == ZERO_MAC:
        return "auth"
    msg.mac = ZERO_MAC
    try:
        want = mac(key, [DOMAIN, channel.encode(), msg.encode()])
    finally:
        msg.mac = tag
    return "" if hmac.compare_digest(want, tag) else "mac"


def run_key(given: str, run_dir: Path) -> Path:
    """The key file of a run: `given` (checked), or a new one in run_dir/key."""
    if given:
        load_key(Path(given))
        return Path(given)
    return new_key(run_dir / "key")


def key_arg(path: str | Path | None) -> bytes | None:
    """The key of an optional --key argument (None: none given)."""
    return None if path is None or str(path) == "" else load_key(Path(path))


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m verifsa.core.authkey", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    n = sub.add_parser("new", help="make a new key file (mode 0600; refuses to overwrite)")
    n.add_argument("path", type=Path, help="where the key file goes, e.g. /etc/verifsa/key")
    c = sub.add_parser("check", help="check that a key file is usable (prints its path, never the key)")
    c.add_argument("path", type=Path)
    a = ap.parse_args(argv)
    try:
        if a.cmd == "new":
            print(f"keys: wrote a new key to {new_key(a.path)} (mode 0600)")
        else:
            load_key(a.path)
            print(f"keys: {a.path} is a usable key file")
    except (KeyFileError, OSError) as e:
        print(f"keys: error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Isolated network namespaces for LCM over udpm (make run, make replay, the tests).

A namespace is created (`ip netns add`), its loopback brought up, the multicast route udpm
needs added (224.0.0.0/4 dev lo), and it is removed afterwards, also after a failure. The
simulated robot's traffic can never reach a real robot's LCM network this way. Needs root.

    with Netns() as ns:
        proc = ns.popen([exe, "--lcm-url", URL])   # a process inside the namespace
        with ns.entered():                         # this thread inside it, e.g. for lcm.LCM()
            lc = lcm.LCM(URL)
        ...                                        # lc's sockets stay in the namespace

Processes started through popen() are ended by PID (SIGTERM, then SIGKILL) on exit.
"""

from __future__ import annotations

import contextlib
import ctypes
import itertools
import os
import signal
import subprocess
from typing import Any, Iterator, Sequence

URL = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
CLONE_NEWNET = 0x40000000
_counter = itertools.count()
_libc = ctypes.CDLL(None, use_errno=True)


def _ip(*args: str) -> None:
    r = subprocess.run(["ip", *args], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)} failed: {r.stderr.strip()}")


def _setns(fd: int) -> None:
    if _libc.setns(fd, CLONE_NEWNET) != 0:
        err = ctypes.get_errno()
        raise OSError(err, f"setns: {os.strerror(err)}")


@contextlib.contextmanager
def entered_named(name: str) -> Iterator[None]:
    """This thread inside the existing namespace `name` for the body (e.g. the view's receiver)."""
    with open("/proc/thread-self/ns/net") as home, open(f"/run/netns/{name}") as target:
        _setns(target.fileno())
        try:
            yield
        finally:
            _setns(home.fileno())


class Netns:
    def __init__(self, tag: str = "run", loopback_route: bool = True) -> None:
        """loopback_route=False: no multicast route on lo (deploy/netnet.py routes it on a veth)."""
        self.name = f"vf-{tag}-{os.getpid()}-{next(_counter)}"
        self.procs: list[subprocess.Popen[Any]] = []
        self.loopback_route = loopback_route

    def __enter__(self) -> "Netns":
        if os.geteuid() != 0:
            raise PermissionError("creating a network namespace needs root (ip netns add)")
        _ip("netns", "add", self.name)
        try:
            _ip("-n", self.name, "link", "set", "lo", "up")
            if self.loopback_route:
                _ip("-n", self.name, "route", "add", "224.0.0.0/4", "dev", "lo")
        except Exception:
            _ip("netns", "delete", self.name)
            raise
        return self

    def popen(self, cmd: Sequence[str], **kw: Any) -> subprocess.Popen[Any]:
        """Start cmd inside the namespace; it is ended when the namespace is left."""
        p = subprocess.Popen(["ip", "netns", "exec", self.name, *cmd], **kw)
        self.procs.append(p)
        return p

    def run(self, cmd: Sequence[str], **kw: Any) -> subprocess.CompletedProcess[Any]:
        return subprocess.run(["ip", "netns", "exec", self.name, *cmd], **kw)

    def entered(self) -> contextlib.AbstractContextManager[None]:
        """Run the body with this thread inside the namespace (sockets made here stay there)."""
        return entered_named(self.name)

    def stop(self, p: subprocess.Popen[Any], timeout: float = 5.0) -> int:
        """End one process started here, by its PID: SIGTERM, then SIGKILL."""
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
            try:
                p.wait(timeout)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        return p.returncode

    def __exit__(self, *exc: object) -> None:
        for p in self.procs:
            self.stop(p)
        _ip("netns", "delete", self.name)

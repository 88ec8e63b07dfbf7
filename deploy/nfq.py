"""Delay and reorder packets in user space through the kernel's NFQUEUE (for `make hil-net`).

This machine's kernel has no sch_netem, so `tc qdisc ... netem delay` cannot be used. An
iptables rule `-j NFQUEUE --queue-num N --queue-bypass` hands each matching packet to this
queue; the kernel holds the packet until a verdict for its id comes back, and verdicts may come
back in any order and at any time. Delayer gives each packet its verdict (ACCEPT) after a delay
it draws: netem's `delay D J` (uniform in D ± J) or a reorder rule (a share of the packets held
back longer than the gap between two packets, so later ones overtake them).

The netlink protocol (nfnetlink_queue, linux/netfilter/nfnetlink_queue.h) is spoken directly
over an AF_NETLINK socket: bind the queue, ask for packet metadata only (no payload), read
NFQNL_MSG_PACKET, send NFQNL_MSG_VERDICT. With --queue-bypass, packets pass unharmed when no
Delayer is listening. Needs CAP_NET_ADMIN in the namespace the socket is made in.
"""

from __future__ import annotations

import errno
import heapq
import os
import random
import select
import socket
import struct
import threading
import time
from dataclasses import dataclass

NETLINK_NETFILTER = 12
NFNL_SUBSYS_QUEUE = 3
NFQNL_MSG_PACKET, NFQNL_MSG_VERDICT, NFQNL_MSG_CONFIG = 0, 1, 2
NFQA_CFG_CMD, NFQA_CFG_PARAMS = 1, 2
NFQNL_CFG_CMD_BIND, NFQNL_CFG_CMD_UNBIND = 1, 2
NFQNL_COPY_META = 1
NFQA_PACKET_HDR, NFQA_VERDICT_HDR = 1, 2
NF_ACCEPT = 1
NLM_F_REQUEST, NLM_F_ACK = 1, 4
NLMSG_ERROR = 2


@dataclass(frozen=True)
class Delay:
    """netem `delay BASE JITTER` (uniform), or with hold_share > 0 a reorder rule: that share
    of the packets is held for hold_ms, the rest goes at once."""

    base_ms: float = 0.0
    jitter_ms: float = 0.0
    hold_share: float = 0.0
    hold_ms: float = 0.0

    def draw(self, rng: random.Random) -> float:
        if self.hold_share > 0:
            return self.hold_ms / 1e3 if rng.random() < self.hold_share else 0.0
        return max(0.0, self.base_ms + rng.uniform(-self.jitter_ms, self.jitter_ms)) / 1e3


def _attr(typ: int, payload: bytes) -> bytes:
    a = struct.pack("=HH", 4 + len(payload), typ) + payload
    return a + b"\0" * (-len(a) % 4)


def _msg(msg: int, queue: int, attrs: bytes, flags: int, seq: int) -> bytes:
    body = struct.pack("=BBH", socket.AF_UNSPEC, 0, socket.htons(queue)) + attrs
    return struct.pack("=IHHII", 16 + len(body), (NFNL_SUBSYS_QUEUE << 8) | msg, flags, seq, 0) + body


class Delayer:
    """Listen on NFQUEUE `queue` (in the namespace the caller is in when start() runs) and give
    each packet its verdict after Delay.draw(). Counts what it did (queued, delayed, overtaken)."""

    def __init__(self, queue: int, delay: Delay, seed: int = 1) -> None:
        self.queue = queue
        self.delay = delay
        self.rng = random.Random(seed)
        self.queued = 0          # packets the kernel handed over
        self.released = 0        # verdicts given
        self.overtaken = 0       # packets released after a packet that arrived later (reordered)
        self.max_delay_ms = 0.0
        self.errors: list[str] = []
        self._sock: socket.socket | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._seq = 0
        self._released_max_id = -1

    def start(self) -> "Delayer":
        s = socket.socket(socket.AF_NETLINK, socket.SOCK_RAW, NETLINK_NETFILTER)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        s.bind((0, 0))
        self._sock = s
        self._config(_attr(NFQA_CFG_CMD, struct.pack("!BBH", NFQNL_CFG_CMD_BIND, 0, socket.AF_INET)))
        self._config(_attr(NFQA_CFG_PARAMS, struct.pack("!IB", 0, NFQNL_COPY_META)))
        self._thread = threading.Thread(target=self._loop, name=f"nfq{self.queue}", daemon=True)
        self._thread.start()
        return self

    def _config(self, attrs: bytes) -> None:
        assert self._sock is not None
        self._seq += 1
        self._sock.send(_msg(NFQNL_MSG_CONFIG, self.queue, attrs, NLM_F_REQUEST | NLM_F_ACK, self._seq))
        data = self._sock.recv(65536)
        _, typ, _, _, _ = struct.unpack_from("=IHHII", data)
        if typ == NLMSG_ERROR:
            (code,) = struct.unpack_from("=i", data, 16)
            if code != 0:
                raise OSError(-code, f"nfqueue {self.queue} config: {os.strerror(-code)}")

    def _verdict(self, pid: int) -> None:
        assert self._sock is not None
        self._seq += 1
        self._sock.send(_msg(NFQNL_MSG_VERDICT, self.queue,
                             _attr(NFQA_VERDICT_HDR, struct.pack("!II", NF_ACCEPT, pid)), NLM_F_REQUEST, self._seq))
        self.released += 1
        if pid < self._released_max_id:
            self.overtaken += 1
        self._released_max_id = max(self._released_max_id, pid)

    def _packets(self, data: bytes) -> list[int]:
        ids: list[int] = []
        off = 0
        while off + 16 <= len(data):
            ln, typ, _, _, _ = struct.unpack_from("=IHHII", data, off)
            if ln < 16:
                break
            if typ == (NFNL_SUBSYS_QUEUE << 8) | NFQNL_MSG_PACKET:
                a = off + 20
                while a + 4 <= off + ln:
                    alen, atyp = struct.unpack_from("=HH", data, a)
                    if alen < 4:
                        break
                    if (atyp & 0x7FFF) == NFQA_PACKET_HDR:
                        ids.append(struct.unpack_from("!I", data, a + 4)[0])
                    a += (alen + 3) & ~3
            elif typ == NLMSG_ERROR:
                (code,) = struct.unpack_from("=i", data, off + 16)
                if code != 0:
                    self.errors.append(f"nfqueue {self.queue}: {os.strerror(-code)}")
            off += (ln + 3) & ~3
        return ids

    def _loop(self) -> None:
        try:
            self._serve()
        except OSError as e:  # recorded: the runner reports it; the kernel drops what was held
            self.errors.append(f"nfqueue {self.queue}: {e}"[:200])

    def _serve(self) -> None:
        assert self._sock is not None
        due: list[tuple[float, int]] = []
        while not self._stop.is_set():
            now = time.monotonic()
            while due and due[0][0] <= now:
                self._verdict(heapq.heappop(due)[1])
            wait = min(0.05, max(0.0, due[0][0] - now)) if due else 0.05
            r, _, _ = select.select([self._sock], [], [], wait)
            if not r:
                continue
            try:
                data = self._sock.recv(1 << 16)
            except OSError as e:
                if e.errno == errno.ENOBUFS:  # the kernel dropped queue messages; count and go on
                    self.errors.append("nfqueue: receive buffer overflow (ENOBUFS)")
                    continue
                raise
            for pid in self._packets(data):
                self.queued += 1
                d = self.delay.draw(self.rng)
                self.max_delay_ms = max(self.max_delay_ms, d * 1e3)
                heapq.heappush(due, (time.monotonic() + d, pid))
        for _, pid in sorted(due):  # let what is held go before the queue is unbound
            self._verdict(pid)

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5)
        if self._sock is not None:
            try:
                self._config(_attr(NFQA_CFG_CMD, struct.pack("!BBH", NFQNL_CFG_CMD_UNBIND, 0, socket.AF_INET)))
            except OSError:
                pass
            self._sock.close()
            self._sock = None

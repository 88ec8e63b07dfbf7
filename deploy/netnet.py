"""Several hosts on one switch, each its own network namespace (`make hil-net`).

    with Network(["sim", "perc", "exec"]) as net:
        net.hosts["perc"].popen([...])           # a process on the perception host
        net.fault(LOSS, on=["perc", "exec"])     # 20 % of what those hosts send is lost
        net.partition(["perc", "exec"], True)    # their cables pulled out of the switch

Layout: a switch namespace holds the bridge br0 (IGMP snooping off, so multicast floods like on
a plain switch); each host namespace has one veth `eth0` with 10.77.0.<k>/24, its peer
`p-<host>` a port of br0. The multicast route 224.0.0.0/4 is on eth0 only (not on lo), and LCM
is used with ttl=1 (URL below): nothing is routed beyond the one link. 10.77.0.0/24 exists only
inside these namespaces; no traffic reaches the machine's own interfaces.

Faults act where `tc qdisc add dev eth0 root netem ...` on a host would: on what the host
sends onto its link. This kernel has no sch_netem (CONFIG_NET_SCH_NETEM is not set), so the
same effects are made in the switch, per port, with br_netfilter and iptables (the chain
VF_FAULT, matched by `-m physdev --physdev-in p-<host>`): loss with `statistic` + DROP,
duplication with `statistic` + TEE, delay and reordering with NFQUEUE and deploy/nfq.py. A
partition sets the hosts' switch ports down (a cable pulled at the switch: the host keeps its
address and routes, its sends are dropped on the wire). The rule counters and the port counters
show that each fault happened.

Every namespace is deleted on leaving, also after a failure or Ctrl-C (deleting a namespace
removes its veth and the rules in it). Needs root.
"""

from __future__ import annotations

import contextlib
import re
import subprocess
from dataclasses import dataclass
from typing import Any, Sequence

from .netns import Netns, _ip
from .nfq import Delay, Delayer

URL = "udpm://239.255.76.67:7667?ttl=1&recv_buf_size=4194304"
SUBNET = "10.77.0"
CHAIN = "VF_FAULT"


@dataclass(frozen=True)
class Fault:
    """One fault, netem's words in `netem`; kind: none, loss, duplicate, delay, partition."""

    name: str
    kind: str
    netem: str
    share: float = 0.0             # loss, duplicate: probability per packet
    delay: Delay | None = None     # delay, reorder
    partition_s: float = 0.0       # partition: how long the ports are down


FAULTS: dict[str, Fault] = {f.name: f for f in (
    Fault("none", "none", "-"),
    Fault("loss", "loss", "loss 20%", share=0.20),
    Fault("delay", "delay", "delay 5ms 5ms", delay=Delay(5.0, 5.0)),
    Fault("duplicate", "duplicate", "duplicate 25%", share=0.25),
    Fault("reorder", "delay", "delay 150ms reorder 75%", delay=Delay(hold_share=0.25, hold_ms=150.0)),
    Fault("partition", "partition", "loss 100% for 5 s (ports down)", partition_s=5.0),
)}


def _run(ns: Netns, *cmd: str) -> str:
    r = ns.run(list(cmd), capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} in {ns.name} failed: {r.stderr.strip()[:200]}")
    return str(r.stdout)


class Network:
    def __init__(self, hosts: Sequence[str], tag: str = "hn") -> None:
        if len(set(hosts)) != len(hosts) or not all(re.fullmatch(r"[a-z]{1,10}", h) for h in hosts):
            raise ValueError(f"host names must be distinct, 1-10 lowercase letters: {list(hosts)!r}"[:200])
        self.switch = Netns(f"{tag}sw", loopback_route=False)
        self.hosts = {h: Netns(f"{tag}{h}", loopback_route=False) for h in hosts}
        self.addr = {h: f"{SUBNET}.{k + 1}" for k, h in enumerate(hosts)}
        self._stack = contextlib.ExitStack()
        self._delayer: Delayer | None = None

    def names(self) -> list[str]:
        return [self.switch.name, *(ns.name for ns in self.hosts.values())]

    def __enter__(self) -> "Network":
        with contextlib.ExitStack() as stack:
            stack.enter_context(self.switch)
            sw = self.switch.name
            _ip("-n", sw, "link", "add", "br0", "type", "bridge", "mcast_snooping", "0")
            _ip("-n", sw, "addr", "add", f"{SUBNET}.254/24", "dev", "br0")  # TEE routes its copies from here
            _ip("-n", sw, "link", "set", "br0", "up")
            for h, ns in self.hosts.items():
                stack.enter_context(ns)
                _ip("link", "add", "eth0", "netns", ns.name, "type", "veth", "peer", "name", f"p-{h}", "netns", sw)
                _ip("-n", ns.name, "addr", "add", f"{self.addr[h]}/24", "dev", "eth0")
                _ip("-n", ns.name, "link", "set", "eth0", "up")
                _ip("-n", ns.name, "route", "add", "224.0.0.0/4", "dev", "eth0")
                _ip("-n", sw, "link", "set", f"p-{h}", "master", "br0", "up")
            _run(self.switch, "sysctl", "-qw", "net.bridge.bridge-nf-call-iptables=1")
            _run(self.switch, "iptables", "-N", CHAIN)
            _run(self.switch, "iptables", "-A", "FORWARD", "-j", CHAIN)
            self._stack = stack.pop_all()
        return self

    def fault(self, f: Fault, on: Sequence[str], seed: int = 1) -> None:
        """Apply f to what the hosts `on` send (partition: see partition())."""
        for h in on:
            m = ["iptables", "-A", CHAIN, "-m", "physdev", "--physdev-in", f"p-{h}"]
            if f.kind == "loss":
                _run(self.switch, *m, "-m", "statistic", "--mode", "random", "--probability", str(f.share), "-j", "DROP")
            elif f.kind == "duplicate":
                # the copy goes to every other host: TEE once per receiver (its address as gateway)
                for other in self.hosts:
                    if other != h:
                        _run(self.switch, *m, "-m", "statistic", "--mode", "random", "--probability",
                             str(f.share), "-j", "TEE", "--gateway", self.addr[other])
            elif f.kind == "delay":
                _run(self.switch, *m, "-j", "NFQUEUE", "--queue-num", "0", "--queue-bypass")
        if f.kind == "delay" and self._delayer is None:
            assert f.delay is not None
            with self.switch.entered():
                self._delayer = Delayer(0, f.delay, seed).start()

    def partition(self, hosts: Sequence[str], cut: bool) -> None:
        for h in hosts:
            _ip("-n", self.switch.name, "link", "set", f"p-{h}", "down" if cut else "up")

    def counters(self) -> dict[str, Any]:
        """What the faults did: packets per rule (dropped, copied, queued), the delayer's counts,
        and per host the packets its eth0 could not put on the wire (a pulled cable)."""
        out: dict[str, Any] = {"rules": []}
        for line in _run(self.switch, "iptables", "-L", CHAIN, "-v", "-x", "-n").splitlines()[2:]:
            f = line.split()
            if len(f) >= 3:
                out["rules"].append({"packets": int(f[0]), "target": f[2], "rule": " ".join(f[3:])[:200]})
        for target, key in (("DROP", "dropped"), ("TEE", "duplicated"), ("NFQUEUE", "queued")):
            out[key] = sum(r["packets"] for r in out["rules"] if r["target"] == target)
        if self._delayer is not None:
            d = self._delayer
            out.update({"released": d.released, "overtaken": d.overtaken,
                        "max_delay_ms": round(d.max_delay_ms, 2), "delayer_errors": d.errors[:5]})
        out["tx_dropped"] = {h: self.tx_dropped(h) for h in self.hosts}
        return out

    def tx_dropped(self, host: str) -> int:
        text = _run(self.hosts[host], "ip", "-s", "-s", "link", "show", "eth0")
        lines = text.splitlines()
        for i, line in enumerate(lines):
            if line.strip().startswith("TX:") and i + 1 < len(lines):
                return int(lines[i + 1].split()[3])   # bytes packets errors dropped ...
        raise RuntimeError(f"no TX counters for {host}'s eth0 in {text[:200]!r}")

    def __exit__(self, *exc: object) -> None:
        try:
            if self._delayer is not None:
                self._delayer.stop()
        finally:
            self._stack.close()   # ends the hosts' processes, deletes every namespace

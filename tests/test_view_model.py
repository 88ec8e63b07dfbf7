"""The view's data (deploy/view/model.py, server.load_replay) without a browser: every SVG edge
of gen/<task>/controller.svg is mapped to the controller edge it draws, and a log with bad
messages becomes events that say so (quoting the channel) instead of a crash."""

from __future__ import annotations

import html
import re
from pathlib import Path

import pytest

from verifsa.deploy.view.model import Decoder, meta
from verifsa.deploy.view.server import Art, Hub, load_replay
from verifsa.synth.fsa import Controller
from verifsa.core.task import load_task
from test_export_mcap import _log

from conftest import ROOT, make, table


@pytest.mark.parametrize("name", ["red_blocks", "cross_road"])
def test_every_svg_edge_is_mapped_to_the_edge_it_draws(name: str) -> None:
    make(table(name))
    gen = ROOT / "gen" / name
    c = Controller.load(gen / "controller.json")
    m = meta(load_task(ROOT / "tasks" / name), c, gen, "replay")
    svg = (gen / "controller.svg").read_text()
    titles = {g: html.unescape(t) for g, t in re.findall(r'<g id="(edge\d+)" class="edge">\s*<title>([^<]*)</title>', svg)}
    assert set(m["svg_edges"]) == set(titles)
    for sid, info in m["svg_edges"].items():
        src = "start" if info.get("start") else f"s{info['src']}"
        port = ":s" if info.get("unc") else ""   # the UNC loop hangs below its state
        assert titles[sid] == f"{src}{port}->s{info['dst']}{port}", (sid, info)
    for q in range(len(c.states)):   # each edge of each state once, in priority order, and one UNC loop
        mine = sorted((i["k"], i["dst"]) for i in m["svg_edges"].values() if i.get("src") == q and "k" in i)
        assert mine == [(k, e.dst) for k, e in enumerate(c.out(q))]
        assert sum(1 for i in m["svg_edges"].values() if i.get("src") == q and i.get("unc")) == 1


def test_bad_messages_become_events_that_quote_them(tmp_path: Path) -> None:
    log = tmp_path / "run.lcmlog"
    _log(log)
    task = load_task(ROOT / "tasks/red_blocks")
    gen = ROOT / "gen/red_blocks"
    c = Controller.load(gen / "controller.json")
    hub = Hub(meta(task, c, gen, "replay"), Art(task, c))
    load_replay(hub, Decoder(c), log)
    bad = [e for e in hub.events if e["k"] == "bad"]
    assert sorted(e["channel"] for e in bad) == ["VF_EXEC_STATUS", "VF_PROPS"]
    kinds = [e["kind"] for e in hub.events if e["k"] == "action"]
    assert kinds == ["UNC"] + ["TAKE"] * 5
    assert hub.meta["span"][0] < hub.meta["span"][1]
    a1 = [e for e in hub.events if e["k"] == "a1"]
    assert [(e["prop"], e["value"], e["truth"], e["props_seq"]) for e in a1] == [("block_on_table", "F", "T", 3)]
    frame = next(e for e in hub.events if e["k"] == "frame")
    got = hub.frame_bytes(frame["id"])
    assert got is not None and hub.art.jpeg(got[0], got[1], ["T", "T", "T", "F"])[:2] == b"\xff\xd8"   # a JPEG


# --- only the view's own page, and only authentic messages (issue 25, item 13) -----------------

def _props(seq: int, values: list[int], t: int) -> Any:
    from vf import props_t
    p = props_t()
    p.utime, p.seq, p.nprops = t, seq, 4
    p.value = values + [0] * 28
    p.score = [0.9] * 4 + [0.0] * 28
    return p


def _keyed_log(path: Path, key: bytes) -> None:
    """props #1 tagged with the key, #2 untagged (sender 100, no tag), #3 tagged with another
    key, #4 untagged with sender 0; each of the spoofed ones claims another valuation."""
    import lcm
    from verifsa.core.authkey import seal
    import secrets

    log = lcm.EventLog(str(path), "w", overwrite=True)
    t0 = 1_800_000_000_000_000
    log.write_event(t0, "VF_PROPS", seal(_props(1, [1, 1, 0, 0], t0), "VF_PROPS", key, 100))
    log.write_event(t0 + 100_000, "VF_PROPS", seal(_props(2, [0, 0, 1, 1], t0 + 100_000), "VF_PROPS", None, 100))
    log.write_event(t0 + 200_000, "VF_PROPS",
                    seal(_props(3, [0, 0, 1, 1], t0 + 200_000), "VF_PROPS", secrets.token_bytes(32), 100))
    log.write_event(t0 + 300_000, "VF_PROPS", seal(_props(4, [0, 0, 1, 1], t0 + 300_000), "VF_PROPS", None, 0))
    log.close()


def test_with_a_key_an_untagged_or_wrongly_tagged_props_message_is_not_shown_as_real(tmp_path: Path) -> None:
    from verifsa.core.authkey import load_key, new_key
    key = load_key(new_key(tmp_path / "key"))
    log = tmp_path / "run.lcmlog"
    _keyed_log(log, key)
    task = load_task(ROOT / "tasks/red_blocks")
    gen = ROOT / "gen/red_blocks"
    c = Controller.load(gen / "controller.json")
    dec = Decoder(c, key=key)
    hub = Hub(meta(task, c, gen, "replay"), Art(task, c), dec)
    load_replay(hub, dec, log)
    props = [e for e in hub.events if e["k"] == "props"]
    assert [e["seq"] for e in props] == [1]            # only the authentic one is a props event
    spoofed = [(e["channel"], e["sender"], e["why"]) for e in hub.events if e["k"] == "spoofed"]
    assert spoofed == [("VF_PROPS", 100, "no tag (or sender 0)"), ("VF_PROPS", 100, "wrong tag"),
                       ("VF_PROPS", 0, "no tag (or sender 0)")]
    assert dec.bad_tags == {"VF_PROPS": 3} and hub.counts()["not_authentic"] == {"VF_PROPS": 3}
    assert hub.values_at(hub.meta["span"][1]) == ["T", "T", "F", "F"]   # the frames' colours: #1's
    # without a key the same log is shown as it is (and the page says the tags are not checked)
    plain = Decoder(c)
    assert [e["k"] for e in plain.decode("VF_PROPS", log_bytes(log)[1], 0)] == ["props"]


def log_bytes(path: Path) -> list[bytes]:
    import lcm
    return [bytes(ev.data) for ev in lcm.EventLog(str(path), "r")]


class ViewProc:
    """python -m verifsa.deploy.view as a process of its own inside the namespace ns (its
    HTTP socket too: the test's requests stay in ns), its URL from its first line."""

    def __init__(self, ns: Any, args: list[str]) -> None:
        import subprocess
        import sys
        self.p = ns.popen([sys.executable, "-m", "verifsa.deploy.view", *args], cwd=ROOT, stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True)
        assert self.p.stdout is not None
        line = self.p.stdout.readline()
        if not line.startswith("view: http://127.0.0.1:"):
            self.p.kill()
            raise AssertionError(line + (self.p.communicate()[1] or ""))
        self.url = line.split()[1].rstrip("/")
        self.port = int(self.url.rsplit(":", 1)[1])
        self.err = ""

    def stop(self) -> str:
        import signal
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGTERM)
        _, self.err = self.p.communicate(timeout=30)
        return self.err


def _http(port: int, path: str, headers: dict[str, str]) -> tuple[int, bytes]:
    import http.client
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=20)
    try:
        conn.putrequest("GET", path, skip_host=True)
        for k, v in headers.items():
            conn.putheader(k, v)
        conn.endheaders()
        r = conn.getresponse()
        return r.status, r.read() if r.status != 101 else b""
    finally:
        conn.close()


def _ws_handshake(port: int, origin: str | None, host: str | None = None) -> int:
    """The status of a real WebSocket opening handshake (101: accepted)."""
    h = {"Host": host or f"127.0.0.1:{port}", "Connection": "Upgrade", "Upgrade": "websocket",
         "Sec-WebSocket-Version": "13", "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ=="}
    if origin is not None:
        h["Origin"] = origin
    return _http(port, "/ws", h)[0]


def _ws_events(url: str, origin: str, until: Any, timeout: float = 60.0) -> list[dict[str, Any]]:
    """The events a page of `origin` receives over the view's WebSocket, until until(events)."""
    import asyncio
    import json
    import aiohttp

    async def go() -> list[dict[str, Any]]:
        got: list[dict[str, Any]] = []
        async with aiohttp.ClientSession() as s:
            async with s.ws_connect(url.replace("http://", "ws://") + "/ws", origin=origin) as ws:
                async with asyncio.timeout(timeout):
                    while not until(got):
                        msg = await ws.receive()
                        assert msg.type == aiohttp.WSMsgType.TEXT, msg
                        got.extend(json.loads(msg.data)["events"])
        return got

    return asyncio.run(go())


def test_the_view_refuses_other_origins_and_other_host_names(tmp_path: Path) -> None:
    """A page of another site open in the operator's browser (Origin evil.example), or a name
    rebound to 127.0.0.1 (Host evil.example): 403, counted, logged; the view's own page (and a
    client that is not a page, with no Origin) gets the stream."""
    import json
    from netns import Netns
    from verifsa.core.authkey import load_key, new_key

    key = load_key(new_key(tmp_path / "key"))     # beside the log: the replay takes it
    _keyed_log(tmp_path / "run.lcmlog", key)
    with Netns("view") as ns:
        v = ViewProc(ns, ["replay", str(tmp_path / "run.lcmlog"), "--task", "tasks/red_blocks"])
        try:
            with ns.entered():
                port = v.port
                assert _ws_handshake(port, "http://evil.example") == 403
                assert _ws_handshake(port, "https://evil.example") == 403
                assert _ws_handshake(port, "null") == 403                       # a sandboxed frame, file://
                assert _ws_handshake(port, f"http://evil.example:{port}") == 403
                assert _ws_handshake(port, f"http://127.0.0.1:{port}", host=f"evil.example:{port}") == 403
                status, body = _http(port, "/meta.json", {"Host": f"evil.example:{port}"})   # DNS rebinding
                assert status == 403 and b"Host 'evil.example:" in body, body
                assert _http(port, "/", {"Host": f"evil.example:{port}"})[0] == 403
                assert _http(port, "/meta.json", {})[0] == 400   # no Host: aiohttp refuses it itself
                # the view's own page, by either name, and a client with no Origin
                assert _ws_handshake(port, f"http://127.0.0.1:{port}") == 101
                assert _ws_handshake(port, f"http://localhost:{port}", host=f"localhost:{port}") == 101
                assert _ws_handshake(port, None) == 101
                events = _ws_events(v.url, v.url, lambda got: bool(got))
                assert [e["seq"] for e in events if e["k"] == "props"] == [1]
                assert sum(1 for e in events if e["k"] == "spoofed") == 3
                status, body = _http(port, "/meta.json", {"Host": f"127.0.0.1:{port}",
                                                          "Origin": f"http://127.0.0.1:{port}"})
                m = json.loads(body)
                assert status == 200 and m["auth"] is True
                assert m["refused"] == {"origin": 4, "host": 3} and m["not_authentic"] == {"VF_PROPS": 3}
        finally:
            err = v.stop()
    assert "view: refused (origin): GET /ws: Origin 'http://evil.example' is not the view's own" in err, err
    assert "view: refused (host): GET /meta.json: Host 'evil.example:" in err, err


def test_live_the_view_shows_only_props_tagged_with_the_run_key(tmp_path: Path) -> None:
    """make run VIEW=1 passes the run's key: props over real LCM without its tag are not shown."""
    import lcm
    from netns import URL, Netns
    from verifsa.core.authkey import load_key, new_key, seal
    import time

    key_path = new_key(tmp_path / "key")
    key = load_key(key_path)
    with Netns("viewlive") as ns:
        v = ViewProc(ns, ["live", "--task", "tasks/red_blocks", "--lcm-url", URL, "--key", str(key_path)])
        try:
            with ns.entered():
                lc = lcm.LCM(URL)
                seq = [0]

                def publish(got: list[dict[str, Any]]) -> bool:
                    """Spoofed props, then genuine ones, until the page has seen both kinds."""
                    if any(e["k"] == "props" for e in got) and any(e["k"] == "spoofed" for e in got):
                        return True
                    t = int(time.time() * 1e6)
                    seq[0] += 2
                    lc.publish("VF_PROPS", seal(_props(seq[0], [0, 0, 1, 1], t), "VF_PROPS", None, 100))
                    lc.publish("VF_PROPS", seal(_props(seq[0] + 1, [1, 1, 0, 0], t), "VF_PROPS", key, 100))
                    return False

                events = _ws_events(v.url, v.url, publish)
            props = [e for e in events if e["k"] == "props"]
            assert props and all(e["seq"] % 2 == 1 and e["values"] == ["T", "T", "F", "F"] for e in props), props
            assert all(e["channel"] == "VF_PROPS" and e["why"] == "no tag (or sender 0)"
                       for e in events if e["k"] == "spoofed")
        finally:
            v.stop()


def test_budget_and_beyond_the_guarantee_become_events() -> None:
    """A status entering BUDGET, and one whose N_crit went beyond the budget (on_budget: warn),
    each become one event the view lists, with N_crit of the budget (issue 23, item 2)."""
    from vf import exec_status_t
    c = Controller.load(ROOT / "gen/red_blocks/controller.json")
    dec = Decoder(c)

    def status(mode: int, n_crit: int, beyond: int, why: bytes = b"") -> list[dict[str, object]]:
        s = exec_status_t()
        s.utime, s.mode, s.n_crit, s.budget, s.beyond_guarantee = 1_000 + n_crit, mode, n_crit, 5, beyond
        s.fault = why.ljust(64, b"\0")
        return dec.decode("VF_EXEC_STATUS", s.encode(), s.utime)

    assert [e["k"] for e in status(exec_status_t.RUN, 5, 0)] == ["status"]
    ev = status(exec_status_t.BUDGET, 5, 0, b"budget 5: q1 would make N_crit 6")
    assert [e["k"] for e in ev] == ["status", "budget"] and ev[0]["mode_name"] == "BUDGET"
    assert ev[1]["reason"] == "budget 5: q1 would make N_crit 6" and ev[0]["n_crit"] == 5 and ev[0]["budget"] == 5
    assert [e["k"] for e in status(exec_status_t.BUDGET, 5, 0)] == ["status"]        # once, on entering
    dec2 = Decoder(c)
    dec = dec2
    assert [e["k"] for e in status(exec_status_t.RUN, 5, 0)] == ["status"]
    ev = status(exec_status_t.RUN, 6, 1)
    assert [e["k"] for e in ev] == ["status", "beyond"] and (ev[1]["n_crit"], ev[1]["budget"]) == (6, 5)
    assert [e["k"] for e in status(exec_status_t.RUN, 7, 1)] == ["status"]


def test_drift_and_effect_contradictions_become_events() -> None:
    """Issue 24 item 2: a status whose drift monitor fired becomes one `drift` event (signal, prop,
    reason, halted or not), and a contradiction count going up one `contradiction` event naming
    the action and prop; summary.json's `drift` says the same of the run."""
    from vf import exec_status_t
    from verifsa.deploy.summary import _drift
    c = Controller.load(ROOT / "gen/red_blocks/controller.json")
    dec = Decoder(c)
    sent: list[object] = []

    def status(mode: int, drift: int, contra: int, why: bytes = b"") -> list[dict[str, object]]:
        s = exec_status_t()
        s.utime, s.mode, s.drift, s.drift_signal, s.drift_prop = 1_000 + len(sent), mode, drift, 1 if drift else 0, 2 if drift else -1
        s.drift_h, s.drift_stat, s.drift_at = 13.1, 13.2 if drift else 0.0, 7 if drift else 0
        s.effect_checks, s.contradictions = 3 + contra, contra
        s.contra_action, s.contra_prop = (1, 1) if contra else (-1, -1)
        s.fault = why.ljust(64, b"\0")
        sent.append(s)
        return dec.decode("VF_EXEC_STATUS", s.encode(), s.utime)

    assert [e["k"] for e in status(exec_status_t.RUN, 0, 0)] == ["status"]
    ev = status(exec_status_t.RUN, 0, 1)
    assert [e["k"] for e in ev] == ["status", "contradiction"]
    assert (ev[1]["action"], ev[1]["prop"], ev[1]["total"]) == ("target_one_block", "block_targeted", 1)
    why = b"drift: uncertain rate of block_red (CUSUM 13.2 >= 13.1)"
    ev = status(exec_status_t.DRIFT, 1, 1, why)
    assert [e["k"] for e in ev] == ["status", "drift"] and ev[0]["mode_name"] == "DRIFT"
    assert (ev[1]["signal"], ev[1]["prop"], ev[1]["halted"], ev[1]["at_decision"]) == \
        ("uncertain_rate", "block_red", True, 8)
    assert ev[1]["reason"] == why.decode()
    assert [e["k"] for e in status(exec_status_t.DRIFT, 1, 1, why)] == ["status"]     # once, on firing
    d = _drift(c, sent)
    assert d == {"monitored": True, "fired": True, "effect_checks": 4, "contradictions": 1, "ended_in_drift": True,
                 "last_contradiction": {"action": "target_one_block", "prop": "block_targeted"},
                 "at_decision": 8, "signal": "uncertain_rate", "prop": "block_red", "statistic": 13.2,
                 "threshold": 13.1, "reason": why.decode()}

"""The view's one small server (aiohttp): the static page, the run's meta data, a WebSocket
that streams the events (deploy/view/model.py), and camera frames as JPEG with perception's
detections drawn. It listens on 127.0.0.1 only and prints its URL on stdout.

    python -m verifsa.deploy.view live --task tasks/red_blocks [--netns NAME] [--lcm-url URL] [--key FILE]
    python -m verifsa.deploy.view replay logs/<run>/run.lcmlog [--task tasks/red_blocks] [--key FILE]
        (verifsa view LOG)

Only the view's own page may talk to it (issue 25, item 13): every request's Host must be the
view's own address (127.0.0.1:PORT or localhost:PORT: a DNS-rebound name is refused), and a
request that carries an Origin (a browser always sends one with a WebSocket) must come from
http://127.0.0.1:PORT or http://localhost:PORT. Any other is answered 403, counted per reason
and logged on stderr; /meta.json says how many were refused. With --key (make run VIEW=1 passes
the run's key; a replay takes the `key` beside the log) every tagged message is checked and one
not tagged with it is shown only as "not authentic" (deploy/view/model.py).

Live, a thread receives every LCM channel (inside the run's network namespace when --netns
names one: only that thread's socket is made there; the HTTP socket stays on the host's
loopback), and each message is pushed to the page as it arrives. Replay reads the log once;
the page then scrubs through it with its time slider.
"""

from __future__ import annotations

import argparse
import asyncio
import bisect
import json
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Sequence

from verifsa.core import authkey
from verifsa.core.errors import VerifsaError
from verifsa.core.task import Task, load_task
from verifsa.core.wire import Tri
from verifsa.synth.fsa import Controller

from .model import ROOT, Decoder, meta

STATIC = Path(__file__).resolve().parent / "static"
HOST = "127.0.0.1"
LIVE_FRAME_HZ = 4.0     # frames offered to the page per camera and second, live (the CPU is shared)
LIVE_KEEP = 50_000      # events kept live (a new page gets these; minutes of a run), also in the page
LOG_REFUSED = 20        # refused requests logged one by one; after these, every 1000th


def foreign(host: str | None, origin: str | None, port: int) -> tuple[str, str]:
    """(reason, message) when a request with these Host and Origin headers is not from the
    view's own page at HOST:port: ("host", …) or ("origin", …); ("", "") when it is. No Origin
    is a client that is not a web page (a browser always sends one with a WebSocket)."""
    own = (f"{HOST}:{port}", f"localhost:{port}")
    if host is None or host.strip().lower() not in own:
        return "host", f"Host {(host or '')[:100]!r} is not the view's own address ({own[0]})"
    if origin is not None and origin.strip().lower() not in tuple(f"http://{h}" for h in own):
        return "origin", f"Origin {origin[:100]!r} is not the view's own (http://{own[0]})"
    return "", ""


class Art:
    """Camera frames as JPEG with the detections drawn the way make run's camera.mp4 draws them:
    the task's backend scores the frame again, boxes are coloured by the latest published value."""

    def __init__(self, task: Task, c: Controller) -> None:
        self.task, self.c = task, c
        self._backend: Any = None
        self._lock = threading.Lock()

    def jpeg(self, cam: str, data: bytes, values: Sequence[str]) -> bytes:
        import cv2
        import numpy as np
        from vf import image_t

        from verifsa.perception import task_io
        from verifsa.perception.backend import make_backend
        from verifsa.perception.draw import draw_camera

        img = image_t.decode(data)
        if img.format == 0 and img.size == img.width * img.height * 3:
            rgb = np.frombuffer(bytes(img.data), np.uint8).reshape(img.height, img.width, 3)
        elif img.format == 1 and img.size == img.width * img.height:
            rgb = np.repeat(np.frombuffer(bytes(img.data), np.uint8).reshape(img.height, img.width, 1), 3, 2)
        else:
            raise ValueError(f"camera {cam}: frame {img.width}x{img.height} format {img.format} size {img.size}")
        with self._lock:   # the backend is not shared between threads
            if self._backend is None:
                _, scene = task_io.load(str(self.task.root))
                self._backend = make_backend(self.task.perception.backend, scene, list(self.c.props))
            vals = {p: int(Tri[v]) for p, v in zip(self.c.props, values) if v in Tri.__members__}
            if cam in self._backend.cameras:
                bgr = draw_camera(rgb, self._backend.score(cam, rgb), vals, cam)
            else:
                bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, 85])
        if not ok:
            raise ValueError(f"camera {cam}: JPEG encoding failed")
        return bytes(buf)


class Hub:
    """The events so far, the pages connected, and where each frame's bytes are."""

    def __init__(self, meta_doc: dict[str, Any], art: Art, dec: Decoder | None = None) -> None:
        self.meta = meta_doc
        self.art = art
        self.dec = dec
        self.refused: dict[str, int] = {}              # reason (host, origin) -> requests refused
        self.events: list[dict[str, Any]] = []
        self.props_t: list[int] = []                   # times of the props events, for frame colours
        self.props_v: list[list[str]] = []
        self.clients: set[Any] = set()
        self.frame_bytes: Callable[[int], tuple[str, bytes] | None] = lambda i: None
        self.loop: asyncio.AbstractEventLoop | None = None
        self._pending: list[dict[str, Any]] = []

    def add(self, evs: list[dict[str, Any]]) -> None:
        for e in evs:
            if e["k"] == "props":
                self.props_t.append(e["t"])
                self.props_v.append(e["values"])
        self.events.extend(evs)

    def refuse(self, reason: str, what: str) -> None:
        """Count a refused request, and log it (the first LOG_REFUSED, then every 1000th)."""
        self.refused[reason] = n = self.refused.get(reason, 0) + 1
        total = sum(self.refused.values())
        if total <= LOG_REFUSED or total % 1000 == 0:
            print(f"view: refused ({reason}): {what} ({n} so far)", file=sys.stderr, flush=True)

    def counts(self) -> dict[str, Any]:
        """What /meta.json adds: requests refused, messages not shown as not authentic."""
        return {"refused": dict(self.refused), "not_authentic": dict(self.dec.bad_tags) if self.dec else {}}

    def values_at(self, t: int) -> list[str]:
        i = bisect.bisect_right(self.props_t, t) - 1
        return self.props_v[i] if i >= 0 else ["U"] * len(self.meta["props"])

    # live: called on the loop's thread through call_soon_threadsafe
    def push(self, evs: list[dict[str, Any]]) -> None:
        self.add(evs)
        if len(self.events) > LIVE_KEEP + 1000:   # drop the oldest, a thousand at a time
            del self.events[: len(self.events) - LIVE_KEEP]
            i = bisect.bisect_left(self.props_t, self.events[0]["t"])
            del self.props_t[:i], self.props_v[:i]
        if not self._pending and self.loop is not None:
            self.loop.call_later(0.1, self._flush)
        self._pending.extend(evs)

    def _flush(self) -> None:
        batch, self._pending = self._pending, []
        for ws in list(self.clients):
            asyncio.ensure_future(_send(ws, batch))


async def _send(ws: Any, batch: list[dict[str, Any]]) -> None:
    try:
        await ws.send_str(json.dumps({"events": batch}))
    except (ConnectionError, RuntimeError):
        pass   # the page went away; the handler removes it


def make_app(hub: Hub) -> Any:
    from aiohttp import WSMsgType, web

    async def index(request: web.Request) -> web.StreamResponse:
        return web.FileResponse(STATIC / "index.html")

    @web.middleware
    async def own_page_only(request: web.Request, handler: Any) -> web.StreamResponse:
        sock = request.transport.get_extra_info("sockname") if request.transport is not None else None
        port = int(sock[1]) if isinstance(sock, tuple) and len(sock) >= 2 else -1
        reason, why = foreign(request.headers.get("Host"), request.headers.get("Origin"), port)
        if reason:
            hub.refuse(reason, f"{request.method} {request.path[:80]}: {why}")
            raise web.HTTPForbidden(text=f"refused: {why}\n")
        resp: web.StreamResponse = await handler(request)
        return resp

    async def meta_json(request: web.Request) -> web.Response:
        return web.json_response({**hub.meta, **hub.counts()})

    async def ws(request: web.Request) -> web.WebSocketResponse:
        sock = web.WebSocketResponse(heartbeat=20)
        await sock.prepare(request)
        await sock.send_str(json.dumps({"events": hub.events, "initial": True}))
        hub.clients.add(sock)
        try:
            async for msg in sock:
                if msg.type == WSMsgType.ERROR:
                    break
        finally:
            hub.clients.discard(sock)
        return sock

    async def frame(request: web.Request) -> web.Response:
        try:
            fid = int(request.match_info["id"])
        except ValueError:
            raise web.HTTPBadRequest(text=f"frame id {request.match_info['id'][:80]!r} is not a number")
        got = hub.frame_bytes(fid)
        if got is None:
            raise web.HTTPNotFound(text=f"frame {fid} is not (or no longer) held")
        cam, data = got
        try:
            t = int(request.query.get("t", "0") or 0)
        except ValueError:
            raise web.HTTPBadRequest(text=f"t {request.query.get('t', '')[:80]!r} is not a time in us")
        try:
            body = await asyncio.get_running_loop().run_in_executor(None, hub.art.jpeg, cam, data, hub.values_at(t))
        except ValueError as e:
            raise web.HTTPUnprocessableEntity(text=str(e)[:200])
        return web.Response(body=body, content_type="image/jpeg", headers={"Cache-Control": "max-age=3600"})

    app = web.Application(middlewares=[own_page_only])
    app.router.add_get("/", index)
    app.router.add_get("/meta.json", meta_json)
    app.router.add_get("/ws", ws)
    app.router.add_get("/frame/{id}.jpg", frame)
    app.router.add_static("/static/", STATIC)
    return app


def load_replay(hub: Hub, dec: Decoder, log_path: Path) -> None:
    """Read the whole log once: its events, and each frame's place in the file (read again on demand)."""
    import lcm
    where: dict[int, tuple[str, int]] = {}
    log = lcm.EventLog(str(log_path), "r")
    while True:
        pos = log.tell()
        ev = log.read_next_event()
        if ev is None:
            break
        evs = dec.decode(ev.channel, ev.data, int(ev.timestamp))
        for e in evs:
            if e["k"] == "frame":
                where[e["id"]] = (e["cam"], pos)
        hub.add(evs)
    log.close()
    t = [e["t"] for e in hub.events]
    hub.meta["span"] = [min(t), max(t)] if t else [0, 0]
    lock = threading.Lock()

    def frame_bytes(fid: int) -> tuple[str, bytes] | None:
        if fid not in where:
            return None
        cam, pos = where[fid]
        with lock:
            lg = lcm.EventLog(str(log_path), "r")
            try:
                lg.seek(pos)
                ev = lg.read_next_event()
            finally:
                lg.close()
        return (cam, bytes(ev.data)) if ev is not None else None

    hub.frame_bytes = frame_bytes


def start_live(hub: Hub, dec: Decoder, url: str, netns: str, stop: threading.Event) -> threading.Event:
    """Receive every channel on a thread of its own (made inside the namespace `netns`, if given);
    returns an event set once it is subscribed."""
    import lcm
    ready = threading.Event()
    held: dict[int, tuple[str, bytes]] = {}
    last_offer: dict[str, float] = {}
    lock = threading.Lock()
    assert hub.loop is not None
    loop = hub.loop

    def on(channel: str, data: bytes) -> None:
        t = int(time.time() * 1e6)
        if channel.startswith("VF_CAM_"):
            now = time.monotonic()
            if now - last_offer.get(channel, 0.0) < 1.0 / LIVE_FRAME_HZ:
                return
            last_offer[channel] = now
        evs = dec.decode(channel, data, t)
        for e in evs:
            if e["k"] == "frame":
                with lock:
                    held[e["id"]] = (e["cam"], data)
                    for old in [i for i in held if i < e["id"] - 32]:
                        del held[old]
        if evs:
            loop.call_soon_threadsafe(hub.push, evs)

    def frame_bytes(fid: int) -> tuple[str, bytes] | None:
        with lock:
            return held.get(fid)

    hub.frame_bytes = frame_bytes

    def body() -> None:
        from ..netns import entered_named
        if netns:
            with entered_named(netns):
                lc = lcm.LCM(url)
                lc.subscribe(".*", on)
        else:
            lc = lcm.LCM(url)
            lc.subscribe(".*", on)
        ready.set()
        while not stop.is_set():
            lc.handle_timeout(100)

    threading.Thread(target=body, name="view-lcm", daemon=True).start()
    return ready


def task_for_log(log: Path, given: str) -> Task:
    """The task of a recorded run: --task, else summary.json's task beside the log, else the run
    folder's name (<stamp>-<task>)."""
    if given:
        return load_task(given)
    summary = log.parent / "summary.json"
    name = ""
    if summary.is_file():
        try:
            name = str(json.loads(summary.read_text(encoding="utf-8"))["outcome"]["task"])
        except (ValueError, KeyError, TypeError):
            name = ""
    if not name and log.parent.name.count("-") >= 2:
        name = log.parent.name.split("-", 2)[2]
    if not name or not (ROOT / "tasks" / name / "task.yaml").is_file():
        raise VerifsaError(f"{str(log)[:200]}: cannot tell the run's task; give --task tasks/<name>")
    return load_task(ROOT / "tasks" / name)


async def serve(hub: Hub, port: int, announce: str, on_loop: Callable[[], None] = lambda: None) -> None:
    from aiohttp import web
    hub.loop = asyncio.get_running_loop()
    runner = web.AppRunner(make_app(hub), access_log=None)
    await runner.setup()
    site = web.TCPSite(runner, HOST, port)
    await site.start()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        hub.loop.add_signal_handler(sig, stop.set)
    on_loop()
    bound = runner.addresses[0][1]
    print(f"view: http://{HOST}:{bound}/ {announce}", flush=True)
    try:
        await stop.wait()
    finally:
        for ws in list(hub.clients):   # else cleanup waits for the pages to hang up
            await ws.close()
        await runner.cleanup()


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m verifsa.deploy.view", description=__doc__.splitlines()[0] if __doc__ else "")
    sub = p.add_subparsers(dest="mode", required=True)
    lv = sub.add_parser("live", help="show a running stack (make run VIEW=1 starts this)")
    lv.add_argument("--task", default="tasks/red_blocks", help="the run's task package")
    lv.add_argument("--netns", default="", help="receive LCM inside this network namespace (ip netns name)")
    lv.add_argument("--lcm-url", default="", help="LCM URL (default deploy/netns.py's URL)")
    rp = sub.add_parser("replay", help="show a recorded log with a time slider (verifsa view LOG)")
    rp.add_argument("log", type=Path, help="logs/<run>/run.lcmlog")
    rp.add_argument("--task", default="", help="the run's task package (default: from the run's summary.json)")
    for s in (lv, rp):
        s.add_argument("--port", type=int, default=0, help="port on 127.0.0.1 (default: any free one)")
    lv.add_argument("--key", default="", help="deployment key file: show only messages tagged with it "
                    "(make run VIEW=1 passes the run's key)")
    rp.add_argument("--key", default="", help="deployment key file (default: the `key` beside the log, if any)")
    a = p.parse_args(argv)
    try:
        if a.mode == "replay" and not a.log.is_file():
            raise VerifsaError(f"no log at {str(a.log)[:200]!r}")
        task = task_for_log(a.log, a.task) if a.mode == "replay" else load_task(a.task)
        gen = ROOT / "gen" / task.root.resolve().name
        if not (gen / "controller.json").is_file():
            raise VerifsaError(f"{gen}/controller.json is missing: make gen TASK={task.root}")
        c = Controller.load(gen / "controller.json")
        key_file = a.key or ("" if a.mode == "live" or not (a.log.parent / "key").is_file() else str(a.log.parent / "key"))
        dec = Decoder(c, key=authkey.key_arg(key_file))
        hub = Hub({**meta(task, c, gen, a.mode), "auth": dec.key is not None}, Art(task, c), dec)
        if dec.key is None:
            print("view: no --key: messages are shown without checking their tags (the page says so)",
                  file=sys.stderr, flush=True)
        if a.mode == "replay":
            load_replay(hub, dec, a.log)
            asyncio.run(serve(hub, a.port, f"(replay of {a.log}; Ctrl-C ends)"))
        else:
            from ..netns import URL
            stop = threading.Event()
            started: list[threading.Event] = []

            def go() -> None:
                started.append(start_live(hub, dec, a.lcm_url or URL, a.netns, stop))
                if not started[0].wait(10):
                    raise VerifsaError("the view's LCM receiver did not start within 10 s")

            try:
                asyncio.run(serve(hub, a.port, "(live; Ctrl-C ends)", go))
            finally:
                stop.set()
    except (VerifsaError, OSError) as e:
        print(f"view: error: {e}", file=sys.stderr)
        return 2
    return 0

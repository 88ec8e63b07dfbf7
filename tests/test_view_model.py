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

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", ["red_blocks", "cross_road"])
def test_every_svg_edge_is_mapped_to_the_edge_it_draws(name: str) -> None:
    import subprocess
    r = subprocess.run(["make", "-s", "gen", f"TASK=tasks/{name}"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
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

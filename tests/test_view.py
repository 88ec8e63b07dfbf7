"""The browser view (deploy/view) in a real browser: headless Debian Chromium driven by Selenium
through /usr/bin/chromedriver, on a short real run (sim, perception, executor and lcm-logger in a
network namespace, the view started the way `make run VIEW=1` starts it) and on the replay of
its log (`verifsa view LOG`). Checked is what a person sees on the page: the highlighted state,
the event log, the halt banner, every panel's time after moving the slider. Screenshots go to
the test's tmp_path.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Iterator

import pytest

from netns import URL, Netns, require_root

from verifsa.core.schema import calib_digest

from conftest import ROOT, make, table
pytestmark = pytest.mark.slow
CHROMIUM, DRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--window-size=1400,1050"]


@pytest.fixture
def browser(tmp_path: Path) -> Iterator[Any]:
    if not (CHROMIUM.exists() and DRIVER.exists()):
        pytest.skip("needs Debian chromium and chromium-driver (tools/apt-packages.txt)")
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    opts = Options()
    opts.binary_location = str(CHROMIUM)
    for f in FLAGS + [f"--user-data-dir={tmp_path / 'chromium-profile'}"]:
        opts.add_argument(f)
    d = webdriver.Chrome(service=Service(str(DRIVER)), options=opts)
    try:
        yield d
    finally:
        d.quit()


def until(cond: Callable[[], Any], timeout: float, what: str, pump: Callable[[], None] = lambda: time.sleep(0.1)) -> Any:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        got = cond()
        if got:
            return got
        pump()
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def text(d: Any, css: str) -> str:
    return str(d.execute_script(f"const e = document.querySelector({css!r}); return e ? e.textContent : '';"))


def log_rows(d: Any, cls: str) -> list[str]:
    """The event log's rows of one class, without their time stamps."""
    rows = d.execute_script(f"return [...document.querySelectorAll('#log li.{cls}')].map(e => e.textContent);")
    return [r.split("] ", 1)[1] for r in rows]


def shot(d: Any, path: Path) -> None:
    """A screenshot once every camera image on the page has loaded."""
    until(lambda: d.execute_script("const i = [...document.querySelectorAll('#cams img')];"
                                   "return i.length > 0 && i.every(x => x.complete && x.naturalWidth > 0);"),
          20, "the camera frames")
    d.save_screenshot(str(path))


def build() -> None:
    make(table("red_blocks"), "build/red_blocks/vf-exec", "build/sim/vf-sim")


def read_log(path: Path) -> dict[str, list[tuple[int, Any]]]:
    import lcm
    from vf import action_t, exec_status_t, props_t

    dec = {"VF_ACTION": action_t, "VF_EXEC_STATUS": exec_status_t, "VF_PROPS": props_t}
    out: dict[str, list[tuple[int, Any]]] = {}
    for ev in lcm.EventLog(str(path), "r"):
        key = "VF_CAM" if ev.channel.startswith("VF_CAM_") else ev.channel
        msg = dec[ev.channel].decode(ev.data) if ev.channel in dec else None
        out.setdefault(key, []).append((int(ev.timestamp), msg))
    return out


def action_text(c: Any, a: Any) -> str:
    name = c.actions[c.action_ids.index(a.action)]
    return f"action {name}: {c.states[a.state_from].name} -> {c.states[a.state_to].name}"


def test_view_follows_a_live_run_shows_its_halt_and_scrubs_its_replay(tmp_path: Path, browser: Any) -> None:
    import lcm
    from vf import action_t

    from verifsa.deploy import stack
    from verifsa.deploy.procs import Part, Supervisor
    from verifsa.deploy.view.launch import start_view
    from verifsa.synth.fsa import Controller
    from verifsa.core.task import load_task

    require_root()
    build()
    d = browser
    task = load_task(ROOT / "tasks/red_blocks")
    c = Controller.load(ROOT / "gen/red_blocks/controller.json")
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    # keyed as make run is (core/authkey.py): every part tags, the view checks (issue 25, item 13)
    from verifsa.core.authkey import new_key
    key_path = new_key(run_dir / "key")   # beside the log: the replay below takes it
    args = argparse.Namespace(seed=3, red=3, yellow=1, add_rate=0.0, variation="on", realtime=1.0, backend="",
                              key_path=key_path)
    decisions: list[Any] = []
    with Netns("view") as ns:
        sup = Supervisor(run_dir, ns)
        parts = stack.parts(task, ROOT / "gen/red_blocks", run_dir, URL, args)
        # A what-if run (docs/runtime.md, calibration digest): perception on thresholds of the
        # command line, which the executor is told to accept. The color backend's scores are 0 or
        # 1 and stay certain at them; the cnn backend's later are not, and perception with the same
        # thresholds carries the same digest, so the executor acts on its props: uncertain ones.
        whatif = ["--t", "0.9999", "--f", "0.0001"]
        for p in parts:
            if p.name == "perception":
                p.cmd += whatif
            elif p.name == "executor":
                p.cmd += ["--calib-digest", f"{calib_digest(0.9999, 0.0001, ''):x}"]
        view = start_view(task, URL, ns.name, run_dir, key=key_path)       # as make run VIEW=1 does
        try:
            assert view.url.startswith("http://127.0.0.1:")
            with ns.entered():
                lc = lcm.LCM(URL)
                lc.subscribe("VF_ACTION", lambda ch, data: decisions.append(action_t.decode(data)))
            d.get(view.url)
            until(lambda: text(d, "#mode-badge") == "LIVE", 20, "the page")
            assert text(d, "#auth-badge") == "tags checked"
            for p in parts:
                sup.start(p)

            def pump() -> None:
                lc.handle_timeout(50)
                assert not sup.dead(), [(p.name, p.tail()) for p in sup.dead()]

            # the highlighted state, sampled as a person glancing at the page would see it
            seen: list[str] = []

            def sample() -> bool:
                cur = text(d, "#diagram g.node.current title")
                if cur and (not seen or seen[-1] != cur):
                    seen.append(cur)
                return sum(1 for a in decisions if a.action != 0) >= 4

            until(sample, 120, "four actions", pump)
            until(lambda: len(log_rows(d, "action")) >= 4, 10, "the page's event log to show them", pump)
            shot(d, tmp_path / "live.png")
            shown = [r for r in log_rows(d, "action") if r.startswith("action ")]

            def taken() -> list[str]:
                return [action_text(c, a) for a in decisions if a.kind == 0 and a.action != 0]

            until(lambda: len(taken()) >= len(shown), 10, "the test's own subscriber to catch up", pump)
            assert shown == taken()[: len(shown)] and len(shown) >= 4, (shown, taken())
            # the states highlighted, in the order seen, follow the executor's states in order
            settle = time.monotonic() + 1.0   # (the page may be a message ahead of this subscriber)
            while time.monotonic() < settle:
                pump()
            path = [f"s{c.initial}"] + [f"s{a.state_to}" for a in decisions]
            it = iter(path)
            assert all(any(s == p for p in it) for s in seen), (seen, path)
            assert len(seen) >= 3, seen

            # perception made uncertain: restarted with a backend whose scores are not certain at
            # these thresholds (the same thresholds: the same calibration digest)
            perception = next(p for p in parts if p.name == "perception")
            sup.stop(perception)
            sup.parts.remove(perception)
            unsure = Part("perception", perception.cmd + ["--backend", "cnn"], perception.env)
            sup.start(unsure)
            n0 = len(decisions)
            until(lambda: any(a.kind == 1 for a in decisions[n0:]), 90, "an uncertain halt", pump)
            halt = next(a for a in decisions[n0:] if a.kind == 1)
            where = c.states[halt.state_from].name
            until(lambda: any(r.startswith(f"halt (uncertain) at {where}") for r in log_rows(d, "unc")), 10,
                  "the halt in the page's log", pump)
            shot(d, tmp_path / "live-halt.png")
        finally:
            sup.stop_all()
            view.stop()
    log = run_dir / "run.lcmlog"
    rec = read_log(log)

    # the replay: verifsa view LOG
    srv = subprocess.Popen([sys.executable, "-m", "verifsa.synth", "view", str(log), "--task", "tasks/red_blocks"],
                           cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert srv.stdout is not None
        line = srv.stdout.readline()
        assert line.startswith("view: http://127.0.0.1:"), line + (srv.stderr.read() if srv.stderr else "")
        d.get(line.split()[1])
        until(lambda: text(d, "#mode-badge") == "REPLAY" and text(d, "#conn") == "log loaded", 20, "the replay")
        assert text(d, "#auth-badge") == "tags checked" and not log_rows(d, "spoofed")

        def at(t: int) -> None:   # drag the slider to t
            d.execute_script("const s = document.getElementById('slider'); s.value = arguments[0];"
                             "s.dispatchEvent(new Event('input'));", t)

        def latest(key: str, t: int) -> tuple[int, Any]:
            return [x for x in rec[key] if x[0] <= t][-1]

        def panel_t(css: str) -> int:
            return int(d.execute_script(f"return document.querySelector({css!r}).dataset.t") or 0)

        takes = [(t, a) for t, a in rec["VF_ACTION"] if a.kind == 0 and a.action != 0]
        assert len(takes) >= 4
        for t, a in takes[:4]:
            for when in (t, t + 300_000):     # at the decision, and a little after
                at(when)
                shown_t = panel_t("#clock")
                assert shown_t == when
                # the executor's latest word on its state: its status, or a newer decision
                st_t, st = latest("VF_EXEC_STATUS", when)
                de_t, de = latest("VF_ACTION", when)
                q_t, q = (de_t, de.state_to) if de_t >= st_t else (st_t, st.state)
                assert panel_t("#state") == q_t and text(d, "#state-name") == c.states[q].name
                assert text(d, "#diagram g.node.current title") == f"s{q}"
                assert panel_t("#props") == latest("VF_PROPS", when)[0]
                assert panel_t("#cams") == latest("VF_CAM", when)[0]
                assert panel_t("#bound") == st_t
                arm = [x[0] for k in ("VF_ARM_CMD", "VF_ARM_STATUS") for x in rec.get(k, []) if x[0] <= when]
                assert panel_t("#arm") == max(arm, default=0)
                rows = log_rows(d, "action")
                assert rows and rows[-1] == action_text(c, a), (rows[-3:], action_text(c, a))
        shot(d, tmp_path / "replay.png")
        # jump to the next halt from the start: the slider lands on the first uncertain decision
        at(rec["VF_ACTION"][0][0] - 1)
        d.find_element("id", "next-halt").click()
        first_unc = next(t for t, a in rec["VF_ACTION"] if a.kind == 1)
        until(lambda: panel_t("#clock") == first_unc, 5, "the jump to the first halt")
        assert "HALT (uncertain)" in text(d, "#halt") and d.find_element("id", "halt").is_displayed()
        assert "unc" in (d.find_element("css selector", "#diagram g.node.current").get_attribute("class") or "")
        shot(d, tmp_path / "replay-halt.png")
        at(rec["VF_ACTION"][0][0] - 1)
        for t, a in takes[:2]:   # jump to the next action, twice
            d.find_element("id", "next-action").click()
            until(lambda: panel_t("#clock") == t, 5, f"the jump to {action_text(c, a)}")
            assert log_rows(d, "action")[-1] == action_text(c, a)
    finally:
        srv.terminate()
        srv.wait(10)
    for png in ("live.png", "live-halt.png", "replay.png", "replay-halt.png"):
        assert (tmp_path / png).stat().st_size > 10_000, png
    # and the same run as MCAP for Foxglove (tests/test_export_mcap.py checks it against the log)
    from test_export_mcap import check_mcap
    out = tmp_path / "run.mcap"
    r = subprocess.run([sys.executable, "-m", "verifsa.synth", "export", str(log), "--mcap", str(out), "--task",
                        "tasks/red_blocks"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    got = check_mcap(log, out)
    assert any(m["kind_name"] == "UNC" for m in got["/executor/decision"])


def test_make_run_view_serves_on_loopback_only_and_ends_with_the_run(tmp_path: Path) -> None:
    """`make run VIEW=1` (deploy.launch --view): the URL is printed, the page answers there, the
    port is bound on 127.0.0.1 and on no other address, and the server is gone after the run."""
    import re
    import urllib.request

    require_root()
    build()
    p = subprocess.Popen([sys.executable, "-m", "verifsa.deploy.launch", "--task", "tasks/red_blocks", "--view",
                          "--duration", "6", "--duration-ok", "--quiet", "--no-video", "--log-dir", str(tmp_path)],
                         cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert p.stderr is not None
        line = p.stderr.readline()
        while "view at" not in line:
            line = p.stderr.readline()
            assert line, "the launcher ended without printing the view's URL"
        m = re.search(r"view at http://127\.0\.0\.1:(\d+)/", line)
        assert m, line
        port = m.group(1)
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/meta.json", timeout=10) as r:
            assert b'"mode": "live"' in r.read()
        listen = subprocess.run(["ss", "-Htln"], capture_output=True, text=True).stdout.splitlines()
        local = [ln.split()[3] for ln in listen if ln.split()[3].endswith(f":{port}")]
        assert local == [f"127.0.0.1:{port}"], listen
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
        after = subprocess.run(["ss", "-Htln"], capture_output=True, text=True).stdout
        assert f":{port} " not in after
    finally:
        if p.poll() is None:
            p.terminate()
            p.wait(30)

"""make campaign (deploy/campaign.py): a short real campaign, recounted independently from its
episode logs; seeds reproduce outcomes; a killed episode is reported as failed; an interrupted
campaign leaves no namespace behind; the same campaign on a private Ray cluster (127.0.0.1,
inside a network namespace, so nothing can leave the machine).

Every episode is a full hardware-in-the-loop run (vf-sim, perception, vf-exec, lcm-logger in its
own namespace); they are short (red_blocks clears its three red blocks in ~13 s at --realtime 2).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from tests.netns import Netns, require_root

from conftest import ROOT, make

# tests/README.md "Tests in parallel": the module's campaigns (local, on_ray: a private Ray cluster) run once, in one worker
pytestmark = pytest.mark.xdist_group("campaign")
TASK = "tasks/red_blocks"
ENV = {**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT / 'gen/lcmtypes/python'}", "VERIFSA_PROGRESS": "0",
       "RAY_USAGE_STATS_ENABLED": "0"}


def _cmd(out: Path, cid: str, *extra: str) -> list[str]:
    return [sys.executable, "-m", "verifsa.deploy.campaign", "--task", TASK, "--out", str(out), "--id", cid,
            "--duration", "40", "--realtime", "2", *extra]


def _campaign(out: Path, cid: str, *extra: str, ns: str = "") -> dict[str, Any]:
    cmd = _cmd(out, cid, *extra)
    if ns:
        cmd = ["ip", "netns", "exec", ns, *cmd]
    r = subprocess.run(cmd, cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=400)
    assert r.returncode == 0, r.stderr[-2000:]
    doc: dict[str, Any] = json.loads((out / cid / "results.json").read_text())
    return doc


@pytest.fixture(scope="module")
def built() -> None:
    require_root()
    make("build/red_blocks/vf-exec", "build/sim/vf-sim")


@pytest.fixture(scope="module")
def local(built: None, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("campaign")
    return out / "c", _campaign(out, "c", "--episodes", "2", "--levels", "0,3", "--jobs", "2")


@pytest.fixture(scope="module")
def on_ray(built: None, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    pytest.importorskip("ray")
    out = tmp_path_factory.mktemp("campaign_ray")
    with Netns("ray") as ns:  # only a loopback: the private Ray cluster cannot reach anything
        doc = _campaign(out, "r", "--episodes", "2", "--levels", "0", "--jobs", "2", "--ray", "local", ns=ns.name)
    return out / "r", doc


def _recount(log: Path) -> dict[str, Any]:
    """The episode's numbers, read straight from its log by field name (not through the
    campaign's code): the truth's unsafe counter, N and the A1 violations per prop evaluation
    (each TAKE or BLOCKED decision in q evaluates the props of R(q), the controller's), the
    decisions behind them, halts."""
    from vf import action_t, exec_status_t, props_t, sim_truth_t

    from verifsa.core.wire import counter
    from verifsa.deploy import lcmlog
    from verifsa.synth.fsa import Controller

    c = Controller.load(ROOT / "gen/red_blocks/controller.json")
    rec = json.loads((ROOT / "gen/red_blocks/verification.json").read_text()).get("critical")
    crit = {s.id: set(c.relevant(s.id)) if rec is None else set(rec["states"].get(s.name, {}).get("critical", []))
            for s in c.states}
    n_crit = a1_crit = crit_unjudged = unjudged = 0
    props, truth, acts, status = {}, [], [], None
    props_pos: dict[int, int] = {}
    truth_pos: list[int] = []
    for pos, ev in enumerate(lcmlog.events(lcmlog.verified(log))):
        if ev.channel == "VF_PROPS":
            m = props_t.decode(ev.data)
            props[m.seq] = m
            props_pos[m.seq] = pos
        elif ev.channel == "VF_SIM_TRUTH":
            truth.append(sim_truth_t.decode(ev.data))
            truth_pos.append(pos)
        elif ev.channel == "VF_ACTION":
            acts.append(action_t.decode(ev.data))
        elif ev.channel == "VF_EXEC_STATUS":
            status = exec_status_t.decode(ev.data)
        assert not ev.channel.startswith("VF_CAM_"), "the pruned log keeps no camera frames"
    n = a1 = n_dec = a1_dec = followup = 0
    per_prop = {p: [0, 0] for p in c.props}
    per_value = {p: {"T": [0, 0], "F": [0, 0]} for p in c.props}
    prev: Any = None
    for a in acts:
        reads = c.relevant(a.state_from)
        acted = a.kind != action_t.UNC and bool(reads)
        followup += acted and prev is not None and a.props_seq - prev.props_seq == 1 and \
            prev.kind != action_t.UNC and bool(c.relevant(prev.state_from))
        prev = a
        if not acted:
            continue
        m = props[a.props_seq]
        assert all(m.value[c.props.index(p)] != props_t.U for p in reads), "a TAKE or BLOCKED reads certain props"
        n += len(reads)
        n_dec += 1
        # judged against the truth at the stamp only where every truth from there to the first one
        # logged after the message agrees (a newer camera's frame may be of any instant between)
        i0 = max(i for i, x in enumerate(truth) if x.utime <= m.utime)
        i1 = next((i for i, q in enumerate(truth_pos) if q > props_pos[a.props_seq]), len(truth) - 1)
        t = truth[i0]
        mixed = {p for k, p in enumerate(c.props) if p in reads
                 and len({x.value[k] for x in truth[i0:max(i0, i1) + 1]}) > 1}
        unjudged += len(mixed)
        crit_unjudged += len(mixed & crit[a.state_from])
        wrong = [p for k, p in enumerate(c.props) if p in reads and p not in mixed and m.value[k] != t.value[k]]
        a1 += len(wrong)
        a1_dec += bool(wrong)
        n_crit += len(crit[a.state_from])
        a1_crit += len([p for p in wrong if p in crit[a.state_from]])
        for k, p in enumerate(c.props):
            if p in reads and p not in mixed and m.value[k] != props_t.U:
                per_prop[p][0] += 1
                per_prop[p][1] += p in wrong
                v = per_value[p]["T" if m.value[k] == props_t.T else "F"]
                v[0] += 1
                v[1] += p in wrong
    assert status is not None
    return {"safe": max(t.unsafe for t in truth) == 0 and max(counter(t, "yellow_in_bin") for t in truth) == 0,
            "n": n, "a1": a1, "n_decisions": n_dec, "a1_decisions": a1_dec,
            "n_followup": followup, "halts": sum(a.kind == action_t.UNC for a in acts),
            "blocked": sum(a.kind == action_t.BLOCKED for a in acts), "exec_n": status.n_certain,
            "seqs": [a.seq for a in acts], "exec_decisions": max([status.decisions] + [a.seq for a in acts]),
            "exec_p_min": status.p_min, "rej_calib": status.rej_calib,
            "actions": [a.action for a in acts if a.action != 0], "per_prop": per_prop, "per_value": per_value,
            "red_on_table_end": counter(truth[-1], "red_on_table"), "n_crit": n_crit, "a1_crit": a1_crit,
            "n_unjudged": unjudged, "crit_unjudged": crit_unjudged}


def _binom_tail(k: int, n: int, p: float) -> float:
    """P[X >= k] for X ~ Binomial(n, p)."""
    return sum(math.comb(n, i) * p ** i * (1 - p) ** (n - i) for i in range(k, n + 1))


def test_table_is_recounted_from_the_episode_logs(local: tuple[Path, dict[str, Any]]) -> None:
    d, doc = local
    assert doc["format"] == "verifsa.campaign/2" and not doc["interrupted"]
    assert [e["status"] for e in doc["episodes"]] == ["ok"] * 4
    counts: dict[int, dict[str, Any]] = {}
    for e in doc["episodes"]:
        k = e["spec"]["level"]
        cal = json.loads((ROOT / TASK / f"calibration.L{k}.json").read_text())
        p_min = min(cal["p_t"], cal["p_f"])
        r = _recount(d / e["dir"] / "decisions.lcmlog")
        m = e["metrics"]
        keys = ("safe", "n", "a1", "n_decisions", "a1_decisions", "n_followup", "halts", "blocked")
        assert {x: m[x] for x in keys} == {x: r[x] for x in keys}
        assert m["per_prop"] == r["per_prop"] and m["per_value"] == r["per_value"]
        # every decision's props and truth are in the log: the unjudged are the mixed windows only
        assert m["n_unjudged"] == m["n_mixed"] == r["n_unjudged"]
        assert (m["n_crit"], m["a1_crit"], m["crit_unjudged"], m["clean"]) == \
            (r["n_crit"], r["a1_crit"], r["crit_unjudged"], r["a1_crit"] == r["crit_unjudged"] == 0)
        assert m["n_crit"] <= m["n"]
        assert m["scene"]["red_on_table"] == r["red_on_table_end"], "metrics.scene is the final scene"
        # N is the executor's own count of certain prop evaluations acted on, where the log has
        # every decision (lcm-logger can drop messages on an overloaded machine: then they are counted)
        assert m["lost_decisions"] == r["exec_decisions"] - len(r["seqs"]) >= 0
        assert (r["n"] == r["exec_n"]) if m["lost_decisions"] == 0 else (r["n"] < r["exec_n"])
        assert sum(v[0] for v in r["per_prop"].values()) == r["n"] - r["n_unjudged"]
        assert sum(v[1] for v in r["per_prop"].values()) == r["a1"]
        # the executor's rate is the level table's p_eval: the worst prop's of the level's calibration
        from verifsa.core.calibration import load_calibration
        from verifsa.core.task import load_task
        from verifsa.synth.fsa import Controller
        from verifsa.synth.guarantee import bound_rate, prop_rates
        p_eval = bound_rate(prop_rates(load_calibration(ROOT / TASK / f"calibration.L{k}.json"),
                                       load_task(ROOT / TASK).prop_names),
                            Controller.load(ROOT / "gen/red_blocks/controller.json"))
        assert r["exec_p_min"] == pytest.approx(p_eval), "the level's table records the level's calibration"
        assert r["rej_calib"] == 0, "perception ran with the calibration the level's table records"
        c = counts.setdefault(k, {"eps": 0, "safe": 0, "bounds": [], "n": 0, "judged": 0, "a1": 0, "p_min": p_min,
                                  "p_eval": p_eval})
        c["eps"] += 1
        c["safe"] += r["safe"]
        c["bounds"].append(p_min ** r["n"])
        c["n"] += r["n"]
        c["judged"] += r["n"] - r["n_unjudged"]   # the accuracy is over the judged evaluations
        c["a1"] += r["a1"]
    rows = {r["level"]: r for r in doc["table"]}
    assert sorted(rows) == [0, 3]
    for k, c in counts.items():
        row = rows[k]
        assert row["episodes"] == row["ran"] == c["eps"]
        assert row["p_phi"] == pytest.approx(c["safe"] / c["eps"])
        lo, hi = row["p_phi_ci"]
        assert lo <= row["p_phi"] <= hi
        assert row["bound_mean"] == pytest.approx(sum(c["bounds"]) / len(c["bounds"]))
        assert row["bound_min"] == pytest.approx(min(c["bounds"]))
        assert row["accuracy"] == pytest.approx(1 - c["a1"] / c["judged"])
        assert (row["n_sum"], row["a1_sum"]) == (c["n"], c["a1"])
        # the bound tested is the executor's: its rate (the table's p_eval) to the budget
        assert row["budget"] == 40 and row["bound_fixed"] == pytest.approx(c["p_eval"] ** 40)
        assert row["theorem2_test"]["word"] in ("held", "refuted", "not testable at this size")
        blo, bhi = row["accuracy_bootstrap"]
        assert blo <= row["accuracy"] <= bhi
        alo, ahi = row["accuracy_ci"]
        good = c["judged"] - c["a1"]   # over the judged evaluations
        if good > 0:  # Clopper-Pearson: P[X >= good | p = lower] = 2.5 % (X ~ Bin(judged, p))
            assert _binom_tail(good, c["judged"], alo) == pytest.approx(0.025, rel=1e-3)
        if good < c["judged"]:
            assert 1 - _binom_tail(good + 1, c["judged"], ahi) == pytest.approx(0.025, rel=1e-3)
        assert row["p_min"] == pytest.approx(c["p_min"])
        assert row["per_prop"] == {p: [sum(e["metrics"]["per_prop"][p][i] for e in doc["episodes"]
                                           if e["spec"]["level"] == k) for i in (0, 1)] for p in row["per_prop"]}
    report = (d / "report.md").read_text()
    assert "| level |" in report and all((d / f"{n}.png").is_file() for n in ("bound_vs_empirical", "accuracy",
                                                                             "n_distribution", "halts"))


def test_seeds_reproduce_outcomes(local: tuple[Path, dict[str, Any]], on_ray: tuple[Path, dict[str, Any]]) -> None:
    """Level 0, same seeds, another campaign (on Ray): the same actions in the same order, the
    same spec outcome; two seeds give two different scenes (the seed is used)."""
    (ld, ldoc), (rd, rdoc) = local, on_ray
    first = {e["spec"]["seed"]: _recount(ld / e["dir"] / "decisions.lcmlog") for e in ldoc["episodes"]
             if e["spec"]["level"] == 0}
    again = {e["spec"]["seed"]: _recount(rd / e["dir"] / "decisions.lcmlog") for e in rdoc["episodes"]}
    assert sorted(first) == sorted(again) == [1, 2]
    for s in (1, 2):
        assert (first[s]["actions"], first[s]["safe"]) == (again[s]["actions"], again[s]["safe"])
    assert first[1]["actions"] != first[2]["actions"]


@pytest.fixture(scope="module")
def legacy(built: None, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("campaign_legacy")
    return out / "o", _campaign(out, "o", "--episodes", "2", "--levels", "0", "--jobs", "2", "--legacy-episode")


def _channels(log: Path) -> set[str]:
    from verifsa.deploy import lcmlog
    return {ev.channel for ev in lcmlog.events(lcmlog.verified(log))}


def test_lean_episode_is_the_legacy_episode(local: tuple[Path, dict[str, Any]],
                                            legacy: tuple[Path, dict[str, Any]]) -> None:
    """Issue 23 item 4: the default episode (the logger records no camera frames, the campaign
    draws the timeline) and --legacy-episode (the launcher as before) at level 0, same seeds:
    the same actions in the same order, the same outcome, the same N (recounted from the log and
    the executor's own), the same channels in the kept log, a timeline.png in both; and each
    episode's stage timing adds up to its total (no stage is left out of the breakdown)."""
    from verifsa.deploy.campaign_episode import STAGES

    (nd, ndoc), (od, odoc) = local, legacy
    assert odoc["legacy_episode"] is True and ndoc["legacy_episode"] is False
    new = {e["spec"]["seed"]: e for e in ndoc["episodes"] if e["spec"]["level"] == 0}
    old = {e["spec"]["seed"]: e for e in odoc["episodes"]}
    assert sorted(new) == sorted(old) == [1, 2]
    for s in (1, 2):
        a, b = _recount(nd / new[s]["dir"] / "decisions.lcmlog"), _recount(od / old[s]["dir"] / "decisions.lcmlog")
        assert (a["actions"], a["safe"]) == (b["actions"], b["safe"]), s
        assert (new[s]["metrics"]["n"], new[s]["metrics"]["safe"]) == (a["n"], a["safe"])
        assert _channels(nd / new[s]["dir"] / "decisions.lcmlog") == _channels(od / old[s]["dir"] / "decisions.lcmlog")
        for d, e in ((nd, new[s]), (od, old[s])):
            assert (d / e["dir"] / "timeline.png").stat().st_size > 1000 and "timeline_error" not in e
            t = e["timing"]
            chain = [name for name, _, _ in STAGES if not name.startswith(" ")]
            assert set(chain) <= set(t), sorted(set(chain) - set(t))
            assert sum(t[k] for k in chain) == pytest.approx(t["total"], abs=0.001 * len(chain))
            assert t["run: executor started to end condition"] > 0
    launch = (nd / new[1]["dir"] / "launch.log").read_text()
    assert "timeline.png" not in launch and "timeline.png" in (od / old[1]["dir"] / "launch.log").read_text()


def test_channels_but_leaves_out_only_the_prefix() -> None:
    """The logger's channel regex for --no-frames-log (LCM anchors it: ^(...)$)."""
    import re

    from verifsa.deploy.stack import CAMERA_PREFIX, channels_but

    rx = channels_but(CAMERA_PREFIX)
    for ch in ("VF_CAM_OVERHEAD", "VF_CAM_WRIST", "VF_CAM_", "VF_CAM_X_Y"):
        assert not re.fullmatch(rx, ch), ch
    for ch in ("VF_PROPS", "VF_SIM_TRUTH", "VF_ACTION", "VF_EXEC_STATUS", "VF_ARM_CMD", "VF_ARM_STATUS",
               "LCM_SELF_TEST", "V", "VF", "VF_CA", "VF_CAM", "VF_CAMX", "XVF_CAM_OVERHEAD", "VF_cam_x"):
        assert re.fullmatch(rx, ch), ch
    with pytest.raises(ValueError, match="'a.b'"):
        channels_but("a.b")


def test_launcher_refuses_a_frameless_log_with_a_video() -> None:
    r = subprocess.run([sys.executable, "-m", "verifsa.deploy.launch", "--no-frames-log"], cwd=ROOT, env=ENV,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--no-frames-log needs --no-video" in r.stderr, r.stderr


def test_ray_campaign_runs_each_episode_as_a_ray_task(on_ray: tuple[Path, dict[str, Any]]) -> None:
    d, doc = on_ray
    assert doc["engine"] == "ray:local"
    assert [e["status"] for e in doc["episodes"]] == ["ok", "ok"]
    assert all((d / e["dir"] / "decisions.lcmlog").is_file() for e in doc["episodes"])


def _netns() -> str:
    return subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout


def _launchers(runner: subprocess.Popen[bytes], want: int, timeout: float = 90.0) -> list[int]:
    """PIDs of the runner's launchers once `want` of them have made their namespace."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        kids = subprocess.run(["ps", "-o", "pid=", "--ppid", str(runner.pid)], capture_output=True, text=True).stdout
        pids = [int(x) for x in kids.split()]
        ready = [p for p in pids if f"vf-run-{p}-" in _netns()]
        if len(ready) >= want:
            return ready
        assert runner.poll() is None, "the campaign ended before its episodes started"
        time.sleep(0.2)
    raise AssertionError(f"no {want} launchers with namespaces after {timeout} s")


def test_killed_episode_is_reported_as_failed(built: None, tmp_path: Path) -> None:
    runner = subprocess.Popen(_cmd(tmp_path, "k", "--episodes", "1", "--levels", "0", "--jobs", "1", "--seed", "7"),
                              cwd=ROOT, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        [pid] = _launchers(runner, 1)
        os.kill(pid, signal.SIGKILL)  # the launcher cannot clean up after itself
        assert runner.wait(120) == 0
    finally:
        if runner.poll() is None:
            runner.kill()
    doc = json.loads((tmp_path / "k/results.json").read_text())
    [e] = doc["episodes"]
    assert e["status"] == "failed" and "signal 9" in e["reason"], e
    assert [r["failed"] for r in doc["table"]] == [1]
    assert f"vf-run-{pid}-" not in _netns(), "the runner removed the dead launcher's namespace"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_campaign_cleans_up(built: None, tmp_path: Path, sig: int) -> None:
    runner = subprocess.Popen(_cmd(tmp_path, "i", "--episodes", "3", "--levels", "0", "--jobs", "2", "--seed", "11"),
                              cwd=ROOT, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        pids = _launchers(runner, 2)
        runner.send_signal(sig)
        assert runner.wait(120) == 130
    finally:
        if runner.poll() is None:
            runner.kill()
    doc = json.loads((tmp_path / "i/results.json").read_text())
    assert doc["interrupted"] is True
    assert len(doc["episodes"]) == 3, "no episode is dropped"
    assert {e["status"] for e in doc["episodes"]} <= {"interrupted", "not run", "ok"}
    assert "not run" in {e["status"] for e in doc["episodes"]}
    left = _netns()
    assert not [p for p in pids if f"vf-run-{p}-" in left], left
    assert not list((tmp_path / "i").glob("*.tmp")), "results are moved into place whole"


def test_bad_levels_and_seeds_are_refused(tmp_path: Path) -> None:
    for extra, quoted in ((["--levels", "0,7"], "'0,7'"), (["--seed", "9999", "--episodes", "2"], "9999..10000"),
                          (["--stop", "sprt", "--ray", "local"], "local pool only"),
                          (["--stop", "sprt", "--sprt-delta", "1.5"], "1.5")):
        r = subprocess.run(_cmd(tmp_path, "x", *extra), cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and quoted in r.stderr, r.stderr
    assert not (tmp_path / "x").exists()


def test_compare_sets_decisions_of_a_v1_campaign_against_v2() -> None:
    """deploy/campaign_compare.py: /1's n and a1 counted decisions, /2's count prop evaluations;
    the comparison is of decisions either way (the same run in both formats agrees)."""
    from verifsa.deploy.campaign_compare import compare

    def doc(fmt: str, n: int, a1: int, **more: int) -> dict[str, Any]:
        m = {"safe": True, "actions": [1, 2, 3], "n": n, "a1": a1, "halts": 0, **more}
        return {"format": fmt, "episodes": [{"spec": {"level": 3, "seed": 1}, "status": "ok", "completed": True,
                                             "metrics": m}]}

    v1 = doc("verifsa.campaign/1", 3, 1)
    v2 = doc("verifsa.campaign/2", 5, 2, n_decisions=3, a1_decisions=1)
    c = compare(v1, v2)
    assert c["per_level"][3] == {"pairs": 1, "safe": 1, "completed": 1, "actions": 1, "n_decisions": 1,
                                 "a1_decisions": 1, "halts": 1} and not c["differ"]
    assert compare(v2, doc("verifsa.campaign/2", 5, 2, n_decisions=4, a1_decisions=1))["per_level"][3]["n_decisions"] == 0

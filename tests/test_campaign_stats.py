"""The campaign's statistics on hand-made episode records (no run): the Theorem 2 test against
the bound fixed before the campaign, with its power; Holm over the levels; accuracy over judged
evaluations only; the cluster bootstrap per prop and predicted value. And one definition of the
evaluations acted on: summary.json's a1_acted_on leaves out UNC decisions, as the executor's N
and the campaign do. The campaign runs themselves are test_campaign.py's."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from verifsa.core import boundtest
from verifsa.core.calibration import load_calibration
from verifsa.core.stats import clopper_pearson_lower
from verifsa.deploy.campaign_report import cp95, level_rows, markdown_table, per_value_table

from conftest import ROOT
CAL = "tasks/red_blocks/calibration.L0.json"


def _episode(level: int, safe: bool, n: int, a1: int = 0, unjudged: int = 0,
             t: tuple[int, int] = (0, 0), f: tuple[int, int] = (0, 0), clean: bool | None = None) -> dict[str, Any]:
    m: dict[str, Any] = {} if clean is None else {"clean": clean, "n_crit": n, "a1_crit": 0 if clean else 1}
    m |= {"safe": safe, "n": n, "a1": a1, "n_unjudged": unjudged, "n_decisions": n, "a1_decisions": a1,
         "n_followup": 0, "lost_decisions": 0, "decisions": n, "halts": 0, "blocked": 0, "rt_factor": 1.0,
         "sim_time_s": 1.0, "per_prop": {"p": [t[0] + f[0], t[1] + f[1]]},
         "per_value": {"p": {"T": list(t), "F": list(f)}}}
    return {"spec": {"level": level}, "status": "ok", "completed": True, "metrics": m, "name": "e"}


def _doc(eps: list[dict[str, Any]], levels: list[int], budget: int = 40) -> dict[str, Any]:
    return {"levels": levels, "episodes": eps, "calibrations": {str(k): CAL for k in levels}, "budget": budget,
            "task": "t"}


def test_fixed_bound_all_safe_held_with_its_power() -> None:
    cal = load_calibration(ROOT / CAL)
    p = min(cal.p_t, cal.p_f)
    [r] = level_rows(_doc([_episode(0, True, 10) for _ in range(60)], [0], budget=40))
    assert r["bound_fixed"] == pytest.approx(p ** 40)
    t = r["theorem2_test"]
    assert t["word"] == "held" and t["p_value"] == 1.0
    assert t["k_crit"] == boundtest.k_crit(60, p ** 40)
    assert r["over_budget"] == 0 and not r["finding"]


def test_refuted_bound_is_a_finding() -> None:
    # 60 episodes, 30 safe, against a bound of about 0.95: refuted
    eps = [_episode(0, i % 2 == 0, 10) for i in range(60)]
    [r] = level_rows(_doc(eps, [0], budget=40))
    assert r["theorem2_test"]["word"] == "refuted"
    assert r["finding"].startswith("level 0: P[Φ]: level 0: 30/60 against bound")


def test_small_campaign_is_not_testable_and_budget_overrun_is_counted() -> None:
    # 2 episodes cannot refute a bound below 1 - 0.05^(1/2) = 0.776: budget 1000 makes it ~0
    eps = [_episode(3, False, 50), _episode(3, False, 5)]
    [r] = level_rows(_doc(eps, [3], budget=20))
    assert r["over_budget"] == 1
    [r] = level_rows(_doc(eps, [3], budget=1000))
    assert r["theorem2_test"]["word"] == "not testable at this size"
    # the table says which bounds this size could test: 2 episodes refute only bounds >= 1 - 0.05^(1/2)
    assert r["theorem2_test"]["min_refutable"] == pytest.approx(1 - 0.05 ** 0.5)
    assert "not testable at this size (refutes only bounds ≥ 0.776)" in markdown_table([r])


def test_holm_over_levels() -> None:
    # level 0 alone would be refuted at 0.05; beside three levels Holm multiplies its p-value
    cal = load_calibration(ROOT / CAL)
    b = min(cal.p_t, cal.p_f) ** 40
    n = 30
    k = boundtest.k_crit(n, b)
    assert boundtest.p_value(k, n, b) > 0.05 / 4 or pytest.skip("bound too far from the data for this case")
    eps = [_episode(0, i < k, 10) for i in range(n)] + [_episode(lv, True, 10) for lv in (1, 2, 3) for _ in range(n)]
    rows = level_rows(_doc(eps, [0, 1, 2, 3], budget=40))
    t0 = rows[0]["theorem2_test"]
    assert t0["p_value"] <= 0.05 < t0["p_adjusted"] and t0["word"] == "held"


def test_unjudged_evaluations_are_not_correct() -> None:
    # 10 evaluations, 4 wrong, 5 unjudged: accuracy 1 - 4/5, not 1 - 4/10
    [r] = level_rows(_doc([_episode(0, True, 10, a1=4, unjudged=5)], [0]))
    assert r["accuracy"] == pytest.approx(0.2)
    assert r["n_unjudged_sum"] == 5


def test_accuracy_per_value_against_calibration_lower_bound() -> None:
    cal = load_calibration(ROOT / CAL)
    lt, lf = cal.total.lower(cal.confidence)
    # predicted T: 10 wrong of 20 in every episode (far below p_t_lower); predicted F: all right
    eps = [_episode(0, True, 40, a1=10, t=(20, 10), f=(20, 0)) for _ in range(8)]
    [r] = level_rows(_doc(eps, [0]))
    by = {a["value"]: a for a in r["accuracy_per_value"]}
    assert by["T"]["accuracy"] == pytest.approx(0.5) and by["T"]["bootstrap"] == [0.5, 0.5]
    assert by["T"]["calib_lower"] == pytest.approx(cal.per_prop.get("p", cal.total).lower(cal.confidence)[0])
    assert by["F"]["accuracy"] == 1.0 and by["F"]["calib_lower"] == pytest.approx(lf)
    assert "p predicted T" in r["finding"] and "p predicted F" not in r["finding"]
    assert "**below**" in per_value_table([r])
    assert lt > 0.5


def test_summary_a1_acted_on_leaves_out_unc_decisions() -> None:
    """An UNC decision acts on none of its props: its certain (here wrong) values are not in
    a1_acted_on, as they are not in the executor's N."""
    from verifsa.core.task import load_task
    from verifsa.core.wire import Kind
    from verifsa.deploy.summary import Recording, outcome
    from verifsa.synth.verify.examples import red_blocks

    c = red_blocks()
    q = next(i for i in range(len(c.states)) if len(c.relevant(i)) >= 2)
    reads = c.relevant(q)
    n = len(c.props)
    # one prop of R(q) uncertain (so UNC), the others certain and contradicting the truth
    value = [1] * n
    value[c.props.index(reads[0])] = 2
    from vf import action_t, props_t, sim_truth_t

    props = props_t()
    props.seq, props.utime, props.nprops = 1, 100, n
    props.value = value + [0] * (32 - n)
    truth = sim_truth_t()
    truth.utime, truth.nprops, truth.value = 50, n, [0] * 32
    unc = action_t()
    unc.kind, unc.state_from, unc.state_to, unc.props_seq, unc.utime, unc.seq = Kind.UNC, q, q, 1, 100, 1
    rec = Recording(props=[props], truth=[truth], actions=[unc])
    out = outcome(load_task(ROOT / "tasks/red_blocks"), c, rec, "end", 1.0)
    assert out["a1_acted_on"]["certain"] == 0 and out["a1_acted_on"]["wrong"] == 0
    assert out["a1_published"]["wrong"] == len(reads) - 1 + (n - len(reads))


def test_level_sprt_feeds_episodes_in_index_order() -> None:
    """An unsafe episode that ends first does not decide the level before the episodes started
    before it have ended: the test sees episodes in index order."""
    from verifsa.deploy.campaign import LevelSprt
    from verifsa.deploy.campaign_episode import EpisodeSpec

    eps = [EpisodeSpec(i, "t", 0, i + 1, 60.0, 2.0) for i in range(40)]
    s = LevelSprt(eps, {0: 1.0}, 0.1)   # a bound of 1: one unsafe episode refutes it

    def rec(i: int, safe: bool, status: str = "ok") -> dict[str, Any]:
        return {"spec": {"index": i, "level": 0}, "status": status, "metrics": {"safe": safe}}

    s.record(rec(3, False))
    assert s.tests[0].decision == "undecided" and not s.skip(eps[10])
    s.record(rec(0, True))
    s.record(rec(1, True, status="failed"))   # skipped, listed elsewhere
    assert s.tests[0].n == 1
    s.record(rec(2, True))
    assert s.tests[0].decision == "refuted" and s.at[0] == 3 and s.skip(eps[10])
    assert s.summary()["0"]["episodes"] == 3 and s.summary()["0"]["safe"] == 2


def test_clean_episodes_are_tested_beside_phi() -> None:
    """E (no critical evaluation wrong) has its lower bound and its own test in the Holm family:
    60 safe episodes hold the bound, 30 clean of them refute it (P[Φ] >= P[E] is what the proof
    gives, so a refuted E says the calibration does not describe deployment)."""
    eps = [_episode(0, True, 10, clean=i % 2 == 0) for i in range(60)]
    [r] = level_rows(_doc(eps, [0], budget=40))
    assert r["clean"] == 30 and r["clean_lower"] == pytest.approx(boundtest_lower(30, 60))
    assert r["theorem2_test"]["word"] == "held" and r["e_test"]["word"] == "refuted"
    assert "clean episodes" in r["finding"]
    # two tests in the family: Holm doubles the smaller p-value
    assert r["e_test"]["p_adjusted"] == pytest.approx(2 * r["e_test"]["p_value"])
    assert "30/60" in markdown_table([r])


def boundtest_lower(k: int, n: int) -> float:
    from verifsa.core.stats import clopper_pearson_lower
    return clopper_pearson_lower(k, n, 0.95)


def test_e_test_never_refutes_on_unjudged_values() -> None:
    # 60 episodes, 20 of them unclean only because a critical value went unjudged (the truth changed
    # inside its window): E is 40/60 for the lower bound, but the test must count them as clean,
    # or it refutes a bound the robot may well keep (40/60 against ~0.95 is refuted)
    eps = [_episode(0, True, 10, clean=True) for _ in range(40)]
    for _ in range(20):
        e = _episode(0, True, 10, clean=True)
        e["metrics"] |= {"clean": False, "a1_crit": 0, "crit_unjudged": 1}
        eps.append(e)
    [r] = level_rows(_doc(eps, [0], budget=10))
    assert r["clean"] == 40 and r["clean_if_judged"] == 60
    assert r["clean_lower"] == pytest.approx(clopper_pearson_lower(40, 60, 0.95))
    assert r["e_test"]["word"] == "held"
    assert "60 with the unjudged counted right" in markdown_table([r])
    # a wrong critical value does count against it
    for e in eps[40:]:
        e["metrics"]["a1_crit"] = 1
    [r] = level_rows(_doc(eps, [0], budget=10))
    assert r["clean_if_judged"] == 40 and r["e_test"]["word"] == "refuted"


def test_drift_columns_count_false_alarms_and_detection() -> None:
    """Issue 24 item 3: per level, the episodes the drift monitor fired in (CP95), the median
    decision it fired at, which signal and prop, and the wrong acted-on evaluations before it; a
    level of episodes from before the monitor has none, and the report leaves its row out."""
    from verifsa.deploy.campaign_report import drift_table
    eps = [_episode(0, True, 10) for _ in range(4)] + [_episode(2, True, 10, a1=3) for _ in range(3)]
    for i, e in enumerate(eps):
        fired = e["spec"]["level"] == 2 and i != 6
        e["metrics"] |= {"drift_fired": fired, "drift_at_decision": 5 + i if fired else None,
                         "drift_signal": "uncertain_rate" if fired else None, "drift_prop": "p" if fired else None,
                         "a1_before_drift": 1 if fired else 3, "effect_checks": 2, "contradictions": 0}
    r0, r2 = level_rows(_doc(eps, [0, 2]))
    assert (r0["drift_episodes"], r0["drift_fired"], r0["drift_at_median"]) == (4, 0, None)
    assert r0["drift_rate_ci"] == list(cp95(0, 4))
    assert (r2["drift_fired"], r2["drift_at_median"], r2["drift_signals"]) == (2, 10, {"uncertain_rate:p": 2})
    assert (r2["a1_before_drift_sum"], r2["a1_drift_eps_sum"]) == (1 + 1 + 3, 9)
    t = drift_table([r0, r2])
    assert "| 0 | 0 of 4 (" in t and "| 2 | 2 of 3 (" in t and "uncertain_rate:p (2)" in t
    [old] = level_rows(_doc([_episode(0, True, 10)], [0]))
    assert old["drift_episodes"] == 0 and drift_table([old]) == ""


def test_a_log_this_code_cannot_read_is_an_error_naming_the_commit_not_a_crash(tmp_path: Path,
                                                                                capsys: pytest.CaptureFixture[str]) -> None:
    # a campaign recounted after an LCM type changed (exec_status_t gained the drift fields): its
    # logs no longer decode. `campaign_report DIR` says which episode and which commit can read
    # it, exits 2 and rewrites nothing (it crashed with a traceback before)
    import json

    import lcm

    from verifsa.core.task import load_task
    from verifsa.deploy import campaign_report, leveltable
    task = load_task(ROOT / "tasks/red_blocks")
    leveltable.ensure(task, task.perception.backend, 0)
    d = tmp_path / "c"
    ep = d / "episodes" / "L0-s0001"
    ep.mkdir(parents=True)
    log = lcm.EventLog(str(ep / "decisions.lcmlog"), "w", overwrite=True)
    log.write_event(1, "VF_EXEC_STATUS", b"\x01" * 8 + b"an older exec_status_t")
    log.close()
    spec = {"index": 0, "task": "tasks/red_blocks", "level": 0, "seed": 1, "duration": 60.0, "realtime": 2.0}
    (d / "results.json").write_text(json.dumps({"commit": "abc1234", "episodes": [
        {"status": "ok", "dir": "episodes/L0-s0001", "spec": spec}]}))
    before = (d / "results.json").read_text()
    assert campaign_report.main([str(d)]) == 2
    err = capsys.readouterr().err
    assert "L0-s0001/decisions.lcmlog: this code cannot read the episode's log" in err and "'abc1234'" in err
    assert (d / "results.json").read_text() == before and not (d / "report.md").exists()

"""The guarantee: the paper's numbers (Theorems 1 and 2), Clopper–Pearson lower bounds, the
calibration file, and the exact probability by stormpy (really run), which must never be below
the paper's bound where A1 → Φ is proved."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from verifsa.core.task import load_task
from verifsa.synth import guarantee as g
from verifsa.synth.fsa import Controller, Edge, State
from verifsa.synth.report import check
from verifsa.synth.verify import ltl
from verifsa.synth.verify.examples import cross_road, red_blocks
from verifsa.synth.verify.model import TRUE_DNF, Command, System, load_model
from verifsa.synth.verify.storm import exact_safety

from conftest import ROOT


def paper_calibration(tmp_path: Path, **over: Any) -> Path:
    """The paper's t = 0.45, f = 0.2, p_t = 0.983, p_f = 0.975, as counts."""
    d: dict[str, Any] = {"format": "verifsa.calibration/1", "backend": "paper", "t": 0.45, "f": 0.2,
                         "p_t": 0.983, "p_f": 0.975, "n_pred_true": 1000, "n_correct_true": 983,
                         "n_pred_false": 1000, "n_correct_false": 975, "n_uncertain": 200, "n_samples": 2200,
                         "confidence": 0.95, "p_t_lower": 0.0, "p_f_lower": 0.0, "per_prop": {}}
    lt = g.clopper_pearson_lower(983, 1000, 0.95)
    lf = g.clopper_pearson_lower(975, 1000, 0.95)
    d.update(p_t_lower=lt, p_f_lower=lf)
    d.update(over)
    p = tmp_path / "calibration.json"
    p.write_text(json.dumps(d, indent=2))
    return p


def test_paper_numbers() -> None:
    assert g.theorem1(0.983, 0.975) == 0.975
    for n in (1, 3, 5, 20, 40):
        assert g.theorem2(0.983, 0.975, n) == pytest.approx(0.975 ** n, rel=1e-12)
    assert g.theorem2(0.983, 0.975, 5) == pytest.approx(0.8811, abs=1e-4)     # cross_road, N = 5
    assert g.theorem2(0.983, 0.975, 3) == pytest.approx(0.9269, abs=1e-4)     # red_blocks, N = 3


def _binom_lower(k: int, n: int, conf: float) -> float:
    """Reference: bisection on the exact binomial tail sum (independent of the beta function)."""
    def tail(p: float) -> float:
        return sum(math.comb(n, i) * p ** i * (1 - p) ** (n - i) for i in range(k, n + 1))
    lo, hi = 0.0, 1.0
    for _ in range(100):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if tail(mid) < 1 - conf else (lo, mid)
    return lo


@pytest.mark.parametrize("k,n", [(1, 1), (5, 10), (9, 10), (10, 10), (0, 7), (47, 50), (98, 100), (60, 61)])
@pytest.mark.parametrize("conf", [0.9, 0.95, 0.99])
def test_clopper_pearson_matches_the_binomial_tail(k: int, n: int, conf: float) -> None:
    got = g.clopper_pearson_lower(k, n, conf)
    assert got == pytest.approx(_binom_lower(k, n, conf), abs=1e-9)
    if k == n:
        assert got == pytest.approx((1 - conf) ** (1 / n), rel=1e-12)
    assert got <= k / n


def test_perception_writes_the_bounds_synth_reads() -> None:
    """One implementation (core/stats.py) serves the calibration writer and the guarantee."""
    from verifsa.perception import calibration
    assert calibration.clopper_pearson_lower is g.clopper_pearson_lower


def test_clopper_pearson_rejects_impossible_counts() -> None:
    with pytest.raises(ValueError):
        g.clopper_pearson_lower(5, 4)
    with pytest.raises(ValueError):
        g.clopper_pearson_lower(1, 2, 1.0)


def test_calibration_file_loads_and_bad_ones_quote_the_line(tmp_path: Path) -> None:
    cal = g.load_calibration(paper_calibration(tmp_path))
    assert (cal.t, cal.f, cal.p_t, cal.p_f) == (0.45, 0.2, 0.983, 0.975)
    for over, why, key in (({"p_t": 1.5}, "p_t must be a number in [0, 1]", '"p_t"'),
                           ({"format": "x"}, "format must be", '"format"'),
                           ({"n_correct_true": 1001}, "more correct than predicted", '"n_correct_true"'),
                           ({"n_samples": 10}, "exceed n_samples", '"n_samples"'),
                           ({"n_uncertain": -1}, "must be a count", '"n_uncertain"'),
                           ({"p_t": 0.99}, "disagrees with its counts, which give 0.983", '"p_t"'),
                           ({"t": 0.1}, "thresholds need 0 <= f < t <= 1, got t=0.1, f=0.2", '"t"'),
                           ({"backend": 7}, "backend must be the name", '"backend"')):
        p = paper_calibration(tmp_path, **over)
        with pytest.raises(g.CalibrationError) as e:
            g.load_calibration(p)
        msg = str(e.value)
        assert why in msg and f"{p}:" in msg and key in msg, msg


def one_state_light(p_green: bool = False) -> tuple[System, Controller]:
    """A light that is never green, and a controller that crosses whenever it reads green."""
    labels = (("green", () if not p_green else ((),)),)
    m = System("light", "explicit", ("state",), (1,), labels, TRUE_DNF,
               tuple(Command(((0, 0),), a, ((0, (0,)),)) for a in ("noop", "cross")), TRUE_DNF, ("s0",))
    c = Controller("t", ("green",), ("noop", "cross"), 0, (State(0, "q1", 1, ""),),
                   (Edge(0, 0, "green", "cross", "VP"), Edge(0, 0, "!green", "noop", "VP")))
    return m, c


@pytest.mark.parametrize("p_t,h", [(0.9, 5), (0.983, 10), (0.5, 3)])
def test_exact_probability_of_a_hand_computable_product(p_t: float, h: int) -> None:
    """Each certain reading of the red light is green with probability 1 - p_t, and the
    adversary keeps perception certain: P[no crossing on red in h steps] = p_t^h."""
    m, c = one_state_light()
    psi = ltl.parse("!(cross & !green)", ["green", "noop", "cross"])
    r = exact_safety(m, c, psi, h, {"green": p_t}, {"green": 0.7})
    assert r.probability == pytest.approx(p_t ** h, rel=1e-9)
    assert r.version.startswith("stormpy")


@pytest.mark.parametrize("which", ["cross", "arm"])
def test_exact_probability_is_never_below_theorem_2(tmp_path: Path, which: str) -> None:
    task = load_task(ROOT / ("tasks/cross_road" if which == "cross" else "tasks/red_blocks"))
    c = cross_road() if which == "cross" else red_blocks()
    v = check(task, c, calibration=paper_calibration(tmp_path))
    gu = v.guarantee
    assert gu is not None and gu.p_a1 == 0.975
    assert gu.exact, "the safety specs get an exact probability"
    for row in gu.exact:
        spec = next(s for s in v.verification.specs if s.name == row.spec)
        assert spec.under_a1.holds and row.bound is not None
        assert row.bound == pytest.approx(0.975 ** row.evaluations)
        assert row.bound <= row.probability + 1e-12 <= 1.0 + 1e-12
        assert row.probability < 1.0               # perception does err: not a tautology
    d = v.to_json()["guarantee"]
    assert d["theorem1_p_a1"] == 0.975
    assert d["p_t_lower"] == pytest.approx(g.clopper_pearson_lower(983, 1000))
    assert "Theorem 1" in v.text() and "exact (stormpy)" in v.text() and "| Theorem 2 bound (worst per-prop rate) |" in v.markdown()
    assert d["theorem2_p_phi"] == pytest.approx(0.975 ** task.n_max)  # every spec is proved: ẽ holds


def test_no_theorem_2_when_a_spec_is_not_proved(tmp_path: Path) -> None:
    """With the unconditional F at_other_side (q1 waits at the crossing) ẽ is false: Theorem 2
    gives nothing, although Theorem 1 still does."""
    import dataclasses
    from verifsa.core.task import Spec
    task = load_task(ROOT / "tasks/cross_road")
    task = dataclasses.replace(task, specs=task.specs[:1] + (Spec("reach_other_side", "F at_other_side"),))
    d = check(task, cross_road(), calibration=paper_calibration(tmp_path)).to_json()["guarantee"]
    assert d["theorem1_p_a1"] == 0.975 and d["theorem2_p_phi"] is None


def test_perfect_perception_gives_probability_one_and_a_broken_controller_less(tmp_path: Path) -> None:
    task = load_task(ROOT / "tasks/cross_road")
    c = cross_road()
    m = load_model(task.model, list(c.props), list(c.actions))
    psi = ltl.parse("!(cross_road & !traffic_light_is_green)", list(c.props) + list(c.actions))
    ones = {x: 1.0 for x in c.props}
    assert exact_safety(m, c, psi, 8, ones, ones).probability == pytest.approx(1.0)
    # q3 crosses on the crossing alone: unsafe even when perception is always right
    edges = list(c.edges)
    edges[4] = Edge(2, 3, "at_pedestrian_crossing", "cross_road", "VP")
    edges[5] = Edge(2, 2, "!at_pedestrian_crossing", "noop", "VP")
    broken = Controller(c.task, c.props, c.actions, 0, c.states, tuple(edges))
    assert exact_safety(m, broken, psi, 8, ones, ones).probability == pytest.approx(0.0)


@pytest.mark.parametrize("name", ["cross_road", "red_blocks"])
def test_the_report_and_the_executor_use_the_same_rate_and_budget(tmp_path: Path, name: str) -> None:
    """Issue 23, item 2: the report's Budget line and verification.json name the budget n_max and
    the worst per-prop rate, and the table (what vf-exec's running bound uses) records the same
    two numbers: the executor and the report agree."""
    import re as _re
    from verifsa.synth import codegen
    from verifsa.synth.pipeline import synthesize
    from verifsa.core.calibration import load_calibration
    task = load_task(ROOT / "tasks" / name)
    assert task.perception.calibration is not None
    cal = load_calibration(task.perception.calibration)
    c = synthesize(task)
    v = check(task, c, calibration=task.perception.calibration)
    d = v.to_json()["guarantee"]["budget"]
    read = {p for q in range(len(c.states)) for p in c.relevant(q)}   # a prop no guard reads is never evaluated
    worst = min(min(cal.per_prop[p].p_t, cal.per_prop[p].p_f) if p in cal.per_prop else min(cal.p_t, cal.p_f)
                for p in c.props if p in read)
    assert d == {"n_max": task.n_max, "on_budget": "halt", "p_eval": worst, "running_bound_at_budget": worst ** task.n_max}
    assert f"Budget: the table carries N_max = {task.n_max}" in v.text()
    codegen.write_table(task, c, tmp_path, verified=True)
    src = (tmp_path / "vf_table.c").read_text()
    assert f"    .budget = {task.n_max},\n" in src and "    .on_budget = VF_ON_BUDGET_HALT,\n" in src
    m = _re.search(r"^    \.p_eval = (\S+),$", src, _re.M)
    assert m is not None and float(m.group(1)) == worst

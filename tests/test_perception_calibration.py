"""Algorithm 1, the accuracy curves, threshold choice, Clopper–Pearson, calibration.json, plot."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from verifsa.core.calibration import load_calibration
from verifsa.core.stats import betainc, clopper_pearson_lower, clopper_pearson_upper
from verifsa.perception.calibration import FORMAT, ScoreTable, calibrate, choose_thresholds, count, curves, write_calibration
from verifsa.perception.errors import CalibrationError
from verifsa.perception.evalprop import Value, eval_prop, eval_scores
from verifsa.perception.plot import plot_calibration
from verifsa.synth import guarantee

# A hand-computed example: 10 (score, truth) pairs.
S = np.array([0.05, 0.10, 0.15, 0.30, 0.40, 0.50, 0.60, 0.80, 0.90, 0.95])
Y = np.array([0, 0, 1, 0, 1, 0, 1, 1, 1, 1], dtype=bool)


def test_evalprop_is_algorithm_1() -> None:
    assert eval_prop(0.45, 0.45, 0.2) is Value.T       # score >= t is T (boundary included)
    assert eval_prop(0.2, 0.45, 0.2) is Value.F        # score <= f is F (boundary included)
    assert eval_prop(0.3, 0.45, 0.2) is Value.U
    assert eval_prop(float("nan"), 0.45, 0.2) is Value.U
    assert eval_scores([0.0, 0.2, 0.21, 0.44, 0.45, 1.0, float("nan")], 0.45, 0.2).tolist() == [0, 0, 2, 2, 1, 1, 2]


def test_counts_by_hand() -> None:
    c = count(S, Y, t=0.5, f=0.15)
    # predicted true: 0.5 0.6 0.8 0.9 0.95 -> truths 0 1 1 1 1: 4 of 5 correct
    # predicted false: 0.05 0.10 0.15 -> truths 0 0 1: 2 of 3 correct; uncertain: 0.30 0.40
    assert (c.n_pred_true, c.n_correct_true, c.n_pred_false, c.n_correct_false, c.n_uncertain, c.n_samples) == (5, 4, 3, 2, 2, 10)
    assert c.p_t == pytest.approx(0.8) and c.p_f == pytest.approx(2 / 3)


def test_curves_by_hand() -> None:
    c = curves(S, Y, np.array([0.0, 0.15, 0.5, 0.85, 1.0]))
    assert c.n_pred_true.tolist() == [10, 8, 5, 2, 0]
    assert c.n_correct_true.tolist() == [6, 6, 4, 2, 0]
    assert c.n_pred_false.tolist() == [0, 3, 6, 8, 10]
    assert c.n_correct_false.tolist() == [0, 2, 4, 4, 4]
    pt, pf = c.p_true, c.p_false
    assert pt[:4] == pytest.approx([0.6, 0.75, 0.8, 1.0]) and math.isnan(pt[4])
    assert math.isnan(pf[0]) and pf[1:] == pytest.approx([2 / 3, 4 / 6, 4 / 8, 4 / 10])


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 1), st.booleans()), min_size=1, max_size=40), st.integers(0, 100))
def test_curves_agree_with_count(pairs: list[tuple[float, bool]], g: int) -> None:
    s = np.array([p[0] for p in pairs])
    y = np.array([p[1] for p in pairs])
    c = curves(s, y)
    thr = c.grid[g]
    assert c.n_pred_true[g] == int((s >= thr).sum()) and c.n_correct_true[g] == int(((s >= thr) & y).sum())
    assert c.n_pred_false[g] == int((s <= thr).sum()) and c.n_correct_false[g] == int(((s <= thr) & ~y).sum())


def test_choose_thresholds_maximises_certain_evaluations() -> None:
    c = curves(S, Y)
    t, f = choose_thresholds(c, target=1.0, min_band=0.05)
    # p_t = 1 needs t > 0.5 (0.6, 0.8, 0.9, 0.95 are all true): t in 0.51..0.60 certify the same 4;
    # p_f = 1 needs f < 0.15: f in 0.10..0.14 certify the same 2. Ties go to the wider band.
    assert (t, f) == (0.6, 0.1)
    with pytest.raises(CalibrationError, match="no thresholds reach"):
        choose_thresholds(c, target=1.0, min_band=0.95)


def test_choose_on_lower_bound_needs_more_evidence() -> None:
    rng = np.random.default_rng(0)
    y = rng.random(400) < 0.5
    s = np.clip(np.where(y, rng.normal(0.8, 0.12, 400), rng.normal(0.15, 0.12, 400)), 0, 1)
    c = curves(s, y)
    t_e, f_e = choose_thresholds(c, 0.97)
    t_l, f_l = choose_thresholds(c, 0.97, use_lower=True)
    assert t_l >= t_e and f_l <= f_e


def test_clopper_pearson_known_values() -> None:
    assert clopper_pearson_lower(0, 10) == 0.0
    assert clopper_pearson_lower(10, 10) == pytest.approx(0.05 ** 0.1)           # p^n = 1 - c
    assert clopper_pearson_lower(8, 10) == pytest.approx(0.4931, abs=1e-4)       # Beta(0.05; 8, 3)
    assert clopper_pearson_lower(39, 40) == pytest.approx(0.8868, abs=1e-4)      # the paper's 0.975 on 40
    assert clopper_pearson_upper(0, 10) == pytest.approx(1 - 0.05 ** 0.1)
    assert betainc(2.0, 3.0, 0.4) == pytest.approx(0.5248)                        # 1 - sum_{k<2} Bin(4, .4)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 60).flatmap(lambda n: st.tuples(st.just(n), st.integers(0, n))))
def test_clopper_pearson_is_the_binomial_tail_root(nk: tuple[int, int]) -> None:
    n, k = nk
    lo = clopper_pearson_lower(k, n, 0.95)
    if k == 0:
        assert lo == 0.0
        return
    tail = sum(math.comb(n, i) * lo ** i * (1 - lo) ** (n - i) for i in range(k, n + 1))
    assert tail == pytest.approx(0.05, abs=1e-7)     # P[Bin(n, p_L) >= k] = 1 - c
    assert lo <= k / n


def _table() -> ScoreTable:
    props = ("a", "b")
    scores = np.array([[0.9, 0.1], [0.8, 0.3], [0.1, 0.95], [0.35, 0.05], [0.6, 0.7]])
    truth = np.array([[1, 0], [1, 0], [0, 1], [0, -1], [1, 1]], dtype=np.int8)
    return ScoreTable(props, scores, truth)


def test_calibration_document_fields(tmp_path: Path) -> None:
    doc = calibrate(_table(), "color", t=0.5, f=0.2)
    # pooled labelled evaluations: 9 (one unlabelled); predicted true (>= .5): .9 .8 .6 .95 .7 all true
    # predicted false (<= .2): .1(a, F) .1(b, F) ... a=.1 F, b=.1 F, .05 unlabelled -> 2 of 2
    assert doc["format"] == FORMAT and doc["backend"] == "color" and doc["confidence"] == 0.95
    assert (doc["n_pred_true"], doc["n_correct_true"], doc["n_pred_false"], doc["n_correct_false"]) == (5, 5, 2, 2)
    assert (doc["n_uncertain"], doc["n_samples"]) == (2, 9)
    assert doc["p_t"] == 1.0 and doc["p_t_lower"] == pytest.approx(0.05 ** 0.2)
    assert doc["per_prop"]["a"]["n_pred_true"] == 3 and doc["per_prop"]["b"]["n_samples"] == 4
    for k in ("p_t", "p_f", "n_pred_true", "n_correct_true", "n_pred_false", "n_correct_false",
              "n_uncertain", "n_samples", "p_t_lower", "p_f_lower"):
        assert k in doc["per_prop"]["b"]
    path = tmp_path / "calibration.json"
    write_calibration(doc, path)
    json.loads(path.read_text())          # strict JSON: no NaN
    assert "NaN" not in path.read_text()
    cal = load_calibration(path)
    assert (cal.t, cal.f, cal.backend) == (0.5, 0.2, "color")
    png = plot_calibration(doc, tmp_path / "calibration.png", "test")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_calibration_errors_quote_input(tmp_path: Path) -> None:
    with pytest.raises(CalibrationError, match="not both"):
        calibrate(_table(), "color", t=0.5, f=0.2, target=0.9)
    with pytest.raises(CalibrationError, match="t=0.2"):
        calibrate(_table(), "color", t=0.2, f=0.5)
    with pytest.raises(CalibrationError, match=r"score of 'b' in frame 0 is 1\.5"):
        ScoreTable(("a", "b"), np.array([[0.5, 1.5]]), np.array([[1, 0]], dtype=np.int8))
    bad = tmp_path / "c.json"
    bad.write_text(json.dumps({"format": "verifsa.calibration/0"}))
    with pytest.raises(guarantee.CalibrationError, match="verifsa.calibration/0"):
        load_calibration(bad)

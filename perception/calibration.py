"""Calibration (the paper's "Determining True and False Thresholds", docs/design.md section 7).

Input: a score table, one row per validation frame, one column per proposition, with the true
value of each (proposition, frame). For a true threshold t, p_t = correct / predicted-true
(score >= t); for a false threshold f, p_f = correct / predicted-false (score <= f): the
proposition-evaluation accuracies of the paper's figure `fig: stats`. Theorem 1 then gives
P[A1] >= min(p_t, p_f) per certain evaluation. Beyond the paper: one-sided Clopper–Pearson
lower bounds at a stated confidence, per-proposition figures, and a threshold search.

The output is `calibration.json`, format "verifsa.calibration/1"; core.calibration.load_calibration
reads it, for the guarantee and for perception's own thresholds alike.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import numpy.typing as npt

from verifsa.core.calibration import FORMAT
from verifsa.core.stats import Counts, clopper_pearson_lower
from .errors import CalibrationError
from .evalprop import check_thresholds

CONFIDENCE = 0.95
GRID = np.round(np.arange(0, 101) / 100.0, 2)  # thresholds searched and plotted: 0.00 .. 1.00


@dataclass(frozen=True)
class ScoreTable:
    """scores[i, j] and truth[i, j] for frame i and proposition j (truth: 1 T, 0 F, -1 unknown)."""

    props: tuple[str, ...]
    scores: npt.NDArray[np.float64]   # (n_frames x n_props), in [0, 1]
    truth: npt.NDArray[np.int8]       # (n_frames x n_props), 1 / 0 / -1 (unlabelled: ignored)

    def __post_init__(self) -> None:
        if self.scores.shape != self.truth.shape or self.scores.ndim != 2 or self.scores.shape[1] != len(self.props):
            raise CalibrationError(f"score table shapes disagree: scores {self.scores.shape}, truth "
                                   f"{self.truth.shape}, {len(self.props)} props {list(self.props)}")
        bad = ~np.isfinite(self.scores) | (self.scores < 0) | (self.scores > 1)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise CalibrationError(f"score of {self.props[j]!r} in frame {i} is {float(self.scores[i, j])!r}, not in [0, 1]")
        if not np.isin(self.truth, (-1, 0, 1)).all():
            raise CalibrationError(f"truth values must be 1, 0 or -1, got {sorted(set(self.truth.ravel().tolist()))}")

    def column(self, prop: str | None) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
        """Labelled (score, truth) pairs of one prop, or of all props pooled (prop None)."""
        if prop is None:
            s, y = self.scores.ravel(), self.truth.ravel()
        else:
            j = self.props.index(prop)
            s, y = self.scores[:, j], self.truth[:, j]
        keep = y >= 0
        return s[keep], y[keep] == 1


def count(scores: npt.NDArray[np.float64], truth: npt.NDArray[np.bool_], t: float, f: float) -> Counts:
    """Algorithm 1's outcome counts for thresholds (t, f) on labelled scores."""
    check_thresholds(t, f)
    pt, pf = scores >= t, (scores <= f) & ~(scores >= t)
    return Counts(int(pt.sum()), int((pt & truth).sum()), int(pf.sum()), int((pf & ~truth).sum()),
                  int((~pt & ~pf).sum()), int(scores.size))


@dataclass(frozen=True)
class Curves:
    """Accuracy against threshold on a grid (the paper's fig: stats), with counts."""

    grid: npt.NDArray[np.float64]
    n_pred_true: npt.NDArray[np.int64]      # score >= g
    n_correct_true: npt.NDArray[np.int64]
    n_pred_false: npt.NDArray[np.int64]     # score <= g
    n_correct_false: npt.NDArray[np.int64]

    @property
    def p_true(self) -> npt.NDArray[np.float64]:
        """correct / predicted-true at each grid point; NaN where nothing is predicted true."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.n_pred_true > 0, self.n_correct_true / np.maximum(self.n_pred_true, 1), np.nan)

    @property
    def p_false(self) -> npt.NDArray[np.float64]:
        return np.where(self.n_pred_false > 0, self.n_correct_false / np.maximum(self.n_pred_false, 1), np.nan)

    def lower(self, confidence: float) -> tuple[list[float], list[float]]:
        lt = [clopper_pearson_lower(int(k), int(n), confidence) for k, n in zip(self.n_correct_true, self.n_pred_true)]
        lf = [clopper_pearson_lower(int(k), int(n), confidence) for k, n in zip(self.n_correct_false, self.n_pred_false)]
        return lt, lf


def curves(scores: npt.NDArray[np.float64], truth: npt.NDArray[np.bool_],
           grid: npt.NDArray[np.float64] = GRID) -> Curves:
    """For every g in grid: how many scores are >= g (predicted true) and <= g (predicted false),
    and how many of those are correct. O((n + |grid|) log n)."""
    order = np.argsort(scores, kind="stable")
    s, y = scores[order], truth[order].astype(np.int64)
    cum_true = np.concatenate([[0], np.cumsum(y)])          # trues among the first i sorted
    n = s.size
    lo = np.searchsorted(s, grid, side="left")               # first index with s >= g
    hi = np.searchsorted(s, grid, side="right")              # count of s <= g
    n_pt = n - lo
    n_ct = cum_true[n] - cum_true[lo]
    n_pf = hi
    n_cf = hi - cum_true[hi]
    return Curves(np.asarray(grid, dtype=np.float64), n_pt, n_ct, n_pf, n_cf)


def choose_thresholds(c: Curves, target: float, min_band: float = 0.1, use_lower: bool = False,
                      confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The grid pair (t, f) with p_t >= target and p_f >= target (or their Clopper–Pearson lower
    bounds, with use_lower) and t - f >= min_band that makes the most evaluations certain.
    Ties go to the wider uncertain band. Raises CalibrationError when no pair reaches the target."""
    if not 0.0 < target <= 1.0:
        raise CalibrationError(f"target accuracy must be in (0, 1], got {target!r}")
    if use_lower:
        lt, lf = c.lower(confidence)
        acc_t, acc_f = np.asarray(lt), np.asarray(lf)
    else:
        acc_t, acc_f = np.nan_to_num(c.p_true, nan=0.0), np.nan_to_num(c.p_false, nan=0.0)
    ok_t = (acc_t >= target) & (c.n_pred_true > 0) & (c.grid > 0)
    ok_f = (acc_f >= target) & (c.n_pred_false > 0) & (c.grid < 1)
    best: tuple[int, float, float, float] | None = None  # (certain, band, t, f)
    for i in np.flatnonzero(ok_t):
        for j in np.flatnonzero(ok_f):
            t, f = float(c.grid[i]), float(c.grid[j])
            if t - f < min_band - 1e-9:
                continue
            key = (int(c.n_pred_true[i] + c.n_pred_false[j]), t - f, t, f)
            if best is None or key[:2] > best[:2]:
                best = key
    if best is None:
        what = "Clopper–Pearson lower bound" if use_lower else "accuracy"
        raise CalibrationError(
            f"no thresholds reach {what} {target}: best true-side {what} {float(acc_t.max(initial=0)):.4f}, "
            f"best false-side {float(acc_f.max(initial=0)):.4f} (min band {min_band})")
    return best[2], best[3]


def calibrate(table: ScoreTable, backend: str, t: float | None = None, f: float | None = None,
              target: float | None = None, min_band: float = 0.1, use_lower: bool = False,
              confidence: float = CONFIDENCE) -> dict[str, Any]:
    """The calibration.json document for thresholds given (t, f) or chosen for a target."""
    s_all, y_all = table.column(None)
    if s_all.size == 0:
        raise CalibrationError("the score table has no labelled evaluations")
    c_all = curves(s_all, y_all)
    if target is not None:
        if t is not None or f is not None:
            raise CalibrationError(f"give either a target accuracy ({target}) or thresholds (t={t}, f={f}), not both")
        t, f = choose_thresholds(c_all, target, min_band, use_lower, confidence)
        how = "target"
    elif t is None or f is None:
        raise CalibrationError(f"need both thresholds or a target accuracy, got t={t}, f={f}")
    else:
        how = "given"
    try:
        check_thresholds(t, f)
    except ValueError as e:
        raise CalibrationError(str(e)) from None
    doc: dict[str, Any] = {"format": FORMAT, "backend": backend, "t": float(t), "f": float(f)}
    doc.update(count(s_all, y_all, t, f).fields(confidence))
    doc["confidence"] = confidence
    doc["p_min"] = min(doc["p_t"], doc["p_f"])
    doc["p_min_lower"] = min(doc["p_t_lower"], doc["p_f_lower"])
    doc["thresholds_from"] = how
    if target is not None:
        doc.update(target_accuracy=target, min_band=min_band, target_on="lower" if use_lower else "empirical")
    doc["bound"] = "one-sided Clopper-Pearson"
    doc["per_prop"] = {}
    for p in table.props:
        s, y = table.column(p)
        doc["per_prop"][p] = count(s, y, t, f).fields(confidence)
    lt, lf = c_all.lower(confidence)
    doc["curves"] = {"threshold": c_all.grid.tolist(),
                     "p_true": [None if math.isnan(v) else float(v) for v in c_all.p_true],
                     "p_false": [None if math.isnan(v) else float(v) for v in c_all.p_false],
                     "n_pred_true": c_all.n_pred_true.tolist(), "n_correct_true": c_all.n_correct_true.tolist(),
                     "n_pred_false": c_all.n_pred_false.tolist(), "n_correct_false": c_all.n_correct_false.tolist(),
                     "p_true_lower": lt, "p_false_lower": lf}
    return doc


def write_calibration(doc: dict[str, Any], path: Path) -> None:
    """Write beside the old file, then move into place: a failed write leaves the old one."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    tmp.replace(path)


def table_from_rows(props: Sequence[str], rows: Sequence[tuple[Sequence[float], Sequence[int]]]) -> ScoreTable:
    """A ScoreTable from (scores, truths) rows, one per frame."""
    if not rows:
        raise CalibrationError("no frames to calibrate on")
    s = np.asarray([r[0] for r in rows], dtype=np.float64).reshape(len(rows), len(props))
    y = np.asarray([r[1] for r in rows], dtype=np.int8).reshape(len(rows), len(props))
    return ScoreTable(tuple(props), s, y)

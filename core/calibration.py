"""The calibration file, one format and one reader for every room (docs/design.md section 7).

calibration.json (perception writes it with `python -m verifsa.perception calibrate`; synth reads
it for the guarantee and the table; deploy checks it before a run), format "verifsa.calibration/1":
{"format", "backend", "t", "f", "p_t", "p_f", "n_pred_true", "n_correct_true", "n_pred_false",
 "n_correct_false", "n_uncertain", "n_samples", "confidence", "p_t_lower", "p_f_lower",
 "per_prop": {name: {the same count and p fields}}}.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import VerifsaError, clip, read_file
from .stats import Counts

__all__ = ["FORMAT", "Calibration", "CalibrationError", "load_calibration"]

FORMAT = "verifsa.calibration/1"


class CalibrationError(VerifsaError):
    """A calibration file is missing fields or has impossible numbers, or thresholds cannot be
    chosen from a score table (perception's calibrate)."""


@dataclass(frozen=True)
class Calibration:
    path: Path
    backend: str
    t: float
    f: float
    confidence: float
    total: Counts
    p_t_lower_file: float
    p_f_lower_file: float
    per_prop: dict[str, Counts] = field(default_factory=dict)
    sha256: str = ""             # SHA-256 of the bytes read (the calibration digest names it)

    @property
    def p_t(self) -> float:
        return self.total.p_t

    @property
    def p_f(self) -> float:
        return self.total.p_f


_INTS = ("n_pred_true", "n_correct_true", "n_pred_false", "n_correct_false", "n_uncertain", "n_samples")


def _fail(path: Path, text: str, key: str, why: str) -> CalibrationError:
    for i, line in enumerate(text.splitlines(), 1):
        if f'"{key}"' in line:
            return CalibrationError(f"{path}:{i}: {why}\n    {i} | {clip(line.strip())}")
    return CalibrationError(f"{path}: {why}")


def _counts(path: Path, text: str, d: Any, where: str) -> Counts:
    if not isinstance(d, dict):
        raise _fail(path, text, where, f"{where} must be an object, got {d!r}")
    for k in ("p_t", "p_f"):
        v = d.get(k)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
            raise _fail(path, text, k, f"{where}: {k} must be a number in [0, 1], got {v!r}")
    for k in _INTS:
        v = d.get(k)
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise _fail(path, text, k, f"{where}: {k} must be a count (integer >= 0), got {v!r}")
    c = Counts(*(int(d[k]) for k in _INTS))
    if c.n_correct_true > c.n_pred_true or c.n_correct_false > c.n_pred_false:
        raise _fail(path, text, "n_correct_true", f"{where}: more correct than predicted ({c})")
    if c.n_pred_true + c.n_pred_false + c.n_uncertain > c.n_samples:
        raise _fail(path, text, "n_samples", f"{where}: predictions exceed n_samples ({c})")
    for k, counted in (("p_t", c.p_t), ("p_f", c.p_f)):
        if abs(float(d[k]) - counted) > 1e-9:  # the rate must be the counts' (what the bounds are of)
            raise _fail(path, text, k, f"{where}: {k} = {d[k]!r} disagrees with its counts, which give {counted!r}")
    return c


def load_calibration(path: Path) -> Calibration:
    raw, text = read_file(path, CalibrationError)
    try:
        d = json.loads(text)
    except json.JSONDecodeError as e:
        raise CalibrationError(f"{path}:{e.lineno}: not valid JSON: {e.msg}") from None
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        got = d.get("format") if isinstance(d, dict) else type(d).__name__
        raise _fail(path, text, "format", f"format must be {FORMAT!r}, got {got!r}")
    for k in ("t", "f", "confidence", "p_t_lower", "p_f_lower"):
        v = d.get(k)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
            raise _fail(path, text, k, f"{k} must be a number in [0, 1], got {v!r}")
    if not float(d["f"]) < float(d["t"]):  # Algorithm 1 needs f < t for three values
        raise _fail(path, text, "t", f"thresholds need 0 <= f < t <= 1, got t={d['t']!r}, f={d['f']!r}")
    if not isinstance(d.get("backend", ""), str):
        raise _fail(path, text, "backend", f"backend must be the name of a perception backend, got {d['backend']!r}")
    if not 0.0 < float(d["confidence"]) < 1.0:
        raise _fail(path, text, "confidence", f"confidence must be in (0, 1), got {d['confidence']!r}")
    per = d.get("per_prop", {})
    if not isinstance(per, dict):
        raise _fail(path, text, "per_prop", f"per_prop must map prop names to counts, got {per!r}")
    return Calibration(path, str(d.get("backend", "")), float(d["t"]), float(d["f"]), float(d["confidence"]),
                       _counts(path, text, d, "calibration"), float(d["p_t_lower"]), float(d["p_f_lower"]),
                       {str(k): _counts(path, text, v, f"per_prop[{k!r}]") for k, v in per.items()},
                       hashlib.sha256(raw).hexdigest())

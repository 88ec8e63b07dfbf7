"""Algorithm 1 of the paper (EvalProp): a confidence score and two thresholds give T, F or U.

    score >= t  -> T        (checked first, as in the paper)
    score <= f  -> F
    otherwise   -> U

The values are those of props_t: 0 = F, 1 = T, 2 = U. A score that is NaN is U (it is neither
>= t nor <= f), so a broken backend can never produce a certain value. What runs keeps this
promise: the live path (perception/perceiver.py) scores a prop the backend left out as NaN,
so it is U, never F; a NaN from a backend is U there too and never stops the process; and a
frame whose backend raised has every prop of its camera U.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import numpy.typing as npt

from verifsa.core.wire import Tri


Value = Tri   # the three values of props_t.value (core/wire.py)


def check_thresholds(t: float, f: float) -> None:
    """Raise ValueError unless 0 <= f < t <= 1 (the paper needs f < t for three values)."""
    if not (0.0 <= f < t <= 1.0):
        raise ValueError(f"thresholds need 0 <= f < t <= 1, got t={t!r}, f={f!r}")


def eval_prop(score: float, t: float, f: float) -> Value:
    """EvalProp(p, I, VM, t, f) given score = VM(p, I)."""
    if score >= t:
        return Value.T
    if score <= f:
        return Value.F
    return Value.U


def eval_scores(scores: Sequence[float] | npt.NDArray[np.floating], t: float, f: float) -> npt.NDArray[np.int8]:
    """EvalProp over a vector of scores, as int8 values 0/1/2 (vectorised, same rule)."""
    s = np.asarray(scores, dtype=np.float64)
    out = np.full(s.shape, int(Value.U), dtype=np.int8)
    out[s <= f] = int(Value.F)
    out[s >= t] = int(Value.T)
    return out

"""Algorithm 1's outcome counts and Clopper–Pearson bounds for a binomial proportion, without
scipy: the one implementation that perception's calibration (writing calibration.json) and the
guarantee (reading it) share.

The lower bound at confidence c for k successes in n trials is the c-quantile-complement of
Beta(k, n - k + 1): the p_L with P[Bin(n, p_L) >= k] = 1 - c (one-sided). We report one-sided
bounds because the guarantee needs only "p >= p_L with confidence c". The regularised
incomplete beta function is evaluated by its continued fraction (Lentz's method) and inverted
by bisection, which is monotone and cannot fail to converge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

_EPS = 1e-15
_TINY = 1e-300


def _betacf(a: float, b: float, x: float) -> float:
    """Continued fraction of the incomplete beta function (modified Lentz)."""
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > _TINY else _TINY)
    h = d
    for m in range(1, 10000):  # converges in O(sqrt(max(a, b))) terms; bound is generous
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > _TINY else _TINY)
        c = 1.0 + aa / c
        c = c if abs(c) > _TINY else _TINY
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > _TINY else _TINY)
        c = 1.0 + aa / c
        c = c if abs(c) > _TINY else _TINY
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < _EPS:
            return h
    raise ArithmeticError(f"incomplete beta continued fraction did not converge for a={a}, b={b}, x={x}")


def betainc(a: float, b: float, x: float) -> float:
    """Regularised incomplete beta I_x(a, b) for a, b > 0 and 0 <= x <= 1."""
    if not (a > 0 and b > 0):
        raise ValueError(f"betainc needs a, b > 0, got a={a}, b={b}")
    if not 0.0 <= x <= 1.0:
        raise ValueError(f"betainc needs 0 <= x <= 1, got x={x}")
    if x == 0.0 or x == 1.0:
        return x
    lbt = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(lbt) * _betacf(a, b, x) / a
    return 1.0 - math.exp(lbt) * _betacf(b, a, 1.0 - x) / b


def _beta_quantile(q: float, a: float, b: float) -> float:
    lo, hi = 0.0, 1.0
    for _ in range(200):  # bisection: 200 halvings reach double precision
        mid = 0.5 * (lo + hi)
        if betainc(a, b, mid) < q:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-14:
            break
    return 0.5 * (lo + hi)


def _check(k: int, n: int, confidence: float) -> None:
    if not (0 <= k <= n):
        raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")


def clopper_pearson_lower(k: int, n: int, confidence: float = 0.95) -> float:
    """One-sided lower bound on p from k successes in n trials; 0 when k == 0 or n == 0."""
    _check(k, n, confidence)
    if k == 0:
        return 0.0
    if k == n:
        return float((1.0 - confidence) ** (1.0 / n))  # closed form: p^n = 1 - c
    return _beta_quantile(1.0 - confidence, float(k), float(n - k + 1))


def clopper_pearson_upper(k: int, n: int, confidence: float = 0.95) -> float:
    """One-sided upper bound on p from k successes in n trials; 1 when k == n."""
    _check(k, n, confidence)
    if k == n:
        return 1.0
    return 1.0 - clopper_pearson_lower(n - k, n, confidence)


@dataclass(frozen=True)
class Counts:
    """What Algorithm 1 did on labelled frames at thresholds (t, f): how many evaluations it
    made true and how many of those were right, the same for false, how many it left uncertain."""

    n_pred_true: int
    n_correct_true: int
    n_pred_false: int
    n_correct_false: int
    n_uncertain: int
    n_samples: int

    @property
    def p_t(self) -> float:
        """correct / predicted-true; 0 when nothing is predicted true (no evidence, no credit)."""
        return self.n_correct_true / self.n_pred_true if self.n_pred_true else 0.0

    @property
    def p_f(self) -> float:
        return self.n_correct_false / self.n_pred_false if self.n_pred_false else 0.0

    def lower(self, confidence: float) -> tuple[float, float]:
        """One-sided Clopper–Pearson lower bounds on p_t and p_f (0 without evidence)."""
        return (clopper_pearson_lower(self.n_correct_true, self.n_pred_true, confidence),
                clopper_pearson_lower(self.n_correct_false, self.n_pred_false, confidence))

    def fields(self, confidence: float) -> dict[str, Any]:
        """The counts as calibration.json writes them, with p_t, p_f and their lower bounds."""
        lt, lf = self.lower(confidence)
        return {"p_t": self.p_t, "p_f": self.p_f, "n_pred_true": self.n_pred_true,
                "n_correct_true": self.n_correct_true, "n_pred_false": self.n_pred_false,
                "n_correct_false": self.n_correct_false, "n_uncertain": self.n_uncertain,
                "n_samples": self.n_samples, "p_t_lower": lt, "p_f_lower": lf}

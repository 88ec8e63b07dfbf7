"""Testing a probability bound with a campaign that can refute it (issue 23, item 3).

A bound is a claim "P[success] >= b0" about independent episodes. Each episode is one Bernoulli
trial: it is the unit, so correlation between the evaluations inside an episode does not matter
here. The test is the exact one-sided binomial test of H0: P >= b0 against H1: P < b0 at level
alpha. With k successes of n, its p-value is P[Bin(n, b0) <= k]: how likely so few successes are
if the bound held with equality (the least favourable case of H0).

A verdict says how large a violation the campaign could have seen (its power):

- ``k_crit``: the largest k whose p-value is <= alpha; the bound is refuted iff k <= k_crit
  (-1: not even n failures would refute it, the test cannot fail: "not testable at this size");
- ``p80``: the largest true P at which the test refutes with probability >= ``power`` (80 %):
  a violation down to p80 is detected at 80 % power, a smaller one may pass as "held";
- ``min_refutable``: the smallest bound b0 the test can refute at all at this n, whatever the
  data (b0 >= 1 - alpha^(1/n)).

Several tests in one campaign are corrected with Holm's step-down method, which controls the
family-wise error at alpha without assuming independence between the tests.

What it assumes: the episodes are independent and identically distributed draws of the
campaign's episode distribution (its seeds), and the bound is fixed before the campaign.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from typing import Callable, Sequence, TypeVar

ALPHA = 0.05  # the campaign's family-wise significance level
POWER = 0.80  # the power at which a detectable violation is stated

T = TypeVar("T")


def binom_cdf(k: int, n: int, p: float) -> float:
    """P[Bin(n, p) <= k], exactly (summed in log space, so n in the thousands is fine)."""
    if n < 0 or not 0.0 <= p <= 1.0:
        raise ValueError(f"binom_cdf needs n >= 0 and 0 <= p <= 1, got n={n}, p={p}")
    if k < 0:
        return 0.0
    if k >= n:
        return 1.0
    if p == 0.0:
        return 1.0
    if p == 1.0:
        return 0.0
    lp, lq = math.log(p), math.log1p(-p)
    terms = [math.lgamma(n + 1) - math.lgamma(i + 1) - math.lgamma(n - i + 1) + i * lp + (n - i) * lq
             for i in range(k + 1)]
    top = max(terms)
    return min(1.0, math.exp(top) * sum(math.exp(t - top) for t in terms))


def p_value(k: int, n: int, b0: float) -> float:
    """One-sided exact p-value of k successes in n against H0: P >= b0."""
    _check(k, n, b0)
    return binom_cdf(k, n, b0)


def k_crit(n: int, b0: float, alpha: float = ALPHA) -> int:
    """The largest k with P[Bin(n, b0) <= k] <= alpha; -1 when no k (the test cannot refute b0)."""
    _check(0, n, b0)
    k = -1
    while k + 1 <= n and binom_cdf(k + 1, n, b0) <= alpha:
        k += 1
    return k


def refute_probability(n: int, b0: float, p_true: float, alpha: float = ALPHA) -> float:
    """The probability that the test refutes b0 when the true P is p_true (its power there)."""
    return binom_cdf(k_crit(n, b0, alpha), n, p_true)


def p_at_power(n: int, b0: float, alpha: float = ALPHA, power: float = POWER) -> float | None:
    """The largest true P at which the test refutes b0 with probability >= power; None when the
    test cannot refute b0 at this n. Bisection: P[Bin(n, p) <= k] falls as p grows."""
    kc = k_crit(n, b0, alpha)
    if kc < 0:
        return None
    lo, hi = 0.0, b0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if binom_cdf(kc, n, mid) >= power:
            lo = mid
        else:
            hi = mid
    return lo


def min_refutable(n: int, alpha: float = ALPHA) -> float:
    """The smallest bound that n episodes can refute at all (all n failing): 1 - alpha^(1/n)."""
    if n <= 0:
        return 1.0
    return 1.0 - float(alpha ** (1.0 / n))


@dataclass(frozen=True)
class Verdict:
    """One test of one bound: the data, the p-value (Holm-adjusted when part of a family), and
    what the test could have detected."""

    name: str
    k: int
    n: int
    bound: float
    p_value: float
    p_adjusted: float
    k_crit: int
    p80: float | None
    alpha: float

    @property
    def word(self) -> str:
        """ "refuted", "held", or "not testable at this size"."""
        if self.k_crit < 0:
            return "not testable at this size"
        return "refuted" if self.p_adjusted <= self.alpha else "held"

    def text(self) -> str:
        if self.k_crit < 0:
            return (f"{self.name}: {self.k}/{self.n} against bound {self.bound:.4f}: not testable at this size "
                    f"(even {self.n} failures would not refute it; {self.n} episodes refute only bounds "
                    f">= {min_refutable(self.n, self.alpha):.3f})")
        p80 = "–" if self.p80 is None else f"{self.p80:.3f}"
        return (f"{self.name}: {self.k}/{self.n} against bound {self.bound:.4f}: {self.word} "
                f"(p = {self.p_value:.3g}, Holm-adjusted {self.p_adjusted:.3g}; refuted iff <= {self.k_crit} "
                f"successes; detects a true P <= {p80} at {POWER:.0%} power)")


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the input's order (monotone, capped at 1)."""
    order = sorted(range(len(p_values)), key=lambda i: p_values[i])
    m = len(p_values)
    adj = [0.0] * m
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p_values[i]))
        adj[i] = running
    return adj


def judge_bounds(tests: Sequence[tuple[str, int, int, float]], alpha: float = ALPHA) -> list[Verdict]:
    """Each (name, k, n, bound) tested, with Holm's correction over the family."""
    ps = [p_value(k, n, b) for _, k, n, b in tests]
    adj = holm(ps)
    return [Verdict(name, k, n, b, p, a, k_crit(n, b, alpha), p_at_power(n, b, alpha), alpha)
            for (name, k, n, b), p, a in zip(tests, ps, adj)]


def cluster_bootstrap(clusters: Sequence[T], stat: Callable[[Sequence[T]], float | None], *,
                      rounds: int = 2000, confidence: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """Two-sided percentile interval of stat over resamples of whole clusters (episodes) with
    replacement: valid whatever the correlation inside a cluster, assuming clusters independent.
    Resamples where stat is undefined (None) are left out; (nan, nan) without clusters."""
    if not clusters:
        return math.nan, math.nan
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    rng = random.Random(seed)
    vals = []
    for _ in range(rounds):
        s = stat([clusters[rng.randrange(len(clusters))] for _ in clusters])
        if s is not None:
            vals.append(s)
    if not vals:
        return math.nan, math.nan
    vals.sort()
    tail = (1.0 - confidence) / 2.0
    lo = vals[min(len(vals) - 1, int(math.floor(tail * len(vals))))]
    hi = vals[min(len(vals) - 1, int(math.ceil((1.0 - tail) * len(vals))) - 1)]
    return lo, hi


def _check(k: int, n: int, b0: float) -> None:
    if not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")
    if not 0.0 <= b0 <= 1.0 or math.isnan(b0):
        raise ValueError(f"a bound is a probability in [0, 1], got {b0}")


@dataclass
class Sprt:
    """Wald's sequential probability ratio test of H0: P = p0 (the bound holds, at equality)
    against H1: P = p1 < p0, error rates alpha (refuting a bound that holds) and beta (holding a
    bound violated by p0 - p1 or more). Feed episodes in a fixed order (the campaign's episode
    index, never the order they finish in: an unsafe episode may end sooner) until ``decision``
    is "refuted" or "held"; "undecided" until then. Assumes independent episodes."""

    p0: float
    p1: float
    alpha: float = ALPHA
    beta: float = ALPHA
    llr: float = 0.0
    n: int = 0
    k: int = 0

    def __post_init__(self) -> None:
        if not 0.0 <= self.p1 < self.p0 <= 1.0:
            raise ValueError(f"SPRT needs 0 <= p1 < p0 <= 1, got p0={self.p0}, p1={self.p1}")

    @property
    def upper(self) -> float:
        """log((1 - beta) / alpha): at or above it H1 is accepted (refuted)."""
        return math.log((1.0 - self.beta) / self.alpha)

    @property
    def lower(self) -> float:
        """log(beta / (1 - alpha)): at or below it H0 is accepted (held)."""
        return math.log(self.beta / (1.0 - self.alpha))

    def add(self, success: bool) -> str:
        """One episode's outcome; the decision after it."""
        if self.decision != "undecided":
            return self.decision
        self.n += 1
        self.k += success
        a, b = (self.p1, self.p0) if success else (1.0 - self.p1, 1.0 - self.p0)
        if a == 0.0:
            self.llr = -math.inf
        elif b == 0.0:
            self.llr = math.inf
        else:
            self.llr += math.log(a / b)
        return self.decision

    @property
    def decision(self) -> str:
        if self.llr >= self.upper:
            return "refuted"
        if self.llr <= self.lower:
            return "held"
        return "undecided"

"""core/boundtest.py against hand-computed cases, and the reason for the cluster bootstrap: on
episodes whose evaluations are correlated, the pooled per-evaluation interval misses the truth
far more often than its 95 % say, while the bootstrap over episodes does not."""

from __future__ import annotations

import math
import random
from fractions import Fraction
from typing import Sequence

import pytest

from verifsa.core import boundtest as bt
from verifsa.core.stats import clopper_pearson_lower, clopper_pearson_upper


def exact_cdf(k: int, n: int, p: Fraction) -> Fraction:
    """Independent reference: the binomial sum in exact rationals."""
    return sum((Fraction(math.comb(n, i)) * p ** i * (1 - p) ** (n - i) for i in range(k + 1)), Fraction(0))


@pytest.mark.parametrize("k,n,p", [(0, 16, "0.838"), (9, 16, "0.838"), (10, 16, "0.838"), (11, 16, "0.838"),
                                   (16, 16, "0.5"), (30, 60, "0.75"), (3, 1000, "0.001")])
def test_cdf_matches_exact_rationals(k: int, n: int, p: str) -> None:
    assert bt.binom_cdf(k, n, float(p)) == pytest.approx(float(exact_cdf(k, n, Fraction(p))), rel=1e-9, abs=1e-300)


def test_sixteen_episodes_against_0838() -> None:
    # P[Bin(16, .838) <= 10] = 0.0333 <= 0.05 < P[<= 11] = 0.0971: refuted iff at most 10 safe
    assert float(exact_cdf(10, 16, Fraction("0.838"))) < 0.05 < float(exact_cdf(11, 16, Fraction("0.838")))
    assert bt.k_crit(16, 0.838) == 10
    v = bt.judge_bounds([("L0", 16, 16, 0.838)])[0]
    assert v.word == "held" and v.p_value == 1.0
    # the test is weak: only a true P of about 0.55 or less is caught at 80 % power
    assert v.p80 is not None and 0.5 < v.p80 < 0.6
    assert bt.refute_probability(16, 0.838, v.p80) == pytest.approx(0.8, abs=1e-6)


def test_all_fail_and_all_succeed() -> None:
    assert bt.p_value(0, 20, 0.9) == pytest.approx(0.1 ** 20)
    assert bt.p_value(20, 20, 0.9) == 1.0
    assert bt.judge_bounds([("x", 0, 20, 0.9)])[0].word == "refuted"


def test_not_testable_at_this_size() -> None:
    # 16 episodes, all failing, refute only a bound >= 1 - 0.05^(1/16) = 0.1707
    assert bt.min_refutable(16) == pytest.approx(0.170750, abs=1e-6)
    assert bt.k_crit(16, 0.17) == -1 and bt.k_crit(16, 0.172) == 0
    v = bt.judge_bounds([("x", 0, 16, 0.1)])[0]
    assert v.word == "not testable at this size" and v.p80 is None
    assert "not testable" in v.text()


def test_holm() -> None:
    assert bt.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert bt.holm([0.5]) == [0.5]
    assert bt.holm([0.9, 0.8]) == [1.0, 1.0] and bt.holm([0.02, 0.3]) == pytest.approx([0.04, 0.3])
    # a p-value that passes alone fails in a family of four
    vs = bt.judge_bounds([("a", 12, 20, 0.8), ("b", 20, 20, 0.5), ("c", 20, 20, 0.5), ("d", 20, 20, 0.5)])
    assert vs[0].p_value < 0.05 < vs[0].p_adjusted and vs[0].word == "held"


def test_bad_input_quoted() -> None:
    with pytest.raises(ValueError, match="k=5, n=4"):
        bt.p_value(5, 4, 0.5)
    with pytest.raises(ValueError, match="1.5"):
        bt.k_crit(10, 1.5)


def _accuracy(eps: "Sequence[tuple[int, int]]") -> float | None:
    n = sum(e[1] for e in eps)
    return sum(e[0] for e in eps) / n if n else None


def test_cluster_bootstrap_covers_where_the_pooled_interval_does_not() -> None:
    """Each of 30 synthetic episodes draws one lighting: with probability 0.2 every one of its 20
    evaluations is wrong, else each is wrong with probability 0.01. True accuracy
    0.8 * 0.99 = 0.792. The pooled CP interval treats 600 correlated evaluations as independent."""
    rng = random.Random(7)
    truth = 0.8 * 0.99
    pooled_miss = boot_miss = 0
    trials = 60
    for t in range(trials):
        eps = []
        for _ in range(30):
            bad_light = rng.random() < 0.2
            right = sum(1 for _ in range(20) if not bad_light and rng.random() >= 0.01)
            eps.append((right, 20))
        k, n = sum(e[0] for e in eps), sum(e[1] for e in eps)
        lo, hi = clopper_pearson_lower(k, n, 0.975), clopper_pearson_upper(k, n, 0.975)
        pooled_miss += not lo <= truth <= hi
        blo, bhi = bt.cluster_bootstrap(eps, _accuracy, rounds=400, seed=t)
        boot_miss += not blo <= truth <= bhi
    # nominal 5 % misses: the pooled interval misses in most campaigns (45 of 60 with this
    # seed), the bootstrap near its nominal rate (5 of 60; it runs a little liberal on 30 clusters)
    assert pooled_miss >= 0.4 * trials
    assert boot_miss <= 0.15 * trials


def test_cluster_bootstrap_edges() -> None:
    none: list[tuple[int, int]] = []
    assert all(math.isnan(x) for x in bt.cluster_bootstrap(none, _accuracy))
    assert bt.cluster_bootstrap([(5, 5), (3, 3)], _accuracy) == (1.0, 1.0)


def test_sprt_by_hand() -> None:
    # p0 = 0.9, p1 = 0.8: a success adds log(8/9), a failure log(2); A = log(19) = 2.944,
    # B = log(1/19) = -2.944: 5 failures in a row refute (5 log 2 = 3.47), 25 successes hold
    s = bt.Sprt(0.9, 0.8)
    assert [s.add(False) for _ in range(5)] == ["undecided"] * 4 + ["refuted"]
    s = bt.Sprt(0.9, 0.8)
    out = [s.add(True) for _ in range(30)]
    assert out.index("held") == math.ceil(math.log(19) / math.log(9 / 8)) - 1 == 24
    assert s.n == 25, "nothing is counted after the decision"
    # a bound of 1 is refuted by one failure
    assert bt.Sprt(1.0, 0.9).add(False) == "refuted"
    with pytest.raises(ValueError, match="p0=0.5, p1=0.6"):
        bt.Sprt(0.5, 0.6)


def test_sprt_error_rates_hold_in_simulation() -> None:
    """Seeded: under H0 (P = p0) it refutes in at most about alpha of the runs, under H1
    (P = p1) it holds in at most about beta (Wald's bounds, with margin for 400 runs)."""
    rng = random.Random(3)

    def run(p: float) -> str:
        s = bt.Sprt(0.9, 0.75)
        while s.decision == "undecided":
            s.add(rng.random() < p)
        return s.decision

    assert sum(run(0.9) == "refuted" for _ in range(400)) <= 0.09 * 400
    assert sum(run(0.75) == "held" for _ in range(400)) <= 0.09 * 400

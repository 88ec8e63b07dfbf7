"""The drift monitor's parameters and its Python reference (issue 24 item 2; docs/runtime.md
"Drift monitor"; the C monitor is runtime/vf_drift.c, which must compute the same numbers).

Two signals per prop, each a one-sided Bernoulli CUSUM S = max(0, S + inc), inc = ln(r1/r0) on a
hit and ln((1 - r1)/(1 - r0)) otherwise:

- **uncertain rate**: on every props message the executor decides on (not stale), a hit is the
  prop's value U. r0 is the one-sided Clopper-Pearson upper bound (at the calibration's
  confidence) of the prop's uncertain rate in the calibration (n_uncertain / n_samples);
- **effect check**: on the fresh look after an action's DONE, for each prop of the action's
  effect (the environment model's, synth/guarantee.py action_effects) whose value is certain, a
  hit is a value that contradicts the effect. r0 is the upper bound of the prop's error rate
  given the truth among its certain evaluations (the larger of "F given truth T" and "T given
  truth F"), since under the model the truth is the effect's value.

r1 = alternative(r0) = min(max(2 r0, r0 + 0.1), (1 + r0) / 2): the rate the test is tuned to
detect; it sets the power, never the false-alarm rate.

**False alarms, stated.** With K signals on and threshold h = ln(K * horizon / alpha): if each
signal's hits are independent with a rate at most r0 (the stream looks like the calibration), the
probability that any signal fires within its first `horizon` observations is at most alpha. Proof:
for a fixed start k the product of likelihood ratios from k on is a nonnegative supermartingale
of mean at most 1 (E[LR] <= 1 for every rate <= r0 when r1 > r0), so by Ville's inequality it
reaches e^h with probability at most e^-h; the CUSUM fires by observation n only if one of the n
starts does, so P <= n e^-h per signal, and a union over the K signals gives K * horizon * e^-h =
alpha. What it assumes and can break: independence (one visual draw per episode makes looks of
one run correlated: more false alarms than alpha), and that the calibration's rates hold for the
states the controller decides in (docs/perception.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

from .stats import Counts, clopper_pearson_upper

__all__ = ["ALPHA_DEFAULT", "HORIZON_DEFAULT", "SIGNALS", "DriftProp", "DriftParams", "Monitor", "alternative",
           "increments", "params"]

ALPHA_DEFAULT = 0.01       # task.yaml guarantee.drift_alpha
HORIZON_DEFAULT = 1000     # task.yaml guarantee.drift_horizon: observations per signal alpha covers
SIGNALS = ("none", "uncertain_rate", "effect")   # exec_status_t.drift_signal (runtime/vf_drift.h VFD_*)
UNC, EFFECT = 1, 2
F, T, U = 0, 1, 2          # props_t values


def alternative(r0: float) -> float:
    """The out-of-control rate the CUSUM is tuned to, for in-control rate r0 in [0, 1)."""
    return min(max(2.0 * r0, r0 + 0.1), (1.0 + r0) / 2.0)


def increments(r0: float) -> tuple[float, float]:
    """(hit, miss) increments of the Bernoulli CUSUM of r0 against alternative(r0)."""
    if not 0.0 < r0 < 1.0:
        raise ValueError(f"in-control rate must be in (0, 1), got {r0!r}")
    r1 = alternative(r0)
    return math.log(r1 / r0), math.log((1.0 - r1) / (1.0 - r0))


@dataclass(frozen=True)
class DriftProp:
    """The table's vfDriftProp: (0, 0) is a signal that is off. r0s kept for reports."""

    u_hit: float = 0.0
    u_miss: float = 0.0
    e_hit: float = 0.0
    e_miss: float = 0.0
    u_r0: float = 0.0      # in-control uncertain rate (upper bound), 0: off
    e_r0: float = 0.0      # in-control contradiction rate (upper bound), 0: off


@dataclass(frozen=True)
class DriftParams:
    """What the table carries of the monitor (vfTable drift, effects, drift_h, drift_alpha, drift_horizon,
    on_drift). effects: per action (table order, noop first) the (care, value) masks of its effect."""

    props: tuple[DriftProp, ...]
    effects: tuple[tuple[int, int], ...]
    h: float
    alpha: float
    horizon: int
    on_drift: str = "halt"

    @property
    def signals(self) -> int:
        return sum((p.u_r0 > 0) + (p.e_r0 > 0) for p in self.props)


def _truth_error_upper(c: Counts, confidence: float) -> float:
    """Upper bound of P(certain value wrong | truth) for the worse truth value; 0 without evidence."""
    wrong_t = c.n_pred_true - c.n_correct_true      # said T, truth F
    wrong_f = c.n_pred_false - c.n_correct_false    # said F, truth T
    truth_f = c.n_correct_false + wrong_t           # certain evaluations with truth F
    truth_t = c.n_correct_true + wrong_f
    ups = [clopper_pearson_upper(k, n, confidence) for k, n in ((wrong_t, truth_f), (wrong_f, truth_t)) if n > 0]
    return max(ups) if ups else 0.0


def params(props: Sequence[str], per_prop: Mapping[str, Counts], confidence: float,
           effects: Sequence[tuple[int, int]], alpha: float = ALPHA_DEFAULT, horizon: int = HORIZON_DEFAULT,
           on_drift: str = "halt") -> DriftParams:
    """The monitor's parameters from a calibration's per-prop counts and the actions' effects.
    A prop without counts (or with none uncertain bound below 1) has its uncertain-rate signal
    off; a prop in no effect, or without certain evaluations, has its effect check off."""
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"drift_alpha must be in (0, 1), got {alpha!r}")
    if isinstance(horizon, bool) or not isinstance(horizon, int) or not 1 <= horizon <= 2**31 - 1:
        raise ValueError(f"drift_horizon must be an integer in 1..{2**31 - 1}, got {horizon!r}")
    in_effect = 0
    for care, _ in effects:
        in_effect |= care
    out: list[DriftProp] = []
    for i, p in enumerate(props):
        c = per_prop.get(p)
        if c is None or c.n_samples == 0:
            out.append(DriftProp())
            continue
        u0 = clopper_pearson_upper(c.n_uncertain, c.n_samples, confidence)
        e0 = _truth_error_upper(c, confidence) if in_effect >> i & 1 else 0.0
        uh, um = increments(u0) if 0.0 < u0 < 1.0 else (0.0, 0.0)
        eh, em = increments(e0) if 0.0 < e0 < 1.0 else (0.0, 0.0)
        out.append(DriftProp(uh, um, eh, em, u0 if uh else 0.0, e0 if eh else 0.0))
    k = sum((x.u_r0 > 0) + (x.e_r0 > 0) for x in out)
    h = math.log(max(k, 1) * horizon / alpha)
    return DriftParams(tuple(out), tuple(effects), h, alpha, horizon, on_drift)


@dataclass
class Monitor:
    """The reference of runtime/vf_drift.c: the same statistics, in the same order, in binary64."""

    p: DriftParams
    s_unc: list[float] = field(default_factory=list)
    s_eff: list[float] = field(default_factory=list)
    n_obs: int = 0
    n_unc: list[int] = field(default_factory=list)
    n_eff: list[int] = field(default_factory=list)
    contra: list[int] = field(default_factory=list)
    effect_checks: int = 0
    contradictions: int = 0
    last_action: int = -1
    last_prop: int = -1
    fired: bool = False
    signal: int = 0
    prop: int = -1
    stat: float = 0.0
    at_obs: int = 0

    def __post_init__(self) -> None:
        n = len(self.p.props)
        self.s_unc, self.s_eff = [0.0] * n, [0.0] * n
        self.n_unc, self.n_eff, self.contra = [0] * n, [0] * n, [0] * n

    def _step(self, s: list[float], i: int, inc: float, signal: int) -> bool:
        v = s[i] + inc
        if v < 0.0:
            v = 0.0
        now = False
        if v >= self.p.h:
            if not self.fired:
                self.fired, self.signal, self.prop, self.stat, self.at_obs = True, signal, i, s[i] + inc, self.n_obs
                now = True
            v = self.p.h
        s[i] = v
        return now

    def observe(self, value: Sequence[int]) -> bool:
        """A decided-on, fresh props message; True when the monitor fired on it."""
        fired = False
        self.n_obs += 1
        for i, d in enumerate(self.p.props):
            if d.u_hit == 0.0 and d.u_miss == 0.0:
                continue
            hit = value[i] == U
            if hit:
                self.n_unc[i] += 1
            fired |= self._step(self.s_unc, i, d.u_hit if hit else d.u_miss, UNC)
        return fired

    def effect(self, action: int, value: Sequence[int]) -> bool:
        """The fresh look after action (index into the table's actions) finished."""
        if action <= 0 or action >= len(self.p.effects):
            return False
        care, val = self.p.effects[action]
        fired = False
        for i, d in enumerate(self.p.props):
            if not care >> i & 1 or value[i] == U or (d.e_hit == 0.0 and d.e_miss == 0.0):
                continue
            hit = value[i] != (T if val >> i & 1 else F)
            self.n_eff[i] += 1
            self.effect_checks += 1
            if hit:
                self.contra[i] += 1
                self.contradictions += 1
                self.last_action, self.last_prop = action, i
            fired |= self._step(self.s_eff, i, d.e_hit if hit else d.e_miss, EFFECT)
        return fired

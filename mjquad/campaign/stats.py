"""Confidence intervals of a campaign's numbers (numpy and scipy only; no campaign types).

**A metric** over the n seeds of a cell: the mean x̄ with its two-sided 95 % confidence interval
from Student's t with n − 1 degrees of freedom,

    x̄ ± t_{0.975, n−1} · s / √n        (s the sample standard deviation),

which assumes the per-seed values are independent draws from one distribution that is roughly
normal (or n large enough for the mean to be). With n = 1 there is no interval (s is undefined);
with every seed giving the same value (s = 0: a flight the seed does not change) the interval
has zero width, which says only that the seeds did not vary the flight, not that the value is
known exactly.

**A success rate** k/n: the Wilson score interval (Wilson 1927), with z = Φ⁻¹(0.975),

    (p̂ + z²/2n ± z·√(p̂(1 − p̂)/n + z²/4n²)) / (1 + z²/n),    p̂ = k/n,

which, unlike the normal approximation p̂ ± z√(p̂(1−p̂)/n), keeps within [0, 1] and does not
collapse to zero width at k = 0 or k = n: 5/5 successes give [0.566, 1].

**A paired difference** (controller − baseline): the same seed draws the same disturbance
realisation for every controller of a cell (identical physics), so the per-seed differences
d_i = x_i − b_i remove the seed's own effect and the t-interval of d̄ is the test of the
difference: an interval that excludes zero is a difference at the 5 % level (a two-sided paired
t-test), marked :data:`SIGNIFICANT_MARK` in the tables. Only the seeds both runs completed count.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Mapping, Sequence

import numpy as np
from scipy import stats as _st

__all__ = [
    "CI_LEVEL",
    "T_METHOD",
    "WILSON_METHOD",
    "NO_INTERVAL",
    "SIGNIFICANT_MARK",
    "Interval",
    "Paired",
    "t_quantile",
    "t_halfwidth",
    "mean_interval",
    "wilson_interval",
    "paired_difference",
]

#: The confidence level of every interval of the tables.
CI_LEVEL = 0.95
#: The methods, as table.csv's ``ci_method`` column and the tables' headings name them.
T_METHOD = "95 % CI, Student t, n−1 dof"
WILSON_METHOD = "95 % CI, Wilson score"
NO_INTERVAL = "none (n = 1)"
#: The mark of a paired difference whose interval excludes zero.
SIGNIFICANT_MARK = "*"


@dataclasses.dataclass(frozen=True)
class Interval:
    """A two-sided confidence interval [low, high] of ``estimate``; None bounds when there is
    none (``method`` then says why).
    """

    estimate: float
    low: float | None
    high: float | None
    method: str

    @property
    def zero_width(self) -> bool:
        return self.low is not None and self.low == self.high


@dataclasses.dataclass(frozen=True)
class Paired:
    """The paired difference (controller − baseline) over ``n`` common seeds: the mean of the
    per-seed differences and its t-interval; ``excludes_zero``: the interval lies wholly on one
    side of zero (False without an interval).
    """

    n: int
    interval: Interval

    @property
    def mean(self) -> float:
        return self.interval.estimate

    @property
    def excludes_zero(self) -> bool:
        lo, hi = self.interval.low, self.interval.high
        return lo is not None and hi is not None and (lo > 0.0 or hi < 0.0)


def t_quantile(dof: np.ndarray | int, level: float = CI_LEVEL) -> np.ndarray:
    """t_{(1 + level)/2, dof}: the two-sided quantile of Student's t (dof ≥ 1)."""
    return _st.t.ppf(0.5 * (1.0 + level), dof)


def t_halfwidth(std: float, n: int, level: float = CI_LEVEL) -> float | None:
    """t_{(1+level)/2, n−1} · std / √n, None for n < 2."""
    if n < 2:
        return None
    return float(t_quantile(n - 1, level)) * std / math.sqrt(n)


def mean_interval(values: Sequence[float], level: float = CI_LEVEL) -> Interval:
    """The mean of ``values`` with its Student-t interval (none for one value; zero width when
    they are all equal).
    """
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        raise ValueError("expected at least one value")
    if x.size == 1:
        return Interval(float(x[0]), None, None, NO_INTERVAL)
    if np.all(x == x[0]):  # exactly: the mean is the value (a sum / n may miss it by an ulp)
        return Interval(float(x[0]), float(x[0]), float(x[0]), T_METHOD)
    mean = float(x.mean())
    h = t_halfwidth(float(x.std(ddof=1)), x.size, level)
    return Interval(mean, mean - h, mean + h, T_METHOD)


def wilson_interval(k: int, n: int, level: float = CI_LEVEL) -> Interval:
    """The success rate k/n with its Wilson score interval (n ≥ 1)."""
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"expected 0 <= k <= n and n >= 1, got k={k}, n={n}")
    z = float(_st.norm.ppf(0.5 * (1.0 + level)))
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2.0 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n)) / denom
    return Interval(p, max(0.0, centre - half), min(1.0, centre + half), WILSON_METHOD)


def paired_difference(x: Mapping[int, float], baseline: Mapping[int, float], level: float = CI_LEVEL) -> Paired | None:
    """x − baseline on the seeds both have (seed → value): the mean difference with its
    t-interval; None when they share no seed.
    """
    seeds = [s for s in x if s in baseline]
    if not seeds:
        return None
    d = [x[s] - baseline[s] for s in seeds]
    return Paired(len(seeds), mean_interval(d, level))

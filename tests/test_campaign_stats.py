"""The campaign's statistics (mjquad.campaign.stats): Student-t intervals of the means, Wilson
intervals of the success rates, paired differences from a baseline; against cases worked by
hand and against scipy.stats on random data; and the tables' aggregate against them.
"""

import dataclasses
import math

import numpy as np
import pytest
from conftest import short_scenario
from scipy import stats as st

from mjquad.campaign import CampaignSpec
from mjquad.campaign.aggregate import Row, aggregate
from mjquad.campaign.document import paired_text, rate_text
from mjquad.campaign.stats import (
    NO_INTERVAL,
    T_METHOD,
    mean_interval,
    paired_difference,
    wilson_interval,
)
from mjquad.errors import ConfigError, RunState

#: The two-sided 95 % quantiles used by the hand-worked cases, to the digits printed in tables of
#: them: t_{0.975, 3} = 3.182446 and z = Φ⁻¹(0.975) = 1.959964; relative error below 1e-6.
T_975_3 = 3.182446
Z_975 = 1.959964
HAND_REL = 1e-6


def test_a_t_interval_worked_by_hand():
    """x = 1, 2, 3, 4: x̄ = 2.5; s² = (1.5² + 0.5² + 0.5² + 1.5²)/3 = 5/3; the half-width
    t_{0.975,3}·s/√4 = 3.182446 · 1.290994 / 2 = 2.054260: [0.445740, 4.554260]."""
    iv = mean_interval([1.0, 2.0, 3.0, 4.0])
    half = T_975_3 * math.sqrt(5.0 / 3.0) / 2.0
    assert iv.estimate == 2.5 and iv.method == T_METHOD
    assert iv.low == pytest.approx(2.5 - half, rel=HAND_REL) and iv.high == pytest.approx(2.5 + half, rel=HAND_REL)
    assert half == pytest.approx(2.054260, rel=HAND_REL)


def test_t_intervals_match_scipy_on_random_data():
    rng = np.random.default_rng(11)
    for n in (2, 3, 5, 10, 40):
        for _ in range(5):
            x = rng.normal(rng.uniform(-5, 5), rng.uniform(0.01, 3.0), size=n)
            lo, hi = st.t.interval(0.95, n - 1, loc=x.mean(), scale=st.sem(x))
            iv = mean_interval(x)
            # the same formula, summed in another order: a few ulp of the half-width apart
            assert iv.low == pytest.approx(lo, rel=1e-12, abs=1e-12) and iv.high == pytest.approx(hi, rel=1e-12, abs=1e-12)


def test_one_value_has_no_interval_and_equal_values_a_zero_width_one():
    one = mean_interval([0.3])
    assert (one.estimate, one.low, one.high, one.method) == (0.3, None, None, NO_INTERVAL)
    same = mean_interval([0.1, 0.1, 0.1])  # 0.1 exactly, not (0.1 + 0.1 + 0.1)/3
    assert (same.estimate, same.low, same.high) == (0.1, 0.1, 0.1) and same.zero_width


def test_wilson_intervals_worked_by_hand():
    """k = n = 5: p̂ = 1, so the centre ± half-width is (1 + z²/10 ± z²/10)/(1 + z²/5): the
    upper bound 1, the lower 1/(1 + z²/5) = 5/(5 + z²) = 5/8.841459 = 0.565518. k = 0 of 10:
    the mirror image, [0, z²/(10 + z²)] = [0, 3.841459/13.841459] = [0, 0.277533]."""
    five = wilson_interval(5, 5)
    assert five.high == 1.0 and five.low == pytest.approx(5.0 / (5.0 + Z_975**2), rel=HAND_REL)
    assert five.low == pytest.approx(0.565518, rel=HAND_REL)
    none = wilson_interval(0, 10)
    assert none.low == 0.0 and none.high == pytest.approx(Z_975**2 / (10.0 + Z_975**2), rel=HAND_REL)
    assert rate_text(5, 5) == "100 [57, 100]"


def test_wilson_intervals_match_scipy_on_random_counts():
    rng = np.random.default_rng(3)
    for _ in range(60):
        n = int(rng.integers(1, 200))
        k = int(rng.integers(0, n + 1))
        ref = st.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
        iv = wilson_interval(k, n)
        assert iv.estimate == k / n
        assert iv.low == pytest.approx(ref.low, abs=1e-12) and iv.high == pytest.approx(ref.high, abs=1e-12)


def test_a_paired_difference_excludes_zero_where_the_unpaired_intervals_overlap():
    """Seeds of very different difficulty (0, 10, ..., 40 m of error: the seed's wind), and a
    controller 1 m worse on every seed, give or take 0.1 m: the two means' intervals overlap
    widely (s ≈ 15.8 m), but the per-seed differences d = 1 ± 0.1 m have the interval
    1 ± t_{0.975,4}·s_d/√5 ⊂ [0.8, 1.2], far from zero."""
    seeds = range(5)
    base = {s: 10.0 * s for s in seeds}
    wobble = (0.1, -0.1, 0.05, -0.05, 0.0)
    worse = {s: base[s] + 1.0 + wobble[s] for s in seeds}
    a, b = mean_interval(list(worse.values())), mean_interval(list(base.values()))
    assert a.low < b.high and b.low < a.high  # the unpaired intervals overlap
    p = paired_difference(worse, base)
    assert p.n == 5 and p.mean == pytest.approx(1.0, abs=1e-12)
    assert 0.8 < p.interval.low < 1.0 < p.interval.high < 1.2 and p.excludes_zero
    assert paired_text(p).startswith("+1 [") and paired_text(p).endswith(" *")
    # differences of either sign: an interval about zero, no mark
    even = paired_difference({0: 1.0, 1: -1.0, 2: 1.0, 3: -1.0}, {s: 0.0 for s in range(4)})
    assert even.interval.low < 0.0 < even.interval.high and not even.excludes_zero and "*" not in paired_text(even)
    # only the seeds both have count
    assert paired_difference({0: 1.0, 1: 2.0}, {1: 0.5, 2: 0.0}).n == 1


def test_the_aggregate_gives_each_cell_its_interval_and_the_paired_differences():
    """The grouped statistics' intervals equal each cell's computed alone, and the paired
    differences the per-seed differences' t-interval, against the first controller by default and
    against --baseline."""
    rng = np.random.default_rng(5)
    scen = (short_scenario(), dataclasses.replace(short_scenario(), name="hop2"))
    spec = CampaignSpec(scen, ("pd", "mpc", "mpc-of"), (0, 1, 2, 3))
    rows, vals = [], {}
    for s in scen:
        for seed in spec.seeds:
            for c in spec.labels:
                v = {"rmse_m": float(rng.normal(1.0, 0.3))}
                vals[(s.name, c, seed)] = v["rmse_m"]
                rows.append(Row(s.name, s.name, "ardrone", c, seed, RunState.FINISHED, "completed", "", True, v, {}))
    for baseline in ("pd", "mpc"):
        agg = aggregate(rows, dataclasses.replace(spec, baseline=baseline) if baseline != "pd" else spec)
        assert agg.baseline == baseline
        for s in scen:
            for c in spec.labels:
                x = [vals[(s.name, c, seed)] for seed in spec.seeds]
                iv, got = mean_interval(x), agg.stats[(s.name, c, "rmse_m")]
                assert got.ci_low == pytest.approx(iv.low, rel=1e-12) and got.ci_high == pytest.approx(iv.high, rel=1e-12)
                if c == baseline:
                    assert (s.name, c, "rmse_m") not in agg.paired
                    continue
                d = mean_interval([vals[(s.name, c, seed)] - vals[(s.name, baseline, seed)] for seed in spec.seeds])
                p = agg.paired[(s.name, c, "rmse_m")]
                assert p.n == 4 and p.interval.low == pytest.approx(d.low, rel=1e-12) and p.interval.high == pytest.approx(d.high, rel=1e-12)


def test_a_baseline_that_is_not_a_controller_of_the_campaign_is_refused():
    with pytest.raises(ConfigError, match="--baseline"):
        CampaignSpec((short_scenario(),), ("pd", "mpc"), (0,), baseline="se3")

"""The verdicts' intervals cover at their nominal level with few seeds; rliable's aggregates by hand."""

import numpy as np
import pytest
from scipy import stats as sps

from repro.analysis import intervals
from repro.analysis.stats import stratified_bootstrap

SIMULATIONS = 40_000  # coverage's standard error at 95%: 0.11 points, far inside the 3 points allowed


@pytest.mark.parametrize("n", [3, 5, 10])
def test_t_interval_of_a_mean_covers_95_percent_on_normal_data(n: int) -> None:
    rng = np.random.default_rng(n)
    samples = rng.normal(2.0, 3.0, (SIMULATIONS, n))
    low, high = intervals.t_mean_ci(samples, axis=1)
    assert np.mean((low <= 2.0) & (2.0 <= high)) == pytest.approx(0.95, abs=0.03)


@pytest.mark.parametrize("n", [3, 5, 10])
def test_welch_interval_of_a_difference_covers_95_percent_with_unequal_spreads(n: int) -> None:
    rng = np.random.default_rng(100 + n)
    a, b = rng.normal(5.0, 1.0, (SIMULATIONS, n)), rng.normal(1.0, 4.0, (SIMULATIONS, n))
    low, high = intervals.welch_ci(a, b, axis=1)
    assert np.mean((low <= 4.0) & (4.0 <= high)) == pytest.approx(0.95, abs=0.03)


def test_the_percentile_bootstrap_it_replaces_undercovers_at_three_seeds() -> None:
    """Why the verdicts moved off the bootstrap: at n = 3 its 95% interval is about the seeds' range."""
    rng = np.random.default_rng(7)
    samples = rng.normal(0.0, 1.0, (400, 3))
    covered = [(ci := stratified_bootstrap([s], lambda x: x.mean(axis=1), resamples=400))[0] <= 0 <= ci[1]
               for s in samples]
    assert np.mean(covered) < 0.85


def test_intervals_by_hand() -> None:
    a, b = np.array([1.0, 2.0, 3.0]), np.array([0.0, 0.5, 4.0])
    # mean 2, s 1, t(0.975, 2) = 4.303: 2 +- 4.303 / sqrt(3)
    assert intervals.mean_interval(a) == pytest.approx((2 - 4.3027 / 3 ** 0.5, 2 + 4.3027 / 3 ** 0.5), abs=1e-3)
    welch = intervals.difference_interval(a, b)
    assert welch == pytest.approx(tuple(sps.ttest_ind(a, b, equal_var=False).confidence_interval()))
    assert intervals.contrast_ci([a, b], [1.0, -1.0]) == pytest.approx(welch)  # Satterthwaite = Welch for two
    assert intervals.difference_interval(np.full(3, 5.0), np.full(3, 2.0)) == (3.0, 3.0)  # no spread: the point
    assert intervals.mean_interval(np.array([4.0])) is None and intervals.difference_interval(a, a[:1]) is None


def test_iqm_and_probability_of_improvement_as_rliable_defines_them() -> None:
    scores = np.array([0.0, 1.0, 2.0, 3.0, 100.0, 4.0, 5.0, 6.0])
    assert intervals.iqm(scores) == pytest.approx(np.mean([2.0, 3.0, 4.0, 5.0]))  # the middle half
    x, y = np.array([3.0, 4.0, 5.0]), np.array([1.0, 4.0, 2.0])
    # pairs x > y: 3>1, 3>2, 4>1, 4>2, 5>1, 5>4, 5>2 = 7, one tie (4, 4) counts half: 7.5 / 9
    assert intervals.probability_of_improvement(x, y) == pytest.approx(7.5 / 9)
    low, high = intervals.probability_of_improvement_ci(x, y)
    assert 0.0 <= low <= 7.5 / 9 <= high <= 1.0
    shares, band = intervals.performance_profile(x, np.array([2.0, 3.5, 5.0]))
    assert shares.tolist() == pytest.approx([1.0, 2 / 3, 0.0])
    assert band.shape == (2, 3) and np.all(band[0] <= shares) and np.all(shares <= band[1])

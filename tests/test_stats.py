"""The report's statistics against values computed by hand."""

import numpy as np
import pytest

from repro.analysis import stats


def test_moving_average_is_trailing_with_a_short_start() -> None:
    assert stats.moving_average(np.array([1.0, 2.0, 3.0, 4.0]), 2).tolist() == [1.0, 1.5, 2.5, 3.5]
    assert stats.moving_average(np.array([3.0, 6.0, 9.0]), 5).tolist() == [3.0, 4.5, 6.0]
    assert stats.moving_average(np.array([1.0, 5.0]), 1).tolist() == [1.0, 5.0]
    with pytest.raises(ValueError, match="window"):
        stats.moving_average(np.array([1.0]), 0)


def test_align_interpolates_onto_the_common_span() -> None:
    a = (np.array([0.0, 10.0]), np.array([0.0, 10.0]))
    b = (np.array([5.0, 15.0]), np.array([0.0, 10.0]))
    grid, matrix = stats.align([a, b], points=2)
    assert grid.tolist() == [5.0, 10.0]
    assert matrix.tolist() == [[5.0, 10.0], [0.0, 5.0]]
    with pytest.raises(ValueError, match="no span"):
        stats.align([a, (np.array([20.0, 30.0]), np.array([1.0, 1.0]))])


def test_t_interval_of_identical_values_is_a_point_and_one_seed_has_none() -> None:
    assert stats.mean_ci(np.array([3.0, 3.0, 3.0])) == (3.0, 3.0)
    assert stats.mean_ci(np.array([3.0])) is None


def test_t_interval_of_two_values_by_hand() -> None:
    # {0, 1}: mean 0.5, sd 1/sqrt(2), se 0.5, t(0.975, 1 df) = 12.7062: 0.5 -+ 6.3531
    low, high = stats.mean_ci(np.array([0.0, 1.0]))
    assert (low, high) == pytest.approx((0.5 - 6.35310, 0.5 + 6.35310), abs=1e-4)


def test_bootstrap_is_reproducible_and_brackets_the_mean() -> None:
    values = np.array([1.0, 4.0, 2.0, 8.0, 5.0])
    first = stats.stratified_bootstrap([values], lambda a: a.mean(axis=1)).tolist()
    assert first == stats.stratified_bootstrap([values], lambda a: a.mean(axis=1)).tolist()
    low, high = first
    assert values.min() <= low < values.mean() < high <= values.max()
    assert stats.stratified_bootstrap([values], lambda a: a.mean(axis=1), seed=1).tolist() != first


def test_curve_band_is_the_pointwise_t_interval() -> None:
    matrix = np.array([[1.0, 2.0, 3.0], [1.0, 2.0, 5.0]])
    low, high = stats.curve_ci(matrix)
    assert low[:2].tolist() == [1.0, 2.0] and high[:2].tolist() == [1.0, 2.0]
    # column 3: mean 4, sd sqrt(2), se 1, t(0.975, 1 df) = 12.7062
    assert (low[2], high[2]) == pytest.approx((4 - 12.7062, 4 + 12.7062), abs=1e-3)
    assert stats.curve_ci(matrix[:1]) is None


def test_steps_to_threshold_of_a_known_ramp() -> None:
    t = np.arange(0, 1001, 100, dtype=float)
    ramp = t / 1000
    assert stats.steps_to_threshold(t, ramp, 0.45) == pytest.approx(450.0)
    assert stats.steps_to_threshold(t, ramp, 0.5) == pytest.approx(500.0)
    assert stats.steps_to_threshold(t, ramp, -1.0) == 0.0
    assert stats.steps_to_threshold(t, ramp, 1.01) is None
    # the first crossing counts, even if the curve drops again
    assert stats.steps_to_threshold(t, np.array([0, 2, 0, 0, 0, 0, 0, 0, 0, 0, 0], dtype=float), 1.0) == 50.0


def test_final_mean_uses_the_last_tenth_of_the_steps() -> None:
    t = np.arange(10, 101, 10, dtype=float)
    assert stats.final_mean(t, t) == 95.0  # rows at 90 and 100 steps
    assert stats.final_mean(t, t, fraction=0.5) == 75.0  # 50..100
    assert stats.final_mean(np.array([7.0]), np.array([3.0])) == 3.0
    with pytest.raises(ValueError):
        stats.final_mean(np.array([]), np.array([]))


def test_value_at_interpolates() -> None:
    assert stats.value_at(np.array([0.0, 10.0]), np.array([0.0, 100.0]), 2.5) == 25.0
    assert stats.value_at(np.array([0.0, 10.0]), np.array([0.0, 100.0]), 50.0) == 100.0

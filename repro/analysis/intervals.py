"""Intervals that the verdicts rest on, with honest coverage at 3 seeds, and rliable's aggregates.

A percentile bootstrap over 3 seeds spans about the seeds' [min, max]: simulated on normal data its
95% interval covers the mean about 75% of the time. Student's t for a mean, and Welch's t for a
difference of two curves' means (unequal variances, Welch-Satterthwaite degrees of freedom), cover
at their nominal level when the seeds' numbers are roughly normal, which tests/test_intervals.py
checks by simulation at n = 3, 5 and 10. Both are scipy.stats' own (t.interval, ttest_ind with
equal_var=False); `contrast_ci` is the same Welch-Satterthwaite interval for a weighted sum of more
than two curves' means (e.g. one figure's gain minus another's), which scipy has no function for.

IQM and probability of improvement follow rliable (Agarwal et al. 2021): the interquartile mean is
scipy.stats.trim_mean(scores, 0.25), the probability that a run of X beats a run of Y is the
Mann-Whitney U statistic over n_x n_y, and their CIs are the stratified percentile bootstrap rliable
uses (each curve's seeds resampled on their own; scipy.stats.bootstrap). rliable itself needs
pandas < 3, so these few lines are the glue. At 3 seeds those bootstrap CIs are as narrow as the
seeds' range: the report shows them as description, never as the ground of a verdict.
"""

import warnings
from collections.abc import Sequence

import numpy as np
from scipy import stats as sps

from repro.analysis.stats import CI_LEVEL, Interval, stratified_bootstrap, t_mean_ci

IQM_TRIM = 0.25  # rliable: the mean of the middle 50% of the runs


def welch_ci(a: np.ndarray, b: np.ndarray, level: float = CI_LEVEL, axis: int = -1) -> np.ndarray:
    """Welch's t interval of mean(a) - mean(b), a and b independent (scipy.stats.ttest_ind, equal_var
    False); shape (2, ...). Two constant samples give the point; a sample of 1 gives nan."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape[axis] < 2 or b.shape[axis] < 2:
        return np.full((2, *np.shape(a.mean(axis=axis))), np.nan)
    diff = a.mean(axis=axis) - b.mean(axis=axis)
    spread = a.var(axis=axis, ddof=1) + b.var(axis=axis, ddof=1)
    with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # constant samples: handled below, they give the point
        ci = sps.ttest_ind(a, b, equal_var=False, axis=axis).confidence_interval(level)
    low, high = np.asarray(ci.low, dtype=float), np.asarray(ci.high, dtype=float)
    return np.array([np.where(spread == 0, diff, low), np.where(spread == 0, diff, high)])


def contrast_ci(groups: Sequence[np.ndarray], weights: Sequence[float], level: float = CI_LEVEL) -> Interval | None:
    """Welch-Satterthwaite t interval of sum(w_i mean_i) over independent groups (seeds per curve):
    se^2 = sum w_i^2 s_i^2 / n_i, df = se^4 / sum((w_i^2 s_i^2 / n_i)^2 / (n_i - 1)). With weights
    (1, -1) it is welch_ci. None when a group has fewer than 2 seeds."""
    arrays = [np.asarray(g, dtype=float) for g in groups]
    if any(len(g) < 2 for g in arrays):
        return None
    estimate = float(sum(w * g.mean() for w, g in zip(weights, arrays)))
    parts = np.array([w * w * g.var(ddof=1) / len(g) for w, g in zip(weights, arrays)])
    se2 = float(parts.sum())
    if se2 == 0:
        return estimate, estimate
    df = se2 ** 2 / float(sum(p * p / (len(g) - 1) for p, g in zip(parts, arrays)))
    half = float(sps.t.ppf(0.5 + level / 2, df)) * np.sqrt(se2)
    return estimate - half, estimate + half


def mean_interval(values: np.ndarray) -> Interval | None:
    """t interval of one curve's seed mean, as a pair (None with one seed)."""
    if len(values) < 2:
        return None
    low, high = t_mean_ci(values)
    return float(low), float(high)


def difference_interval(a: np.ndarray, b: np.ndarray) -> Interval | None:
    """Welch interval of mean(a) - mean(b), as a pair (None when a curve has one seed)."""
    if len(a) < 2 or len(b) < 2:
        return None
    low, high = welch_ci(a, b)
    return float(low), float(high)


def iqm(scores: np.ndarray) -> float:
    """rliable's interquartile mean: the 25%-trimmed mean of the runs' scores."""
    return float(sps.trim_mean(np.asarray(scores, dtype=float), IQM_TRIM))


def iqm_ci(scores: np.ndarray) -> Interval | None:
    """Percentile-bootstrap CI of the IQM (resamples the seeds; rliable's StratifiedBootstrap of one task)."""
    ci = stratified_bootstrap([scores], lambda a: sps.trim_mean(a, IQM_TRIM, axis=1))
    return None if ci is None else (float(ci[0]), float(ci[1]))


def _improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + P(X = Y) / 2 over all pairs of runs, along the last axis (the U statistic / (n m))."""
    greater = (x[..., :, None] > y[..., None, :]).mean(axis=(-2, -1))
    ties = (x[..., :, None] == y[..., None, :]).mean(axis=(-2, -1))
    return greater + ties / 2


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """rliable's probability that a run of X scores higher than a run of Y (Mann-Whitney U / (n m))."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return float(sps.mannwhitneyu(x, y).statistic / (len(x) * len(y)))


def probability_of_improvement_ci(x: np.ndarray, y: np.ndarray) -> Interval | None:
    """Stratified percentile-bootstrap CI of P(X > Y): each curve's seeds resampled on their own."""
    ci = stratified_bootstrap([x, y], _improvement)
    return None if ci is None else (float(ci[0]), float(ci[1]))


def performance_profile(scores: np.ndarray, taus: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """rliable's score distribution: the share of runs scoring above each tau, and its stratified
    percentile-bootstrap band (None with one seed). Returns (shares, band of shape (2, len(taus)))."""
    scores = np.asarray(scores, dtype=float)
    shares = (scores[:, None] > taus[None, :]).mean(axis=0)
    band = stratified_bootstrap([scores], lambda a: (a[..., None] > taus).mean(axis=1))
    return shares, band


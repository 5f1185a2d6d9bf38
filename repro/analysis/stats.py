"""The statistics behind the figures and the report, as small pure functions of numpy arrays.

Seeds are few (3 in the specs). The figures' bands, the online outcomes' intervals and the report's
verdicts rest on Student's t interval of the seed mean (`t_mean_ci`; Welch's for differences, in
repro.analysis.intervals), which covers honestly at 3 seeds where a percentile bootstrap spans about
the seeds' [min, max]. The stratified bootstrap (scipy.stats.bootstrap, method "percentile",
vectorized, one generator seeded by BOOTSTRAP_SEED, each curve's seeds resampled on their own as
rliable does) serves rliable's aggregates only: seed 0 of one method shares nothing with seed 0 of
another but a number.
"""

from collections.abc import Callable, Sequence

import numpy as np
from scipy import stats as sps
from scipy.stats import bootstrap

BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0
CI_LEVEL = 0.95
FINAL_FRACTION = 0.1  # "final reward" = mean over the last 10% of a run's training steps
GRID_POINTS = 200

Interval = tuple[float, float]


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean of the last `window` points (fewer at the start).

    Trailing, not centred, so a smoothed curve never "knows" rewards logged later: steps-to-threshold
    read off it cannot be earlier than the data allow.
    """
    values = np.asarray(values, dtype=float)
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    sums = np.cumsum(np.insert(values, 0, 0.0))
    ends = np.arange(1, len(values) + 1)
    starts = np.maximum(ends - window, 0)
    return (sums[ends] - sums[starts]) / (ends - starts)


def align(curves: Sequence[tuple[np.ndarray, np.ndarray]], points: int = GRID_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Seeds' (timesteps, values) curves linearly interpolated onto one grid over their common span.

    Seeds log at different steps once NaN rows (no episode ended) are dropped, so averaging row by
    row would mix different training times. Returns (grid, matrix of shape seeds x grid).
    """
    if not curves or any(len(x) == 0 for x, _ in curves):
        raise ValueError("every curve needs at least one point")
    start = max(float(x[0]) for x, _ in curves)
    stop = min(float(x[-1]) for x, _ in curves)
    if start > stop:
        raise ValueError(f"curves share no span of timesteps (latest start {start:g} > earliest end {stop:g})")
    grid = np.linspace(start, stop, points) if stop > start else np.array([start])
    return grid, np.array([np.interp(grid, x, y) for x, y in curves])


def stratified_bootstrap(
    groups: Sequence[np.ndarray],
    statistic: Callable[..., np.ndarray],
    resamples: int = BOOTSTRAP_RESAMPLES,
    level: float = CI_LEVEL,
    seed: int = BOOTSTRAP_SEED,
) -> np.ndarray | None:
    """Percentile CI of `statistic` with each group's seeds (axis 0) resampled on their own
    (scipy.stats.bootstrap, which resamples each of several samples independently).

    `statistic(*samples)` gets one array per group of shape (resamples, seeds, ...) and returns
    shape (resamples, ...). None when a group has a single seed: one seed says nothing about spread.
    Returns an array whose first axis is (low, high).
    """
    arrays = [np.asarray(g, dtype=float) for g in groups]
    if any(len(a) < 2 for a in arrays):
        return None

    def on_scipy_axes(*samples: np.ndarray, axis: int) -> np.ndarray:
        """scipy hands each sample as (..., resamples, seeds) and wants (..., resamples) back."""
        assert axis == -1
        return np.moveaxis(statistic(*(np.moveaxis(s, (-2, -1), (0, 1)) for s in samples)), 0, -1)

    result = bootstrap(arrays, on_scipy_axes, n_resamples=resamples, confidence_level=level, method="percentile",
                       rng=np.random.default_rng(seed), vectorized=True, axis=0)
    return np.array(result.confidence_interval)


def t_mean_ci(values: np.ndarray, level: float = CI_LEVEL, axis: int = -1) -> np.ndarray:
    """Student's t interval of the mean along `axis` (shape (2, ...): low, high). Seeds that all agree
    give the point itself; fewer than 2 give nan."""
    x = np.asarray(values, dtype=float)
    mean, n = x.mean(axis=axis), x.shape[axis]
    if n < 2:
        return np.full((2, *np.shape(mean)), np.nan)
    se = x.std(axis=axis, ddof=1) / np.sqrt(n)
    with np.errstate(invalid="ignore", divide="ignore"):
        low, high = sps.t.interval(level, n - 1, loc=mean, scale=se)
    return np.array([np.where(se == 0, mean, low), np.where(se == 0, mean, high)])


def mean_ci(values: np.ndarray) -> Interval | None:
    """95% t interval of the mean over seeds (values: one number per seed); None for one seed."""
    if len(values) < 2:
        return None
    low, high = t_mean_ci(values)
    return float(low), float(high)


def curve_ci(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Pointwise 95% t interval of the seed mean of aligned curves (seeds x grid), for the shaded band."""
    if len(matrix) < 2:
        return None
    low, high = t_mean_ci(matrix, axis=0)
    return low, high


def steps_to_threshold(timesteps: np.ndarray, smoothed: np.ndarray, threshold: float) -> float | None:
    """First training step at which a smoothed curve reaches `threshold`, None if it never does.

    Linear interpolation between the last point below and the first at or above the threshold, so
    the answer does not jump by a whole logging interval when the threshold moves a little.
    """
    timesteps, smoothed = np.asarray(timesteps, dtype=float), np.asarray(smoothed, dtype=float)
    above = np.flatnonzero(smoothed >= threshold)
    if len(above) == 0:
        return None
    i = int(above[0])
    if i == 0:
        return float(timesteps[0])
    x0, x1, y0, y1 = timesteps[i - 1], timesteps[i], smoothed[i - 1], smoothed[i]
    return float(x0 + (threshold - y0) / (y1 - y0) * (x1 - x0))


def final_mean(timesteps: np.ndarray, values: np.ndarray, fraction: float = FINAL_FRACTION) -> float:
    """Mean of the points in the last `fraction` of the run's steps (the last point is always in)."""
    timesteps, values = np.asarray(timesteps, dtype=float), np.asarray(values, dtype=float)
    if len(values) == 0:
        raise ValueError("an empty curve has no final value")
    return float(values[timesteps >= timesteps[-1] * (1 - fraction)].mean())


def value_at(timesteps: np.ndarray, values: np.ndarray, step: float) -> float:
    """A curve's value at `step` (linear interpolation; held flat outside the logged span)."""
    return float(np.interp(step, np.asarray(timesteps, dtype=float), np.asarray(values, dtype=float)))

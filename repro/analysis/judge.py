"""The three-way rule: does a check hold, fail, or do the runs not decide it, and how many seeds would.

Every check is an estimate (a weighted sum of curves' seed means: one curve's mean, a difference of
two, a difference of two figures' gains) with its Welch-Satterthwaite t interval, against a bound on
a claimed side (or inside +-margin, for "the same"). holds: the interval lies on the claimed side;
fails: wholly on the other; undecided: otherwise. A number known only as a bound (steps of a seed
that never reached the threshold count its last step) can only move one way, so an outcome that
such a move could overturn is undecided: longer runs, not more seeds, would decide it.
"""

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import stats as sps

from repro.analysis.intervals import contrast_ci
from repro.analysis.stats import Interval

HOLDS, FAILS, UNDECIDED = "holds", "fails", "undecided"
REPRODUCED, NOT_REPRODUCED = "reproduced", "not reproduced"
MARKS = {HOLDS: "x", FAILS: " ", UNDECIDED: "?"}


@dataclass(frozen=True)
class Contrast:
    """sum(w_i mean(groups_i)): the estimate a check is about. `may_be_higher` / `may_be_lower`: some
    group's values are bounds (censored), so the true estimate can lie on that side."""

    groups: tuple[np.ndarray, ...]
    weights: tuple[float, ...]
    may_be_higher: bool = False
    may_be_lower: bool = False

    @property
    def estimate(self) -> float:
        return float(sum(w * g.mean() for w, g in zip(self.weights, self.groups)))

    def interval(self, level: float) -> Interval | None:
        return contrast_ci(self.groups, self.weights, level)

    def at_seeds(self, seeds: int, level: float) -> float:
        """Half-width of the interval if every group had `seeds` seeds with the spread it has now."""
        parts = np.array([w * w * g.var(ddof=1) / seeds for w, g in zip(self.weights, self.groups)])
        se2 = float(parts.sum())
        if se2 == 0:
            return 0.0
        df = se2 ** 2 / float(np.sum(parts ** 2) / (seeds - 1))
        return float(sps.t.ppf(0.5 + level / 2, df)) * np.sqrt(se2)


@dataclass(frozen=True)
class Bound:
    """What the estimate is claimed to be: `side` 'above' or 'below' `value`, or (side None) inside
    [-value, +value]. `scaled` moves its margin (value - base), for the sensitivity."""

    side: str | None
    value: float
    base: float = 0.0  # the bound at zero margin (0 for a difference, the fixed number of a behaviour check)

    def scaled(self, factor: float) -> "Bound":
        return Bound(self.side, self.base + factor * (self.value - self.base), self.base)

    def text(self) -> str:
        if self.side is None:
            return f"within +-{number_text(self.value)}"
        return f"{'>' if self.side == 'above' else '<'} {number_text(self.value)}"


def outcome(low: float, high: float, bound: Bound, may_be_higher: bool = False, may_be_lower: bool = False) -> str:
    """The three-way rule on an interval [low, high]; a censored estimate that could move to the other
    outcome is undecided."""
    if bound.side is None:
        m = bound.value
        result = HOLDS if -m < low and high < m else FAILS if high < -m or low > m else UNDECIDED
        return UNDECIDED if (may_be_higher or may_be_lower) and result != UNDECIDED else result
    above = bound.side == "above"
    if (low > bound.value) if above else (high < bound.value):
        result = HOLDS
    elif (high < bound.value) if above else (low > bound.value):
        result = FAILS
    else:
        return UNDECIDED
    toward_holding = may_be_higher if above else may_be_lower
    toward_failing = may_be_lower if above else may_be_higher
    return UNDECIDED if (result == FAILS and toward_holding) or (result == HOLDS and toward_failing) else result


def seeds_needed(contrast: Contrast, bound: Bound, level: float, most: int) -> int | None:
    """Seeds per curve at which the observed spread would decide the check (None: more than `most`)."""
    d = contrast.estimate
    if bound.side is None:
        distance = abs(abs(d) - bound.value)
    else:
        distance = abs(d - bound.value)
    if distance == 0:
        return None
    for seeds in range(max(len(g) for g in contrast.groups) + 1, most + 1):
        if contrast.at_seeds(seeds, level) < distance:
            return seeds
    return None


@dataclass
class CheckResult:
    """One judged check, as REPORT.md and REPORT.csv list it."""

    part: str  # reward or behaviour
    what: str  # the compared quantity, in words and numbers
    words: str  # the paper's words it rests on
    estimate: float | None
    interval: Interval | None
    bound: Bound | None
    outcome: str
    sensitivity: dict[float, str] = field(default_factory=dict)
    seeds: int | None = None  # seeds per curve that would decide it (undecided only); None: more than most
    note: str = ""  # why undecided without seeds (1 seed, censored, no replay), or where the numbers come from
    figure: str | None = None
    leaning: str = ""  # the outcome at the point estimate: which way those seeds would likely decide it

    def text(self) -> str:
        number = "n/a" if self.estimate is None else number_text(self.estimate)
        ci = "" if self.interval is None else f" [{number_text(self.interval[0])}, {number_text(self.interval[1])}]"
        bound = "" if self.bound is None else f" {self.bound.text()}"
        return f"{self.what} = {number}{ci}{bound}"

    def seeds_text(self, most: int) -> str:
        if self.outcome != UNDECIDED:
            return ""
        if "censored" in self.note or self.estimate is None or self.interval is None:
            return self.note
        if self.seeds is None and self.interval[0] == self.interval[1]:
            return "no spread and on the bound: more seeds alike cannot decide it"
        if not self.seeds:
            return f"more than {most} seeds"
        return f"{self.seeds} seeds per curve would decide it (the estimate lies where it {self.leaning})"


def judged(part: str, what: str, words: str, contrast: Contrast, bound: Bound, level: float, most: int,
           factors: Sequence[float], note: str = "", figure: str | None = None) -> CheckResult:
    """A check's outcome at its margin and at each sensitivity factor, and the seeds that would decide it."""
    interval = contrast.interval(level)
    if interval is None:
        return CheckResult(part, what, words, contrast.estimate, None, bound, UNDECIDED,
                           dict.fromkeys(factors, UNDECIDED), None, note or "1 seed: no interval", figure)
    flags = dict(may_be_higher=contrast.may_be_higher, may_be_lower=contrast.may_be_lower)
    result = outcome(*interval, bound, **flags)
    sensitivity = {f: outcome(*interval, bound.scaled(f), **flags) for f in factors}
    censored = contrast.may_be_higher or contrast.may_be_lower
    seeds = seeds_needed(contrast, bound, level, most) if result == UNDECIDED and not censored else None
    if result == UNDECIDED and censored:
        note = (note + "; " if note else "") + "censored: a seed never reached the threshold, longer runs decide it"
    leaning = outcome(contrast.estimate, contrast.estimate, bound)
    return CheckResult(part, what, words, contrast.estimate, interval, bound, result, sensitivity, seeds, note, figure,
                       leaning)


def undecided(part: str, what: str, words: str, note: str, factors: Sequence[float], figure: str | None = None
              ) -> CheckResult:
    """A check with no numbers to judge (no replay, a missing curve): undecided, saying why."""
    return CheckResult(part, what, words, None, None, None, UNDECIDED, dict.fromkeys(factors, UNDECIDED), None,
                       note, figure)


def verdict(outcomes: Iterable[str]) -> str | None:
    """Every check holds: reproduced; any fails: not reproduced; else undecided (None: no checks)."""
    outcomes = list(outcomes)
    if not outcomes:
        return None
    return NOT_REPRODUCED if FAILS in outcomes else REPRODUCED if all(o == HOLDS for o in outcomes) else UNDECIDED


def combined(*parts: str | None) -> str:
    """The claims file's combined rule: the same three-way rule over the parts' verdicts."""
    given = [p for p in parts if p is not None]
    mapped = [{REPRODUCED: HOLDS, NOT_REPRODUCED: FAILS}.get(p, UNDECIDED) for p in given]
    return verdict(mapped) or UNDECIDED


def number_text(x: float) -> str:
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.3g}"

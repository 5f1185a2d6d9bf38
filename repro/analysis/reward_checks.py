"""Reward checks of the claims file on training curves: each curve's seeds' final reward, early reward
and steps to its compared curve's own threshold, judged by the three-way rule (repro.analysis.judge)."""

from dataclasses import dataclass

import numpy as np

from repro.analysis import stats
from repro.analysis.claims import ClaimsFile, RewardCheck
from repro.analysis.judge import Bound, CheckResult, Contrast, judged, undecided
from repro.analysis.results import FigureRuns, Group, SeedCurve
from repro.sim.robots import load_robot

PART = "reward"


@dataclass(frozen=True)
class Curve:
    """One curve's per-seed numbers (arrays: one entry per complete seed)."""

    group: Group
    final: np.ndarray
    final_len: np.ndarray
    start: np.ndarray
    early: np.ndarray
    smoothed: tuple[np.ndarray, ...]


def curves(runs: FigureRuns, early_fraction: float) -> dict[str, Curve]:
    """Every curve of a figure with its seeds' final and early rewards (smoothed as the figure is)."""
    out = {}
    for g in runs.groups:
        smoothed = tuple(stats.moving_average(s.reward, runs.window) for s in g.seeds)
        out[g.label] = Curve(
            g, np.array([stats.final_mean(s.timesteps, s.reward) for s in g.seeds]),
            np.array([stats.final_mean(s.timesteps, s.ep_len) for s in g.seeds]),
            np.array([s.reward[0] for s in g.seeds]),
            np.array([stats.value_at(s.timesteps, y, early_fraction * runs.steps) for s, y in zip(g.seeds, smoothed)]),
            smoothed)
    return out


def own_threshold(curve: Curve, fraction: float) -> float:
    """A curve's own threshold: its first logged reward + `fraction` of its rise to its final reward."""
    start, final = float(curve.start.mean()), float(curve.final.mean())
    return start + fraction * (final - start)


def steps_to(curve: Curve, threshold: float) -> tuple[np.ndarray, int]:
    """Each seed's steps to `threshold` (one that never reaches it counts its last step) and how many never did."""
    reached = [stats.steps_to_threshold(s.timesteps, y, threshold) for s, y in zip(curve.group.seeds, curve.smoothed)]
    steps = np.array([r if r is not None else s.timesteps[-1] for r, s in zip(reached, curve.group.seeds)])
    return steps, sum(r is None for r in reached)


def rises(curve: Curve) -> bool:
    return float(curve.final.mean()) > float(curve.start.mean())


def _values(quantity: str, a: Curve, b: Curve, fraction: float) -> tuple[np.ndarray, np.ndarray, int, int, str]:
    if quantity == "steps":
        # b's own threshold; a b that never rises reaches no reward above its start: then a's threshold
        # (the callers judge no steps where neither rises)
        owner = b if rises(b) else a
        threshold = own_threshold(owner, fraction)
        (sa, ca), (sb, cb) = steps_to(a, threshold), steps_to(b, threshold)
        return sa, sb, ca, cb, f"steps to {owner.group.label}'s own threshold {_num(threshold)}"
    values = {"final": (a.final, b.final, "final reward"), "early": (a.early, b.early, "reward at first")}[quantity]
    return values[0], values[1], 0, 0, values[2]


def _bound(check: RewardCheck, ref: float, degrees: dict[str, float]) -> Bound:
    margin = degrees[check.degree] * abs(ref)
    if check.degree == "same" and check.side is None:
        return Bound(None, margin)
    if check.degree == "same":  # non-inferiority: a is not below (above) b by more than the margin
        return Bound(check.side, -margin if check.side == "above" else margin)
    return Bound(check.side, margin if check.side == "above" else -margin)


def compare_pairs(check: RewardCheck, figure: str, data: dict[str, Curve], claims: ClaimsFile) -> list[CheckResult]:
    """a - b of the check's quantity for each pair against the margin its degree gives of b's own value."""
    s, degrees = claims.settings, claims.degrees.model_dump()
    out = []
    for a_label, b_label in check.pairs:
        what = f"{figure}: {a_label} - {b_label}"
        if a_label not in data or b_label not in data:
            out.append(undecided(PART, what, check.words, f"{figure} has no curve {a_label} or {b_label}",
                                 s.sensitivity, figure))
            continue
        a, b = data[a_label], data[b_label]
        if check.quantity == "steps" and not (rises(a) or rises(b)):
            out.append(undecided(PART, f"{what}, steps to a threshold", check.words,
                                 "neither curve rises above its first logged reward: no threshold to reach",
                                 s.sensitivity, figure))
            continue
        va, vb, ca, cb, name = _values(check.quantity, a, b, s.threshold_fraction)
        contrast = Contrast((va, vb), (1.0, -1.0), may_be_higher=ca > 0, may_be_lower=cb > 0)
        ref = float(vb.mean())
        bound = _bound(check, ref, degrees)
        margin = f"{degrees[check.degree]:g} x |{b_label}'s {_num(ref)}|" if check.degree != "plain" else "0"
        out.append(judged(PART, f"{what}, {name} (margin {check.degree}: {margin})", check.words, contrast, bound,
                          s.level, s.most_seeds, s.sensitivity, figure=figure))
    return out


def gain_is_larger(check: RewardCheck, data: dict[str, dict[str, Curve]], claims: ClaimsFile) -> list[CheckResult]:
    """b's relative lead in steps over a, (b - a) / b, in the first figure minus that in the second;
    each figure's b mean is held fixed as the scale, so the difference is a contrast of four curves' means."""
    s = claims.settings
    (a_label, b_label), (first, second) = check.pairs[0], check.figures
    what = f"gain in steps (b - a) / b of {b_label} over {a_label}: {first} - {second}"
    if any(f not in data or a_label not in data[f] or b_label not in data[f] for f in (first, second)):
        return [undecided(PART, what, check.words, "a figure lacks a curve", s.sensitivity)]
    flat = [f for f in (first, second) if not (rises(data[f][a_label]) or rises(data[f][b_label]))]
    if flat:
        return [undecided(PART, what, check.words, f"in {', '.join(flat)} neither curve rises above its first "
                          "logged reward: no threshold to reach", s.sensitivity)]
    groups, weights, higher, lower = [], [], False, False
    for figure, sign in ((first, 1.0), (second, -1.0)):
        a, b = data[figure][a_label], data[figure][b_label]
        sa, sb, ca, cb, _ = _values("steps", a, b, s.threshold_fraction)
        scale = float(sb.mean())
        groups += [sb, sa]
        weights += [sign / scale, -sign / scale]
        # a censored value is too low: a censored b understates its figure's gain, a censored a overstates it
        higher |= (cb > 0) if sign > 0 else (ca > 0)
        lower |= (ca > 0) if sign > 0 else (cb > 0)
    contrast = Contrast(tuple(groups), tuple(weights), may_be_higher=higher, may_be_lower=lower)
    bound = Bound("above", claims.degrees.model_dump()[check.degree])
    return [judged(PART, what, check.words, contrast, bound, s.level, s.most_seeds, s.sensitivity)]


def learned_step(seed: SeedCurve, window: int, baseline: float, length: float) -> float | None:
    """First logged step at which the smoothed episode length >= `length` (the robot survives the
    episode) and the smoothed reward exceeds `baseline` (the untrained policy's); None if never."""
    lengths = stats.moving_average(seed.ep_len, window)
    reward = stats.moving_average(seed.reward, window)
    hits = np.flatnonzero((lengths >= length) & (reward > baseline))
    return float(seed.timesteps[hits[0]]) if len(hits) else None


def gaits_learned_within_budget(check: RewardCheck, figure: str, runs: FigureRuns, data: dict[str, Curve],
                                claims: ClaimsFile) -> list[CheckResult]:
    """Per gait: the seeds' mean step at which the gait is learned (a seed that never learns counts its
    last step, so it is a bound) below the budget of its robot's number of feet."""
    s, out = claims.settings, []
    for group in runs.groups:
        feet = str(len(load_robot(group.configs[0].robot).feet))
        what = f"{figure} {group.label}: steps to learned"
        if feet not in check.budget_by_feet:
            out.append(undecided(PART, what, check.words, f"no budget for a robot with {feet} feet", s.sensitivity,
                                 figure))
            continue
        budget = check.budget_by_feet[feet]
        baseline = float(data[group.label].start.mean())
        steps = [learned_step(seed, runs.window, baseline, s.learned_length) for seed in group.seeds]
        values = np.array([x if x is not None else seed.timesteps[-1] for x, seed in zip(steps, group.seeds)])
        never = sum(x is None for x in steps)
        note = f"{never} of {len(steps)} seeds never learned (counted at their last step)" if never else ""
        contrast = Contrast((values,), (1.0,), may_be_higher=never > 0)
        out.append(judged(PART, f"{what} ({len(steps) - never} of {len(steps)} seeds learned)", check.words,
                          contrast, Bound("below", budget, budget), s.level, s.most_seeds, s.sensitivity, note,
                          figure))
    return out


def _num(x: float) -> str:
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.3g}"

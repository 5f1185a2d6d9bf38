"""`repro report`: claim by claim, do our cached runs reproduce the paper? (REPORT.md + REPORT.csv)

Every number is computed here from the caches, through the same loaders as the figures. A claim is
judged only on complete full-length runs; shortened (smoke) runs give numbers labelled
"smoke only" and never earn "reproduced". The rules are constants below and are printed in the
report, so a reader can check each verdict by hand from the numbers beside it.
"""

import csv
import io
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from repro import paths
from repro.analysis import adaptation, stats
from repro.analysis.plots import (
    ONLINE_OUTCOMES,
    FigureRanges,
    FigureRuns,
    Range,
    SeedCurve,
    load_curves,
    load_online,
    load_ranges,
    online_outcome,
)
from repro.errors import ReproError
from repro.files import atomic_write_text
from repro.harness.cache import run_folders
from repro.harness.spec import LITERAL, Spec, figure_names, load_profiles, load_spec
from repro.sim.robots import load_robot

THRESHOLD_FRACTION = 0.8  # threshold = lowest start + 80% of the way to the best final reward
SAME_TOL = 0.10  # "almost the same": final rewards within 10% of the figure's reward span
SAME_RATIO = (2 / 3, 3 / 2)  # ... and steps to threshold within a factor 1.5 of each other
MUCH_LOWER = 0.25  # "much lower": at least 25% of the span below
FAR_FEWER = 1.5  # "far fewer steps": the other method needs at least 1.5x as many
SLOWER = 1.5  # Fig. 7 "markedly slower": at least 1.5x the steps of k_b 0.5 and 1
EARLY_FRACTION = 0.1  # Fig. 7 "fast at first": reward at 10% of the training steps
LEARNED_EP_LEN = 950.0  # of 1000 steps: the robot survives (nearly) the full episode
# paper Sec. V.B: steps within which every gait is learned, by the robot's number of feet (any biped's
# table, torsion_biped's too, gets the biped's budget)
BUDGETS = {2: 1_000_000, 4: 3_000_000}
# paper Sec. V.C: the biped's motions (a gait's name after its robot's: torsion_biped_hop is a hop) whose
# adaptation ranges are narrower, and those they are narrower than
NARROW = ("march_walk", "jump", "hop")
WIDE = ("walk", "level_walk")

REPRODUCED, NOT_REPRODUCED, NOT_YET_RUN, SMOKE_ONLY = "reproduced", "not reproduced", "not yet run", "smoke only"
# full-length runs with at least one complete seed per curve, but not all seeds yet
PROVISIONALLY_REPRODUCED, PROVISIONALLY_NOT = "provisionally reproduced", "provisionally not reproduced"
# no check fails, but one needs steps that a curve never reached: longer runs would decide it
UNDECIDED, PROVISIONALLY_UNDECIDED = "undecided", "provisionally undecided"
MARKS = {True: "x", False: " ", None: "?"}  # a check in REPORT.md: holds, fails, undecided


# --- numbers of one curves figure ----------------------------------------------------------------

@dataclass(frozen=True)
class GroupStats:
    """Per-seed numbers of one curve (arrays have one entry per complete seed)."""

    final: np.ndarray
    final_len: np.ndarray
    start: np.ndarray
    steps: np.ndarray  # steps to the threshold; a seed that never reaches it counts its last step
    censored: int  # how many seeds never reached the threshold
    early: np.ndarray


@dataclass(frozen=True)
class FigureStats:
    runs: FigureRuns
    low: float
    best: float
    threshold: float
    groups: dict[str, GroupStats]

    @property
    def span(self) -> float:
        return self.best - self.low


def figure_stats(runs: FigureRuns) -> FigureStats:
    """Final rewards, starts, steps to threshold and early rewards of every curve of a usable figure."""
    smoothed = {g.label: [stats.moving_average(s.reward, runs.window) for s in g.seeds] for g in runs.groups}
    finals = {g.label: np.array([stats.final_mean(s.timesteps, s.reward) for s in g.seeds]) for g in runs.groups}
    starts = {g.label: np.array([s.reward[0] for s in g.seeds]) for g in runs.groups}
    low = min(float(v.mean()) for v in starts.values())
    best = max(float(v.mean()) for v in finals.values())
    threshold = low + THRESHOLD_FRACTION * (best - low)
    groups = {}
    for g in runs.groups:
        reached = [stats.steps_to_threshold(s.timesteps, y, threshold) for s, y in zip(g.seeds, smoothed[g.label])]
        groups[g.label] = GroupStats(
            final=finals[g.label], start=starts[g.label],
            final_len=np.array([stats.final_mean(s.timesteps, s.ep_len) for s in g.seeds]),
            steps=np.array([r if r is not None else s.timesteps[-1] for r, s in zip(reached, g.seeds)]),
            censored=sum(r is None for r in reached),
            early=np.array([stats.value_at(s.timesteps, y, EARLY_FRACTION * runs.steps)
                            for s, y in zip(g.seeds, smoothed[g.label])]),
        )
    return FigureStats(runs, low, best, threshold, groups)


@dataclass(frozen=True)
class Bound:
    """A number computed from steps to threshold, where a seed that never reached the threshold
    counts its last step: its true steps are at least that, so the number is then only a bound.
    `may_be_lower` / `may_be_higher`: the true value can lie on that side of `value`."""

    value: float
    may_be_lower: bool = False
    may_be_higher: bool = False

    @classmethod
    def steps(cls, group: GroupStats) -> "Bound":
        return cls(float(group.steps.mean()), may_be_higher=group.censored > 0)

    def __truediv__(self, other: "Bound") -> "Bound":
        return Bound(self.value / other.value, self.may_be_lower or other.may_be_higher,
                     self.may_be_higher or other.may_be_lower)

    def like(self, value: float) -> "Bound":
        """A statistic that moves with this one (its CI bound): bounded on the same sides."""
        return Bound(value, self.may_be_lower, self.may_be_higher)

    def text(self, digits: int = 2) -> str:
        side = {(False, True): " or more", (True, False): " or less", (True, True): " (bound unknown)"}
        return f"{self.value:.{digits}f}{side.get((self.may_be_lower, self.may_be_higher), '')}"


def at_least(a: Bound, b: Bound | float, strict: bool = False) -> bool | None:
    """a >= b (a > b if strict): True or False when the bounds settle it, None when they cannot."""
    b = b if isinstance(b, Bound) else Bound(b)
    holds = a.value > b.value if strict else a.value >= b.value
    if holds:
        return None if a.may_be_lower or b.may_be_higher else True
    return None if a.may_be_higher or b.may_be_lower else False


def within(a: Bound, low: float, high: float) -> bool | None:
    """low <= a <= high, as settled by the bounds (None: they cannot say)."""
    above, below = at_least(a, low), at_least(Bound(high), a)
    return False if False in (above, below) else None if None in (above, below) else True


# --- claims --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Measure:
    name: str
    value: float | None
    ci: stats.Interval | None = None
    unit: str = ""
    has_ci: bool = True  # False for numbers that get no interval (ratios to the span, counts)

    def text(self) -> str:
        if self.value is None:
            return "n/a"
        if not self.has_ci:
            return f"{_num(self.value)}{self.unit}"
        ci = "1 seed, no CI" if self.ci is None else f"95% CI [{_num(self.ci[0])}, {_num(self.ci[1])}]"
        return f"{_num(self.value)}{self.unit} ({ci})"


@dataclass(frozen=True)
class Check:
    rule: str
    passed: bool | None  # None: undecided (it needs steps a curve never reached)
    figure: str | None = None  # the one figure whose runs alone decide it (None: several figures')
    # the part of `figure` (a Fig. 12 gait) whose runs alone decide it, when they are all there: a failure is final
    complete_part: str | None = None


@dataclass
class Result:
    verdict: str
    source: str
    measures: list[Measure] = field(default_factory=list)
    checks: list[Check] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    commits: set[str] = field(default_factory=set)


@dataclass(frozen=True)
class Claim:
    number: int
    text: str
    evidence: str
    figures: tuple[str, ...]
    rule: str
    judge: Callable[[dict[str, Any]], tuple[list[Measure], list[Check]]]


def _num(x: float) -> str:
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.3g}"


def _steps(b: Bound) -> str:
    return f"{_num(b.value)}{' or more' if b.may_be_higher else ''}"


def _cell(text: str) -> str:
    """A markdown table cell: a '|' in it (as in |a - b|) would end the cell."""
    return text.replace("|", "\\|")


def _checks(*items: Check | None) -> list[Check]:
    """The checks that apply: a check on a CI is None (skipped) when a curve has one seed."""
    return [c for c in items if c is not None]


def _groups(s: FigureStats, *labels: str) -> list[GroupStats]:
    """The named curves of a figure; a spec without them cannot be judged against the paper."""
    absent = [label for label in labels if label not in s.groups]
    if absent:
        raise ReproError(
            f"{s.runs.figure}: the report needs the curves {', '.join(labels)} but the spec has no "
            f"{', '.join(absent)} (it has {', '.join(s.groups)}); "
            f"restore the paper's grid in experiments/{s.runs.figure}.toml"
        )
    return [s.groups[label] for label in labels]


def _claim1(data: dict[str, FigureStats]) -> tuple[list[Measure], list[Check]]:
    measures, checks = [], []
    for fig, s in data.items():
        inl, ro = _groups(s, "INL", "INL-RO")
        diff = float(inl.final.mean() - ro.final.mean())
        ratio = Bound.steps(ro) / Bound.steps(inl)
        measures += [
            Measure(f"{fig}: final reward INL - INL-RO", diff, stats.difference_ci(inl.final, ro.final)),
            Measure(f"{fig}: |INL - INL-RO| / reward span", abs(diff) / s.span, has_ci=False),
            Measure(f"{fig}: steps to threshold INL-RO / INL", ratio.value, stats.ratio_ci(ro.steps, inl.steps)),
        ]
        checks += [
            Check(f"{fig}: |final INL - INL-RO| = {_num(abs(diff))} <= {SAME_TOL:g} x span ({_num(SAME_TOL * s.span)})",
                  abs(diff) <= SAME_TOL * s.span, fig),
            Check(f"{fig}: steps ratio INL-RO / INL = {ratio.text()} in [{SAME_RATIO[0]:.2f}, {SAME_RATIO[1]:.2f}]",
                  within(ratio, *SAME_RATIO), fig),
        ]
    return measures, checks


def _claim2(data: dict[str, FigureStats]) -> tuple[list[Measure], list[Check]]:
    measures, checks = [], []
    for fig, s in data.items():
        iml, ro = _groups(s, "IML", "IML-RO")
        gap = float(ro.final.mean() - iml.final.mean())
        ci = stats.difference_ci(ro.final, iml.final)
        measures += [
            Measure(f"{fig}: final reward IML-RO - IML", gap, ci),
            Measure(f"{fig}: (IML-RO - IML) / reward span", gap / s.span, has_ci=False),
            Measure(f"{fig}: IML final episode length (1000 = never falls: standing still survives)",
                    float(iml.final_len.mean()), stats.mean_ci(iml.final_len)),
        ]
        checks += _checks(
            Check(f"{fig}: IML-RO - IML = {_num(gap)} >= {MUCH_LOWER:g} x span ({_num(MUCH_LOWER * s.span)})",
                  gap >= MUCH_LOWER * s.span, fig),
            ci and Check(f"{fig}: final IML-RO - IML, 95% CI lower bound {_num(ci[0])} > 0", ci[0] > 0, fig),
        )
    return measures, checks


def _claim3(data: dict[str, FigureStats]) -> tuple[list[Measure], list[Check]]:
    measures, checks, ratios = [], [], {}
    for fig, s in data.items():
        inl, ro = _groups(s, "INL", "IML-RO")
        ratios[fig] = ratio = Bound.steps(ro) / Bound.steps(inl)
        ratio_ci = stats.ratio_ci(ro.steps, inl.steps)
        diff = float(inl.final.mean() - ro.final.mean())
        diff_ci = stats.difference_ci(inl.final, ro.final)
        measures += [
            Measure(f"{fig}: steps to threshold IML-RO / INL", ratio.value, ratio_ci, "x"),
            Measure(f"{fig}: final reward INL - IML-RO", diff, diff_ci),
        ]
        checks += _checks(
            Check(f"{fig}: steps ratio IML-RO / INL = {ratio.text()} >= {FAR_FEWER:g}", at_least(ratio, FAR_FEWER), fig),
            ratio_ci and Check(f"{fig}: steps ratio, 95% CI lower bound {ratio.like(ratio_ci[0]).text()} > 1",
                               at_least(ratio.like(ratio_ci[0]), 1.0, strict=True), fig),
            Check(f"{fig}: final INL - IML-RO = {_num(diff)} > 0", diff > 0, fig),
            diff_ci and Check(f"{fig}: final INL - IML-RO, 95% CI lower bound {_num(diff_ci[0])} > 0", diff_ci[0] > 0,
                              fig),
        )
    if {"fig5", "fig6"} <= set(ratios):
        checks.append(Check(f"quadruped gain larger: ratio fig6 {ratios['fig6'].text()} > fig5 {ratios['fig5'].text()}",
                            at_least(ratios["fig6"], ratios["fig5"], strict=True)))
    return measures, checks


def _claim4(data: dict[str, FigureStats]) -> tuple[list[Measure], list[Check]]:
    s = data["fig7"]
    wanted = ("0.1", "0.3", "0.5", "1", "1.2", "1.5")
    g = dict(zip(wanted, _groups(s, *(f"k_b = {k}" for k in wanted))))
    measures = []
    for k, group in g.items():
        never = f" ({group.censored} seed(s) never reached it)" if group.censored else ""
        measures += [
            Measure(f"k_b {k}: final reward", float(group.final.mean()), stats.mean_ci(group.final)),
            Measure(f"k_b {k}: reward at {EARLY_FRACTION:g} x steps", float(group.early.mean()),
                    stats.mean_ci(group.early)),
            Measure(f"k_b {k}: steps to threshold{never}", float(group.steps.mean()), stats.mean_ci(group.steps)),
        ]
    final = {k: float(v.final.mean()) for k, v in g.items()}
    early = {k: float(v.early.mean()) for k, v in g.items()}
    steps = {k: Bound.steps(v) for k, v in g.items()}
    tol = SAME_TOL * s.span
    high_final, high_early = min(final["0.5"], final["1"]), min(early["0.5"], early["1"])
    slower_of = max(steps["0.5"], steps["1"], key=lambda b: b.value)
    high_steps = Bound(SLOWER * slower_of.value, may_be_higher=steps["0.5"].may_be_higher or steps["1"].may_be_higher)
    checks = [
        *(Check(f"k_b {k} converges high: final {_num(final[k])} >= best {_num(s.best)} - {SAME_TOL:g} x span",
                final[k] >= s.best - tol) for k in ("0.5", "1")),
        *(Check(f"k_b {k} converges lower: final {_num(final[k])} <= min(k_b 0.5, 1) {_num(high_final)} - "
                f"{SAME_TOL:g} x span", final[k] <= high_final - tol) for k in ("0.1", "0.3")),
        *(Check(f"k_b {k} fast at first: reward at {EARLY_FRACTION:g} x steps {_num(early[k])} >= min(k_b 0.5, 1) "
                f"{_num(high_early)} - {SAME_TOL:g} x span", early[k] >= high_early - tol) for k in ("0.1", "0.3")),
        *(Check(f"k_b {k} markedly slower: steps {_steps(steps[k])} >= {SLOWER:g} x max(k_b 0.5, 1) "
                f"{_steps(slower_of)}", at_least(steps[k], high_steps)) for k in ("1.2", "1.5")),
    ]
    return measures, checks


def learned_step(seed: SeedCurve, window: int, baseline: float) -> float | None:
    """First step at which the smoothed episode length >= LEARNED_EP_LEN and the smoothed reward
    exceeds `baseline` (the untrained policy's reward); None if never."""
    length = stats.moving_average(seed.ep_len, window)
    reward = stats.moving_average(seed.reward, window)
    hits = np.flatnonzero((length >= LEARNED_EP_LEN) & (reward > baseline))
    return float(seed.timesteps[hits[0]]) if len(hits) else None


def _claim5(data: dict[str, FigureStats]) -> tuple[list[Measure], list[Check]]:
    measures, checks = [], []
    for fig, s in data.items():
        for group in s.runs.groups:
            budget = BUDGETS[len(load_robot(group.configs[0].robot).feet)]
            baseline = float(s.groups[group.label].start.mean())
            steps = [learned_step(seed, s.runs.window, baseline) for seed in group.seeds]
            within = sum(x is not None and x <= budget for x in steps)
            learned = np.array([x for x in steps if x is not None])
            measures.append(Measure(f"{fig} {group.label}: steps to learned ({within} of {len(steps)} seeds within "
                                    f"{budget:,})", float(learned.mean()) if len(learned) else None,
                                    stats.mean_ci(learned), has_ci=len(learned) == len(steps)))
            checks.append(Check(f"{fig} {group.label}: {within} of {len(steps)} seeds learned within {budget:,} steps",
                                within == len(steps), fig))
    return measures, checks


def _widths(data: FigureRanges) -> dict[str, np.ndarray]:
    """Per gait with a measured seed, per seed: ln(high / low) averaged over both knobs (0 for a knob with no range)."""
    out = {}
    for gait in data.gaits:
        seeds = sorted({r.seed for r in data.ranges if r.gait == gait})
        if not seeds:
            continue
        out[gait] = np.array([np.mean([_width(r) for r in data.ranges if r.gait == gait and r.seed == seed])
                              for seed in seeds])
    return out


def _width(r: Range) -> float:
    return float(np.log(r.high / r.low)) if r.feasible else 0.0


def _claim6(data: dict[str, FigureRanges]) -> tuple[list[Measure], list[Check]]:
    d = data["fig12"]
    measures, checks = [], []
    for gait in d.gaits:
        for knob in adaptation.KNOBS:
            mine = [r for r in d.ranges if r.gait == gait and r.knob == knob]
            ok = [r for r in mine if r.feasible]
            lows, highs = np.array([r.low for r in ok]), np.array([r.high for r in ok])
            if ok:
                measures += [Measure(f"{gait} {knob}: low factor", float(lows.mean()), stats.mean_ci(lows)),
                             Measure(f"{gait} {knob}: high factor", float(highs.mean()), stats.mean_ci(highs))]
            checks.append(Check(f"{gait} {knob}: {len(ok)} of {len(mine)} seeds have a range with low <= 1 <= high, "
                                "low < high", bool(mine) and len(ok) == len(mine),
                                "fig12", None if gait in d.unmeasured else gait))
    widths = _widths(d)
    robot_of = {r.gait: r.robot for r in d.ranges}
    motion = {g: g.removeprefix(f"{robot_of[g]}_") for g in widths if len(load_robot(robot_of[g]).feet) == 2}
    narrow = [widths[g] for m in NARROW for g in motion if motion[g] == m]
    wide = [widths[g] for m in WIDE for g in motion if motion[g] == m]
    if len(narrow) < len(NARROW) or len(wide) < len(WIDE):
        checks.append(Check(f"fig12 sources include the biped's {', '.join(NARROW + WIDE)}", False))
        return measures, checks
    diff = float(np.mean([w.mean() for w in wide]) - np.mean([w.mean() for w in narrow]))
    def wide_minus_narrow(*g: np.ndarray) -> np.ndarray:  # each gait's seeds resampled on their own
        gait_means = [a.mean(axis=1) for a in g]
        return np.mean(gait_means[:len(wide)], axis=0) - np.mean(gait_means[len(wide):], axis=0)

    ci = stats.stratified_bootstrap(wide + narrow, wide_minus_narrow)
    interval = None if ci is None else (float(ci[0]), float(ci[1]))
    for gait, w in widths.items():
        measures.append(Measure(f"{gait}: ln(high/low), mean of both knobs", float(w.mean()), stats.mean_ci(w)))
    measures.append(Measure("ln-width walk & level walk minus march walk, jump & hop", diff, interval))
    checks += _checks(
        Check(f"march walk, jump, hop narrower: width difference {diff:.3g} > 0", diff > 0),
        interval and Check(f"width difference, 95% CI lower bound {interval[0]:.3g} > 0", interval[0] > 0),
    )
    return measures, checks


SPAN_TEXT = "span = best final reward in the figure - lowest start (mean first logged reward) of any curve"

CLAIMS = (
    Claim(1, "INL and INL-RO learn almost the same (reference in the observation adds nothing to INL).",
          "Sec. V.A obs. 1; Figs. 5, 6: the INL and INL-RO curves are almost the same.", ("fig5", "fig6"),
          f"In both figures: |final INL - final INL-RO| <= {SAME_TOL:g} x span and steps-to-threshold ratio "
          f"INL-RO / INL within [{SAME_RATIO[0]:.2f}, {SAME_RATIO[1]:.2f}].", _claim1),
    Claim(2, "IML without RO converges to a much lower reward (the robot learns to stand still).",
          "Sec. V.A obs. 2; Figs. 5, 6: the reward of IML converges to a much smaller value than IML-RO.",
          ("fig5", "fig6"),
          f"In both figures: final IML-RO - final IML >= {MUCH_LOWER:g} x span, and its 95% CI lies above 0 "
          "(with >= 2 seeds). The IML episode length is shown (standing still survives the episode) but not judged.",
          _claim2),
    Claim(3, "INL reaches a given reward in far fewer steps than IML-RO, most of all on the quadruped; "
             "INL stays higher after learning.",
          "Sec. V.A obs. 3; Figs. 5, 6: INL spends much fewer time steps to achieve the same reward, "
          "especially for the quadruped; INL maintains a higher reward at the post-learning stage.",
          ("fig5", "fig6"),
          f"In both figures: steps-to-threshold ratio IML-RO / INL >= {FAR_FEWER:g} with 95% CI above 1, and final "
          "INL - final IML-RO > 0 with 95% CI above 0 (CIs with >= 2 seeds); and the ratio is larger in fig6 "
          "(quadruped) than in fig5 (biped).", _claim3),
    Claim(4, "k_b = 0.5 and 1 learn fast and converge high; 0.1 and 0.3 are fast at first, then lower; "
             "1.2 and 1.5 are markedly slower.",
          "Sec. V.A, action bounding; Fig. 7.", ("fig7",),
          f"On seed means (CIs shown, not judged): k_b 0.5 and 1 end within {SAME_TOL:g} x span of the best final "
          f"reward; k_b 0.1 and 0.3 end at least {SAME_TOL:g} x span below the lower of k_b 0.5 and 1, yet at "
          f"{EARLY_FRACTION:g} x the training steps are no more than {SAME_TOL:g} x span below them; k_b 1.2 and 1.5 "
          f"need >= {SLOWER:g} x the steps to threshold of the slower of k_b 0.5 and 1 (a curve that never reaches "
          "the threshold counts its last step: at least that slow; undecided when that bound cannot settle it).",
          _claim4),
    Claim(5, "All biped gaits are learned within 1M steps and all quadruped gaits within 3M steps.",
          "Sec. V.B; Figs. 8, 9: 1 million (biped) and 3 million (quadruped) steps are enough to learn all gaits.",
          ("fig8", "fig9"),
          f"A seed has learned its gait at the first logged step where its smoothed mean episode length is >= "
          f"{LEARNED_EP_LEN:g} of 1000 steps (it survives the episode) and its smoothed reward exceeds the gait's "
          "baseline: the mean first logged reward, i.e. the untrained policy (feedforward plus near-zero random "
          "feedback), since no feedforward-only evaluation is cached. Reproduced if every seed of every gait has "
          f"learned within {BUDGETS[2]:,} (biped) / {BUDGETS[4]:,} (quadruped) steps.", _claim5),
    Claim(6, "Every gait has a feasible adaptation range; biped march walk, jump and hop have narrower ones.",
          "Sec. V.C; Fig. 12: for all gaits a feasible range exists (as low as 0.2, as high as 4); biped march "
          "walking, jumping and hopping have smaller ranges.", ("fig12",),
          "Every gait, knob (period, amplitude) and seed has a range with low <= 1 <= high and low < high; and the mean "
          "log-width ln(high/low) (averaged over both knobs, then seeds, then gaits) of biped walk and level walk "
          "exceeds that of march walk, jump and hop, with a stratified-bootstrap 95% CI (per gait) above 0 when "
          "there are >= 2 seeds.", _claim6),
)


def _load(figure: str, smoke: bool, profile: str = LITERAL) -> FigureRuns | FigureRanges:
    spec = load_spec(figure, profile)
    return load_ranges(spec, smoke) if spec.kind == "adaptation" else load_curves(spec, smoke)


def _prepared(data: FigureRuns | FigureRanges) -> FigureStats | FigureRanges:
    return figure_stats(data) if isinstance(data, FigureRuns) else data


def judge(claim: Claim, cache: dict[tuple[str, bool], Any], profile: str = LITERAL) -> Result:
    """Verdict of one claim under `profile` from the best evidence there is: complete full runs,
    full runs with a seed per curve (provisional), complete smoke runs ('smoke only'), else 'not yet run'."""
    def data(smoke: bool) -> dict[str, Any]:
        loaded = {}
        for f in claim.figures:  # keyed (figure, smoke) for the literal profile, (figure, smoke, profile) otherwise
            key = (f, smoke) if profile == LITERAL else (f, smoke, profile)
            if key not in cache:
                cache[key] = _load(f, smoke, profile)
            loaded[f] = cache[key]
        return loaded

    full, smoke = data(False), data(True)
    missing = [f"{f}: {item}" for f, d in full.items() for item in d.missing]

    def result(source: dict[str, Any], label: str, verdict_of: Callable[[bool | None], str]) -> Result:
        measures, checks = claim.judge({f: _prepared(d) for f, d in source.items()})
        outcomes = [c.passed for c in checks]
        verdict = verdict_of(False if False in outcomes else None if None in outcomes else True)
        return Result(verdict, label, measures, checks, missing, {c for d in source.values() for c in d.commits})

    # Best evidence first: complete full runs, then full runs with a seed per curve, then smoke runs.
    if all(d.complete for d in full.values()):
        return result(full, "full runs", lambda ok: {True: REPRODUCED, None: UNDECIDED}.get(ok, NOT_REPRODUCED))
    def settled(judged: Result) -> Result | None:
        """Every check must hold, so one that fails on a complete figure's runs alone is final."""
        parts: dict[str, list[str]] = {}  # figure -> its complete parts that fail ([] for the whole figure)
        for c in judged.checks:
            if c.passed is False and c.figure and full[c.figure].complete:
                parts.setdefault(c.figure, [])
            elif c.passed is False and c.figure and c.complete_part:
                parts.setdefault(c.figure, []).append(c.complete_part)
        if not parts:
            return None
        named = [f"{f} ({', '.join(sorted(set(p)))})" if p else f for f, p in sorted(parts.items())]
        judged.verdict = NOT_REPRODUCED
        judged.source = f"full runs, incomplete, but {', '.join(named)} complete and failing: final"
        return judged

    if all(d.usable for d in full.values()):
        provisional = result(full, "full runs, incomplete: provisional",
                             lambda ok: {True: PROVISIONALLY_REPRODUCED, None: PROVISIONALLY_UNDECIDED}.get(ok, PROVISIONALLY_NOT))
        return settled(provisional) or provisional
    # A figure without a seed per curve cannot be judged, but a complete one can fail alone, and so can
    # the gaits of an adaptation figure whose sources are all measured.
    judgeable = {f: d for f, d in full.items() if d.complete or isinstance(d, FigureRanges)}
    if judgeable and (final := settled(result(judgeable, "", lambda ok: NOT_YET_RUN))):
        return final
    if all(d.complete for d in smoke.values()):
        return result(smoke, "SHORTENED (smoke) runs", lambda ok: SMOKE_ONLY)
    if all(d.usable for d in smoke.values()):
        return result(smoke, "SHORTENED (smoke) runs, incomplete: provisional", lambda ok: NOT_YET_RUN)
    return Result(NOT_YET_RUN, "none", missing=missing)


# --- writing -------------------------------------------------------------------------------------

def _figure_table(s: FigureStats) -> list[str]:
    runs = s.runs
    lines = [
        f"### {runs.figure}{' (SHORTENED smoke runs)' if runs.smoke else ''}"
        f"{'' if runs.complete else f' - incomplete ({len(runs.missing)} runs not done): provisional'}",
        "",
        f"Reward span {_num(s.low)} to {_num(s.best)}; threshold {_num(s.threshold)} "
        f"(= {_num(s.low)} + {THRESHOLD_FRACTION:g} x span); smoothing: trailing mean of {runs.window} logged "
        f"iterations ({runs.window * runs.steps_per_row:,} steps); {runs.steps:,} steps per run.",
        "",
        "| curve | seeds | final reward | steps to threshold | reward at "
        f"{EARLY_FRACTION:g} x steps | final episode length |",
        "|---|---|---|---|---|---|",
    ]
    for group in runs.groups:
        g = s.groups[group.label]
        never = f", {g.censored} never reached it (counted at last step)" if g.censored else ""
        final, steps, early, length = (Measure("", float(v.mean()), stats.mean_ci(v)).text()
                                       for v in (g.final, g.steps, g.early, g.final_len))
        lines.append(f"| {group.label} | {len(group.seeds)} | {final} | {steps}{never} | {early} | {length} |")
    return lines + [""]


def _markdown(by_profile: dict[str, list[tuple[Claim, Result]]], figures: list[FigureStats],
              online: list[str] = (), made_with: list[str] = ()) -> str:
    results = by_profile[LITERAL]
    others = [p for p in by_profile if p != LITERAL]
    commits = sorted({c for rs in by_profile.values() for _, r in rs for c in r.commits})
    out = [
        "# Claims report: do our runs reproduce the paper?",
        "",
        "Written by `repro report` from the run cache (results/); every number is computed from cached runs "
        "(no number is typed by hand). Commit(s) of the runs used: " + (", ".join(commits) or "none") + ".",
        *(f"Runs made with other library versions than this machine's: {label}." for label in made_with),
        "",
        "## Summary",
        "",
        "| # | claim | figures | verdict | numbers from |" + "".join(f" {p} profile | numbers from |" for p in others),
        "|---|---|---|---|---|" + "---|---|" * len(others),
    ]
    for i, (c, r) in enumerate(results):
        more = "".join(f" **{by_profile[p][i][1].verdict}** | {by_profile[p][i][1].source} |" for p in others)
        out.append(f"| {c.number} | {_cell(c.text)} | {', '.join(c.figures)} | **{r.verdict}** | {r.source} |{more}")
    if others:
        profiles = load_profiles()
        out += ["", "Profiles: the verdict columns are the paper as written (literal) and "
                + "; ".join(f"the {p} profile ({profiles[p].description}; repro/data/profiles.toml)" for p in others)
                + ". Each profile's runs are its own figures (FIG_PROFILE)."]
    out += [
        "",
        "## Definitions",
        "",
        "- Reward per episode: a run's curve.csv, one row per PPO iteration; rows in which no episode ended (NaN) "
        "are dropped. Only complete runs (meta.json status complete, readable curve) are used; "
        "corrupt, partial and missing runs are listed, never used.",
        "- Smoothed curve: trailing moving average over the figure's `[plot] smoothing` logged iterations.",
        f"- Final reward: mean of the unsmoothed rows in the last {stats.FINAL_FRACTION:.0%} of a run's steps, per seed.",
        "- Final episode length: the same mean of curve.csv's episode lengths (steps the robot stayed up, at "
        "most the episode's 1000).",
        f"- Threshold (per figure): lowest start + {THRESHOLD_FRACTION:g} x span, where {SPAN_TEXT} (seed means). "
        "Steps to threshold: first step at which a seed's smoothed curve reaches it (linear interpolation "
        "between logged rows); a seed that never does counts its last step, so its curve's steps (and ratios "
        "built on them) are then only bounds, written 'or more' / 'or less'.",
        f"- 95% CIs: percentile bootstrap over seeds, {stats.BOOTSTRAP_RESAMPLES} resamples, RNG seed "
        f"{stats.BOOTSTRAP_SEED} (reports are reproducible); differences and ratios between curves resample each "
        "curve's seeds independently (stratified). One seed: no CI, and checks on CIs are skipped.",
        "- Effect sizes: difference of final means; ratio of mean steps to threshold.",
        "",
        "## Verdict rules",
        "",
        f"- **{REPRODUCED}**: the full-length runs of every figure the claim uses are complete and every check holds.",
        f"- **{NOT_REPRODUCED}**: those runs are complete and at least one check fails; or some runs are missing, but "
        "a check that one figure's runs alone decide fails on a figure whose runs are all complete (or, for an "
        "adaptation figure, on a gait whose seeds are all measured), which no missing run can change (every check "
        "must hold), even where another figure lacks a whole curve.",
        f"- **{UNDECIDED}**: those runs are complete and no check fails, but at least one (marked [?]) cannot be "
        "decided: it compares steps to threshold, and a curve that never reached the threshold is known only to "
        "need at least its last step (a number written 'or more'); longer runs would decide it.",
        f"- **{SMOKE_ONLY}**: the full runs are incomplete but the shortened (smoke) runs are complete; their numbers "
        "are shown, labelled, and never count as reproduced.",
        f"- **{PROVISIONALLY_REPRODUCED}** / **{PROVISIONALLY_NOT}** / **{PROVISIONALLY_UNDECIDED}**: every curve of the claim has at least one "
        "complete full-length seed, but not all its seeds; the checks are judged on the seeds there are, and the "
        "missing runs are listed.",
        f"- **{NOT_YET_RUN}**: neither is complete; the missing full runs are listed. Numbers, if shown, come from "
        "the runs that are complete and are provisional.",
        "",
        "## Claims",
        "",
    ]
    for i, (claim, r) in enumerate(results):
        out += [
            f"### Claim {claim.number}: {claim.text}",
            "",
            f"- Paper's evidence: {claim.evidence}",
            f"- Rule: {claim.rule}",
            f"- Verdict: **{r.verdict}** (numbers from: {r.source})",
            "",
        ]
        out += _claim_numbers(r)
        for p in others:
            other = by_profile[p][i][1]
            out += [f"#### Claim {claim.number} under the {p} profile", "",
                    f"- Verdict: **{other.verdict}** (numbers from: {other.source})", ""] + _claim_numbers(other)
    if figures:
        out += ["## Numbers per figure", ""]
        for s in figures:
            out += _figure_table(s)
    if online:
        out += ["## Online learning without resets (paper Sec. VI.B)", "",
                "Numbers only: the paper states no measure to judge them by; docs/findings.md holds the "
                "criteria and the verdict.", ""]
        out += [line for summary in online for line in (summary, "")]
    return "\n".join(out).rstrip() + "\n"


def _claim_numbers(r: Result) -> list[str]:
    """A claim's checks, measures and missing runs under one profile, as REPORT.md lists them."""
    out: list[str] = []
    if r.checks:
        out += ["Checks:", ""] + [f"- [{MARKS[c.passed]}] {c.rule}" for c in r.checks] + [""]
    if r.measures:
        out += ["| measure | our number |", "|---|---|"]
        out += [f"| {_cell(m.name)} | {m.text()} |" for m in r.measures] + [""]
    if r.missing:
        out += [f"Full runs not complete ({len(r.missing)}):", ""] + [f"- {m}" for m in r.missing] + [""]
    return out


def _csv(by_profile: dict[str, list[tuple[Claim, Result]]]) -> str:
    handle = io.StringIO()
    writer = csv.writer(handle, lineterminator="\n")
    writer.writerow(["claim", "verdict", "source", "kind", "name", "value", "ci_low", "ci_high", "passed", "profile"])
    for profile, results in by_profile.items():
        for claim, r in results:
            rows = [["check", c.rule, "", "", "", "undecided" if c.passed is None else c.passed] for c in r.checks]
            rows += [["measure", m.name, m.value, *(m.ci or ("", "")), ""] for m in r.measures]
            for row in rows or [["", "", "", "", "", ""]]:
                writer.writerow([claim.number, r.verdict, r.source, *row, profile])
    return handle.getvalue()


def figure_summary(spec: Spec, smoke: bool = False) -> str:
    """One curves spec's numbers as REPORT.md tabulates them, and every curve against the first
    (difference of final rewards, ratio of steps to threshold, difference of final episode lengths,
    95% CIs over seeds): for studies, which no claim judges, and for those where staying up is the
    signal and the reward barely moves (narrow_biped). `repro report FIG` prints it and leaves
    REPORT.md alone."""
    if spec.kind == "online":
        return online_summary(spec, smoke)
    if spec.kind != "curves":
        raise ReproError(f"{spec.path}: kind '{spec.kind}'; `repro report FIG` summarises specs of kind 'curves' "
                         "and 'online' (the ones that train); `repro report` alone judges the derived figures' claims")
    runs = load_curves(spec, smoke)
    lacking = [g.label for g in runs.groups if not g.seeds]
    if len(lacking) == len(runs.groups):
        return (f"### {spec.figure}{' (SHORTENED smoke runs)' if smoke else ''}: no complete run yet for "
                f"{', '.join(lacking)} (`repro status`)")
    runs = replace(runs, groups=tuple(g for g in runs.groups if g.seeds))  # the curves that have numbers
    s = figure_stats(runs)
    lines = _figure_table(s)
    first = runs.groups[0].label
    base = s.groups[first]
    if len(runs.groups) > 1:
        lines += [f"| curve | final reward minus {first}'s | steps to threshold / {first}'s "
                  f"| final episode length minus {first}'s |", "|---|---|---|---|"]
        for group in runs.groups[1:]:
            g = s.groups[group.label]
            diff = Measure("", float(g.final.mean() - base.final.mean()), stats.difference_ci(g.final, base.final))
            ratio = Measure("", float(g.steps.mean() / base.steps.mean()), stats.ratio_ci(g.steps, base.steps))
            longer = Measure("", float(g.final_len.mean() - base.final_len.mean()),
                             stats.difference_ci(g.final_len, base.final_len))
            bound = " (a bound: seeds that never reached the threshold count their last step)" if g.censored or base.censored else ""
            lines.append(f"| {group.label} | {diff.text()} | {ratio.text()}{bound} | {longer.text()} |")
        lines.append("")
    lines += [f"no complete run yet, left out: {label}" for label in lacking]
    lines += [f"not done, left out: {name}" for name in runs.missing]
    return "\n".join(lines).rstrip()


def online_summary(spec: Spec, smoke: bool = False) -> str:
    """An online spec's numbers (Fig. 16): per task, the seed means over the first and the last
    stats.FINAL_FRACTION of the simulated time of the reward per episode, the mean yaw rate and the
    forward distance per minute (95% CIs over seeds), and the falls of each seed."""
    data = load_online(spec, smoke)
    first_last = f"first -> last {stats.FINAL_FRACTION:.0%} of the time"
    lines = [f"### {spec.figure}{' (SHORTENED smoke runs)' if smoke else ''}"
             f"{'' if data.complete else f' - incomplete ({len(data.missing)} runs not done): provisional'}", "",
             f"{data.minutes:.1f} simulated minutes per run; each cell: {first_last}, seed mean [95% CI].", "",
             "| task | seeds | falls per seed | reward per episode | " + " | ".join(
                 f"{label} ({unit})" for _, label, unit, _ in ONLINE_OUTCOMES) + " |",
             "|---|---|---|---|" + "---|" * len(ONLINE_OUTCOMES)]
    for task in data.tasks:
        if not task.seeds:
            lines.append(f"| {task.name} | 0 | - | - |" + " - |" * len(ONLINE_OUTCOMES))
            continue
        cells = [online_outcome(task, field).text() for field in ("reward", *(f for f, *_ in ONLINE_OUTCOMES))]
        falls = ", ".join(str(s.falls) for s in task.seeds)
        lines.append(f"| {task.name} | {len(task.seeds)} | {falls} | " + " | ".join(cells) + " |")
    lines += ["", *(f"not done, left out: {name}" for name in data.missing)]
    return "\n".join(lines).rstrip()


def judged_profiles() -> list[str]:
    """The literal profile, and every other profile with a run folder of a claim's figure."""
    figures = {f for claim in CLAIMS for f in claim.figures}
    return [p for p in load_profiles() if p == LITERAL or any(run_folders(f"{f}_{p}") for f in figures)]


def write_report() -> None:
    """Judge every claim from the caches; write REPORT.md and REPORT.csv into paths.figures_dir()."""
    cache: dict[tuple[str, bool], Any] = {}
    by_profile = {profile: [(claim, judge(claim, cache, profile)) for claim in CLAIMS] for profile in judged_profiles()}
    figures = []
    for figure in dict.fromkeys(key[0] for key in cache if len(key) == 2):
        usable = [cache[figure, smoke] for smoke in (False, True) if cache[figure, smoke].usable]
        if usable and isinstance(usable[0], FigureRuns):
            figures.append(figure_stats(usable[0]))
    out_dir = paths.figures_dir()
    out_dir.mkdir(parents=True, exist_ok=True)
    if not any(r.commits for rs in by_profile.values() for _, r in rs) and (out_dir / "REPORT.md").is_file():
        # after a code change every cached run is stale until retrained: keep the report judged before
        print(f"no current run for any claim (all missing or stale: `repro status`); kept {out_dir / 'REPORT.md'}")
        return
    online = [online_summary(spec) for spec in map(load_spec, figure_names())
              if spec.kind == "online" and run_folders(spec.figure)]
    made_with = sorted({label for data in cache.values() for label in getattr(data, "made_with", ())})
    atomic_write_text(out_dir / "REPORT.md", _markdown(by_profile, figures, online, made_with))
    atomic_write_text(out_dir / "REPORT.csv", _csv(by_profile))
    for profile, rs in by_profile.items():
        for claim, r in rs:
            print(f"claim {claim.number}{'' if profile == LITERAL else f' ({profile} profile)'}: {r.verdict} ({r.source})")
    print(f"wrote {out_dir / 'REPORT.md'} and {out_dir / 'REPORT.csv'}")

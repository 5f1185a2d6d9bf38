"""The numbers of a curves spec (kind 'curves') as REPORT.md and `repro report FIG` tabulate them:
per curve the final reward, its IQM, the early reward and the final episode length, with intervals."""

from dataclasses import replace

from repro.analysis import intervals, reward_checks
from repro.analysis.claims import load_claims
from repro.analysis.results import FigureRuns, load_curves
from repro.harness.spec import Spec


def number(x: float) -> str:
    """Whole numbers from 100 up (rewards, steps), three significant digits below."""
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.3g}"


def with_ci(value: float, ci: tuple[float, float] | None, how: str = "95% CI") -> str:
    """A value and its interval, or that one seed has none."""
    return f"{number(value)} ({'1 seed, no CI' if ci is None else f'{how} [{number(ci[0])}, {number(ci[1])}]'})"


def figure_table(runs: FigureRuns, early_fraction: float) -> list[str]:
    curves = reward_checks.curves(runs, early_fraction)
    lines = [
        f"### {runs.figure}{' (SHORTENED smoke runs)' if runs.smoke else ''}"
        f"{'' if runs.complete else f' - incomplete ({len(runs.missing)} runs not done): provisional'}",
        "",
        f"Smoothing: trailing mean of {runs.window} logged iterations ({runs.window * runs.steps_per_row:,} steps); "
        f"{runs.steps:,} steps per run. Means with t intervals; IQM with a stratified-bootstrap CI (rliable's).",
        "",
        f"| curve | seeds | final reward | final reward IQM | reward at {early_fraction:g} x steps | final episode length |",
        "|---|---|---|---|---|---|",
    ]
    for label, c in curves.items():
        if not len(c.final):
            continue
        final, early, length = (with_ci(float(v.mean()), intervals.mean_interval(v)) for v in (c.final, c.early,
                                                                                                c.final_len))
        iqm = with_ci(intervals.iqm(c.final), intervals.iqm_ci(c.final), "bootstrap")
        lines.append(f"| {label} | {len(c.final)} | {final} | {iqm} | {early} | {length} |")
    return lines + [""]


def curves_summary(spec: Spec, smoke: bool = False) -> str:
    """One curves spec's numbers as REPORT.md tabulates them, and every curve against the first
    (difference of final rewards and of final episode lengths, Welch intervals over seeds): for
    studies, which no claim judges."""
    runs = load_curves(spec, smoke)
    lacking = [g.label for g in runs.groups if not g.seeds]
    if len(lacking) == len(runs.groups):
        return (f"### {spec.figure}{' (SHORTENED smoke runs)' if smoke else ''}: no complete run yet for "
                f"{', '.join(lacking)} (`repro status`)")
    runs = replace(runs, groups=tuple(g for g in runs.groups if g.seeds))  # the curves that have numbers
    early = load_claims().settings.early_fraction
    lines = figure_table(runs, early)
    curves = reward_checks.curves(runs, early)
    first, *rest = curves
    base = curves[first]
    if rest:
        lines += [f"| curve | final reward minus {first}'s | final episode length minus {first}'s |", "|---|---|---|"]
        for label in rest:
            g = curves[label]
            diff = with_ci(float(g.final.mean() - base.final.mean()), intervals.difference_interval(g.final, base.final))
            longer = with_ci(float(g.final_len.mean() - base.final_len.mean()),
                              intervals.difference_interval(g.final_len, base.final_len))
            lines.append(f"| {label} | {diff} | {longer} |")
        lines.append("")
    lines += [f"no complete run yet, left out: {label}" for label in lacking]
    lines += [f"not done, left out: {name}" for name in runs.missing]
    return "\n".join(lines).rstrip()

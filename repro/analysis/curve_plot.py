"""Training-curve figures (Figs. 5-9, kind 'curves'): per curve, each complete seed's reward per
episode smoothed by a trailing moving average, interpolated onto a common grid of training steps,
averaged over seeds with the seed mean's 95% t interval as a shaded band; one panel per `[plot]
panels` entry. Curve figures import no simulator, so they draw in seconds however busy the machine is.
"""

from pathlib import Path
from typing import Any

import numpy as np

from repro.analysis import stats
from repro.analysis.figure_parts import FIG_SIZE_IN, draw_or_keep, footer, pyplot, seed_counts, title
from repro.analysis.results import FigureRuns, Group, load_curves
from repro.harness.spec import PLOT_PANELS, Spec


def mean_curve(group: Group, window: int, panel: str = "reward"
               ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
    """(grid, seed mean, 95% CI band or None for one seed) of a group's smoothed rewards, or of
    another panel's curve.csv column (episode length)."""
    field = PLOT_PANELS[panel][0]
    smoothed = [(s.timesteps, stats.moving_average(getattr(s, field), window)) for s in group.seeds]
    grid, matrix = stats.align(smoothed)
    return grid, matrix.mean(axis=0), stats.curve_ci(matrix)


def plot_curves(spec: Spec, smoke: bool) -> list[Path]:
    """Draw a curves spec's figure from the caches (or keep the one drawn before when none is complete)."""
    runs = load_curves(spec, smoke)
    return draw_or_keep(spec, smoke, runs, not any(group.seeds for group in runs.groups), curves_figure)


def curves_figure(spec: Spec, runs: FigureRuns) -> Any:
    """The matplotlib Figure of a curves spec: one panel per `[plot] panels` entry (the reward
    alone by default), seed-mean curves, CI bands, footer."""
    smoke = runs.smoke
    plt = pyplot()
    panels = spec.plot.get("panels", ["reward"])
    height = FIG_SIZE_IN[1] * (1.0 + 0.6 * (len(panels) - 1))  # each extra panel adds 60 % of the height
    fig, axes = plt.subplots(len(panels), 1, figsize=(FIG_SIZE_IN[0], height), sharex=True, squeeze=False)
    window_steps = runs.window * runs.steps_per_row
    for ax, panel in zip(axes[:, 0], panels):
        for i, group in enumerate(runs.groups):
            if not group.seeds:
                continue
            grid, mean, band = mean_curve(group, runs.window, panel)
            n = len(group.seeds)
            note = "1 seed, no CI" if band is None else f"{n} seeds"
            marker = "o" if len(grid) == 1 else None  # a curve with one logged point is still shown
            ax.plot(grid, mean, color=f"C{i}", marker=marker, label=f"{group.label} ({note})")
            if band is not None:
                ax.fill_between(grid, band[0], band[1], color=f"C{i}", alpha=0.2, linewidth=0)
        ax.set_ylabel(f"{PLOT_PANELS[panel][1]}, mean over seeds\n(trailing mean of {runs.window} logged "
                      f"iterations = {window_steps:,} steps)", fontsize=9)
        ax.grid(alpha=0.3)
    ax = axes[0, 0]
    if not any(group.seeds for group in runs.groups):
        ax.text(0.5, 0.5, "no complete runs yet", transform=ax.transAxes, ha="center", va="center", fontsize=14)
    else:
        ax.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("training steps")
    ax.set_title(title(spec, smoke), fontsize=11, color="red" if smoke else "black")
    seeds = seed_counts([len(g.seeds) for g in runs.groups if g.seeds], "curve", "in legend order")
    note = footer(smoke, seeds, f"{runs.steps:,}", runs.commits, runs.missing, runs.made_with)
    note += "\nshaded: 95% t interval of the seed mean (Student's t over seeds); seeds aligned on a common step grid "
    note += "by linear interpolation"
    fig.text(0.01, 0.01, note, fontsize=6.5, va="bottom", ha="left", color="red" if smoke else "0.3")
    inches = FIG_SIZE_IN[1] / height  # the title and the footer keep their size in inches
    fig.subplots_adjust(left=0.1, right=0.98, top=1.0 - 0.12 * inches, bottom=0.2 * inches, hspace=0.08)
    return fig

"""Online-learning figures (Fig. 16, kind 'online'): per task, the reward per episode against
simulated minutes and what the robot did (mean yaw rate, forward distance per minute) with the falls,
seed means with 95% t intervals, and each measure's start -> end boxed (results.online_outcome).
"""

from pathlib import Path
from typing import Any

from repro.analysis import stats
from repro.analysis.figure_parts import FIG_SIZE_IN, draw_or_keep, footer, pyplot, seed_counts, title
from repro.analysis.results import ONLINE_OUTCOMES, FigureOnline, load_online, online_outcome
from repro.harness.spec import Spec


def plot_online(spec: Spec, smoke: bool) -> list[Path]:
    """Draw an online spec's figure from the caches (or keep the one drawn before when none is complete)."""
    data = load_online(spec, smoke)
    return draw_or_keep(spec, smoke, data, not any(task.seeds for task in data.tasks), online_figure)


def online_figure(spec: Spec, data: FigureOnline) -> Any:
    """The matplotlib Figure of Fig. 16: one column per task; rows: reward per episode, then each
    ONLINE_OUTCOMES measure, against simulated minutes (seed means, 95% CI bands; start -> end boxed)."""
    smoke = data.smoke
    plt = pyplot()
    rows = 1 + len(ONLINE_OUTCOMES)
    fig, axes = plt.subplots(rows, len(data.tasks), figsize=(FIG_SIZE_IN[0], FIG_SIZE_IN[1] * 1.5), sharex=True,
                             squeeze=False)
    for column, task in enumerate(data.tasks):
        measures = [("reward", "", "", f"reward per episode\n({task.reward})")] + list(ONLINE_OUTCOMES)
        for row, (field, _, unit, axis_label) in enumerate(measures):
            ax = axes[row, column]
            ax.grid(alpha=0.3)
            ax.set_ylabel(f"{axis_label}{f' ({unit})' if unit else ''}", fontsize=8)
            if not task.seeds:
                ax.text(0.5, 0.5, "no complete run yet", transform=ax.transAxes, ha="center", va="center")
                continue
            curves = [(s.minutes, stats.moving_average(getattr(s, field), data.window)) for s in task.seeds]
            grid, matrix = stats.align(curves)
            band = stats.curve_ci(matrix)
            ax.plot(grid, matrix.mean(axis=0), color=f"C{column}", marker="o" if len(grid) == 1 else None)
            if band is not None:
                ax.fill_between(grid, band[0], band[1], color=f"C{column}", alpha=0.2, linewidth=0)
            if field != "reward":
                ax.axhline(0.0, color="k", linewidth=0.8)
            outcome = online_outcome(task, field)
            ax.text(0.02, 0.95, f"first -> last {stats.FINAL_FRACTION:.0%} of the time:\n{outcome.text()}",
                    transform=ax.transAxes, va="top", fontsize=7, bbox={"facecolor": "white", "alpha": 0.8, "linewidth": 0})
        falls = ", ".join(str(s.falls) for s in task.seeds) or "-"
        n = len(task.seeds)
        axes[0, column].set_title(f"task '{task.name}': {n} seed{'s' if n != 1 else ''}"
                                  f"{', no CI' if n == 1 else ''}; falls per seed: {falls}", fontsize=9)
        axes[-1, column].set_xlabel("simulated minutes")
    fig.suptitle(title(spec, smoke), fontsize=11, color="red" if smoke else "black")
    seeds = seed_counts([len(t.seeds) for t in data.tasks if t.seeds], "task", "left to right")
    note = footer(smoke, seeds, f"{data.minutes:.1f} simulated minutes", data.commits, data.missing, data.made_with)
    note += (f"\ncurves: trailing mean of {data.window} episodes, mean over seeds; shaded: 95% t interval of the seed mean"
               "\nboxed: seed means over the first and "
               f"the last {stats.FINAL_FRACTION:.0%} of the simulated time [95% CI]; yaw rate and distance while the "
               "policy acts, distance along the initial heading")
    fig.text(0.01, 0.01, note, fontsize=6.5, va="bottom", ha="left", color="red" if smoke else "0.3")
    fig.subplots_adjust(left=0.09, right=0.98, top=0.9, bottom=0.13, hspace=0.1, wspace=0.25)
    return fig

"""Adaptation-range figures (Fig. 12, kind 'adaptation'): the feasible period and amplitude factors
of every learned gait, read from repro.analysis.adaptation's range.csv files, as low-high bars on a log
axis with each seed marked.
"""

from pathlib import Path
from typing import Any

import numpy as np

from repro.analysis import adaptation
from repro.analysis.figure_parts import FIG_SIZE_IN, draw_or_keep, footer, pyplot, seed_counts, title
from repro.analysis.results import FigureRanges, load_ranges
from repro.harness.spec import Spec


def _geometric_mean(values: list[float]) -> float:
    return float(np.exp(np.mean(np.log(values))))


def plot_ranges(spec: Spec, smoke: bool) -> list[Path]:
    """Draw an adaptation spec's figure from the caches (or keep the one drawn before when none is measured)."""
    data = load_ranges(spec, smoke)
    return draw_or_keep(spec, smoke, data, not data.ranges, ranges_figure)


def ranges_figure(spec: Spec, data: FigureRanges) -> Any:
    """The matplotlib Figure of Fig. 12: low-high bars per gait and knob on a log axis, 1 marked."""
    smoke = data.smoke
    plt = pyplot()
    fig, axes = plt.subplots(1, len(adaptation.KNOBS), figsize=FIG_SIZE_IN, sharey=True)
    rows = {gait: i for i, gait in enumerate(reversed(data.gaits))}
    robots = {r.gait: r.robot for r in data.ranges}
    colours = {robot: f"C{i}" for i, robot in enumerate(dict.fromkeys(robots[g] for g in data.gaits if g in robots))}
    for ax, knob in zip(axes, adaptation.KNOBS):
        for gait, y in rows.items():
            mine = [r for r in data.ranges if r.gait == gait and r.knob == knob]
            feasible = [r for r in mine if r.feasible]
            if feasible:
                low = _geometric_mean([r.low for r in feasible])
                high = _geometric_mean([r.high for r in feasible])
                ax.barh(y, high - low, left=low, height=0.5, color=colours[robots[gait]])
                ax.plot([r.low for r in feasible] + [r.high for r in feasible], [y] * 2 * len(feasible),
                        "k|", markersize=9)
            infeasible = len(mine) - len(feasible)
            if infeasible or not mine:
                text = "not evaluated" if not mine else f"{infeasible} of {len(mine)} seeds: no range (fails at 1)"
                ax.text(adaptation.MIN_FACTOR, y, text, va="center", fontsize=7, color="0.3")
        ax.axvline(1.0, color="k", linewidth=1)
        ax.set_xscale("log")
        ax.set_xlim(adaptation.MIN_FACTOR * 0.8, adaptation.MAX_FACTOR * 1.25)
        ax.set_xticks([0.1, 0.2, 0.5, 1, 2, 5], labels=["0.1", "0.2", "0.5", "1", "2", "5"])
        ax.set_xlabel(f"{knob} factor (log scale)", fontsize=9)
        ax.set_title(f"feedforward {knob}", fontsize=10)
        ax.grid(alpha=0.3, axis="x")
    axes[0].set_yticks(list(rows.values()), labels=list(rows))
    fig.suptitle(title(spec, smoke), fontsize=11, color="red" if smoke else "black")
    per_gait = [len({r.seed for r in data.ranges if r.gait == gait}) for gait in data.gaits]
    steps = "; ".join(f"{robot} {n:,}" for robot, n in data.steps.items())
    note = footer(smoke, seed_counts(per_gait, "gait", "top to bottom"), steps, data.commits, data.missing,
                     data.made_with)
    note += ("\nbar: geometric means over seeds of the low and high factors, |: each seed's"
               f"\nsearch: factors {adaptation.MIN_FACTOR:g}-{adaptation.MAX_FACTOR:g}; a gait holds when the robot "
               f"does not fall and keeps >= {adaptation.SPEED_FRACTION:g} x its forward speed at 1 "
               f"(and >= {adaptation.MIN_SPEED_M_S:g} m/s)")
    fig.text(0.01, 0.01, note, fontsize=6.5, va="bottom", ha="left", color="red" if smoke else "0.3")
    fig.subplots_adjust(left=0.16, right=0.98, top=0.86, bottom=0.2, wspace=0.08)
    return fig

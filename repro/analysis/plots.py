"""`repro plot`: the paper's figures drawn from cached runs only, never training. Each spec kind has
its own drawing module (the figures' data come from repro.analysis.results); DRAWERS picks it.
Runs that are missing, partial or corrupt are listed on stdout and in the figure's footer, never plotted.
"""

from collections.abc import Callable
from pathlib import Path

from repro.analysis.curve_plot import plot_curves
from repro.analysis.online_plot import plot_online
from repro.analysis.range_plot import plot_ranges
from repro.analysis.snapshot_plot import plot_snapshots
from repro.harness.spec import Spec

# spec kind -> the function that draws its figure(s) and returns the files written
DRAWERS: dict[str, Callable[[Spec, bool], list[Path]]] = {
    "curves": plot_curves, "adaptation": plot_ranges, "online": plot_online, "snapshots": plot_snapshots,
}


def plot_figure(spec: Spec, smoke: bool = False) -> list[Path]:
    """Draw one figure from the caches into paths.figures_dir(); returns the files written."""
    return DRAWERS[spec.kind](spec, smoke)

"""Performance profiles (rliable's score distributions) of a method comparison: for each curve, the
share of its seeds whose final reward exceeds tau, over tau, with a stratified-bootstrap band.
`repro report` draws one per figure that a claim compares curves in (paper_figures/<figure>_profile.png)."""

import io
from pathlib import Path

import numpy as np

from repro import paths
from repro.analysis.figure_parts import DPI
from repro.analysis.intervals import performance_profile
from repro.analysis.results import FigureRuns
from repro.analysis.reward_checks import Curve
from repro.files import atomic_write_bytes

TAUS = 200
SUFFIX = "_profile"


def profile_path(figure: str) -> Path:
    return paths.figures_dir() / f"{figure}{SUFFIX}.png"


def draw_profile(runs: FigureRuns, curves: dict[str, Curve]) -> bytes:
    """The PNG of one figure's performance profile of final rewards."""
    import matplotlib

    matplotlib.use("Agg")  # no display: files only
    import matplotlib.pyplot as plt

    finals = {label: c.final for label, c in curves.items() if len(c.final)}
    every = np.concatenate(list(finals.values()))
    pad = 0.05 * max(float(np.ptp(every)), 1.0)
    taus = np.linspace(every.min() - pad, every.max() + pad, TAUS)
    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    for label, scores in finals.items():
        shares, band = performance_profile(scores, taus)
        line, = ax.step(taus, shares, where="post", label=f"{label} ({len(scores)} seeds)")
        if band is not None:
            ax.fill_between(taus, band[0], band[1], step="post", alpha=0.15, color=line.get_color())
    ax.set_xlabel("final reward tau (mean of the last 10% of the steps)")
    ax.set_ylabel("share of seeds with final reward > tau")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(f"{runs.figure}: performance profile (bands: stratified bootstrap, descriptive at 3 seeds)",
                 fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = io.BytesIO()
    fig.savefig(out, dpi=DPI, format="png")
    plt.close(fig)
    return out.getvalue()


def write_profile(runs: FigureRuns, curves: dict[str, Curve]) -> Path:
    path = profile_path(runs.figure)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, draw_profile(runs, curves))
    return path

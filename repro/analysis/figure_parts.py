"""What every figure of `repro plot` shares: the page size, the title, the footer naming the runs
behind the figure and the runs left out, and writing the PNG and PDF together."""

import contextlib
import textwrap
from collections.abc import Callable
from pathlib import Path
from typing import Any

from repro import paths
from repro.files import atomic_output
from repro.harness.spec import Spec

FIG_SIZE_IN = (9.0, 5.6)
DPI = 100  # with FIG_SIZE_IN: 900 x 560 px PNGs
SMOKE_LABEL = "SHORTENED (smoke) RUN"
FOOTER_MISSING_SHOWN = 4  # the footer names a few missing runs; stdout names them all


def pyplot() -> Any:
    """matplotlib's pyplot without a display, imported only when a figure is drawn."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def footer(smoke: bool, seeds: str, steps: str, commits: tuple[str, ...], missing: tuple[str, ...],
           made_with: tuple[str, ...] = ()) -> str:
    """The lines under a figure: run length, seeds, commits, other environments, the runs left out."""
    kind = f"{SMOKE_LABEL}: not the paper's training length" if smoke else "full runs"
    lines = [f"{kind} | seeds: {seeds} | steps per run: {steps} | commit(s): {', '.join(commits) or 'none'}"]
    lines += [f"runs made with other library versions: {label}" for label in made_with]
    if missing:
        shown = "; ".join(missing[:FOOTER_MISSING_SHOWN])
        extra = len(missing) - FOOTER_MISSING_SHOWN
        more = f"; +{extra} more (see `repro plot` output)" if extra > 0 else ""
        lines.append(f"not plotted ({len(missing)} runs): {shown}{more}")
    return "\n".join(lines)


TITLE_WIDTH = 95  # characters of a suptitle line that fit the figure's width at its font size


def title(spec: Spec, smoke: bool) -> str:
    wrapped = textwrap.fill(spec.title, TITLE_WIDTH)  # a study's long title would run off the figure
    return f"{wrapped}\n{SMOKE_LABEL}" if smoke else wrapped


def draw_or_keep(spec: Spec, smoke: bool, data: Any, empty: bool, draw: Callable[[Spec, Any], Any]) -> list[Path]:
    """Draw `data` (a results.Figure* of the spec) with `draw` and save it, unless it is `empty` and a
    figure drawn before is kept (see `kept`); returns the files written."""
    if empty and kept(spec.figure, smoke, data.missing):
        return []
    return save(draw(spec, data), spec.figure, smoke, data.missing)


def save(fig: Any, figure: str, smoke: bool, missing: tuple[str, ...]) -> list[Path]:
    """Write PNG and PDF, then say on stdout what was written and which runs are not in it."""
    plt = pyplot()
    written = figure_files(figure, smoke)
    written[0].parent.mkdir(parents=True, exist_ok=True)
    try:  # both whole or neither: a full disk leaves the old PNG and PDF as they were, never one of each
        with contextlib.ExitStack() as outputs:
            for path in written:
                temp = outputs.enter_context(atomic_output(path))
                # no CreationDate in the PDF: replotting the same cache gives the same bytes (no git noise)
                fig.savefig(temp, dpi=DPI, format=path.suffix[1:],
                            metadata={"CreationDate": None} if path.suffix == ".pdf" else None)
    finally:
        plt.close(fig)
    if missing:
        print(f"{figure}: {len(missing)} run(s) not plotted:")
        for item in missing:
            print(f"  {item}")
    print(f"{figure}: wrote {', '.join(str(p) for p in written)}{' (' + SMOKE_LABEL + ')' if smoke else ''}")
    return written


def figure_files(figure: str, smoke: bool) -> list[Path]:
    """The PNG and PDF a curves, adaptation or online figure is drawn into."""
    stem = f"{figure}_smoke" if smoke else figure
    return [paths.figures_dir() / f"{stem}.{suffix}" for suffix in ("png", "pdf")]


def kept(figure: str, smoke: bool, missing: tuple[str, ...]) -> bool:
    """With nothing to plot, a figure already drawn stays (its footer names its runs' commits):
    after a code change every cached run is stale until retrained, and an empty placeholder would
    replace the committed figures. True (and says so) if the figure's files exist."""
    files = figure_files(figure, smoke)
    if not all(path.is_file() for path in files):
        return False
    print(f"{figure}: nothing to plot ({len(missing)} runs missing or stale, e.g. {missing[0] if missing else '-'}); "
          f"kept {files[0]} as drawn before (`repro run {figure}{' --smoke' if smoke else ''}` retrains)")
    return True


def seed_counts(counts: list[int], unit: str, order: str) -> str:
    """'3 per curve', or '3, 3, 1 (per curve, in legend order)' when they differ."""
    if not counts:
        return "none"
    if len(set(counts)) == 1:
        return f"{counts[0]} per {unit}"
    return ", ".join(map(str, counts)) + f" (per {unit}, {order})"

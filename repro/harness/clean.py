"""`repro clean`: which of a figure's folders go (runs in progress never do), and their removal."""

from collections.abc import Iterator
from pathlib import Path

from repro.errors import ReproError
from repro.harness.cache import remove_run, run_folders, run_state
from repro.harness.derived import derived_of, remove_entries
from repro.harness.listing import stale
from repro.harness.spec import Spec


def clean(spec: Spec, partial: bool = False, smoke: bool = False,
          stale_only: bool = False) -> Iterator[tuple[Path, str | None]]:
    """Remove the spec figure's run folders (only unfinished, only smoke, only stale ones if asked),
    then its derived entries (only smoke ones; only orphans, whose source run is gone, with
    `stale_only`; none with `partial`: an entry is written whole). Yields (folder, None) for each
    folder removed and (folder, why) for each one kept."""
    for folder in run_folders(spec.figure):
        state = run_state(folder)
        if (smoke and not state.smoke) or (partial and state.state == "done") or (stale_only and not stale(folder, state)):
            continue
        try:
            remove_run(folder)
        except ReproError as exc:
            yield folder, str(exc)
            continue
        yield folder, None
    if not partial:
        for entry in remove_entries(spec, smoke_only=smoke, orphans_only=stale_only):
            yield entry, None


def removed_text(spec: Spec, removed: list[Path]) -> str:
    """'fig7: removed 6 run folder(s)'; a figure of derived results counts its entries."""
    derived = derived_of(spec)
    runs = [folder for folder in removed if all(folder.parent != results.folder() for results in derived)]
    parts = [f"{len(runs)} run folder(s)"] if runs or not derived else []
    parts += [f"{sum(folder.parent == results.folder() for folder in removed)} {results.noun}(s)" for results in derived]
    return f"{spec.figure}: removed {' and '.join(parts)}"

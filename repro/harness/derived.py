"""Derived results: what an evaluator measures from one finished source run (Fig. 12's adaptation
ranges), cached as entries like runs are. An entry is results/<root>/<source run folder name>/: the
source's folder name holds its key, and the entry's config.json records the source's settings and
the evaluator's; it is written last, so an entry without it (or with another record) is not cached.
Every command reads and removes them through this module, whatever the figure."""

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from repro import paths
from repro.files import CONFIG_FILE, atomic_write_json, atomic_write_text, read_json
from repro.harness.cache import LABELS, remove_run
from repro.harness.elsewhere import result_dir
from repro.settings import RunSettings

SMOKE_MARK = "_smoke-"  # in a smoke source run's folder name, and so in its entry's


@dataclass(frozen=True)
class DerivedResults:
    """One kind of derived result: its entries' folder under results/ and the files each holds."""

    name: str
    root: str  # results/<root>/
    files: tuple[str, ...]  # what a reader needs of an entry, besides config.json
    noun: str  # what `repro clean` calls an entry

    def folder(self) -> Path:
        return paths.results_dir() / self.root

    def entry(self, config: RunSettings) -> Path:
        """The entry of the source run a reader takes for `config` (made here or elsewhere)."""
        return self.folder() / result_dir(config).name

    def record(self, config: RunSettings, settings: dict[str, Any]) -> dict[str, Any]:
        """What an entry's config.json says. The source's labels (figure, name, profile) are left out:
        a twin under another figure or profile is the same run (its folder name holds the key), so
        figures share its entry instead of redoing it."""
        source = {k: v for k, v in config.to_dict().items() if k not in LABELS}
        return {"source_run": result_dir(config).name, "source_config": source, "settings": settings}

    def cached(self, config: RunSettings, settings: dict[str, Any]) -> bool:
        """The entry is on disk, measured for this source run and these evaluator settings."""
        entry = self.entry(config)
        if not all((entry / name).is_file() for name in (*self.files, CONFIG_FILE)):
            return False
        try:
            return read_json(entry / CONFIG_FILE) == self.record(config, settings)
        except (OSError, ValueError):
            return False

    def write(self, config: RunSettings, settings: dict[str, Any], texts: dict[str, str],
              objects: dict[str, Any]) -> Path:
        """Write an entry's files (each atomically), its config.json last."""
        entry = self.entry(config)
        entry.mkdir(parents=True, exist_ok=True)
        for name, text in texts.items():
            atomic_write_text(entry / name, text)
        for name, obj in objects.items():
            atomic_write_json(entry / name, obj)
        atomic_write_json(entry / CONFIG_FILE, self.record(config, settings))
        return entry

    def entries(self) -> list[Path]:
        """Every entry on disk (hidden folders, a removal in progress, are none)."""
        return sorted(p for p in self.folder().glob("*") if p.is_dir() and not p.name.startswith("."))

    def is_orphan(self, entry: Path) -> bool:
        """Whether the entry's source run folder is gone (cleaned, or replaced by a run of newer code)."""
        return not any(source.parent != self.folder() for source in paths.results_dir().glob(f"*/{entry.name}"))


DERIVED: dict[str, DerivedResults] = {  # by the name a spec kind's `derived` gives
    "adaptation": DerivedResults("adaptation", "fig12", ("range.csv",), "range folder"),
}


def derived_of(spec: Any) -> list[DerivedResults]:
    """The derived results a spec's figure reads (none for a kind that reads runs alone)."""
    return [DERIVED[name] for name in spec.derived]


def remove_entries(spec: Any, smoke_only: bool, orphans_only: bool) -> Iterator[Path]:
    """Remove the derived entries of a spec's figure (only smoke ones, only orphans), yielding each;
    renamed away first, as a run folder is: a crash midway leaves no half entry."""
    for results in derived_of(spec):
        for entry in results.entries():
            if (smoke_only and SMOKE_MARK not in entry.name) or (orphans_only and not results.is_orphan(entry)):
                continue
            remove_run(entry)
            yield entry

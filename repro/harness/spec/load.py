"""Finding and loading spec files (experiments/<figure>.toml), each validated completely (its
sources too) as the model of its `kind` before anything runs."""

import re
from pathlib import Path
from typing import Any, Literal, get_args

from pydantic import ConfigDict, Field

from repro import paths
from repro.errors import ReproError
from repro.files import safe_name
from repro.harness.spec.curves import CurvesSpec
from repro.harness.spec.derived import AdaptationSpec, DerivedSpec, SnapshotsSpec
from repro.harness.spec.online import OnlineSpec
from repro.schema import Table, load_table
from repro.settings import RunSettings
from repro.tomlfile import closest, read_toml

Spec = CurvesSpec | AdaptationSpec | SnapshotsSpec | OnlineSpec  # discriminated by `kind`
SPEC_MODELS: dict[str, type[Spec]] = {get_args(model.model_fields["kind"].annotation)[0]: model
                                      for model in get_args(Spec)}
KINDS = tuple(SPEC_MODELS)


class SpecKind(Table):
    """A spec's `kind`, which decides the model of the rest."""

    model_config = ConfigDict(extra="ignore")
    kind: Literal[KINDS] = Field(description=f"one of {', '.join(KINDS)}")


def figure_names() -> list[str]:
    """The paper's figures with a spec in the workspace's experiments/, in figure order (fig5 before fig10)."""
    return sorted((p.stem for p in paths.experiments_dir().glob("*.toml")), key=_natural_key)


def _natural_key(name: str) -> list[Any]:
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name)]


def spec_path(figure: str, relative_to: Path | None = None) -> Path:
    """A figure name (fig5) or a spec file's path; an unknown name suggests the closest figure."""
    if figure.endswith(".toml") or "/" in figure:
        path = Path(figure)
        if relative_to is not None and not path.is_absolute():
            path = relative_to / path
        if not _is_file(path):
            raise ReproError(f"{path}: spec file not found")
        return path
    path = paths.experiments_dir() / f"{figure}.toml"
    if not _is_file(path):
        names = figure_names()
        raise ReproError(
            f"unknown figure '{figure}'{closest(figure, names)}; figures: {', '.join(names) or '(none)'}; "
            "or give the path of a spec file (ending in .toml)"
        )
    return path


def _is_file(path: Path) -> bool:
    """Path.is_file, False also for a name the OS rejects (too long): it names no spec either."""
    try:
        return path.is_file()
    except OSError:
        return False


def load_spec(figure: str, profile: str | None = None) -> Spec:
    """Load and fully validate a spec by figure name or path (its sources too), under `profile`
    (default: the spec's `profile` key, else literal)."""
    return _load(spec_path(figure), chain=(), profile=profile)


def _load(path: Path, chain: tuple[Path, ...], profile: str | None = None) -> Spec:
    """The spec at `path` under `profile` (default its own): the literal one as figure FIG, another
    as figure FIG_PROFILE."""
    safe_name(path.stem, f"{path}: the figure name (the file's name without .toml)")
    raw = read_toml(path, "spec")
    spec = load_table(SPEC_MODELS[load_table(SpecKind, path, raw).kind], path, raw)
    if isinstance(spec, DerivedSpec):
        spec = spec.with_sources(_sources(path, spec.source, chain + (path.resolve(),), profile or spec.profile))
    return spec.bound(path, profile)


def _sources(path: Path, names: list[str], chain: tuple[Path, ...], profile: str | None) -> tuple[CurvesSpec, ...]:
    sources = []
    for name in names:
        try:
            source_path = spec_path(name, relative_to=path.parent)
        except ReproError as exc:
            raise ReproError(f"{path}: key 'source' = {name!r}: {exc}") from None
        if source_path.resolve() in chain:
            raise ReproError(f"{path}: key 'source' = {name!r} refers back to this spec (a cycle)")
        source = _load(source_path, chain, profile)
        if not isinstance(source, CurvesSpec):
            raise ReproError(
                f"{path}: key 'source' = {name!r} is a '{source.kind}' spec; allowed: specs of kind 'curves' "
                "(the ones that train policies)"
            )
        sources.append(source)
    return tuple(sources)


def expand(spec: Spec, smoke: bool = False, seeds: int | None = None) -> list[RunSettings]:
    """The runs a spec needs as RunSettings (its kind's `runs`); `seeds` overrides every seed count."""
    return spec.runs(smoke, seeds)

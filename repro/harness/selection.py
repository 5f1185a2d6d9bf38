"""Which specs and runs a command means: FIG arguments (names, spec paths, or `all`) and `--only`
patterns over run names, each checked so that a typo is an error, not a launch of nothing."""

import fnmatch

from repro.errors import ReproError
from repro.harness.spec import Spec, figure_names, load_spec
from repro.settings import RunSettings


def load_specs(figures: list[str], profile: str | None = None) -> list[Spec]:
    """The specs of FIG arguments (names, spec paths, or `all` alone), every one loaded and validated,
    under `profile` (default: each spec's own, else literal)."""
    if "all" in figures and len(figures) > 1:
        raise ReproError(f"'all' already names every figure; give it alone, not with {', '.join(f for f in figures if f != 'all')}")
    return [load_spec(figure, profile) for figure in (figure_names() if figures == ["all"] else figures)]


def select_runs(configs: list[RunSettings], patterns: list[str], figures: list[str]) -> list[RunSettings]:
    """The runs named (as `repro list` names them) by one of the shell-style patterns; all without any.
    A pattern that names no run is an error, not a launch that silently trains nothing; `figures`
    are the arguments the error's hint repeats."""
    if not patterns:
        return configs
    for pattern in patterns:
        if not any(named(config, [pattern]) for config in configs):
            raise ReproError(f"--only {pattern}: no run is named so (`repro list {' '.join(figures)}` "
                             "names the runs; * and ? match any text)")
    return [config for config in configs if named(config, patterns)]


def named(config: RunSettings, patterns: list[str]) -> bool:
    return not patterns or any(fnmatch.fnmatchcase(config.name, pattern) for pattern in patterns)

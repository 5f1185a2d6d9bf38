"""Runs made elsewhere: with other library versions than this machine's, and the same behaviour
version, settings and data. Their keys differ (a key hashes the versions), yet they are the results
every reader uses (plot, report, list, replay), labelled with the environment that made them; only
training (repro.harness.launch) decides whether versions matter.
"""

from pathlib import Path

from repro.files import CONFIG_FILE, read_json
from repro.harness.cache import (FINISHED, canonical_json, key_ingredients, library_versions, run_dir, run_key,
                                 run_state)
from repro.settings import RunSettings


def made_elsewhere(folder: Path) -> dict[str, tuple[str, str]]:
    """The library versions the run in `folder` recorded that differ from this machine's:
    {library: (the run's, this machine's)}; empty for a run of this environment or without a record."""
    try:
        recorded = read_json(folder / CONFIG_FILE).get("versions")
    except (OSError, ValueError, AttributeError):
        return {}
    here = library_versions()
    if not isinstance(recorded, dict):
        return {}
    return {name: (str(recorded.get(name)), here[name]) for name in here if recorded.get(name) != here[name]}


def environment_label(folder: Path) -> str | None:
    """'torch 2.13.0+cpu, numpy 2.4.6 (here: torch 2.13.0, numpy 2.5.5)' for a run made with other
    library versions than this machine's (what figures, the report and `repro list` label it with);
    None for a run of this environment."""
    differences = made_elsewhere(folder)
    if not differences:
        return None
    made = ", ".join(f"{name} {theirs}" for name, (theirs, _) in differences.items())
    here = ", ".join(f"{name} {ours}" for name, (_, ours) in differences.items())
    return f"{made} (here: {here})"


def result_dir(config: RunSettings) -> Path:
    """The folder a reader (plot, report, list, replay) takes for `config`: this environment's run
    folder if it exists, else a run of the same behaviour version, settings and data made with other
    library versions (a finished one first). Training uses run_dir: only it decides whether versions matter."""
    exact = run_dir(config)
    if exact.is_dir():
        return exact
    ingredients = key_ingredients(config)
    wanted = canonical_json({part: ingredients[part] for part in ("behaviour", "settings", "data")})
    matches = []
    for folder in sorted(exact.parent.glob(f"{config.name}-*")):
        try:
            recorded = read_json(folder / CONFIG_FILE)
        except (OSError, ValueError):
            continue
        if (folder.name[:-13] == config.name and isinstance(recorded, dict)
                and canonical_json({part: recorded.get(part) for part in ("behaviour", "settings", "data")}) == wanted):
            matches.append(folder)
    done = [folder for folder in matches if run_state(folder).state in FINISHED]
    return (done or matches or [exact])[0]


def recorded_key(folder: Path) -> str | None:
    """The key the run in `folder` recorded in its config.json (None without a readable one)."""
    try:
        key = read_json(folder / CONFIG_FILE).get("key")
    except (OSError, ValueError, AttributeError):
        return None
    return key if isinstance(key, str) else None


def result_key(config: RunSettings) -> str | None:
    """The key of the run a reader takes for `config` (result_dir): its own key here, else the key the run
    made elsewhere recorded; what replay files name their runs by."""
    folder = result_dir(config)
    return run_key(config) if folder == run_dir(config) else recorded_key(folder)

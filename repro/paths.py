"""Where the project's files live; one place so every module agrees.

Two kinds of place:
- the package's own data (robots, gaits, URDFs, reward mixes, PPO settings, profiles and a copy of
  the paper's experiment specs) ships inside the package, under repro/data/, wherever it is
  installed (editable from a checkout or a plain `pip install .`);
- the *workspace*: the project folder commands work on, found from the current directory upward.
  It holds experiments/ (the specs `repro run fig7` finds by name), results/ (the run cache) and
  paper_figures/. A folder is a workspace when it has a `repro.toml` marker (written by
  `repro init`), or when it is a checkout of this project: experiments/ next to a pyproject.toml
  naming project "repro" or next to the repro/ package's source. Outputs never go next to the
  installed package. `REPRO_RESULTS` and `REPRO_FIGURES` redirect results/ and paper_figures/
  (the tests use temporary folders); with both set, a command that reads no spec by name needs no
  workspace.
"""

import os
import tomllib
from pathlib import Path
from typing import Any

from repro.errors import ReproError
from repro.files import atomic_write_bytes

PACKAGE_DIR = Path(__file__).resolve().parent
# Where the code is (a checkout when installed editable): only for the code's git commit in run
# metadata; never read for inputs nor written to.
ROOT = PACKAGE_DIR.parent
DATA_DIR = PACKAGE_DIR / "data"
ROBOTS_DIR = DATA_DIR / "robots"
GAITS_DIR = DATA_DIR / "gaits"
URDF_DIR = DATA_DIR / "urdf"  # robot tables name their URDF relative to this folder
PAPER_SPECS_DIR = DATA_DIR / "experiments"  # the paper's specs as shipped; `repro init` copies them
MARKER = "repro.toml"  # a workspace's marker file


def _is_checkout(folder: Path) -> bool:
    """experiments/ next to the project's pyproject.toml or next to the package's source."""
    if not (folder / "experiments").is_dir():
        return False
    if (folder / "repro" / "__init__.py").is_file():
        return True
    try:
        project = tomllib.loads((folder / "pyproject.toml").read_text()).get("project", {})
    except (OSError, ValueError):
        return False
    return isinstance(project, dict) and project.get("name") == "repro"


def find_workspace(start: Path | None = None) -> Path | None:
    """The workspace containing `start` (default: the current directory), or None."""
    here = (start or Path.cwd()).resolve()
    for folder in (here, *here.parents):
        if (folder / MARKER).is_file() or _is_checkout(folder):
            return folder
    return None


def workspace() -> Path:
    """The current workspace; outside one, a ReproError (exit 2) that says how to get one."""
    found = find_workspace()
    if found is None:
        raise ReproError(
            f"no repro workspace here: neither {Path.cwd()} nor a folder above it has a {MARKER} or is a "
            "checkout of repro (experiments/ next to its pyproject.toml); cd into a checkout or a workspace, "
            "or make one with `repro init [DIR]`"
        )
    return found


def experiments_dir() -> Path:
    """The workspace's experiments/: the specs that figure names (fig7) refer to."""
    return workspace() / "experiments"


def results_dir() -> Path:
    """The run cache: the workspace's results/; `REPRO_RESULTS` redirects it."""
    override = os.environ.get("REPRO_RESULTS")
    return Path(override) if override else workspace() / "results"


def figures_dir() -> Path:
    """Where figures and the report go: the workspace's paper_figures/; `REPRO_FIGURES` redirects it."""
    override = os.environ.get("REPRO_FIGURES")
    return Path(override) if override else workspace() / "paper_figures"


def __getattr__(name: str) -> Any:
    """`paths.EXPERIMENTS_DIR`, as before workspaces: the current workspace's experiments/."""
    if name == "EXPERIMENTS_DIR":
        return experiments_dir()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


WORKSPACE_README = """\
# A repro workspace

Made by `repro init`. Commands run anywhere inside this folder work on it:

    repro list                      # the figures in experiments/ and each run's state
    repro run fig7 --smoke          # a shortened Fig. 7: 6 tiny runs, a minute or two
    repro plot fig7 --smoke         # its figure, in paper_figures/
    repro run my_experiment.toml    # your own spec, same format as experiments/*.toml

- `experiments/`: copies of the paper's specs (one per figure; studies in `experiments/studies/`).
  Edit them or add your own: a spec's name (`fig7`) is its file here.
- `results/`: the run cache, one folder per run (made by `repro run`).
- `paper_figures/`: figures and the report (made by `repro plot` and `repro report`).
- `repro.toml`: the marker that makes this folder a workspace.
"""

MARKER_TEXT = """\
# This folder is a repro workspace (written by `repro init`): `repro` commands run in it or below it
# read specs from experiments/ and write results/ and paper_figures/ here.
workspace = 1
"""


def init_workspace(folder: Path) -> list[Path]:
    """Make `folder` a workspace: experiments/ (the paper's specs), a README, the marker. Files that
    exist are kept as they are (a second init changes nothing); returns the files written."""
    folder = folder.resolve()
    if folder.exists() and not folder.is_dir():
        raise ReproError(f"{folder}: not a folder; `repro init DIR` makes DIR a workspace")
    inside = find_workspace(folder)
    if inside == folder and _is_checkout(folder):
        return []  # a checkout is a workspace as it is
    if inside is not None and inside != folder:
        raise ReproError(f"{folder} is inside the workspace {inside}; a workspace within a workspace would "
                         "split its results: use that one, or init a folder outside it")
    written = []
    specs = sorted(p for p in PAPER_SPECS_DIR.rglob("*.toml") if p.is_file())
    if not specs:
        raise ReproError(f"{PAPER_SPECS_DIR}: the paper's specs are missing from this installation of repro")
    for source in specs:  # each whole (atomic_write_bytes), so a full disk never leaves a spec half written
        target = folder / "experiments" / source.relative_to(PAPER_SPECS_DIR)
        if not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(target, source.read_bytes())
            written.append(target)
    for name, text in (("README.md", WORKSPACE_README), (MARKER, MARKER_TEXT)):  # the marker last
        if not (folder / name).exists():
            atomic_write_bytes(folder / name, text.encode("utf-8"))
            written.append(folder / name)
    return written

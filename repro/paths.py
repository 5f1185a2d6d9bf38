"""Where the project's files live; one place so every module agrees.

The package is installed editable from a checkout, so data that researchers edit (URDFs, experiment
specs) and outputs (results/, paper_figures/) sit at the checkout's top level.
"""

import os
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
ROOT = PACKAGE_DIR.parent
DATA_DIR = PACKAGE_DIR / "data"
ROBOTS_DIR = DATA_DIR / "robots"
GAITS_DIR = DATA_DIR / "gaits"
URDF_DIR = ROOT / "urdf"
EXPERIMENTS_DIR = ROOT / "experiments"


def results_dir() -> Path:
    """The run cache; `REPRO_RESULTS` redirects it (tests use a temporary folder)."""
    return Path(os.environ.get("REPRO_RESULTS", ROOT / "results"))


def figures_dir() -> Path:
    """Where figures and the report go; `REPRO_FIGURES` redirects it."""
    return Path(os.environ.get("REPRO_FIGURES", ROOT / "paper_figures"))

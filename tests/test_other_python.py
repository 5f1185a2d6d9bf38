"""The committed results on a second Python (3.13, from pyenv): installed from the lock file into a
fresh venv, the cache read, a figure plotted, the report written and the goldens compared.

The venv gets the reading stack (tests/second_python.py): every dependency but the training stack
(torch, stable-baselines3, tensorboard), which on this Python is PyPI's CUDA build of torch, 5.3 GB
in the venv; so the goldens' two trainings are not compared here.
"""

import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest
import second_python as py313

from repro.paths import ROOT


@pytest.fixture(scope="module")
def second_python(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """The venv's python: installed by the session's start (conftest), or here if it started none
    (then removed here too: 700 MB)."""
    if not py313.PYTHONS:
        if os.environ.get("CI"):
            pytest.fail("no Python 3.13 under ~/.pyenv/versions: CI checks the committed results on it")
        pytest.skip("no Python 3.13 under ~/.pyenv/versions")
    started = os.environ.get(py313.VENV_ENV)
    folder = Path(started) if started else tmp_path_factory.mktemp("py313")
    if not started:
        py313.start_install(folder)
    try:
        yield py313.wait_for_install(folder)
    finally:
        if not started:
            shutil.rmtree(folder / "venv", ignore_errors=True)


def repro_on(python: Path, *args: str, figures: Path) -> subprocess.CompletedProcess:
    """`repro ARGS` on the second Python, on this checkout's committed results/."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "REPRO_FIGURES": str(figures)}
    env.pop("REPRO_RESULTS", None)
    return subprocess.run([str(python), "-m", "repro.cli", *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=600)


def test_the_lock_file_installs_the_stack_that_made_the_cache(second_python: Path) -> None:
    pinned = dict(line.split("==") for line in (ROOT / "constraints.txt").read_text().splitlines()
                  if line and not line.startswith("#"))
    code = "import importlib.metadata as m, sys; print(sys.version_info[:2], *(m.version(n) for n in sys.argv[1:]))"
    names = [name for name in pinned if name not in py313.TRAINING_STACK]
    shown = subprocess.run([str(second_python), "-c", code, *names], capture_output=True, text=True, check=True)
    assert shown.stdout.split() == ["(3,", "13)", *(pinned[name] for name in names)], shown.stdout


def test_the_committed_cache_reads_as_done_and_made_elsewhere(second_python: Path, tmp_path: Path) -> None:
    status = repro_on(second_python, "status", figures=tmp_path)
    assert status.returncode == 0, status.stderr
    rows = [line for line in status.stdout.splitlines() if "/" in line.split("  ")[0]]
    assert rows and not [row for row in rows if "stale" in row or "missing" in row], rows[:3]
    assert all("[made elsewhere: torch 2.13.0+cpu" in row for row in rows if " done" in row), rows[:3]
    listed = repro_on(second_python, "list", "fig7", figures=tmp_path)
    assert "18 runs: 18 done" in listed.stdout, listed.stdout + listed.stderr


def test_the_figures_and_the_report_come_out_as_committed_labelled_with_the_cache_environment(
        second_python: Path, tmp_path: Path) -> None:
    for profile in ("literal", "adapted"):
        plotted = repro_on(second_python, "plot", "all", "--profile", profile, figures=tmp_path)
        assert plotted.returncode == 0, plotted.stdout + plotted.stderr
        assert "not rendered: loading a policy needs torch, stable_baselines3" in plotted.stdout, plotted.stdout
    written = repro_on(second_python, "report", figures=tmp_path)  # it draws the performance profiles
    assert written.returncode == 0, written.stderr
    drawn = {path.name for path in (ROOT / "paper_figures").glob("fig*.png")
             if not path.name.startswith(("fig10_", "fig11_", "fig16_"))}  # the snapshots load policies (torch)
    assert drawn <= {path.name for path in tmp_path.glob("*.png")}, sorted(drawn)
    assert (tmp_path / "REPORT.csv").read_text() == (ROOT / "paper_figures" / "REPORT.csv").read_text()
    report = (tmp_path / "REPORT.md").read_text().splitlines()
    label = [line for line in report if line.startswith("Runs made with other library versions than this machine's")]
    assert label and "torch 2.13.0+cpu" in label[0], report[:5]
    assert [line for line in report if line not in label] == (ROOT / "paper_figures" / "REPORT.md").read_text().splitlines()


def test_the_goldens_agree_within_tolerance(second_python: Path, tmp_path: Path) -> None:
    doctor = repro_on(second_python, "doctor", figures=tmp_path)
    assert doctor.returncode == 0, doctor.stdout + doctor.stderr
    verdict = next(line for line in doctor.stdout.splitlines() if line.startswith("goldens: "))
    assert verdict.startswith(("goldens: identical (12 of 12", "goldens: within tolerance")), doctor.stdout
    assert "trainings not compared: they need torch" in doctor.stdout


def test_without_the_training_stack_a_policy_command_says_what_to_install(second_python: Path, tmp_path: Path) -> None:
    run = next(folder for folder in sorted((ROOT / "results" / "fig8").iterdir()) if (folder / "policy.zip").is_file())
    exported = repro_on(second_python, "export", str(run), "--out", str(tmp_path / "actor.pt"), figures=tmp_path)
    assert exported.returncode == 2 and "Traceback" not in exported.stderr, exported.stderr
    assert "needs torch; an install that only reads the cache has none: pip install -c constraints.txt torch==2.13.0" \
        in exported.stderr

"""Workspaces: commands work on the project folder found from the current directory upward (a
checkout, or a folder `repro init` made), never next to the installed package; the package carries
its data (robots, gaits, URDFs, the paper's specs); no command writes into tracked files unless that
is its job; smoke results are made, not committed."""

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from helpers import SPEC

from repro import bench, paths
from repro.paths import ROOT

NO_WORKSPACE = "no repro workspace here"


def repro_in(cwd: Path, *args: str, timeout: float = 300, **env: str) -> subprocess.CompletedProcess:
    """`python -m repro.cli ARGS` run in `cwd`, without the tests' REPRO_RESULTS / REPRO_FIGURES
    unless given: outputs go where the workspace says."""
    environ = {k: v for k, v in os.environ.items() if k not in ("REPRO_RESULTS", "REPRO_FIGURES")}
    return subprocess.run([sys.executable, "-m", "repro.cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env={**environ, "PYTHONPATH": str(ROOT), **env})


@pytest.fixture
def outside(tmp_path: Path) -> Path:
    folder = tmp_path / "elsewhere"
    folder.mkdir()
    assert paths.find_workspace(folder) is None, "the test needs a folder in no workspace"
    return folder


@pytest.mark.parametrize("command", [["list"], ["run", "fig7", "--smoke"], ["status"], ["plot", "fig7"],
                                     ["gait", "show", "a1_trot"]])
def test_outside_a_workspace_a_command_that_needs_one_says_how_to_get_one(command: list[str], outside: Path) -> None:
    result = repro_in(outside, *command)
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    message = result.stderr.strip()
    assert NO_WORKSPACE in message and str(outside) in message and "repro init" in message and "cd into" in message
    assert list(outside.iterdir()) == [], "nothing written"


def test_outside_a_workspace_commands_that_need_none_work(outside: Path) -> None:
    assert repro_in(outside, "gait", "list").returncode == 0
    assert repro_in(outside, "--help").returncode == 0


def test_the_checkout_is_a_workspace_from_any_folder_inside_it() -> None:
    assert paths.find_workspace(ROOT) == ROOT
    assert paths.find_workspace(ROOT / "experiments" / "studies") == ROOT
    assert paths.find_workspace(ROOT / "repro" / "data") == ROOT
    listed = repro_in(ROOT / "docs", "list", "fig7")  # reads the checkout's results/, writes nothing
    assert listed.returncode == 0 and "18 runs: 18 done" in listed.stdout, listed.stderr


def test_init_writes_a_workspace_that_list_and_a_smoke_run_use(tmp_path: Path, outside: Path) -> None:
    folder = tmp_path / "mine"
    made = repro_in(outside, "init", str(folder))
    assert made.returncode == 0, made.stderr
    specs = sorted(p.relative_to(paths.PAPER_SPECS_DIR) for p in paths.PAPER_SPECS_DIR.rglob("*.toml"))
    assert sorted(p.relative_to(folder / "experiments") for p in (folder / "experiments").rglob("*.toml")) == specs
    for spec in specs:
        assert (folder / "experiments" / spec).read_bytes() == (ROOT / "experiments" / spec).read_bytes()
    assert (folder / paths.MARKER).is_file() and "repro run fig7 --smoke" in (folder / "README.md").read_text()
    assert f"wrote {folder / 'experiments'}/ ({len(specs)} specs)" in made.stdout

    again = repro_in(folder, "init")
    assert again.returncode == 0 and "nothing written" in again.stdout

    listed = repro_in(folder / "experiments" / "studies", "list", "fig7")
    assert listed.returncode == 0 and "18 runs: 18 missing" in listed.stdout, listed.stderr

    (folder / "one.toml").write_text(SPEC.format(steps=1024))
    run = repro_in(folder, "run", "one.toml", "--smoke", "--jobs", "1")
    assert run.returncode == 0, run.stderr
    (trained,) = (folder / "results" / "one").iterdir()
    assert (trained / "curve.csv").is_file()
    assert not (ROOT / "results" / "one").exists(), "nothing next to the package"
    status = repro_in(folder, "status")
    assert f"one/{trained.name}" in status.stdout


def test_init_refuses_a_folder_inside_a_workspace_and_leaves_the_checkout_alone(tmp_path: Path) -> None:
    folder = tmp_path / "ws"
    assert repro_in(tmp_path, "init", str(folder)).returncode == 0
    inner = repro_in(folder, "init", "sub")
    assert inner.returncode == 2 and f"inside the workspace {folder}" in inner.stderr
    assert not (folder / "sub").exists()
    checkout = repro_in(ROOT, "init")
    assert checkout.returncode == 0 and "already" in checkout.stdout and not (ROOT / paths.MARKER).exists()


def test_the_environment_overrides_still_redirect_results_and_figures(tmp_path: Path, outside: Path) -> None:
    results, figures = tmp_path / "r", tmp_path / "f"
    status = repro_in(outside, "status", REPRO_RESULTS=str(results))
    assert status.returncode == 0 and "no runs under results/ yet" in status.stdout
    shown = repro_in(outside, "gait", "show", "a1_trot", REPRO_FIGURES=str(figures))
    assert shown.returncode == 0, shown.stderr
    assert shown.stdout.strip() == f"wrote {figures / 'gait_a1_trot.png'}"


def test_the_package_carries_its_data_and_a_built_wheel_holds_it(tmp_path: Path) -> None:
    """A plain `pip install .` must find robots, gaits, URDFs and the paper's specs inside the package."""
    from repro.sim.robots import load_robot, robot_names

    for name in robot_names():
        urdf = load_robot(name).urdf_path
        assert urdf.is_file() and ("pybullet_data" in urdf.parts or urdf.parent == paths.URDF_DIR)
    assert paths.URDF_DIR.is_relative_to(paths.PACKAGE_DIR) and paths.PAPER_SPECS_DIR.is_relative_to(paths.PACKAGE_DIR)
    source = tmp_path / "source"
    source.mkdir()
    for part in ("pyproject.toml", "README.md", "repro", "experiments"):
        copy = shutil.copytree if (ROOT / part).is_dir() else shutil.copy2
        copy(ROOT / part, source / part, **({"symlinks": True, "ignore": shutil.ignore_patterns("__pycache__")}
                                            if copy is shutil.copytree else {}))
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                            str(source), "-w", str(tmp_path / "wheel")], capture_output=True, text=True, timeout=300)
    assert built.returncode == 0, built.stderr
    (wheel,) = (tmp_path / "wheel").glob("repro-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    wanted = {f"repro/data/urdf/{p.name}" for p in paths.URDF_DIR.glob("*.urdf")}
    wanted |= {f"repro/data/experiments/{p.relative_to(ROOT / 'experiments').as_posix()}"
               for p in (ROOT / "experiments").rglob("*.toml")}
    wanted |= {f"repro/data/{p.relative_to(paths.DATA_DIR).as_posix()}" for p in paths.DATA_DIR.glob("*/*.toml")}
    assert wanted - names == set() and len(wanted) > 40


# --- no command writes into tracked files unless that is its job ----------------------------------

def _ignored(relative: str) -> bool:
    """Whether git ignores a path of the checkout (tracked or not: --no-index asks .gitignore alone)."""
    done = subprocess.run(["git", "check-ignore", "-q", "--no-index", relative], cwd=ROOT, timeout=30)
    assert done.returncode in (0, 1)
    return done.returncode == 0


def test_gait_show_writes_into_the_workspaces_figures_not_docs(tmp_path: Path) -> None:
    folder = tmp_path / "ws"
    assert repro_in(tmp_path, "init", str(folder)).returncode == 0
    docs_image = ROOT / "docs" / "img" / "gait_a1_pace.png"
    before = docs_image.stat().st_mtime_ns if docs_image.exists() else None
    shown = repro_in(folder, "gait", "show", "a1_pace")
    assert shown.returncode == 0, shown.stderr
    assert shown.stdout.strip() == f"wrote {folder / 'paper_figures' / 'gait_a1_pace.png'}"
    assert (docs_image.stat().st_mtime_ns if docs_image.exists() else None) == before
    out = tmp_path / "elsewhere.png"
    assert repro_in(folder, "gait", "show", "a1_pace", "--out", str(out)).returncode == 0 and out.is_file()


def test_a_quick_bench_goes_where_git_ignores_it_a_full_one_where_it_is_kept(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("REPRO_RESULTS")
    monkeypatch.chdir(ROOT)
    quick, full = (bench.output_path(q, "20990101T000000Z").relative_to(ROOT).as_posix() for q in (True, False))
    assert quick.startswith("results/bench/") and _ignored(quick)
    assert full == "results/bench/bench-20990101T000000Z.csv" and not _ignored(full)


def test_smoke_results_are_ignored_and_none_is_committed() -> None:
    """A fresh clone has no smoke run, so the README's first command trains (a minute or two)."""
    assert _ignored("results/fig7/INL_kb0.5_biped_stepping_s0_smoke-0123456789ab/curve.csv")
    assert _ignored("results/fig12/INL_kb0.5_biped_walk_s0_smoke-0123456789ab/range.csv")
    assert _ignored("paper_figures/fig7_smoke.png") and _ignored("paper_figures/fig11_a1_trot_smoke.png")
    assert not _ignored("results/fig7/INL_kb0.5_biped_stepping_s0-0123456789ab/curve.csv")
    assert not _ignored("paper_figures/fig7.png")
    tracked = subprocess.run(["git", "ls-files", "results", "paper_figures"], cwd=ROOT, capture_output=True,
                             text=True, check=True, timeout=30).stdout.splitlines()
    assert tracked and [t for t in tracked if "_smoke-" in t or "_smoke." in t] == []

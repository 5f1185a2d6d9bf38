"""Shared test set-up: outputs go to temporary folders; the CLI is driven as a user would drive it."""

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from repro.paths import ROOT


@pytest.fixture(autouse=True)
def _isolated_outputs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """No test reads or writes the checkout's results/ or paper_figures/."""
    monkeypatch.setenv("REPRO_RESULTS", str(tmp_path / "results"))
    monkeypatch.setenv("REPRO_FIGURES", str(tmp_path / "figures"))


def run_repro(*args: str, results: Path | None = None, timeout: float = 300,
              cwd: Path = ROOT) -> subprocess.CompletedProcess:
    """`python -m repro.cli ARGS` in a fresh process (the real entry point), output captured; `cwd`
    picks the workspace (default: this checkout)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    if results is not None:
        env["REPRO_RESULTS"] = str(results)
        env["REPRO_FIGURES"] = str(results.parent / "figures")
    return subprocess.run(
        [sys.executable, "-m", "repro.cli", *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )


@pytest.fixture(scope="session")
def repro() -> Callable[..., subprocess.CompletedProcess]:
    return run_repro


@pytest.fixture
def repro_main(capsys: pytest.CaptureFixture[str]) -> Callable[..., subprocess.CompletedProcess]:
    """`repro ARGS` through the console script's own function, in this process: for usage and
    messages, where a fresh interpreter costs seconds and checks nothing more (the `repro`
    fixture starts one)."""
    from repro.cli import main

    def run(*args: str) -> subprocess.CompletedProcess:
        try:
            code = main(list(args))
        except SystemExit as exc:  # argparse's --help and its usage errors
            code = exc.code
        out, err = capsys.readouterr()
        return subprocess.CompletedProcess(["repro", *args], code, out, err)

    return run


@pytest.fixture
def hold_lock() -> Iterator[Callable[[Path], subprocess.Popen]]:
    """Start another process that holds a run's lock until the test kills it (or it is killed at the end)."""
    holders: list[subprocess.Popen] = []

    def start(folder: Path) -> subprocess.Popen:
        code = textwrap.dedent(f"""
            import time
            from pathlib import Path
            from repro.harness.cache import run_lock
            with run_lock(Path({str(folder)!r})):
                print("locked", flush=True)
                time.sleep(120)
        """)
        holder = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE, text=True)
        holders.append(holder)
        assert holder.stdout.readline() == "locked\n"
        return holder

    yield start
    for holder in holders:
        holder.kill()
        holder.wait()


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--update-goldens", action="store_true",
                     help="rewrite tests/goldens.json from the current code (after bumping repro.behaviour.BEHAVIOUR)")


SLOW_FIXTURES = {"repro", "hold_lock", "killed_at_first_checkpoint"}  # start the CLI or a training in a subprocess
SLOW_MODULES = {"test_e2e", "test_ray", "test_dying", "test_train", "test_probe", "test_bench", "test_ecosystem", "test_workspace",
                "test_golden", "test_other_python"}  # the goldens train too, the other Python installs; CI runs them


def pytest_sessionstart(session: pytest.Session) -> None:
    """Start the second Python's install (minutes where pybullet compiles) as the session starts, so
    that it overlaps the suite; once, in the controller of an xdist run, for tests/test_other_python.py."""
    import second_python

    config = session.config
    if hasattr(config, "workerinput") or not second_python.PYTHONS or os.environ.get(second_python.VENV_ENV):
        return
    if not second_python.selected(config.args, config.option.markexpr or "", config.invocation_params.dir):
        return
    folder = Path(tempfile.mkdtemp(prefix="repro-py313-"))
    os.environ[second_python.VENV_ENV] = str(folder)  # the workers inherit it
    config.stash[_SECOND_PYTHON] = (second_python.start_install(folder), folder)


def pytest_sessionfinish(session: pytest.Session) -> None:
    """End the second Python's install if it still runs, and remove its venv."""
    started = session.config.stash.get(_SECOND_PYTHON, None)
    if started is None:
        return
    process, folder = started
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGTERM)
        process.wait()
    shutil.rmtree(folder, ignore_errors=True)


_SECOND_PYTHON = pytest.StashKey[tuple[subprocess.Popen, Path]]()


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "slow: trains or starts the CLI in a subprocess (the fast tier: -m 'not slow')")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Everything that trains or starts the CLI in a subprocess is slow; CI runs both tiers."""
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1] if item.module else ""
        if module in SLOW_MODULES or SLOW_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)

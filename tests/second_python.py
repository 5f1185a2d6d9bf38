"""Python 3.13 (pyenv's) in a venv with the reading stack, installed from the lock file.

The install takes minutes where pip has to compile pybullet (no wheel for 3.13; 468 s measured on a
loaded 2-core machine, then pip reuses the wheel it keeps), so conftest starts it in the background
when the session starts, and tests/test_other_python.py waits for it: the build overlaps the suite.
"""

import re
import shlex
import subprocess
import time
import tomllib
from pathlib import Path

from repro.paths import ROOT

TRAINING_STACK = {"torch", "stable-baselines3", "tensorboard"}  # what only training and replays import
INSTALL_TIMEOUT_S = 1500
PYTHONS = sorted(Path.home().glob(".pyenv/versions/3.13*/bin/python"))
VENV_ENV = "REPRO_SECOND_PYTHON_DIR"  # the folder of an install started at the session's start
TEST_FILE = Path(__file__).with_name("test_other_python.py")


def reading_stack() -> list[str]:
    """The project's dependencies (pyproject.toml) without the training stack, as pip requirements."""
    dependencies = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    return [d for d in dependencies if re.split(r"[<>=!~ \[]", d, maxsplit=1)[0] not in TRAINING_STACK]


def start_install(folder: Path) -> subprocess.Popen:
    """Make folder/venv and install the reading stack there, in the background and niced (a pybullet
    build runs 4 compilers; the suite's own tests, some of them timed, go first); the exit code goes
    to folder/rc once done, pip's output to folder/install.log."""
    venv = folder / "venv"
    pip = [str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "-c", str(ROOT / "constraints.txt"),
           *reading_stack()]
    script = (f"({shlex.join([str(PYTHONS[-1]), '-m', 'venv', str(venv)])} && {shlex.join(pip)}) "
              f"> {shlex.quote(str(folder / 'install.log'))} 2>&1; echo $? > {shlex.quote(str(folder / 'rc.tmp'))}; "
              f"mv {shlex.quote(str(folder / 'rc.tmp'))} {shlex.quote(str(folder / 'rc'))}")
    return subprocess.Popen(["nice", "-n", "10", "bash", "-c", script], stdin=subprocess.DEVNULL, start_new_session=True)


def wait_for_install(folder: Path) -> Path:
    """The venv's python once the install in `folder` succeeded; AssertionError with pip's last words if not."""
    deadline = time.monotonic() + INSTALL_TIMEOUT_S
    while not (folder / "rc").exists():
        assert time.monotonic() < deadline, f"the install in {folder} took over {INSTALL_TIMEOUT_S} s"
        time.sleep(1)
    code = (folder / "rc").read_text().strip()
    assert code == "0", f"pip install exited {code}: {(folder / 'install.log').read_text()[-3000:]}"
    return folder / "venv" / "bin" / "python"


def selected(args: list[str], markexpr: str, cwd: Path) -> bool:
    """Whether a session of these command-line paths (relative to `cwd`) and -m expression runs
    tests/test_other_python.py."""
    if "not slow" in markexpr:
        return False
    targets = [(cwd / arg.split("::")[0]).resolve() for arg in args if not arg.startswith("-")] or [TEST_FILE.parent]
    return any(target == TEST_FILE or target in TEST_FILE.parents for target in targets)

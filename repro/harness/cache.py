"""The run cache: run keys, run folders, their states and per-run locks.

A run folder is results/<figure>/<name>-<key[:12]>/. The key hashes the run's resolved settings,
the parsed data it reads, the library versions and the behaviour version that stands for the code
(repro/behaviour.py, guarded by tests/test_golden.py), so changing what a run computes trains anew
instead of silently reusing a stale result, while a refactor or a comment retrains nothing. The
files themselves are written whole by repro.files.
"""

import errno
import fcntl
import hashlib
import json
import os
import shutil
import zipfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any

from filelock import FileLock, Timeout

from repro import paths
from repro.behaviour import BASELINES, BEHAVIOUR
from repro.errors import ReproError, user_os_error
from repro.files import (
    CKPT_DIR,
    DIGESTED,
    DIGESTS,
    CKPT_STATE,
    CONFIG_FILE,
    CURVE_FILE,
    LOCK_FILE,
    META_FILE,
    POLICY_FILE,
    PROGRESS_FILE,
    atomic_write_bytes,
    atomic_write_json,
    read_curve,
    digest_mismatch,
    file_digests,
    read_json,
    safe_name,
)
from repro.settings import RunSettings
from repro.tomlfile import read_toml

LABELS = ("figure", "name", "variant", "profile")  # RunSettings fields that name a run, not how it trains

PROSE_KEYS = ("description", "design", "hung_lift_cm")  # robot and gait keys that change no number: text, and
# the foot lift a test expects of a gait
LIBRARIES = ("torch", "pybullet", "stable_baselines3", "gymnasium", "numpy")
RUN_MARKERS = (LOCK_FILE, META_FILE, CURVE_FILE, CKPT_DIR, POLICY_FILE)  # a folder with any of these is a run
PARSE_ERRORS = (ValueError, KeyError, TypeError, OSError, zipfile.BadZipFile)  # what a damaged run file raises
LOCK_PATIENCE_S = 0.5  # a `repro status` probe holds a lock for microseconds; don't mistake it for a run


# --- keys ---------------------------------------------------------------------------------------

def canonical_json(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"))


def key_settings(config: RunSettings) -> dict[str, Any]:
    """The resolved settings that reach the simulation or the learner: the config minus its labels,
    and minus every option at the value that reproduces the behaviour from before it existed, so
    that adding an option leaves every existing key as it was (behaviour.BASELINES)."""
    settings = {k: v for k, v in config.to_dict().items() if k not in LABELS}
    for option, baseline in BASELINES.items():
        section, _, name = option.rpartition(".")
        table = settings.get(section) if section else settings
        if isinstance(table, dict) and name in table and _same_value(table[name], baseline):
            del table[name]
    return settings


def _same_value(value: Any, baseline: Any) -> bool:
    return canonical_json(value) == canonical_json(baseline) or (
        isinstance(value, (int, float)) and isinstance(baseline, (int, float)) and float(value) == float(baseline)
        and not isinstance(value, bool) and not isinstance(baseline, bool))


def _without_prose(table: dict[str, Any]) -> dict[str, Any]:
    """A parsed data file without its prose (comments are gone with parsing; these keys are text)."""
    return {k: v for k, v in table.items() if k not in PROSE_KEYS}


def data_content(config: RunSettings) -> dict[str, Any]:
    """The parsed data this run reads: its robot table, its URDF's bytes (PyBullet parses those),
    its gait and its reward mix. A comment, a reordering or another robot's, gait's or mix's edit
    leaves it as it is."""
    from repro.sim.robots import load_robot

    robot = load_robot(config.robot)
    return {
        "robot": _without_prose(read_toml(paths.ROBOTS_DIR / f"{config.robot}.toml")),
        "urdf": hashlib.sha256(robot.urdf_path.read_bytes()).hexdigest(),
        "gait": _without_prose(read_toml(paths.GAITS_DIR / f"{config.gait}.toml")),
        "reward": read_toml(paths.DATA_DIR / "rewards.toml").get(config.reward),
    }


@cache
def library_versions() -> dict[str, str]:
    """Installed versions, read from package metadata so that no library has to be imported."""
    versions = {}
    for name in LIBRARIES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def key_ingredients(config: RunSettings) -> dict[str, Any]:
    """What the key hashes: the behaviour version (for the code), the settings, the data, the libraries."""
    return {"behaviour": BEHAVIOUR, "settings": key_settings(config), "data": data_content(config),
            "versions": library_versions()}


def run_key(config: RunSettings) -> str:
    return _key_of(key_ingredients(config))


def _key_of(ingredients: dict[str, Any]) -> str:
    return hashlib.sha256(canonical_json(ingredients).encode()).hexdigest()


def config_record(config: RunSettings) -> dict[str, Any]:
    """A run folder's config.json: its key, what the key hashes, and the whole config (labels too)."""
    ingredients = key_ingredients(config)  # reads the run's data files once for both
    return {"key": _key_of(ingredients), **ingredients, "config": config.to_dict()}


def stale_reason(folder: Path, config: RunSettings) -> str | None:
    """Why the run in `folder` is not this checkout's run of `config` (None if it is): the first of
    behaviour version, data and settings that differs from what it recorded. Library versions alone
    never make a run stale: such a run was made elsewhere (repro.harness.elsewhere), and every reader uses it."""
    ingredients = key_ingredients(config)
    if folder.name.endswith(_key_of(ingredients)[:12]):
        return None
    try:
        recorded = read_json(folder / CONFIG_FILE)
    except (OSError, ValueError):
        recorded = {}
    if "behaviour" not in recorded:
        return "keyed by source code, before behaviour versions"
    if recorded["behaviour"] != ingredients["behaviour"]:
        return f"behaviour version {recorded['behaviour']}, the code is at {ingredients['behaviour']}"
    data = ingredients["data"]
    changed = [part for part in data if recorded.get("data", {}).get(part) != data[part]]
    if changed:
        return f"its {', '.join(changed)} data changed"
    if canonical_json(recorded.get("settings")) != canonical_json(ingredients["settings"]):
        return "other settings"
    if recorded.get("versions") != ingredients["versions"]:
        return None  # the key differs by library versions alone: made elsewhere, not stale
    return "other settings"  # the same recorded ingredients under another key: settings it did not record


def run_dir(config: RunSettings, key: str | None = None) -> Path:
    """The run's folder; pass its `key` if already computed (the key reads the run's data files).
    Its figure and name are each one folder name (a config.json edited by hand could say '..')."""
    name = f"{safe_name(config.name, 'run name')}-{(key or run_key(config))[:12]}"
    return paths.results_dir() / safe_name(config.figure, "figure name") / name


# --- reading run files ---------------------------------------------------------------------------

def run_commit(folder: Path) -> str | None:
    """The run's git commit (10 hex digits, '+dirty' if the tree had edits), from its meta.json;
    None without a readable one. What figures and replays name as a run's code."""
    try:
        meta = read_json(folder / META_FILE)
    except (OSError, ValueError):
        return None
    commit = meta.get("git_commit") if isinstance(meta, dict) else None
    if not commit:
        return "unknown commit"
    return f"{commit[:10]}{'+dirty' if meta.get('git_dirty') else ''}"


def read_object(path: Path) -> dict[str, Any]:
    """A JSON file that must hold an object (meta.json, progress.json): anything else is garbage."""
    obj = read_json(path)
    if not isinstance(obj, dict):
        raise ValueError(f"not a JSON object: {type(obj).__name__}")
    return obj


FINISHED = ("done", "diverged")  # states that a launch keeps as they are (only --force retrains them)


@dataclass(frozen=True)
class RunState:
    """What a run folder holds. `state` is done | diverged | partial | missing | corrupt."""

    state: str
    steps: int = 0
    resumes_at: int = 0  # the checkpoint's steps: where training continues (0: it starts afresh)
    smoke: bool = False
    meta_status: str | None = None
    error: str | None = None
    problems: tuple[str, ...] = ()
    config: RunSettings | None = None
    verified: bool = False  # a finished run whose meta.json digests match its curve (and policy)

    def describe(self) -> str:
        if self.state == "corrupt":
            return f"corrupt ({'; '.join(self.problems)})"
        of = f" of {self.config.steps:,}" if self.config is not None else ""  # how far a long run has got
        text = f"partial at {self.steps:,}{of} steps" if self.state == "partial" else self.state
        if self.state == "diverged":
            return self.error or "diverged"
        if self.state != "done" and self.meta_status in ("failed", "interrupted"):
            text += f" ({self.meta_status})"  # a run that failed before its first checkpoint: missing (failed)
        return text


def run_state(folder: Path) -> RunState:
    """Classify a run folder; files that do not parse make it corrupt (reported, never plotted)."""
    if not folder.is_dir():
        return RunState("missing")
    problems: list[str] = []
    parsed: dict[str, Any] = {}
    for name, parse in RUN_FILE_PARSERS.items():
        path = folder / name
        if path.exists():
            try:
                parsed[name] = parse(path)
            except PARSE_ERRORS as exc:
                problems.append(f"{name}: {exc}")
    config: RunSettings | None = parsed.get(CONFIG_FILE)
    meta = parsed.get(META_FILE, {})
    smoke = bool(config and config.smoke)
    status = meta.get("status")
    if status == "complete":
        problems += _finished_problems(folder, meta, config, parsed.get(CURVE_FILE))
    if problems:
        return RunState("corrupt", smoke=smoke, meta_status=status, problems=tuple(problems), config=config)
    curve = parsed.get(CURVE_FILE) or []
    resumes_at = parsed.get(f"{CKPT_DIR}/{CKPT_STATE}", 0)
    steps = max(int(curve[-1]["timesteps"]) if curve else 0, resumes_at)
    common = {"resumes_at": resumes_at, "smoke": smoke, "meta_status": status, "error": meta.get("error"),
              "config": config}
    # Done = the launcher marked it complete (only after train wrote policy.zip), with its config and a
    # curve that reaches the run's own steps (_finished_problems). policy.zip itself may be absent: git
    # keeps only the policies Figs. 10-12 need (.gitignore), and a fresh clone must still see the
    # other finished runs as results, never retrain over them.
    if status == "complete":
        return RunState("done", steps=steps, verified=isinstance(meta.get(DIGESTS), dict), **common)
    if status == "diverged":  # PPO's numbers blew up: the run's outcome, with its curve up to there
        diverged = meta.get("diverged")
        at = diverged.get("steps") if isinstance(diverged, dict) else None
        return RunState("diverged", steps=max(steps, at if isinstance(at, int) else 0), **common)
    if steps > 0 or POLICY_FILE in parsed:
        return RunState("partial", steps=steps, **common)
    return RunState("missing", **common)


def _finished_problems(folder: Path, meta: dict[str, Any], config: RunSettings | None,
                       curve: list[dict[str, float | int]] | None) -> list[str]:
    """What keeps a run that meta.json calls complete from being a result: a missing config.json
    (its labels, smoke among them), a curve that falls short of the run's own steps (cut or edited),
    a file whose sha256 differs from the one the run recorded (swapped, edited or damaged)."""
    problems = []
    if not (folder / CONFIG_FILE).exists():
        problems.append(f"{CONFIG_FILE}: missing, though {META_FILE} says complete")
    if not curve and not (folder / CURVE_FILE).exists():
        problems.append(f"{CURVE_FILE}: missing, though {META_FILE} says complete")
    elif config is not None and curve is not None and int(curve[-1]["timesteps"] if curve else 0) < config.steps:
        last = int(curve[-1]["timesteps"]) if curve else 0
        problems.append(f"{CURVE_FILE}: short, ends at {last:,} of the run's {config.steps:,} steps")
    for name in DIGESTED:
        if (folder / name).is_file():
            mismatch = digest_mismatch(folder / name, meta)
            if mismatch:
                problems.append(mismatch)
    return problems


def record_digests(folder: Path) -> bool:
    """Record in a done run's meta.json the sha256 of its curve.csv and policy.zip as they are now,
    if it has none yet (runs finished before runs recorded them); True if it wrote them. Under the
    run's lock, so a training run is never written to."""
    with run_lock(folder):
        state = run_state(folder)
        meta = read_json(folder / META_FILE) if state.state == "done" else {}
        if state.state != "done" or DIGESTS in meta:
            return False
        atomic_write_json(folder / META_FILE, {**meta, DIGESTS: file_digests(folder)})
        return True


def policy_unavailable(folder: Path, state: RunState | None = None) -> str | None:
    """Why a run's trained policy cannot be loaded, None if it can: the run is not finished, or it is
    finished without the policy.zip (a study's run, copied by key, whose policies git does not keep).
    `state` is the folder's run_state, for a caller that has read it already."""
    state = run_state(folder) if state is None else state
    if state.state != "done":
        return state.describe()
    return None if (folder / POLICY_FILE).is_file() else "no policy.zip kept"


def checkpoint_steps(path: Path) -> int:
    """Steps of the checkpoint that ckpt/state.json points to; its model file must be a sound zip."""
    state = read_json(path)
    _check_zip(path.parent / state["model"])
    return int(state["timesteps"])


def _check_zip(path: Path) -> None:
    """Reading the directory at a zip's end catches a cut-off file without reading megabytes of
    weights for every run that `repro list` shows."""
    with zipfile.ZipFile(path) as archive:
        if not archive.namelist():
            raise ValueError("empty zip")


RUN_FILE_PARSERS: dict[str, Callable[[Path], Any]] = {  # each file a run writes, and how run_state checks that it parses
    CONFIG_FILE: lambda p: RunSettings.from_dict(read_json(p)["config"]),
    META_FILE: read_object,
    CURVE_FILE: read_curve,
    PROGRESS_FILE: read_object,
    f"{CKPT_DIR}/{CKPT_STATE}": checkpoint_steps,
    POLICY_FILE: _check_zip,
}


def run_folders(figure: str | None = None) -> list[Path]:
    """Training-run folders under results/ (or one figure's): those holding any file a run writes.

    Hidden folders (a clean in progress) and the entries of derived results (repro.harness.derived,
    which hold none of those files) are not runs.
    """
    root = paths.results_dir()
    figures = [root / figure] if figure else sorted(p for p in root.glob("*") if p.is_dir())
    return sorted(
        p for fig in figures if fig.is_dir() for p in fig.iterdir()
        if p.is_dir() and not p.name.startswith(".") and any((p / marker).exists() for marker in RUN_MARKERS)
    )


# --- locks ---------------------------------------------------------------------------------------

def find_twin(folder: Path, key: str) -> Path | None:
    """A finished run elsewhere with this run's `key`: the same config, code, data and libraries
    (only the labels differ), e.g. Fig. 5's INL run and Fig. 7's k_b = 0.5 run, or a study's
    [variants.float32] run and the figure it compares with. Training is deterministic, so its
    result is this run's result."""
    for other in sorted(paths.results_dir().glob(f"*/*-{key[:12]}")):
        if other == folder or run_state(other).state != "done":  # a derived entry is never done
            continue
        try:
            key_there = read_json(other / CONFIG_FILE).get("key")
        except (OSError, ValueError, AttributeError):
            continue
        if key_there == key:
            return other
    return None


def copy_run(source: Path, folder: Path, config: RunSettings) -> None:
    """Copy a finished twin's files into `folder` (whose lock the caller holds) as the run `config`.

    meta.json goes last: until it says complete the copy is not done, so a crash midway leaves a
    checkpoint-less partial run, which the next launch trains afresh. The copy's config.json holds
    its own labels (figure, name, variant), and its meta.json says where it was copied from.
    """
    for path in sorted(source.rglob("*")):
        relative = path.relative_to(source)
        if not path.is_file() or relative.parts[0] in (CKPT_DIR, LOCK_FILE, META_FILE, CONFIG_FILE):
            continue
        (folder / relative).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(folder / relative, path.read_bytes())
    recorded = read_json(source / CONFIG_FILE)
    labels = {label: getattr(config, label) for label in LABELS}
    atomic_write_json(folder / CONFIG_FILE, {**recorded, "config": {**recorded["config"], **labels}})
    meta = read_json(source / META_FILE)
    atomic_write_json(folder / META_FILE, {**meta, "copied_from": source.relative_to(paths.results_dir()).as_posix(),
                                           "copied_at": datetime.now(timezone.utc).isoformat(timespec="seconds")})


class RunBusy(ReproError):
    """Another live process holds the run's lock."""

    def __init__(self, folder: Path, pid: int | None) -> None:
        super().__init__(f"{folder.name}: running elsewhere (pid {pid if pid is not None else 'unknown'})")
        self.pid = pid


@contextmanager
def run_lock(folder: Path) -> Iterator[None]:
    """Hold the run's lock (filelock's flock) for the block; raises RunBusy, with the holder's pid,
    if a live process holds it.

    flock belongs to the open file, so the kernel drops it when its process dies (even by kill -9):
    a stale lock is simply taken over. filelock does not say who holds a lock, so the holder writes
    its pid into the lock file once it has the lock (information only). The file is never replaced
    nor truncated by a waiter (filelock opens it as it is and keeps it on release), so the pid stays
    the holder's and every process locks the same file.
    """
    lock = FileLock(folder / LOCK_FILE, timeout=LOCK_PATIENCE_S, mode=0o644, preserve_lock_file=True,
                    on_acquired=_write_pid)
    try:
        if (folder / LOCK_FILE).is_dir():  # filelock would wait on it until its timeout, then say "busy"
            raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(folder / LOCK_FILE))
        folder.mkdir(parents=True, exist_ok=True)
        lock.acquire()
    except Timeout:
        raise RunBusy(folder, _pid_in(folder / LOCK_FILE)) from None
    except OSError as exc:  # a file where the figure's folder belongs, a full disk, no permission
        message = user_os_error(exc)
        if message is None:
            raise
        raise ReproError(f"cannot take the lock of run {folder}: {message}") from None
    try:
        yield
    finally:
        lock.release()


def _write_pid(fd: int) -> None:
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)


def lock_holder(folder: Path) -> int | None:
    """The pid running this run right now (0 if not yet readable), or None if nobody holds its lock.

    A shared flock probes the lock that run_lock takes exclusively: filelock has no probe that leaves
    a lock alone (acquiring it would make a run starting at that moment see a holder), nor a holder's pid.
    """
    path = folder / LOCK_FILE
    if not path.exists():
        return None
    fd = os.open(path, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return _pid_in(path) or 0
        return None
    finally:
        os.close(fd)


def _pid_in(path: Path) -> int | None:
    try:
        text = path.read_text(errors="replace").strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


def remove_run(folder: Path) -> None:
    """Delete a run folder unless it is running; renamed away first, so a crash midway never leaves
    half a run that looks like a real one (hidden .trash-* folders are finished off next time)."""
    with run_lock(folder):
        trash = folder.with_name(f".trash-{folder.name}-{os.getpid()}")
        os.replace(folder, trash)
    shutil.rmtree(trash)
    for leftover in folder.parent.glob(".trash-*"):
        shutil.rmtree(leftover, ignore_errors=True)

"""The worker side of a launch: one run trained in this process under its lock, recorded in meta.json.

Shared by every backend (local processes, Ray tasks): the process set-up (one torch thread, Ctrl-C
and SIGTERM handling, a watchdog for a dead launcher), the run's attempt (settle what a crash left,
train, record complete / diverged / failed / interrupted), and the facts about this machine and
checkout that every run's meta.json records.
"""

import contextlib
import functools
import multiprocessing
import os
import platform
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from repro import paths
from repro.errors import ReproError, TrainingDiverged, user_os_error
from repro.files import (
    CKPT_DIR,
    CONFIG_FILE,
    CURVE_FILE,
    DIGESTS,
    META_FILE,
    POLICY_FILE,
    PROGRESS_FILE,
    atomic_write_json,
    file_digests,
    read_json,
)
from repro.harness.cache import (
    FINISHED,
    RunBusy,
    config_record,
    library_versions,
    run_lock,
    run_state,
)
from repro.harness.rollback import roll_back
from repro.settings import RunSettings

LOG_FILE = "worker.log"  # the run's stdout/stderr (library banners, warnings): kept off the live display
# --force removes these first-to-last: once the policy and meta are gone the run is no longer done,
# once the checkpoint is gone nothing resumes from the old curve, so a crash midway stays consistent.
FORCE_ORDER = (POLICY_FILE, META_FILE, CKPT_DIR, CURVE_FILE, PROGRESS_FILE, "tb", CONFIG_FILE, LOG_FILE)

_worker = {"in_run": False, "interrupted": False}
worker_idle = threading.Event()  # set while no train_one call is under way
worker_idle.set()
LAUNCHER_POLL_S = 1.0
ORPHAN_GRACE_S = 120.0  # for an orphaned worker's run to finish its checkpoint and meta.json writes


# What a run's process imports (torch, stable-baselines3, PyBullet; torch.optim's first optimizer
# imports torch._dynamo): about 3.5 s of CPU, more than a smoke run trains, paid once per launch.
WORKER_PRELOAD = ["repro.harness.worker", "repro.rl.train", "repro.rl.online", "torch._dynamo"]


@functools.cache
def worker_context() -> multiprocessing.context.BaseContext:
    """Fresh worker processes forked from a server that imported WORKER_PRELOAD once, where the
    platform has one (Linux, macOS); spawned elsewhere. The server ignores Ctrl-C, and so does
    each of its workers until init_worker says otherwise."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    from multiprocessing import forkserver

    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(WORKER_PRELOAD)
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # the server inherits it: Ctrl-C is the launcher's
    # and its stdout and stderr: PyBullet's import prints its build banner, no line of the launch's
    # output; a worker's own output goes to its run's log, its errors come back through the pool
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    os.close(devnull)
    try:
        forkserver.ensure_running()
    finally:
        for fd, original in zip((1, 2), saved):
            os.dup2(original, fd)
            os.close(original)
        signal.signal(signal.SIGINT, previous)
    # Wait here for the imports, where a Ctrl-C leaves nothing behind, not in a pool's first start,
    # which it would cut after the server has taken the work: that worker then finds the pool gone.
    ready = context.Process(target=os.getpid)
    ready.start()
    ready.join()
    return context


def forkserver_gone() -> bool:
    """Whether this launch's forkserver has died (killed), which breaks the pools of its workers
    whether or not the workers themselves died. Probed without reaping it (WNOWAIT), so that
    multiprocessing still sees it gone and starts a new one for the next worker."""
    from multiprocessing import forkserver

    pid = getattr(forkserver._forkserver, "_forkserver_pid", None)
    if pid is None:
        return False
    try:
        return os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is not None
    except ChildProcessError:  # reaped already: gone
        return True


@contextlib.contextmanager
def worker_pool(processes: int, initializer: Callable[[], None] | None = None) -> Iterator[ProcessPoolExecutor]:
    """A pool of worker_context processes for work that needs no checkpoint (measurements): a block
    that ends in an exception (a Ctrl-C, which those workers ignore, a failure, or a consumer that
    stops early) terminates the workers instead of waiting for their work to finish."""
    pool = ProcessPoolExecutor(processes, mp_context=worker_context(), initializer=initializer)
    try:
        yield pool
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        for worker in multiprocessing.active_children():
            worker.terminate()
        raise
    pool.shutdown()


def single_torch_thread() -> None:
    """One BLAS/torch thread in this process: processes are the parallelism (on 2 cores torch's
    default threading made small-MLP PPO several times slower)."""
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["MKL_NUM_THREADS"] = "1"
    import torch

    torch.set_num_threads(1)


def init_worker(takes_ctrl_c: bool = True) -> None:
    """One BLAS/torch thread per run (runs are the parallelism); SIGTERM, and Ctrl-C unless the
    launcher ignores it (as a background job does), handled by on_sigint; a watchdog stops the
    worker when its launcher dies."""
    single_torch_thread()
    signal.signal(signal.SIGINT, on_sigint if takes_ctrl_c else signal.SIG_IGN)
    signal.signal(signal.SIGTERM, on_sigint)
    threading.Thread(target=_exit_with_launcher, args=(os.getppid(),), daemon=True).start()


def _exit_with_launcher(parent: int) -> None:
    """A launcher killed with kill -9 forwards no Ctrl-C, and its orphaned worker would train on,
    then wait for work forever (holding ~1 GB): stop the run as Ctrl-C does, let it record that
    in meta.json, and exit. A local worker's launcher is multiprocessing's parent process (the OS
    parent of a forkserver's worker is the server, which outlives the launcher while a worker
    lives); a Ray task's is its raylet, the OS parent."""
    launcher = multiprocessing.parent_process()
    if launcher is not None:
        launcher.join()  # returns once the launcher's end of their pipe is closed
    else:
        while os.getppid() == parent:
            time.sleep(LAUNCHER_POLL_S)
    os.kill(os.getpid(), signal.SIGTERM)
    worker_idle.wait(ORPHAN_GRACE_S)
    os._exit(130)


def on_sigint(signum: int, frame: Any) -> None:
    """Interrupt training once; a second Ctrl-C (or the parent's forwarded one) must not cut the
    meta.json write that records the interruption, and a run not yet started just doesn't start."""
    if _worker["interrupted"]:
        return
    _worker["interrupted"] = True
    if _worker["in_run"]:
        raise KeyboardInterrupt


@dataclass(frozen=True)
class RunRequest:
    """What a backend is asked to train: one run's config, its folder, the launch's metadata, --force."""

    config: dict[str, Any]
    folder: str
    meta_base: dict[str, Any]
    force: bool


def train_request(request: RunRequest) -> dict[str, Any]:
    return train_one(request.config, request.folder, request.meta_base, request.force)


def train_one(config_dict: dict[str, Any], folder: str, meta_base: dict[str, Any], force: bool) -> dict[str, Any]:
    """Run one config under its lock; returns an outcome dict (never raises for a failed run)."""
    config = RunSettings.from_dict(config_dict)
    run = Path(folder)
    outcome = {"name": config.name, "figure": config.figure, "folder": folder}
    if _worker["interrupted"]:
        return {**outcome, "status": "interrupted", "message": "not started"}
    worker_idle.clear()
    try:
        return train_under_lock(run, force, outcome, lambda settled: _attempt(config, run, meta_base, outcome, settled))
    except (ReproError, OSError) as exc:  # before the attempt could record itself: a full disk, a file
        # where the figure's folder belongs, a lock that is a folder
        message = str(exc) if isinstance(exc, ReproError) else user_os_error(exc)
        if message is None:
            raise
        return {**outcome, "status": "failed", "message": f"{message}; the run's files are as they were"}
    finally:
        worker_idle.set()


@dataclass(frozen=True)
class Settled:
    """A run folder as `settle` leaves it, under the run's lock, before training."""

    skip: dict[str, str] | None  # the outcome to report instead of training (finished meanwhile, corrupt)
    rolled_back: list[str]  # what a crash had left and roll_back undid, one note each
    resumes_at: int  # the steps of the checkpoint the run resumes from (0: from the start)


def train_under_lock(run: Path, force: bool, outcome: dict[str, Any],
                     train: Callable[[Settled], dict[str, Any]]) -> dict[str, Any]:
    """Hold the run's lock, settle its folder, and return `train(settled)`'s outcome, or the outcome
    that says why the run does not train now: finished meanwhile, corrupt, or busy (locked by another
    process). Every backend trains through this, so local and Ray runs treat a folder alike."""
    try:
        with run_lock(run):
            settled = settle(run, force)
            return {**outcome, **settled.skip} if settled.skip is not None else train(settled)
    except RunBusy as exc:
        return {**outcome, "status": "busy", "message": str(exc)}


def settle(run: Path, force: bool) -> Settled:
    """Under the run's lock, before training: undo what a crash left (or clear it for --force)."""
    rolled_back = [] if force else roll_back(run)  # a crash's leftovers, undone first
    state = run_state(run)
    if force:
        _clear(run)
        return Settled(None, rolled_back, 0)
    if state.state in FINISHED:
        return Settled({"status": "cache hit", "message": "finished elsewhere meanwhile"}, rolled_back, 0)
    if state.state == "corrupt":
        return Settled({"status": "failed", "message": f"{state.describe()}; rerun with --force"}, rolled_back, 0)
    return Settled(None, rolled_back, state.resumes_at)


def _clear(run: Path) -> None:
    for name in FORCE_ORDER:
        path = run / name
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)


def _attempt(config: RunSettings, run: Path, meta_base: dict, outcome: dict, settled: Settled) -> dict[str, Any]:
    """Train with meta.json saying running, then complete / failed / interrupted; what roll_back
    undid before this attempt is recorded in meta.json and leads every message."""
    # a Ray driver's roll-back (in the real folder), then ours
    rolled_back = [*meta_base.get("rolled_back", []), *settled.rolled_back]
    atomic_write_json(run / CONFIG_FILE, config_record(config))
    previous = _previous_attempts(run)
    meta = {**meta_base, "status": "running", "pid": os.getpid(), "start": now(),
            "resumed_from_steps": settled.resumes_at, "rolled_back": rolled_back, "previous_attempts": previous}
    said = f"rolled back {'; '.join(rolled_back)}; " if rolled_back else ""
    atomic_write_json(run / META_FILE, meta)
    started = time.monotonic()
    log = os.open(run / LOG_FILE, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    os.dup2(log, 1)  # this process serves this one run, so its output can simply go with the run
    os.dup2(log, 2)
    os.close(log)
    try:
        _worker["in_run"] = True
        if _worker["interrupted"]:  # Ctrl-C came while this attempt was set up: it must not train to the end
            raise KeyboardInterrupt
        if config.online:  # kind "online": one robot learning without resets (paper Sec. VI.B)
            from repro.rl.online import train_online as train
        else:
            from repro.rl.train import train

        note = train(config, run)
    except KeyboardInterrupt:
        _worker["in_run"] = False
        atomic_write_json(run / META_FILE, {**meta, "status": "interrupted", "end": now()})
        return {**outcome, "status": "interrupted", "message": f"{said}stopped at {run_state(run).steps:,} steps"}
    except TrainingDiverged as exc:  # an outcome, kept like a finished run (only --force retrains it)
        _worker["in_run"] = False
        atomic_write_json(run / META_FILE, {**meta, "status": "diverged", "end": now(), "error": str(exc),
                                            "diverged": {"steps": exc.steps, "cause": exc.cause}})
        return {**outcome, "status": "diverged", "message": f"{said}{exc}"}
    except Exception as exc:  # a failed run is reported and recorded, and must not stop the others
        _worker["in_run"] = False
        first_line = next(iter(str(exc).strip().splitlines()), "")  # torch errors go on with whole tensors
        users = user_os_error(exc)  # a full disk, a permission: the machine's, not the code's
        message = (first_line if isinstance(exc, ReproError)
                   else f"{users}; the run resumes from its last checkpoint" if users
                   else f"{type(exc).__name__}: {first_line} (a bug; see {run / META_FILE})")
        failed = {**meta, "status": "failed", "end": now(), "error": message, "traceback": traceback.format_exc()}
        try:
            atomic_write_json(run / META_FILE, failed)
        except OSError:  # the disk that failed the run may not take its record either: the message says it
            pass
        return {**outcome, "status": "failed", "message": f"{said}{message}"}
    _worker["in_run"] = False
    finish(run, {**meta, "status": "complete", "end": now()})
    return {**outcome, "status": "trained", "message": f"{said}{note}; {config.steps:,} steps",
            "seconds": time.monotonic() - started}


def finish(run: Path, meta: dict[str, Any]) -> None:
    """Mark a trained run complete, with the sha256 of its curve and policy (so that a swapped or
    edited file is never taken for the run's own), then drop its checkpoint: a finished run never
    resumes, and its checkpoint (weights and optimizer moments) is three times its policy's size."""
    atomic_write_json(run / META_FILE, {**meta, DIGESTS: file_digests(run)})
    shutil.rmtree(run / CKPT_DIR, ignore_errors=True)


def _previous_attempts(run: Path) -> list[dict[str, Any]]:
    """Earlier attempts of a resumed run, so meta.json keeps the whole history of its curve."""
    try:
        old = read_json(run / META_FILE)
    except (OSError, ValueError):
        return []
    if not isinstance(old, dict):
        return []
    summary = {k: old.get(k) for k in ("status", "start", "end", "error", "command", "git_commit", "hostname")}
    history = old.get("previous_attempts")
    return (history if isinstance(history, list) else []) + [summary]


def now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def meta_base() -> dict[str, Any]:
    """Facts about this launch shared by all its runs' meta.json."""
    commit, dirty = git_state()
    return {
        "git_commit": commit, "git_dirty": dirty, "versions": library_versions(),
        "command": sys.argv, "hostname": socket.gethostname(), "cpu": cpu_model(), "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
    }


OUTPUT_FOLDERS = ("results", "paper_figures")  # what runs write: an edit there is not an edit of the code


def git_state(root: Path = paths.ROOT) -> tuple[str | None, bool | None]:
    """HEAD and whether the code differs from it (the committed outputs may: a replay rewrites its CSV);
    read-only (--no-optional-locks: others share the tree)."""
    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", "--no-optional-locks", *args], cwd=root, capture_output=True,
                                  text=True, timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return done.stdout if done.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no", "--", ".", *(f":!{d}" for d in OUTPUT_FOLDERS))
    return (commit.strip() if commit else None), (bool(status.strip()) if status is not None else None)


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()

"""Run many RunConfigs: skip cached ones, resume partial ones, show live progress, survive failures.

Each run trains in a process of its own (spawned, one torch thread) that holds the run's lock for
its whole life and records the attempt in meta.json. One process per run means a run that crashes
hard (segfault, out of memory) takes down only itself. The backend is the seam where another way
of running workers (a Ray cluster) plugs in: anything with submit / release / shutdown.
"""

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
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Protocol, TextIO

from repro import paths
from repro.cache import (
    CKPT_DIR, CONFIG_FILE, CURVE_FILE, FINISHED, LOCK_FILE, META_FILE, POLICY_FILE, PROGRESS_FILE, RunBusy, atomic_write_json,
    config_record, copy_run, find_twin, holds_result, library_versions, lock_holder, read_json, roll_back, run_dir,
    run_key, run_lock, run_state,
)
from repro.errors import ReproError, TrainingDiverged
from repro.spec import RunConfig

REFRESH_S = 1.0
LOG_FILE = "worker.log"  # the run's stdout/stderr (library banners, warnings): kept off the live display
# --force removes these first-to-last: once the policy and meta are gone the run is no longer done,
# once the checkpoint is gone nothing resumes from the old curve, so a crash midway stays consistent.
FORCE_ORDER = (POLICY_FILE, META_FILE, CKPT_DIR, CURVE_FILE, PROGRESS_FILE, "tb", CONFIG_FILE, LOG_FILE)


class Backend(Protocol):
    """Where runs execute: submit a picklable call, release its resources once done, shut down."""

    def submit(self, fn: Callable[..., dict[str, Any]], *args: Any) -> Future: ...
    def release(self, future: Future) -> None: ...
    def shutdown(self) -> None: ...


class LocalBackend:
    """One spawned single-worker pool per run on this machine."""

    def __init__(self) -> None:
        self._pools: dict[Future, ProcessPoolExecutor] = {}

    def submit(self, fn: Callable[..., dict[str, Any]], *args: Any) -> Future:
        pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"), initializer=_init_worker)
        future = pool.submit(fn, *args)
        self._pools[future] = pool
        return future

    def release(self, future: Future) -> None:
        self._pools.pop(future).shutdown(wait=True)

    def shutdown(self) -> None:
        for future in list(self._pools):
            self.release(future)


def _ray_backend(address: str | None = None) -> Backend:
    """Imported only when chosen: Ray is an optional extra (repro.ray_backend says how to install it)."""
    from repro.ray_backend import RayBackend

    return RayBackend(address)


BACKENDS: dict[str, Callable[..., Backend]] = {"local": LocalBackend, "ray": _ray_backend}


# --- the worker side -----------------------------------------------------------------------------

_worker = {"in_run": False, "interrupted": False}
_worker_idle = threading.Event()  # set while no train_one call is under way
_worker_idle.set()
LAUNCHER_POLL_S = 1.0
ORPHAN_GRACE_S = 120.0  # for an orphaned worker's run to finish its checkpoint and meta.json writes


def single_torch_thread() -> None:
    """One BLAS/torch thread in this process: processes are the parallelism (on 2 cores torch's
    default threading made small-MLP PPO several times slower)."""
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["MKL_NUM_THREADS"] = "1"
    import torch

    torch.set_num_threads(1)


def _init_worker() -> None:
    """One BLAS/torch thread per run (runs are the parallelism); Ctrl-C and SIGTERM handled by
    _on_sigint; a watchdog stops the worker when its launcher dies."""
    single_torch_thread()
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:  # nohup-style launches stay immune
        signal.signal(signal.SIGINT, _on_sigint)
    signal.signal(signal.SIGTERM, _on_sigint)
    threading.Thread(target=_exit_with_launcher, args=(os.getppid(),), daemon=True).start()


def _exit_with_launcher(launcher: int) -> None:
    """A launcher killed with kill -9 forwards no Ctrl-C, and its orphaned worker would train on,
    then wait for work forever (holding ~1 GB): stop the run as Ctrl-C does, let it record that
    in meta.json, and exit."""
    while os.getppid() == launcher:
        time.sleep(LAUNCHER_POLL_S)
    os.kill(os.getpid(), signal.SIGTERM)
    _worker_idle.wait(ORPHAN_GRACE_S)
    os._exit(130)


def _on_sigint(signum: int, frame: Any) -> None:
    """Interrupt training once; a second Ctrl-C (or the parent's forwarded one) must not cut the
    meta.json write that records the interruption, and a run not yet started just doesn't start."""
    if _worker["interrupted"]:
        return
    _worker["interrupted"] = True
    if _worker["in_run"]:
        raise KeyboardInterrupt


def train_one(config_dict: dict[str, Any], folder: str, meta_base: dict[str, Any], force: bool) -> dict[str, Any]:
    """Run one config under its lock; returns an outcome dict (never raises for a failed run)."""
    config = RunConfig.from_dict(config_dict)
    run = Path(folder)
    outcome = {"name": config.name, "figure": config.figure, "folder": folder}
    if _worker["interrupted"]:
        return {**outcome, "status": "interrupted", "message": "not started"}
    _worker_idle.clear()
    try:
        with run_lock(run):
            verdict, rolled_back, resumes_at = settle(run, force)
            if verdict is not None:
                return {**outcome, **verdict}
            return _attempt(config, run, meta_base, outcome, resumes_at, rolled_back)
    except RunBusy as exc:
        return {**outcome, "status": "busy", "message": str(exc)}
    finally:
        _worker_idle.set()


def settle(run: Path, force: bool) -> tuple[dict[str, str] | None, list[str], int]:
    """Under the run's lock, before training: undo what a crash left (or clear it for --force).

    Returns (an outcome if the run must not train now, what was rolled back, the step it resumes
    at); every backend calls this, so local and Ray runs treat a folder alike.
    """
    rolled_back = [] if force else roll_back(run)  # a crash's leftovers, undone first
    state = run_state(run)
    if force:
        _clear(run)
        return None, rolled_back, 0
    if state.state in FINISHED:
        return {"status": "cache hit", "message": "finished elsewhere meanwhile"}, rolled_back, 0
    if state.state == "corrupt":
        return {"status": "failed", "message": f"{state.describe()}; rerun with --force"}, rolled_back, 0
    return None, rolled_back, state.resumes_at


def _clear(run: Path) -> None:
    for name in FORCE_ORDER:
        path = run / name
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)


def _attempt(config: RunConfig, run: Path, meta_base: dict, outcome: dict, resumed_from: int,
             rolled_back: list[str]) -> dict[str, Any]:
    """Train with meta.json saying running, then complete / failed / interrupted; what roll_back
    undid before this attempt is recorded in meta.json and leads every message."""
    rolled_back = [*meta_base.get("rolled_back", []), *rolled_back]  # a Ray driver's (in the real folder), then ours
    atomic_write_json(run / CONFIG_FILE, config_record(config))
    previous = _previous_attempts(run)
    meta = {**meta_base, "status": "running", "pid": os.getpid(), "start": _now(), "resumed_from_steps": resumed_from,
            "rolled_back": rolled_back, "previous_attempts": previous}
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
        from repro.train import train

        note = train(config, run)
    except KeyboardInterrupt:
        _worker["in_run"] = False
        atomic_write_json(run / META_FILE, {**meta, "status": "interrupted", "end": _now()})
        return {**outcome, "status": "interrupted", "message": f"{said}stopped at {run_state(run).steps:,} steps"}
    except TrainingDiverged as exc:  # an outcome, kept like a finished run (only --force retrains it)
        _worker["in_run"] = False
        atomic_write_json(run / META_FILE, {**meta, "status": "diverged", "end": _now(), "error": str(exc),
                                            "diverged": {"steps": exc.steps, "cause": exc.cause}})
        return {**outcome, "status": "diverged", "message": f"{said}{exc}"}
    except Exception as exc:  # a failed run is reported and recorded, and must not stop the others
        _worker["in_run"] = False
        first_line = next(iter(str(exc).strip().splitlines()), "")  # torch errors go on with whole tensors
        message = (first_line if isinstance(exc, ReproError)
                   else f"{type(exc).__name__}: {first_line} (a bug; see {run / META_FILE})")
        atomic_write_json(run / META_FILE, {**meta, "status": "failed", "end": _now(), "error": message,
                                            "traceback": traceback.format_exc()})
        return {**outcome, "status": "failed", "message": f"{said}{message}"}
    _worker["in_run"] = False
    atomic_write_json(run / META_FILE, {**meta, "status": "complete", "end": _now()})
    return {**outcome, "status": "trained", "message": f"{said}{note}; {config.steps:,} steps",
            "seconds": time.monotonic() - started}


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


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


# --- the parent side -----------------------------------------------------------------------------

def meta_base() -> dict[str, Any]:
    """Facts about this launch shared by all its runs' meta.json."""
    commit, dirty = git_state()
    return {
        "git_commit": commit, "git_dirty": dirty, "versions": library_versions(),
        "command": sys.argv, "hostname": socket.gethostname(), "cpu": _cpu_model(), "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
    }


def git_state() -> tuple[str | None, bool | None]:
    """HEAD and whether the tree differs from it; read-only (--no-optional-locks: others share the tree)."""
    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", "--no-optional-locks", *args], cwd=paths.ROOT, capture_output=True,
                                  text=True, timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return done.stdout if done.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no")
    return (commit.strip() if commit else None), (bool(status.strip()) if status is not None else None)


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


@dataclass
class _Run:
    config: RunConfig
    key: str
    folder: Path
    done_steps: int = 0
    resumes_at: int = 0
    status: str = "pending"
    message: str = ""
    started: float = field(default_factory=time.monotonic)


def launch(
    configs: list[RunConfig], jobs: int, force: bool = False, backend: str = "local",
    out: TextIO = sys.stdout, resume_hint: str = "the same command", backend_options: dict[str, Any] | None = None,
) -> int:
    """Train every config not yet done; 0 if all are done now, 1 if any failed, 130 on Ctrl-C.
    `backend_options` go to the backend's factory (the Ray backend's cluster address)."""
    if backend not in BACKENDS:
        raise ReproError(f"unknown backend '{backend}'; allowed: {', '.join(BACKENDS)}")
    if jobs < 1:
        raise ReproError(f"--jobs = {jobs}; allowed: a whole number >= 1")
    runs = _unique_runs(configs)
    display = _Display(out, runs)
    queue: list[_Run] = []
    twins: dict[str, list[_Run]] = {}  # key of a queued run -> runs of other figures waiting to copy it
    for run in runs:
        state = run_state(run.folder)
        run.done_steps, run.resumes_at = state.steps, state.resumes_at
        holder = lock_holder(run.folder)
        if holder is not None:
            display.finish(run, "busy", f"running elsewhere (pid {holder})")
        elif state.state in FINISHED and not force:
            display.finish(run, "cache hit", f"{state.describe()}, {state.steps:,} steps in {run.folder}"
                           if state.state == "diverged" else f"{state.steps:,} steps in {run.folder}")
        elif state.state == "corrupt" and not force and holds_result(run.folder):  # others: roll_back first
            display.finish(run, "failed", f"{state.describe()}; rerun with --force to retrain it")
        elif state.state == "missing" and not force and _take_twin(run, display):
            pass  # copied from the figure that holds it
        elif state.state == "missing" and not force and run.key in twins:
            twins[run.key].append(run)  # trained once, under another figure, then copied
        else:
            twins.setdefault(run.key, [])
            queue.append(run)
    pool = BACKENDS[backend](**(backend_options or {}))
    base = meta_base()
    active: dict[Future, _Run] = {}
    try:
        while queue or active:
            while queue and len(active) < jobs:
                run = queue.pop(0)
                run.started = time.monotonic()
                run.status = "running"
                future = pool.submit(train_one, run.config.to_dict(), str(run.folder), base, force)
                active[future] = run
                resume = f" (resuming at {run.resumes_at:,} steps)" if run.resumes_at and not force else ""
                display.event(run, "start", f"{run.config.steps:,} steps{resume}")
            finished, _ = wait(active, timeout=REFRESH_S, return_when=FIRST_COMPLETED)
            for future in finished:
                run = active.pop(future)
                _collect(future, run, pool, display)
                queue += [twin for twin in twins.pop(run.key, []) if not _take_twin(twin, display)]
            display.refresh(list(active.values()))
    except KeyboardInterrupt:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # wait for the runs' last writes undisturbed
        try:
            display.note(f"Ctrl-C: stopping {len(active)} running run(s) at their last checkpoint ...")
            for child in multiprocessing.active_children():  # a Ctrl-C sent to this process alone
                os.kill(child.pid, signal.SIGINT)
            for future in list(active):
                _collect(future, active.pop(future), pool, display)
            for run in queue + [twin for waiting in twins.values() for twin in waiting]:
                display.finish(run, "interrupted", "not started")
        finally:
            pool.shutdown()
            signal.signal(signal.SIGINT, previous)
    pool.shutdown()
    return display.summary(resume_hint)


def _take_twin(run: _Run, display: "_Display") -> bool:
    """Copy a finished identical run of another figure instead of training this one again.
    False if there is none (or it failed), or another launch is already filling this folder."""
    twin = find_twin(run.folder, run.key)
    if twin is None:
        return False
    try:
        with run_lock(run.folder):
            if {path.name for path in run.folder.iterdir()} - {LOCK_FILE}:  # another launch got here first
                return False
            copy_run(twin, run.folder, run.config)
    except RunBusy:
        return False
    run.done_steps = run.config.steps
    display.finish(run, "cache hit", f"copied from {twin} (same key: same config, code, data, libraries)")
    return True


def _unique_runs(configs: list[RunConfig]) -> list[_Run]:
    """One _Run per run folder (a derived figure and its source may both ask for the same run)."""
    seen: dict[Path, _Run] = {}
    for config in configs:
        key = run_key(config)
        folder = run_dir(config, key)
        seen.setdefault(folder, _Run(config, key, folder))
    return list(seen.values())


def _collect(future: Future, run: _Run, pool: Backend, display: "_Display") -> None:
    try:
        outcome = future.result()
    except Exception as exc:  # the worker process died (segfault, OOM kill): its files are intact
        outcome = {"status": "failed", "message": f"worker process died ({type(exc).__name__}: {exc}); "
                                                  "rerun to resume from the last checkpoint"}
    pool.release(future)
    status = outcome["status"]
    if status == "trained":
        run.done_steps = run.config.steps
    display.finish(run, status, outcome["message"])


class _Display:
    """Live lines per running run on a terminal; one line per event otherwise (logs, CI)."""

    def __init__(self, out: TextIO, runs: list[_Run]) -> None:
        self.out = out
        self.runs = runs
        self.live = out.isatty()
        self.drawn = 0
        self.t0 = time.monotonic()
        self.counts: dict[str, int] = {}

    def _erase(self) -> None:
        if self.drawn:
            self.out.write(f"\x1b[{self.drawn}F\x1b[J")
            self.drawn = 0

    def note(self, text: str) -> None:
        self._erase()
        print(text, file=self.out, flush=True)

    def event(self, run: _Run, what: str, detail: str) -> None:
        self.note(f"{what:<11} {run.config.figure}/{run.config.name}: {detail}")

    def finish(self, run: _Run, status: str, message: str) -> None:
        run.status, run.message = status, message
        self.counts[status] = self.counts.get(status, 0) + 1
        label = {"trained": "done", "failed": "FAILED"}.get(status, status)
        if status == "trained":
            message += f" in {duration_text(time.monotonic() - run.started)}"
        self.event(run, label, message)

    def refresh(self, active: list[_Run]) -> None:
        if not self.live:
            return
        lines, rate = [], 0.0
        for run in active:
            progress = live_progress(run.folder, run.config.steps)
            if progress is None:
                lines.append(f"  {run.config.name:<40} starting")
                continue
            run.done_steps, speed, eta = progress
            rate += speed
            lines.append(f"  {run.config.name:<40} {run.done_steps:>10,}/{run.config.steps:,}  {speed:>6.0f} steps/s  ETA {eta}")
        for figure in dict.fromkeys(r.config.figure for r in self.runs):
            mine = [r for r in self.runs if r.config.figure == figure]
            done = sum(r.status in ("trained", "cache hit") for r in mine)
            left = sum(r.config.steps - r.done_steps for r in mine if r.status in ("pending", "running"))
            eta = "0s" if left <= 0 else duration_text(left / rate) if rate > 0 else "?"
            lines.append(f"{figure}: {done}/{len(mine)} runs done, ETA {eta}")
        self._erase()
        self.out.write("".join(line + "\n" for line in lines))
        self.out.flush()
        self.drawn = len(lines)

    def summary(self, resume_hint: str) -> int:
        """The tally; exit code 1 if any run failed, 130 if any was interrupted (with how to resume)."""
        self._erase()
        parts = ", ".join(f"{n} {status}" for status, n in sorted(self.counts.items()))
        print(f"{len(self.runs)} runs: {parts} ({duration_text(time.monotonic() - self.t0)})", file=self.out, flush=True)
        if self.counts.get("interrupted"):
            print(f"Interrupted. Resume with: {resume_hint}", file=self.out, flush=True)
            return 130
        return 1 if self.counts.get("failed") else 0


def live_progress(folder: Path, total: int) -> tuple[int, float, str] | None:
    """A training run's own last report (progress.json, rewritten every PPO iteration): steps done,
    steps/s and the time left at that rate; None before its first report or if it is unreadable."""
    try:
        progress = read_json(folder / PROGRESS_FILE)
        steps, speed = int(progress["timesteps"]), float(progress.get("steps_per_s", 0.0))
    except (OSError, ValueError, TypeError, KeyError):
        return None
    return steps, speed, duration_text(max(total - steps, 0) / speed) if speed > 0 else "?"


def duration_text(seconds: float) -> str:
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}h{minutes:02d}m" if hours else f"{minutes}m{secs:02d}s" if minutes else f"{secs}s"

"""Run many RunSettingss: skip cached ones, resume partial ones, show live progress, survive failures.

Each run trains in a fresh process of its own (one torch thread; see worker_context) that holds the
run's lock for its whole life and records the attempt in meta.json. One process per run means a run
that crashes hard (segfault, out of memory) takes down only itself. The backend is the seam where
another way of running workers (a Ray cluster) plugs in: anything with submit / release / shutdown.
"""

import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, Self, TextIO

from repro.errors import ReproError, user_os_error
from repro.files import LOCK_FILE, PROGRESS_FILE, read_json
from repro.harness.cache import (
    FINISHED,
    RunBusy,
    copy_run,
    find_twin,
    lock_holder,
    run_dir,
    run_key,
    run_lock,
    run_state,
)
from repro.harness.elsewhere import environment_label, result_dir
from repro.harness.rollback import holds_result
from repro.settings import RunSettings
from repro.harness.worker import (
    RunRequest,
    forkserver_gone,
    init_worker,
    meta_base,
    train_request,
    worker_context,
)

if TYPE_CHECKING:
    from rich.progress import Progress, TaskID

REFRESH_S = 1.0


class Backend(Protocol):
    """Where runs execute: submit a run, release its resources once done, shut down. A future's
    result is train_one's outcome dict."""

    def submit(self, request: RunRequest) -> Future: ...
    def release(self, future: Future) -> None: ...
    def shutdown(self) -> None: ...


class LocalBackend:
    """One single-worker pool per run on this machine."""

    def __init__(self) -> None:
        self._pools: dict[Future, ProcessPoolExecutor] = {}
        self._takes_ctrl_c = signal.getsignal(signal.SIGINT) is not signal.SIG_IGN  # not a background job's

    def submit(self, request: RunRequest) -> Future:
        pool = ProcessPoolExecutor(1, mp_context=worker_context(), initializer=init_worker,
                                   initargs=(self._takes_ctrl_c,))
        try:
            future = pool.submit(train_request, request)
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        self._pools[future] = pool
        return future

    def release(self, future: Future) -> None:
        self._pools.pop(future).shutdown(wait=True)

    def shutdown(self) -> None:
        for future in list(self._pools):
            self.release(future)


def _ray_backend(address: str | None = None) -> Backend:
    """Imported only when chosen: Ray is an optional extra (repro.harness.ray_backend says how to install it)."""
    from repro.harness.ray_backend import RayBackend

    return RayBackend(address)


BACKENDS: dict[str, Callable[..., Backend]] = {"local": LocalBackend, "ray": _ray_backend}


@dataclass
class _Run:
    config: RunSettings
    key: str
    folder: Path
    done_steps: int = 0
    resumes_at: int = 0
    status: str = "pending"
    message: str = ""
    started: float = field(default_factory=time.monotonic)


def launch(
    configs: list[RunSettings], jobs: int, force: bool = False, backend: str = "local",
    out: TextIO = sys.stdout, resume_hint: str = "the same command", backend_options: dict[str, Any] | None = None,
    train: bool = True, retrain_elsewhere: bool = False,
) -> int:
    """Train every config not yet done; 0 if all are done now, 1 if any failed, 130 on Ctrl-C.
    `backend_options` go to the backend's factory (the Ray backend's cluster address). With `train`
    False, only cache hits and copies of finished twins are taken; the rest is listed as not trained.
    A run finished with other library versions (elsewhere.result_dir) is kept as done elsewhere unless
    `retrain_elsewhere` (or `force`) trains it here, into a folder of its own beside it."""
    if backend not in BACKENDS:
        raise ReproError(f"unknown backend '{backend}'; allowed: {', '.join(BACKENDS)}")
    if jobs < 1:
        raise ReproError(f"--jobs = {jobs}; allowed: a whole number >= 1")
    runs = _unique_runs(configs)
    with _Display(out, runs) as display:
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
            elif state.state == "missing" and not (force or retrain_elsewhere) and _done_elsewhere(run, display):
                pass  # read as it is; only asked for, a run of this environment trains beside it
            elif state.state == "missing" and not force and run.key in twins:
                twins[run.key].append(run)  # trained once, under another figure, then copied
            else:
                twins.setdefault(run.key, [])
                queue.append(run)
        if not train:
            for run in queue + [twin for waiting in twins.values() for twin in waiting]:
                display.finish(run, "not trained", "--no-train")
            return display.summary(resume_hint, force)
        pool = BACKENDS[backend](**(backend_options or {}))
        base = meta_base()
        active: dict[Future, _Run] = {}
        previous_term = signal.signal(signal.SIGTERM, _sigterm_as_ctrl_c)  # `kill PID`, a scheduler's preemption
        try:
            while queue or active:
                while queue and len(active) < jobs:
                    run = queue[0]  # left in the queue until submitted: a Ctrl-C meanwhile counts it "not started"
                    run.started = time.monotonic()
                    try:
                        future = pool.submit(RunRequest(run.config.to_dict(), str(run.folder), base, force))
                    except (OSError, EOFError, BrokenProcessPool) as exc:  # e.g. the forkserver was killed
                        queue.pop(0)
                        why = ("the forkserver that workers fork from was killed" if forkserver_gone() or
                               isinstance(exc, EOFError) else f"{type(exc).__name__}: {exc}")
                        display.finish(run, "failed", f"its worker process could not start ({why}); "
                                                      "rerun to resume from the last checkpoint")
                        continue
                    queue.pop(0)
                    run.status = "running"
                    active[future] = run
                    resume = f" (resuming at {run.resumes_at:,} steps)" if run.resumes_at and not force else ""
                    display.event(run, "start", f"{run.config.steps:,} steps{resume}")
                finished, _ = wait(active, timeout=REFRESH_S, return_when=FIRST_COMPLETED)
                for future in finished:
                    run = active[future]
                    _collect(future, run, pool, display)
                    del active[future]
                    queue += [twin for twin in twins.pop(run.key, []) if not _take_twin(twin, display)]
                display.refresh(list(active.values()))
        except KeyboardInterrupt:
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # wait for the runs' last writes undisturbed
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            try:
                display.note(f"stopping {len(active)} running run(s) at their last checkpoint ...")
                for child in multiprocessing.active_children():  # a Ctrl-C sent to this process alone
                    os.kill(child.pid, signal.SIGINT)
                for future, run in list(active.items()):
                    if run.status == "running":  # not already tallied when the interruption came
                        _collect(future, run, pool, display)
                for run in queue + [twin for waiting in twins.values() for twin in waiting]:
                    display.finish(run, "interrupted", "not started")
            finally:
                pool.shutdown()
                signal.signal(signal.SIGINT, previous)
        finally:
            signal.signal(signal.SIGTERM, previous_term)
        pool.shutdown()
        return display.summary(resume_hint, force)


def _sigterm_as_ctrl_c(signum: int, frame: Any) -> None:
    """SIGTERM stops a launch as Ctrl-C does: runs stop at their last checkpoint, the tally and the
    command that resumes are printed. A backend's own Ctrl-C handler (Ray's tells its tasks to stop)
    runs first; in a background job, whose Ctrl-C is ignored, SIGTERM still stops the launch."""
    handler = signal.getsignal(signal.SIGINT)
    if callable(handler) and handler is not signal.default_int_handler:
        handler(signal.SIGINT, frame)
    raise KeyboardInterrupt


def _done_elsewhere(run: _Run, display: "_Display") -> bool:
    """Keep a finished run of this config made with other library versions; False if there is none."""
    folder = result_dir(run.config)
    if folder == run.folder or run_state(folder).state not in FINISHED:
        return False
    run.done_steps = run.config.steps
    display.finish(run, "done elsewhere", f"{folder}, made with {environment_label(folder)}; "
                   "--retrain-elsewhere trains it here")
    return True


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
    display.finish(run, "cache hit", f"copied from {twin} (same key: same settings, data, libraries and behaviour version)")
    return True


def _unique_runs(configs: list[RunSettings]) -> list[_Run]:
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
    except BrokenProcessPool as exc:  # the worker process died (segfault, OOM kill): its files are intact
        what = ("the forkserver that started its worker was killed, which ended the run" if forkserver_gone()
                else f"worker process died ({exc})")
        outcome = {"status": "failed", "message": f"{what}; rerun to resume from the last checkpoint"}
    except Exception as exc:  # raised in the worker outside its run's own error handling
        outcome = {"status": "failed", "message": failure_message(exc)}
    try:
        pool.release(future)
    except (OSError, EOFError):  # a pool whose forkserver was killed: its worker is gone already
        pass
    status = outcome["status"]
    if status == "trained":
        run.done_steps = run.config.steps
    display.finish(run, status, outcome["message"])


def failure_message(exc: BaseException) -> str:
    """A failure the worker did not record: the user's (a full disk, a permission) with its hint,
    or the project's, a bug, with its type."""
    users = user_os_error(exc)
    if users is not None:
        return f"{users}; rerun to resume from the last checkpoint"
    return f"{type(exc).__name__}: {exc} (a bug in repro; please report it with this line)"


def _progress_bars(out: TextIO) -> "Progress":
    """rich's bars on the terminal `out`: a name, a bar and a text of their own on each line, drawn when
    refreshed. rich is imported only here: a command that shows no bars starts without it."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn

    return Progress(TextColumn("{task.description}", markup=False), BarColumn(),
                    TextColumn("{task.fields[text]}", markup=False),
                    console=Console(file=out), auto_refresh=False, transient=True)


class _Display:
    """On a terminal, rich progress bars, refreshed every second: each figure's runs done and time
    left, and under them each running run's steps, steps/s and time left; otherwise (logs, CI) one
    plain line per run start and finish. Events print above the bars either way."""

    def __init__(self, out: TextIO, runs: list[_Run]) -> None:
        self.out = out
        self.runs = runs
        self.t0 = time.monotonic()
        self.counts: dict[str, int] = {}
        self.bars = _progress_bars(out) if out.isatty() else None
        self.bar_of: dict[Path, TaskID] = {}  # a started run's bar, by its folder
        if self.bars is not None:
            figures = dict.fromkeys(r.config.figure for r in runs)
            self.figure_bar = {figure: self.bars.add_task(figure, total=sum(r.config.figure == figure for r in runs),
                                                          text="") for figure in figures}

    def __enter__(self) -> Self:
        if self.bars is not None:
            self.bars.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop()

    def _stop(self) -> None:
        """Take the bars off the terminal (before the tally, or on the way out of a failure)."""
        if self.bars is not None:
            self.bars.stop()

    def note(self, text: str) -> None:
        if self.bars is None:
            print(text, file=self.out, flush=True)
        else:
            self.bars.console.out(text, highlight=False)

    def event(self, run: _Run, what: str, detail: str) -> None:
        self.note(f"{what:<11} {run.config.figure}/{run.config.name}: {detail}")
        if self.bars is not None and what == "start":
            self.bar_of[run.folder] = self.bars.add_task(f"  {run.config.name}", total=run.config.steps,
                                                         completed=run.resumes_at, text="starting")

    def finish(self, run: _Run, status: str, message: str) -> None:
        run.status, run.message = status, message
        self.counts[status] = self.counts.get(status, 0) + 1
        label = {"trained": "done", "failed": "FAILED"}.get(status, status)
        if status == "trained":
            message += f" in {duration_text(time.monotonic() - run.started)}"
        if self.bars is not None and run.folder in self.bar_of:
            self.bars.remove_task(self.bar_of.pop(run.folder))
        self.event(run, label, message)

    def refresh(self, active: list[_Run]) -> None:
        if self.bars is None:
            return
        rate = 0.0
        for run in active:
            progress = live_progress(run.folder, run.config.steps)
            if progress is None:
                continue  # its bar says "starting"
            run.done_steps, speed, eta = progress
            rate += speed
            self.bars.update(self.bar_of[run.folder], completed=run.done_steps,
                             text=f"{run.done_steps:,}/{run.config.steps:,}  {speed:.0f} steps/s  ETA {eta}")
        for figure, bar in self.figure_bar.items():
            mine = [r for r in self.runs if r.config.figure == figure]
            done = sum(r.status in ("trained", "cache hit", "done elsewhere") for r in mine)
            left = sum(r.config.steps - r.done_steps for r in mine if r.status in ("pending", "running"))
            eta = "0s" if left <= 0 else duration_text(left / rate) if rate > 0 else "?"
            self.bars.update(bar, completed=done, text=f"{done}/{len(mine)} runs done, ETA {eta}")
        self.bars.refresh()

    def summary(self, resume_hint: str, force: bool = False) -> int:
        """The tally; exit code 1 if any run failed (or, with --force, was busy elsewhere: not retrained
        as asked), 130 if any was interrupted (with how to resume)."""
        self._stop()
        parts = ", ".join(f"{n} {status}" for status, n in sorted(self.counts.items()))
        print(f"{count_text(len(self.runs), 'run')}: {parts} ({duration_text(time.monotonic() - self.t0)})",
              file=self.out, flush=True)
        if self.counts.get("interrupted"):
            print(f"Interrupted. Resume with: {resume_hint}", file=self.out, flush=True)
            return 130
        return 1 if self.counts.get("failed") or (force and self.counts.get("busy")) else 0


def live_progress(folder: Path, total: int) -> tuple[int, float, str] | None:
    """A training run's own last report (progress.json, rewritten every PPO iteration): steps done,
    steps/s and the time left at that rate; None before its first report or if it is unreadable."""
    try:
        progress = read_json(folder / PROGRESS_FILE)
        steps, speed = int(progress["timesteps"]), float(progress.get("steps_per_s", 0.0))
    except (OSError, ValueError, TypeError, KeyError):
        return None
    return steps, speed, duration_text(max(total - steps, 0) / speed) if speed > 0 else "?"


def count_text(n: int, noun: str) -> str:
    """'1 run', '2 runs': a count with its noun in the right number."""
    return f"{n} {noun}{'' if n == 1 else 's'}"


def duration_text(seconds: float) -> str:
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}h{minutes:02d}m" if hours else f"{minutes}m{secs:02d}s" if minutes else f"{secs}s"

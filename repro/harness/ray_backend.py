"""`repro run --backend ray`: the same runs, keys and cache, trained as Ray tasks on a cluster.

Workers need share no disk with the driver (the machine that ran `repro run`). The driver holds each
run's lock in the real run folder for the run's whole life, ships the run's checkpoint with the task
when it resumes, and writes whatever comes back into the real folder with the cache's atomic
writes. The task trains with the local backend's own `train_one` in a temp run folder on its
worker; a thread beside it reports progress.json every second and a copy of each new checkpoint
(ckpt/ + curve.csv + meta.json) to a small actor, from which the driver pulls them. So a run whose
node dies leaves its last checkpoint in results/ and the next `repro run` resumes it; what is lost
is at most the work since that checkpoint (one checkpoint interval plus a second).

Ctrl-C reaches no worker (Ray starts them in their own sessions), so the driver tells the actor to
stop and each task interrupts itself at once, as a local run does: meta.json says interrupted and
the run resumes from its last checkpoint.
"""

import _thread
import json
import os
import shutil
import signal
import socket
import sys
import tempfile
import threading
from collections.abc import Callable
from concurrent.futures import Future
from pathlib import Path
from types import FrameType
from typing import Any

from repro.errors import ReproError
from repro.files import (
    CKPT_DIR,
    CKPT_STATE,
    CONFIG_FILE,
    CURVE_FILE,
    LOCK_FILE,
    META_FILE,
    POLICY_FILE,
    PROGRESS_FILE,
    atomic_write_bytes,
    atomic_write_json,
    read_json,
)
from repro.harness.cache import key_ingredients, run_state
from repro.rl import checkpoint
from repro.settings import RunSettings
from repro.harness.worker import (
    LOG_FILE,
    RunRequest,
    Settled,
    cpu_model,
    init_worker,
    now,
    train_one,
    train_under_lock,
)

try:
    import ray
except ModuleNotFoundError as exc:
    if exc.name != "ray":
        raise
    raise ReproError(
        "--backend ray needs Ray, which is not installed here; install it with "
        "`pip install -e \".[ray]\"` (or `pip install \"ray[default]\"`), or use --backend local"
    ) from None

CONNECT_TIMEOUT_S = 10.0
WORKER_NICENESS = "RAY_worker_niceness"  # Ray's config variable, read by the raylet it starts
TMP_PREFIX = "repro-ray-"  # + the task's pid: a folder whose process is gone is a leftover
REPORT_S = 1.0  # how often a task reports progress and checks for a stop, and the driver pulls
STATE = f"{CKPT_DIR}/{CKPT_STATE}"
# Written last, in this order, so a driver killed midway leaves the folder partial, never half done:
# the curve before the checkpoint pointer that counts its rows (as repro.rl.checkpoint does), meta.json last.
_WRITE_LAST = (CURVE_FILE, STATE, POLICY_FILE, META_FILE)


@ray.remote(num_cpus=0)
class _Inbox:
    """Per run, the latest progress and the latest unsent checkpoint copy; and the sweep's stop flag."""

    def __init__(self) -> None:
        self.progress: dict[str, dict[str, Any]] = {}
        self.files: dict[str, dict[str, bytes]] = {}
        self.stopping = False

    def report(self, run: str, progress: dict[str, Any] | None, files: dict[str, bytes] | None) -> bool:
        if progress is not None:
            self.progress[run] = progress
        if files is not None:
            self.files[run] = files
        return self.stopping

    def take(self, run: str) -> tuple[dict[str, Any] | None, dict[str, bytes] | None]:
        return self.progress.pop(run, None), self.files.pop(run, None)

    def stop(self) -> None:
        self.stopping = True


# --- the worker side -----------------------------------------------------------------------------

@ray.remote(num_cpus=1, max_calls=1, max_retries=0,
            runtime_env={"env_vars": {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}})
def _train_task(config_dict: dict[str, Any], folder_name: str, shipped: dict[str, bytes], meta_base: dict[str, Any],
                ingredients: dict[str, Any], inbox: Any) -> dict[str, Any]:
    """Train one run in a temp folder on this worker; returns its outcome and the folder's files.

    One process per task (max_calls=1), as for local runs: a hard crash takes down this run only,
    and train_one may point this process's stdout/stderr at the run's log. No retries: a retry
    would restart from the checkpoint first shipped, while a rerun resumes from the last one.
    """
    init_worker(takes_ctrl_c=True)  # the stop from the driver arrives as a simulated SIGINT
    config = RunSettings.from_dict(config_dict)
    host = socket.gethostname()
    mine = key_ingredients(config)
    if mine != ingredients:
        differ = ", ".join(k for k in ingredients if mine.get(k) != ingredients[k])
        outcome = {"name": config.name, "figure": config.figure, "status": "failed",
                   "message": f"worker {host} has other {differ} than the driver, so its results would belong "
                              "to another run key; install the same checkout and libraries on every node"}
        return {"outcome": outcome, "files": {}}
    base = {**meta_base, "backend": "ray", "driver": meta_base["hostname"], "hostname": host, "cpu": cpu_model(),
            "cpu_count": os.cpu_count()}
    _remove_leftovers()
    with tempfile.TemporaryDirectory(prefix=f"{TMP_PREFIX}{os.getpid()}-") as tmp:
        run = Path(tmp) / folder_name
        _write_files(run, shipped)
        done = threading.Event()
        reporter = threading.Thread(target=_report_loop, args=(run, inbox, done), daemon=True)
        reporter.start()
        try:
            outcome = train_one(config_dict, str(run), base, force=False)
        finally:
            done.set()
            reporter.join()
        return {"outcome": outcome, "files": _read_files(run)}


def _remove_leftovers() -> None:
    """Temp run folders of tasks whose process was killed (out of memory, kill -9) on this node."""
    for folder in Path(tempfile.gettempdir()).glob(f"{TMP_PREFIX}*-*"):
        pid = folder.name.removeprefix(TMP_PREFIX).split("-", 1)[0]
        if pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(folder, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def _report_loop(run: Path, inbox: Any, done: threading.Event) -> None:
    """Every REPORT_S: send new progress and a copy of each new checkpoint; stop training if told."""
    sent: dict[str, bytes | None] = {}
    interrupted = False
    while not done.wait(REPORT_S):
        progress = _if_changed(run / PROGRESS_FILE, PROGRESS_FILE, sent)
        files = _checkpoint_copy(run, sent)
        try:
            stopping = ray.get(inbox.report.remote(run.name, json.loads(progress) if progress else None, files))
        except ray.exceptions.RayError:  # the driver is gone: its cleanup ends this task too
            return
        if stopping and not interrupted:
            interrupted = True
            _thread.interrupt_main()  # runs worker.on_sigint in the training thread, as Ctrl-C does locally


def _if_changed(path: Path, name: str, sent: dict[str, bytes | None]) -> bytes | None:
    """The file's bytes if they differ from the last ones sent (recorded), else None."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return None
    if sent.get(name) == data:
        return None
    sent[name] = data
    return data


def _checkpoint_copy(run: Path, sent: dict[str, bytes | None]) -> dict[str, bytes] | None:
    """meta.json, config.json and, once there is one, the checkpoint with its curve, if any changed.

    The pointer is read first and the curve after the files it names, so the curve holds at least
    the rows the pointer counts (repro.rl.checkpoint writes those files, the curve, the pointer); a
    checkpoint replaced meanwhile is skipped and picked up at the next report.
    """
    meta = _if_changed(run / META_FILE, META_FILE, sent)
    state = _if_changed(run / STATE, STATE, sent)
    if meta is None and state is None:
        return None
    files = {name: (run / name).read_bytes() for name in (META_FILE, CONFIG_FILE) if (run / name).exists()}
    pointer = sent.get(STATE)
    if pointer is not None:
        try:
            files.update({f"{CKPT_DIR}/{name}": (run / CKPT_DIR / name).read_bytes()
                          for name in checkpoint.named_files(json.loads(pointer))})
        except FileNotFoundError:
            sent[STATE] = None  # so that the next report sends the newer checkpoint
            return files
        files[CURVE_FILE] = (run / CURVE_FILE).read_bytes()
        files[STATE] = pointer
    return files


def _read_files(run: Path) -> dict[str, bytes]:
    """Every file of a run folder by relative path, without the lock (it belongs to the folder)."""
    return {p.relative_to(run).as_posix(): p.read_bytes() for p in sorted(run.rglob("*"))
            if p.is_file() and p.name != LOCK_FILE}


def _write_files(run: Path, files: dict[str, bytes]) -> None:
    """Write files into a run folder, each atomically, in the order that keeps the folder consistent.

    The log is appended to (a resumed run's folder keeps every attempt's log); once a new checkpoint
    pointer is in, the checkpoint files it no longer names go, as repro.rl.checkpoint does.
    """
    order = sorted(files, key=lambda name: _WRITE_LAST.index(name) + 1 if name in _WRITE_LAST else 0)
    for name in order:
        path = run / name
        path.parent.mkdir(parents=True, exist_ok=True)
        data = files[name]
        if name == LOG_FILE and path.exists():
            data = path.read_bytes() + data
        atomic_write_bytes(path, data)
    if STATE in files:
        checkpoint.prune(run / CKPT_DIR)


# --- the driver side -----------------------------------------------------------------------------

class RayBackend:
    """Runs as Ray tasks; `address` is a cluster's (`auto`, `HOST:PORT`, `ray://HOST:PORT`), or None
    for a private Ray instance on this machine."""

    def __init__(self, address: str | None = None) -> None:
        self._address = address
        self._inbox: Any = None
        self._stopping = threading.Event()
        self._closed = False
        self._sigint: Callable[[int, FrameType | None], Any] | int | None = None

    def _connect(self) -> None:
        """On the first run submitted, so that a sweep whose runs are all cached starts no Ray."""
        where = self._address or "a local Ray instance"
        try:
            if self._address is None:
                # Ray turns 127.0.0.1 into this machine's network address (for other nodes to join);
                # a private instance has no other nodes, so another loopback address keeps it off the net.
                loopback = {"_node_ip_address": "127.0.0.2"} if sys.platform == "linux" else {}
                # Ray starts its workers at nice 15, where any normal-priority process on this
                # machine (a local training, a test suite) takes their cores; this instance's train
                # at the local backend's priority unless the user set RAY_worker_niceness.
                os.environ.setdefault(WORKER_NICENESS, "0")
                ray.init(address="local", num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False,
                         **loopback)
            else:
                _check_reachable(self._address)
                ray.init(address=self._address, log_to_driver=False)
        except (OSError, RuntimeError, ValueError) as exc:  # ConnectionError is an OSError
            raise ReproError(f"--backend ray could not connect to {where}: {exc}; start a cluster with "
                             "`ray start --head` and pass its address (see docs/ray.md)") from None
        self._inbox = _Inbox.remote()
        self._sigint = signal.getsignal(signal.SIGINT)
        signal.signal(signal.SIGINT, self._on_sigint)

    def _on_sigint(self, signum: int, frame: FrameType | None) -> None:
        """Ctrl-C: have every task stop at once, then let the launcher see its KeyboardInterrupt."""
        self._stopping.set()
        if callable(self._sigint):
            self._sigint(signum, frame)

    def submit(self, request: RunRequest) -> Future:
        """Train the run through `_train_task` on a worker, from a thread that drives it here."""
        config_dict, folder, meta_base, force = request.config, request.folder, request.meta_base, request.force
        if self._inbox is None:
            self._connect()
        future: Future = Future()

        def drive() -> None:
            try:
                future.set_result(self._drive(config_dict, Path(folder), meta_base, force))
            except BaseException as exc:  # reported by the launcher as a failed run, as a dead worker is
                future.set_exception(exc)

        threading.Thread(target=drive, name=f"ray {Path(folder).name}", daemon=True).start()
        return future

    def release(self, future: Future) -> None:
        """Nothing to free: the task's process ended with it (max_calls=1)."""

    def shutdown(self) -> None:
        if self._closed or self._inbox is None:
            return
        self._closed = True
        if signal.getsignal(signal.SIGINT) == self._on_sigint:
            signal.signal(signal.SIGINT, self._sigint)
        ray.shutdown()

    def _drive(self, config_dict: dict[str, Any], run: Path, meta_base: dict[str, Any], force: bool) -> dict[str, Any]:
        """The driver's half of train_one: lock and check the real folder, ship, follow, write back."""
        config = RunSettings.from_dict(config_dict)
        outcome = {"name": config.name, "figure": config.figure, "folder": str(run)}

        def ship(settled: Settled) -> dict[str, Any]:
            task_meta = {**meta_base, "rolled_back": settled.rolled_back}  # recorded and said by the task, as locally
            ref = _train_task.remote(config_dict, run.name, _resume_files(run), task_meta,
                                     key_ingredients(config), self._inbox)
            return {**outcome, **self._follow(ref, run)}

        return train_under_lock(run, force, outcome, ship)

    def _follow(self, ref: Any, run: Path) -> dict[str, Any]:
        """Pull progress and checkpoints until the task ends; then write its files or record its loss."""
        told = False
        while True:
            if self._stopping.is_set() and not told:
                self._inbox.stop.remote()
                told = True
            ready, _ = ray.wait([ref], timeout=REPORT_S)
            self._pull(run)
            if ready:
                break
        try:
            result = ray.get(ref)
        except ray.exceptions.RayError as exc:
            return self._lost(run, exc)
        _write_files(run, result["files"])
        if result["outcome"]["status"] == "trained":  # finished: the checkpoints pulled meanwhile go, as locally
            shutil.rmtree(run / CKPT_DIR, ignore_errors=True)
        return {k: v for k, v in result["outcome"].items() if k not in ("name", "figure", "folder")}

    def _pull(self, run: Path) -> None:
        try:
            progress, files = ray.get(self._inbox.take.remote(run.name))
        except ray.exceptions.RayError:  # the actor's node died: no more progress, the result still comes
            return
        if files:
            _write_files(run, files)
        if progress is not None:
            atomic_write_json(run / PROGRESS_FILE, progress)

    def _lost(self, run: Path, exc: Exception) -> dict[str, Any]:
        """A task that died with its worker or node: record it; the checkpoint that reached us stays."""
        lines = [line for line in str(exc).splitlines() if line.strip()]
        error = f"Ray task lost ({type(exc).__name__}: {lines[-1] if lines else exc})"
        state = run_state(run)
        try:
            meta = read_json(run / META_FILE)
        except (OSError, ValueError):
            meta = None
        if isinstance(meta, dict) and meta.get("status") == "running":
            atomic_write_json(run / META_FILE, {**meta, "status": "failed", "end": now(), "error": error})
        kept = f"its checkpoint at {state.steps:,} steps is in {run}" if state.steps else "no checkpoint reached the driver"
        return {"status": "failed", "message": f"{error}; {kept}; rerun to resume"}


def _check_reachable(address: str) -> None:
    """Fail in seconds on a head that does not answer (ray.init keeps retrying it for minutes)."""
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if sep and port.isdigit():
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S).close()


def _resume_files(run: Path) -> dict[str, bytes]:
    """What a partial run needs on the worker to resume like a local one: its checkpoint, the curve
    it belongs to, and meta.json (so the new attempt records the earlier ones)."""
    names = [META_FILE, CURVE_FILE]
    if (run / STATE).exists():
        names += [STATE, *(f"{CKPT_DIR}/{name}" for name in checkpoint.named_files(read_json(run / STATE)))]
    return {name: (run / name).read_bytes() for name in names if (run / name).exists()}

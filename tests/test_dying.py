"""Dying processes and blown-up training, for real: the forkserver killed, SIGTERM, an early Ctrl-C,
runs busy elsewhere under --force, and runs that end (diverged or finished) with what they promise."""

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import SPEC, start_and_wait_for_a_checkpoint

from repro.files import CURVE_FILE, META_FILE, POLICY_FILE, file_digests, read_curve, read_json
from repro.harness.cache import run_dir, run_state
from repro.harness.spec import expand, load_spec
from repro.paths import ROOT
from repro.rl.train import LOG_STD_LIMIT


def _spec(tmp_path: Path, name: str, steps: int, k_b: str = "[0.5]", ppo: str = "") -> tuple[Path, list[Path]]:
    spec = tmp_path / f"{name}.toml"
    spec.write_text(SPEC.format(steps=steps).replace("k_b = [0.5]", f"k_b = {k_b}").replace("n_envs = 1", f"n_envs = 1\n{ppo}"))
    return spec, [run_dir(c) for c in expand(load_spec(str(spec)), smoke=True)]


def _start(spec: Path, *args: str) -> subprocess.Popen:
    """`repro run SPEC --smoke` in its own session, as a terminal's foreground job."""
    return subprocess.Popen([sys.executable, "-m", "repro.cli", "run", str(spec), "--smoke", *args], cwd=ROOT,
                            env=dict(os.environ, PYTHONPATH=str(ROOT)), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _children(pid: int) -> list[tuple[int, str]]:
    """(pid, command line) of each child of `pid`."""
    found = []
    for entry in Path("/proc").iterdir():
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            if entry.name.isdigit() and int(fields[1]) == pid:
                found.append((int(entry.name), (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()))
        except (OSError, IndexError):
            continue
    return found


def _tally(out: str, runs: int) -> dict[str, int]:
    """The launch's last line, `N runs: 1 failed, 2 trained (9s)`, as counts that must add up to N."""
    last = out.strip().splitlines()[-2 if out.strip().splitlines()[-1].startswith("Interrupted") else -1]
    head, _, rest = last.partition(": ")
    assert head == f"{runs} run{'s' if runs > 1 else ''}", last
    counts = {" ".join(part.split()[1:]): int(part.split()[0]) for part in rest.rsplit(" (", 1)[0].split(", ")}
    assert sum(counts.values()) == runs, last
    return counts


# --- dying processes ------------------------------------------------------------------------------

def test_kill_9_of_the_forkserver_fails_the_affected_runs_with_a_resume_hint(tmp_path: Path, repro) -> None:
    spec, folders = _spec(tmp_path, "fork", 1024, k_b="[0.5, 1.0, 1.5]")
    rng = random.Random(7)
    for attempt in range(3):
        runner = _start(spec, "--jobs", "1", "--force")  # work for a forkserver even if an attempt finished all
        deadline = time.monotonic() + 60
        while not (server := [pid for pid, cmd in _children(runner.pid) if "forkserver" in cmd]):
            assert time.monotonic() < deadline and runner.poll() is None, "no forkserver started"
            time.sleep(0.05)
        time.sleep(rng.uniform(0.0, 3.0) if attempt else 0.0)  # at once: while the first worker starts
        os.kill(server[0], signal.SIGKILL)
        out, err = runner.communicate(timeout=180)
        assert "Traceback" not in out + err and "EOFError" not in out + err, out + err
        assert runner.returncode in (0, 1), out + err
        for line in out.splitlines():
            if line.startswith("FAILED"):
                assert "rerun to resume" in line and "worker process died" not in line, line
        _tally(out, 3)
        for folder in folders:
            assert run_state(folder).state != "corrupt"
    resumed = repro("run", str(spec), "--smoke", "--jobs", "1")
    assert resumed.returncode == 0 and all(run_state(f).state == "done" for f in folders), resumed.stdout


def test_sigterm_to_the_launcher_stops_like_ctrl_c_with_a_summary_and_a_resume_hint(tmp_path: Path) -> None:
    spec, (folder,) = _spec(tmp_path, "term", 102400)
    runner = start_and_wait_for_a_checkpoint(spec, folder)
    os.kill(runner.pid, signal.SIGTERM)  # the launcher alone: `kill PID`, a batch scheduler's preemption
    out, err = runner.communicate(timeout=120)
    assert runner.returncode == 130, out + err
    assert f"Resume with: repro run {spec} --smoke --jobs 1" in out and _tally(out, 1) == {"interrupted": 1}
    assert "Traceback" not in out + err and "leaked semaphore" not in err, err
    assert "pybullet build time" not in out + err, "PyBullet's banner is no line of the launch's output"
    assert read_json(folder / META_FILE)["status"] == "interrupted"


def test_a_ctrl_c_right_after_the_start_leaves_no_run_out_of_the_tally(tmp_path: Path) -> None:
    spec, _ = _spec(tmp_path, "early", 102400, k_b="[0.5, 1.0]")
    for delay in (1.0, 1.25, 1.5):  # while the forkserver starts or the first run is being submitted
        runner = _start(spec, "--jobs", "1")
        time.sleep(delay)
        os.killpg(runner.pid, signal.SIGINT)
        out, err = runner.communicate(timeout=120)
        assert "Traceback" not in out + err and runner.returncode == 130, out + err
        if "2 runs: " not in out:  # the Ctrl-C came before the launch began (while the spec loaded)
            assert "repro: interrupted" in err and "start " not in out, out + err
            continue
        _tally(out, 2)


def test_force_on_runs_busy_elsewhere_exits_1(tmp_path: Path, repro, hold_lock) -> None:
    spec, (folder,) = _spec(tmp_path, "busy", 1024)
    hold_lock(folder)
    result = repro("run", str(spec), "--smoke", "--force")
    assert result.returncode == 1 and "busy" in result.stdout and "running elsewhere" in result.stdout
    assert repro("run", str(spec), "--smoke").returncode == 0, "without --force, busy elsewhere is fine"


# --- how runs end -------------------------------------------------------------------------------

def test_a_finished_run_records_its_digests_drops_its_checkpoint_and_a_swap_is_caught(tmp_path: Path, repro) -> None:
    spec, (folder, other) = _spec(tmp_path, "digest", 2048, k_b="[0.5, 1.0]")
    result = repro("run", str(spec), "--smoke", "--jobs", "1")
    assert result.returncode == 0, result.stdout + result.stderr
    for run in (folder, other):
        meta = read_json(run / META_FILE)
        assert meta["digests"] == file_digests(run) and set(meta["digests"]) == {CURVE_FILE, POLICY_FILE}
        assert not (run / "ckpt").exists(), "a finished run keeps no checkpoint"
        assert run_state(run).state == "done" and run_state(run).verified

    (folder / POLICY_FILE).write_bytes((other / POLICY_FILE).read_bytes())  # another valid policy
    status = repro("status").stdout
    assert "policy.zip: sha256" in status and "(tampered or corrupt)" in status
    for command in (("evaluate", "biped_stepping", "--policy", str(folder / POLICY_FILE)), ("export", str(folder))):
        refused = repro(*command)
        assert refused.returncode == 2 and "tampered" in refused.stderr and "Traceback" not in refused.stderr
    replayed = repro("replay", str(spec), "--smoke")
    (skipped,) = [line for line in replayed.stdout.splitlines() if line.startswith("not replayed")]
    assert folder.name.rsplit("-", 1)[0] in skipped and "tampered" in skipped, replayed.stdout
    again = repro("run", str(spec), "--smoke", "--jobs", "1")
    assert again.returncode == 1 and "tampered" in again.stdout and "--force" in again.stdout


def test_lr_0_1_blows_up_exploration_and_ends_diverged(tmp_path: Path, repro) -> None:
    """log_std climbs past LOG_STD_LIMIT within four updates (std ~9 on actions in [-1, 1]): diverged,
    not a result; the curve keeps the rows up to there."""
    spec, (folder,) = _spec(tmp_path, "lr", 6144, ppo="learning_rate = 0.1")
    result = repro("run", str(spec), "--smoke", "--jobs", "1")
    assert result.returncode == 0 and "Traceback" not in result.stdout + result.stderr
    (line,) = [line for line in result.stdout.splitlines() if line.startswith("diverged")]
    assert "exploration blew up: log_std = " in line and f"> {LOG_STD_LIMIT:g}" in line, line
    meta = read_json(folder / META_FILE)
    assert meta["status"] == "diverged" and read_curve(folder / CURVE_FILE)[-1]["timesteps"] == meta["diverged"]["steps"]


def test_a_run_that_diverges_at_its_first_update_keeps_its_row_and_its_cache_hit_says_where(tmp_path: Path,
                                                                                          repro) -> None:
    spec, (folder,) = _spec(tmp_path, "first", 2048, ppo="learning_rate = 1e3")
    assert repro("run", str(spec), "--smoke", "--jobs", "1").returncode == 0
    assert [row["timesteps"] for row in read_curve(folder / CURVE_FILE)] == [1024]
    hit = repro("run", str(spec), "--smoke", "--jobs", "1")
    assert "cache hit" in hit.stdout and "diverged at 1,024 steps" in hit.stdout and "0 steps" not in hit.stdout


def test_every_committed_policy_passes_the_divergence_rule() -> None:
    """The rule stops runs whose log_std exceeds LOG_STD_LIMIT: no committed run came near it."""
    import io
    import zipfile

    import torch

    policies = sorted((ROOT / "results").glob(f"*/*/{POLICY_FILE}"))
    if not policies:
        pytest.skip("no committed policies in this checkout")
    highest = max(float(torch.load(io.BytesIO(zipfile.ZipFile(p).read("policy.pth")), map_location="cpu",
                                   weights_only=True)["log_std"].max()) for p in policies)
    assert highest < LOG_STD_LIMIT - 1.0, highest

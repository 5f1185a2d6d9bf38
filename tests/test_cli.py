"""The CLI end to end, through `python -m repro.cli` as a user runs it: train, cache, resume, clean."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from repro.cache import run_dir
from repro.paths import ROOT
from repro.spec import expand, load_spec

SPEC = """\
title = "one biped stepping run"
kind = "curves"
robot = "biped"
gaits = ["biped_stepping"]
methods = ["INL"]
k_b = [0.5]
steps = 1_000_000

[smoke]
steps = {steps}

[smoke.ppo]
buffer_size = 1024
batch_size = 256
"""


@pytest.mark.parametrize(
    "command", [[], ["list"], ["run"], ["status"], ["clean"], ["plot"], ["report"], ["bench"], ["gait"],
                ["gait", "list"], ["gait", "show"], ["render"]],
)
def test_help_everywhere(command: list[str], repro) -> None:
    result = repro(*command, "--help")
    assert result.returncode == 0 and result.stdout.startswith("usage: repro")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ([], "usage: repro"),
        (["frobnicate"], "invalid choice: 'frobnicate'"),
        (["run"], "the following arguments are required: FIG"),
        (["run", "fig7", "--jobs", "0"], "argument --jobs: must be a whole number >= 1, got '0'"),
        (["run", "fig7", "--seeds", "-1"], "argument --seeds: must be a whole number >= 1, got '-1'"),
        (["run", "fig7", "--backend", "ray"], "argument --backend: invalid choice: 'ray'"),
        (["render", "biped_walk", "--gif", "--mp4"], "argument --mp4: not allowed with argument --gif"),
        (["clean", "fig77"], "unknown figure 'fig77' (did you mean 'fig7'?)"),
        (["gait", "show"], "the following arguments are required: NAME"),
    ],
)
def test_bad_usage_exits_2_without_a_traceback(args: list[str], message: str, repro) -> None:
    result = repro(*args)
    assert result.returncode == 2
    assert message in result.stderr and "Traceback" not in result.stderr


def test_gait_list_names_robot_period_and_reward(repro) -> None:
    result = repro("gait", "list")
    assert result.returncode == 0
    assert any(line.split() == ["biped_hop", "biped", "0.60s", "hop_pronk"] for line in result.stdout.splitlines())


def _files(root: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(root)): (p.stat().st_mtime_ns, p.stat().st_size) for p in root.rglob("*") if p.is_file()}


@pytest.fixture(scope="module")
def fig7_smoke(tmp_path_factory: pytest.TempPathFactory, repro) -> tuple[Path, subprocess.CompletedProcess]:
    """`repro run fig7 --smoke --seeds 1 --jobs 2` once for the tests of this module."""
    results = tmp_path_factory.mktemp("fig7") / "results"
    return results, repro("run", "fig7", "--smoke", "--seeds", "1", "--jobs", "2", results=results)


def test_run_trains_and_caches_every_run(fig7_smoke, repro) -> None:
    results, first = fig7_smoke
    assert first.returncode == 0, first.stdout + first.stderr
    folders = sorted((results / "fig7").iterdir())
    assert len(folders) == 6 and sum(line.startswith("done ") for line in first.stdout.splitlines()) == 6
    for folder in folders:
        meta = json.loads((folder / "meta.json").read_text())
        config = json.loads((folder / "config.json").read_text())
        assert meta["status"] == "complete" and meta["command"][1:] == ["run", "fig7", "--smoke", "--seeds", "1", "--jobs", "2"]
        assert folder.name == f"{config['config']['name']}-{config['key'][:12]}" and config["config"]["smoke"]
        assert (folder / "policy.zip").stat().st_size > 0
        lines = (folder / "curve.csv").read_text().splitlines()
        assert [int(line.split(",")[0]) for line in lines[1:]] == [1024, 2048]


def test_second_run_is_a_cache_hit_that_trains_nothing(fig7_smoke, repro) -> None:
    results, _ = fig7_smoke
    before = _files(results)
    again = repro("run", "fig7", "--smoke", "--seeds", "1", "--jobs", "2", results=results)
    assert again.returncode == 0
    lines = again.stdout.splitlines()
    assert sum(line.startswith("cache hit ") for line in lines) == 6 and lines[-1].startswith("6 runs: 6 cache hit")
    assert not any(line.startswith("start ") for line in lines)
    assert _files(results) == before


def test_list_and_status_label_smoke_runs(fig7_smoke, repro) -> None:
    results, _ = fig7_smoke
    listing = repro("list", "fig7", results=results).stdout
    assert "18 runs: 18 missing" in listing  # the full-size grid is untouched by smoke runs
    assert listing.count("done  [smoke]") == 6
    status = repro("status", results=results).stdout
    assert status.count("done  [smoke]") == 6 and "fig7/INL_kb0.5_biped_stepping_s0_smoke-" in status


def test_clean_partial_keeps_done_runs_and_clean_smoke_removes_them(fig7_smoke, tmp_path: Path, repro) -> None:
    results = tmp_path / "results"
    shutil.copytree(fig7_smoke[0], results)
    assert "removed 0 run folder(s)" in repro("clean", "fig7", "--partial", results=results).stdout
    assert len(list((results / "fig7").iterdir())) == 6
    assert "removed 6 run folder(s)" in repro("clean", "fig7", "--smoke", results=results).stdout
    assert list((results / "fig7").iterdir()) == []


def _start_and_wait_for_a_checkpoint(spec: Path, folder: Path) -> subprocess.Popen:
    """`repro run SPEC --smoke` in its own session (a terminal's process group), once it checkpointed."""
    runner = subprocess.Popen(
        [sys.executable, "-m", "repro.cli", "run", str(spec), "--smoke", "--jobs", "1"], cwd=ROOT,
        env=dict(os.environ, PYTHONPATH=str(ROOT)), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )
    deadline = time.monotonic() + 120
    while not ((folder / "ckpt" / "state.json").exists() and (folder / "curve.csv").exists()):
        assert time.monotonic() < deadline and runner.poll() is None, "no checkpoint before the run ended"
        time.sleep(0.05)
    return runner


def test_ctrl_c_stops_records_interrupted_and_says_how_to_resume(tmp_path: Path) -> None:
    spec = tmp_path / "ctrlc.toml"
    spec.write_text(SPEC.format(steps=8192))
    folder = run_dir(expand(load_spec(str(spec)), smoke=True)[0])
    runner = _start_and_wait_for_a_checkpoint(spec, folder)
    os.killpg(runner.pid, signal.SIGINT)  # what Ctrl-C on a terminal does
    out, err = runner.communicate(timeout=120)
    assert runner.returncode == 130
    assert f"Resume with: repro run {spec} --smoke --jobs 1" in out and "Traceback" not in out + err
    assert json.loads((folder / "meta.json").read_text())["status"] == "interrupted"


def test_killed_run_resumes_and_its_curve_continues(tmp_path: Path, repro) -> None:
    spec = tmp_path / "resume.toml"
    spec.write_text(SPEC.format(steps=8192))
    folder = run_dir(expand(load_spec(str(spec)), smoke=True)[0])
    runner = _start_and_wait_for_a_checkpoint(spec, folder)
    os.killpg(runner.pid, signal.SIGKILL)
    runner.communicate()
    before = (folder / "curve.csv").read_text().splitlines()
    checkpoint = json.loads((folder / "ckpt" / "state.json").read_text())["timesteps"]
    assert 1024 <= checkpoint < 8192, "killed midway"
    assert f"partial at {checkpoint:,} steps" in repro("list", str(spec)).stdout

    resumed = repro("run", str(spec), "--smoke", "--jobs", "1")
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert f"resuming at {checkpoint:,} steps" in resumed.stdout
    after = (folder / "curve.csv").read_text().splitlines()
    assert [int(line.split(",")[0]) for line in after[1:]] == list(range(1024, 8192 + 1, 1024))
    kept = [line for line in before[1:] if int(line.split(",")[0]) <= checkpoint]
    assert after[1 : 1 + len(kept)] == kept and len(kept) == checkpoint // 1024
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["status"] == "complete" and meta["resumed_from_steps"] == checkpoint
    assert [attempt["status"] for attempt in meta["previous_attempts"]] == ["running"]  # the one killed


def test_corrupt_run_is_reported_others_still_train_and_force_retrains(tmp_path: Path, repro) -> None:
    spec = tmp_path / "corrupt.toml"
    spec.write_text(SPEC.format(steps=1024))
    seed0, seed1 = (run_dir(c) for c in expand(load_spec(str(spec)), smoke=True, seeds=2))
    seed0.mkdir(parents=True)
    (seed0 / "curve.csv").write_text("timesteps,ep_rew_mean,ep_rew_std,ep_len_mean,wall_s,steps_per_s\n1024,1.0,0")

    result = repro("run", str(spec), "--smoke", "--seeds", "2")
    assert result.returncode == 1
    assert "FAILED" in result.stdout and "curve.csv: last line is cut off" in result.stdout
    assert json.loads((seed1 / "meta.json").read_text())["status"] == "complete"
    assert "corrupt (curve.csv" in repro("status").stdout

    forced = repro("run", str(spec), "--smoke", "--seeds", "1", "--force")
    assert forced.returncode == 0, forced.stdout + forced.stderr
    assert json.loads((seed0 / "meta.json").read_text())["status"] == "complete"


def test_a_run_locked_elsewhere_is_skipped_with_the_holders_pid(tmp_path: Path, repro, hold_lock) -> None:
    spec = tmp_path / "locked.toml"
    spec.write_text(SPEC.format(steps=1024))
    folder = run_dir(expand(load_spec(str(spec)), smoke=True)[0])
    holder = hold_lock(folder)
    result = repro("run", str(spec), "--smoke")
    assert result.returncode == 0
    assert f"running elsewhere (pid {holder.pid})" in result.stdout and "start " not in result.stdout
    assert f"running (pid {holder.pid})" in repro("status").stdout
    assert [p.name for p in folder.iterdir()] == [".lock"], "nothing was trained"


def test_an_adaptation_spec_trains_its_source_then_measures_ranges(tmp_path: Path, repro) -> None:
    (tmp_path / "walk.toml").write_text(SPEC.format(steps=1024).replace('"biped_stepping"', '"biped_walk"'))
    spec = tmp_path / "ranges.toml"
    spec.write_text('title = "ranges"\nkind = "adaptation"\nsource = ["walk.toml"]\n')
    result = repro("run", str(spec), "--smoke", "--jobs", "1")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "ranges uses the runs of walk" in result.stdout
    folder = run_dir(expand(load_spec(str(spec)), smoke=True)[0])
    assert folder.parent.name == "walk" and json.loads((folder / "meta.json").read_text())["status"] == "complete"
    assert "adaptation  walk/INL_kb0.5_biped_walk_s0_smoke: ranges in" in result.stdout
    assert (folder.parent.parent / "fig12" / folder.name / "range.csv").is_file()
    assert "fig12" not in repro("status").stdout, "adaptation outputs are not run folders"

"""The CLI through `python -m repro.cli` as a user runs it: usage, Ctrl-C, corrupt runs, locks, adaptation.

A whole smoke reproduction (train, cache hit, list, status, clean) is test_e2e.py; kill -9 and
resumption are test_robustness.py.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest
from helpers import SPEC, start_and_wait_for_a_checkpoint

from repro.analysis.results import load_curves
from repro.harness.cache import run_dir, run_state
from repro.settings import RunSettings
from repro.harness.spec import expand, load_spec
from repro.paths import ROOT


@pytest.mark.parametrize(
    "command", [[], ["list"], ["run"], ["status"], ["clean"], ["plot"], ["report"], ["bench"], ["gait"],
                ["gait", "list"], ["gait", "show"], ["render"], ["evaluate"], ["replay"], ["probe"]],
)
def test_help_everywhere(command: list[str], repro_main) -> None:
    result = repro_main(*command, "--help")
    assert result.returncode == 0 and result.stdout.startswith("usage: repro")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ([], "usage: repro"),
        (["frobnicate"], "invalid choice: 'frobnicate'"),
        (["run"], "the following arguments are required: FIG"),
        (["run", "fig7", "--jobs", "0"], "argument --jobs: must be a whole number >= 1, got '0'"),
        (["run", "fig7", "--seeds", "-1"], "argument --seeds: must be a whole number >= 1, got '-1'"),
        (["run", "all", "fig5"], "'all' already names every figure; give it alone, not with fig5"),
        (["run", "fig12", "--no-train", "--force"], "--no-train trains nothing, so there is nothing for --force"),
        (["run", "fig7", "--only", "IML*"], "--only IML*: no run is named so (`repro list fig7` names the runs"),
        (["run", "fig5", "--profile", "adapted", "--only", "*_s3"], "`repro list fig5 --profile adapted` names"),
        (["plot"], "the following arguments are required: FIG"),
        (["plot", "fig5", "all"], "'all' already names every figure; give it alone, not with fig5"),
        (["plot", "fig5", "fig77"], "unknown figure 'fig77' (did you mean 'fig7'?)"),
        (["run", "fig7", "--backend", "slurm"], "argument --backend: invalid choice: 'slurm'"),
        (["render", "biped_walk", "--gif", "--mp4"], "argument --mp4: not allowed with argument --gif"),
        (["clean", "fig77"], "unknown figure 'fig77' (did you mean 'fig7'?)"),
        (["gait", "show"], "the following arguments are required: NAME"),
    ],
)
def test_bad_usage_exits_2_without_a_traceback(args: list[str], message: str, repro_main) -> None:
    result = repro_main(*args)
    assert result.returncode == 2
    assert message in result.stderr and "Traceback" not in result.stderr


def test_the_installed_entry_point_gives_help_and_usage_errors_like_main(repro) -> None:
    assert repro("list", "--help").stdout.startswith("usage: repro list")
    result = repro("plot", "fig5", "fig77")
    assert result.returncode == 2 and "unknown figure 'fig77' (did you mean 'fig7'?)" in result.stderr
    assert "Traceback" not in result.stderr


def test_output_into_a_closed_pipe_exits_quietly_like_head_expects() -> None:
    """`repro list | head`: the reader is gone before the first write; no traceback, exit 128 + SIGPIPE."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "repro.cli", "gait", "list"], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.stdout.close()  # before the child has imported anything, so its first write meets a closed pipe
    stderr = proc.stderr.read()
    assert proc.wait(timeout=120) == 128 + signal.SIGPIPE
    assert stderr == ""


def test_gait_list_names_robot_period_and_reward(repro) -> None:
    result = repro("gait", "list")
    assert result.returncode == 0
    assert any(line.split() == ["biped_hop", "biped", "0.60s", "hop_pronk"] for line in result.stdout.splitlines())


@pytest.mark.slow  # starts the CLI in a subprocess
def test_ctrl_c_stops_records_interrupted_and_says_how_to_resume(tmp_path: Path) -> None:
    spec = tmp_path / "ctrlc.toml"
    spec.write_text(SPEC.format(steps=102400))  # long: Ctrl-C must land mid-run even on a loaded machine
    folder = run_dir(expand(load_spec(str(spec)), smoke=True)[0])
    runner = start_and_wait_for_a_checkpoint(spec, folder)
    os.killpg(runner.pid, signal.SIGINT)  # what Ctrl-C on a terminal does
    out, err = runner.communicate(timeout=120)
    assert runner.returncode == 130
    assert f"Resume with: repro run {spec} --smoke --jobs 1" in out and "Traceback" not in out + err
    assert json.loads((folder / "meta.json").read_text())["status"] == "interrupted"


def test_a_worker_whose_launcher_is_killed_stops_its_run_cleanly_and_exits(tmp_path: Path, repro) -> None:
    """kill -9 of the launcher alone (not its process group): no one forwards a Ctrl-C, yet its worker
    stops the run at a checkpoint, records it as interrupted, releases the lock and exits."""
    spec = tmp_path / "orphan.toml"
    spec.write_text(SPEC.format(steps=102400))
    folder = run_dir(expand(load_spec(str(spec)), smoke=True)[0])
    runner = start_and_wait_for_a_checkpoint(spec, folder)
    worker = json.loads((folder / "meta.json").read_text())["pid"]
    assert worker != runner.pid
    os.kill(runner.pid, signal.SIGKILL)
    runner.wait(timeout=30)
    runner.stdout.close(), runner.stderr.close()  # (an orphaned worker would hold their other ends open)
    deadline = time.monotonic() + 150
    while Path(f"/proc/{worker}").exists() and Path(f"/proc/{worker}/stat").read_text().split()[2] != "Z":
        assert time.monotonic() < deadline, "the orphaned worker is still alive"
        time.sleep(0.2)
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["status"] == "interrupted" and meta["pid"] == worker
    status = repro("status").stdout
    assert "(interrupted)" in status and "running (pid" not in status, status
    assert 0 < run_state(folder).resumes_at < 102400, "it resumes from its checkpoint"


def test_a_run_whose_worker_dies_fails_alone_and_the_rerun_resumes_it(tmp_path: Path, repro) -> None:
    """Each run has a fresh process of its own, though all fork from one server that imported the
    libraries: kill -9 of one run's worker (as a segfault or the OOM killer would end it) fails that
    run alone, the other run of the launch finishes, and a rerun resumes from the checkpoint."""
    spec = tmp_path / "die.toml"
    spec.write_text(SPEC.format(steps=8192))
    victim, other = (run_dir(c) for c in expand(load_spec(str(spec)), smoke=True, seeds=2))
    runner = subprocess.Popen(
        [sys.executable, "-m", "repro.cli", "run", str(spec), "--smoke", "--seeds", "2", "--jobs", "2"], cwd=ROOT,
        env=dict(os.environ, PYTHONPATH=str(ROOT)), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not all((folder / name).exists() for folder in (victim, other) for name in ("ckpt/state.json", "meta.json")):
        assert time.monotonic() < deadline and runner.poll() is None, "no checkpoint of both runs"
        time.sleep(0.05)
    pid, other_pid = (json.loads((folder / "meta.json").read_text())["pid"] for folder in (victim, other))
    assert len({pid, other_pid, runner.pid}) == 3
    os.kill(pid, signal.SIGKILL)
    out, err = runner.communicate(timeout=300)

    assert runner.returncode == 1, out + err
    failed = next(line for line in out.splitlines() if line.startswith("FAILED"))
    assert victim.name.rsplit("-", 1)[0] in failed and "worker process died" in failed and "rerun to resume" in failed
    assert json.loads((other / "meta.json").read_text())["status"] == "complete"
    checkpoint = json.loads((victim / "ckpt" / "state.json").read_text())["timesteps"]
    assert 1024 <= checkpoint < 8192 and run_state(victim).state == "partial"

    resumed = repro("run", str(spec), "--smoke", "--seeds", "2", "--jobs", "2")
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert f"resuming at {checkpoint:,} steps" in resumed.stdout and "1 cache hit" in resumed.stdout
    assert run_state(victim).state == "done"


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


def test_only_trains_the_runs_it_names(tmp_path: Path, repro) -> None:
    spec = tmp_path / "only.toml"
    spec.write_text(SPEC.format(steps=1024))
    seed0, seed1 = (run_dir(c) for c in expand(load_spec(str(spec)), smoke=True, seeds=2))
    result = repro("run", str(spec), "--smoke", "--seeds", "2", "--only", "*_s1_smoke", "--jobs", "1")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "start       only/INL_kb0.5_biped_stepping_s1_smoke" in result.stdout and "1 run: 1 trained" in result.stdout
    assert json.loads((seed1 / "meta.json").read_text())["status"] == "complete"
    assert not seed0.exists() and "_s0_smoke" not in result.stdout, "a run --only does not name was started"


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


def test_list_shows_a_running_runs_speed_and_time_left(tmp_path: Path, repro, hold_lock) -> None:
    """For a launch in the background, `repro list` is where its progress shows (from progress.json)."""
    spec = tmp_path / "background.toml"
    spec.write_text(SPEC.format(steps=1024))
    config = expand(load_spec(str(spec)))[0]  # seed 0, 1,000,000 steps
    folder = run_dir(config)
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps({"config": config.to_dict()}))
    (folder / "progress.json").write_text(json.dumps({"timesteps": 10_000, "total": 1_000_000, "steps_per_s": 1000.0}))
    holder = hold_lock(folder)
    listed = repro("list", str(spec)).stdout
    # 990,000 steps left at 1,000 steps/s: 990 s
    assert f"running (pid {holder.pid}): now at 10,000, 1,000 steps/s, about 16m30s left" in listed, listed
    holder.kill()
    holder.wait()
    assert "running (pid" not in repro("list", str(spec)).stdout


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
    measurement = json.loads((folder.parent.parent / "fig12" / folder.name / "measurement.json").read_text())
    assert measurement["command"][1:] == ["run", str(spec), "--smoke", "--jobs", "1"]
    assert len(measurement["git_commit"]) == 40 and measurement["versions"]["pybullet"] == "3.2.7"
    assert f"ranges measured for 1 of 1 (`repro run {spec}` measures" in repro("list", str(spec), "--smoke").stdout


def test_list_names_the_command_that_measures_an_adaptation_figure_under_its_profile(repro_main) -> None:
    """The hint is a command that works: the spec as given, with the profile flag, not `fig12_adapted`."""
    assert "(`repro run fig12 --profile adapted` measures" in repro_main("list", "fig12", "--profile", "adapted").stdout
    assert "(`repro run fig12` measures" in repro_main("list", "fig12").stdout


def test_no_train_takes_cached_runs_and_twins_measures_finished_sources_and_trains_nothing(
        tmp_path: Path, repro) -> None:
    walk = SPEC.format(steps=1024).replace('"biped_stepping"', '"biped_walk"')
    (tmp_path / "walk.toml").write_text(walk)
    (tmp_path / "again.toml").write_text(walk)  # the same runs under another figure's name: twins by key
    spec = tmp_path / "ranges.toml"
    spec.write_text('title = "ranges"\nkind = "adaptation"\nsource = ["walk.toml"]\n')
    trained = repro("run", str(tmp_path / "walk.toml"), "--smoke", "--seeds", "1", "--jobs", "1")
    assert trained.returncode == 0, trained.stdout + trained.stderr
    done, untrained = (run_dir(c) for c in expand(load_spec(str(spec)), smoke=True, seeds=2))

    result = repro("run", str(spec), "--smoke", "--seeds", "2", "--no-train", "--jobs", "1")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "not trained walk/INL_kb0.5_biped_walk_s1_smoke: --no-train" in result.stdout
    assert "adaptation  walk/INL_kb0.5_biped_walk_s0_smoke: ranges in" in result.stdout
    assert "adaptation  walk/INL_kb0.5_biped_walk_s1_smoke: skipped: its training run is not done" in result.stdout
    assert "start" not in result.stdout and not untrained.exists(), "--no-train started a run"
    assert (tmp_path / "results" / "fig12" / done.name / "range.csv").is_file()
    assert not (tmp_path / "results" / "fig12" / untrained.name).exists()

    copied = repro("run", str(tmp_path / "again.toml"), "--smoke", "--seeds", "2", "--no-train")
    assert copied.returncode == 0, copied.stdout + copied.stderr
    assert f"cache hit   again/INL_kb0.5_biped_walk_s0_smoke: copied from {done}" in copied.stdout
    assert "not trained again/INL_kb0.5_biped_walk_s1_smoke: --no-train" in copied.stdout
    assert "2 runs: 1 cache hit, 1 not trained" in copied.stdout
    assert json.loads((tmp_path / "results" / "again" / done.name / "meta.json").read_text())["status"] == "complete"

    # the twin's range is the source's (fig12 and fig12_adapted share twins' ranges): not measured again
    (tmp_path / "again_ranges.toml").write_text('title = "ranges"\nkind = "adaptation"\nsource = ["again.toml"]\n')
    shared = repro("run", str(tmp_path / "again_ranges.toml"), "--smoke", "--no-train")
    assert shared.returncode == 0 and f"ranges in {tmp_path / 'results' / 'fig12' / done.name}" in shared.stdout
    measurement = json.loads((tmp_path / "results" / "fig12" / done.name / "measurement.json").read_text())
    assert measurement["command"][2] == str(spec), "the twin's range was measured again"

    (done / "policy.zip").unlink()  # a finished run whose policy is not kept (a study's, copied by key)
    shutil.rmtree(tmp_path / "results" / "fig12" / done.name)
    unkept = repro("run", str(spec), "--smoke", "--no-train")
    assert unkept.returncode == 0 and "Traceback" not in unkept.stdout + unkept.stderr, unkept.stderr
    assert "walk/INL_kb0.5_biped_walk_s0_smoke: skipped: its training run is not done or has no policy.zip" in unkept.stdout


def _files_in(folder: Path) -> dict[str, bytes]:
    """A range folder's measured files (measurement.json records the command, which differs by --jobs)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != "measurement.json"}


def test_adaptation_ranges_in_parallel_equal_serial_ones_and_ctrl_c_leaves_none_half_written(
        tmp_path: Path, repro) -> None:
    (tmp_path / "walk.toml").write_text(SPEC.format(steps=1024).replace('"biped_stepping"', '"biped_walk"'))
    spec = tmp_path / "ranges.toml"
    spec.write_text('title = "ranges"\nkind = "adaptation"\nsource = ["walk.toml"]\n')
    names = [run_dir(c).name for c in expand(load_spec(str(spec)), smoke=True, seeds=2)]
    ranges = tmp_path / "results" / "fig12"

    parallel = repro("run", str(spec), "--smoke", "--seeds", "2", "--jobs", "2")
    assert parallel.returncode == 0, parallel.stdout + parallel.stderr
    lines = [line for line in parallel.stdout.splitlines() if line.startswith("adaptation  ")]
    assert [line.split(":")[0] for line in lines] == [f"adaptation  walk/{n.rsplit('-', 1)[0]}" for n in names]
    measured = {name: _files_in(ranges / name) for name in names}
    assert all(set(files) == {"config.json", "episodes.csv", "range.csv"} for files in measured.values())

    shutil.rmtree(ranges)
    runner = subprocess.Popen(
        [sys.executable, "-m", "repro.cli", "run", str(spec), "--smoke", "--seeds", "2", "--jobs", "2"], cwd=ROOT,
        env=dict(os.environ, PYTHONPATH=str(ROOT)), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    while " runs: " not in (line := runner.stdout.readline()):  # the sources are cache hits
        assert line, "the run ended before its adaptation phase"
    time.sleep(1.0)  # the evaluators are starting: spawning, importing, loading the policies
    os.killpg(runner.pid, signal.SIGINT)
    out, err = runner.communicate(timeout=60)
    assert runner.returncode == 130 and "repro: interrupted" in err and "Traceback" not in out + err
    deadline = time.monotonic() + 10
    with pytest.raises(ProcessLookupError):  # no evaluator outlives the command
        while time.monotonic() < deadline:
            os.killpg(runner.pid, 0)
            time.sleep(0.1)
    for name in names:
        assert not (ranges / name).exists() or _files_in(ranges / name) == measured[name], "half-written range"

    serial = repro("run", str(spec), "--smoke", "--seeds", "2", "--jobs", "1")
    assert serial.returncode == 0, serial.stdout + serial.stderr
    assert {name: _files_in(ranges / name) for name in names} == measured, "parallel and serial ranges differ"


def test_a_run_another_figure_already_trained_is_copied_not_retrained(tmp_path: Path, repro) -> None:
    """Fig. 5's INL run and Fig. 7's k_b = 0.5 run share one key: the second figure copies the first's result."""
    first, second = tmp_path / "first.toml", tmp_path / "second.toml"
    for spec in (first, second):
        spec.write_text(SPEC.format(steps=1024))
    assert repro("run", str(first), "--smoke").returncode == 0
    result = repro("run", str(second), "--smoke")
    (source,) = (run_dir(c) for c in expand(load_spec(str(first)), smoke=True))
    (copy,) = (run_dir(c) for c in expand(load_spec(str(second)), smoke=True))
    assert result.returncode == 0 and "1 cache hit" in result.stdout, result.stdout
    assert f"cache hit   second/INL_kb0.5_biped_stepping_s0_smoke: copied from {source}" in result.stdout
    assert (copy / "curve.csv").read_text() == (source / "curve.csv").read_text()
    assert (copy / "policy.zip").read_bytes() == (source / "policy.zip").read_bytes()
    config, meta = (json.loads((copy / name).read_text()) for name in ("config.json", "meta.json"))
    assert config["config"]["figure"] == "second" and config["key"] == json.loads((source / "config.json").read_text())["key"]
    assert meta["status"] == "complete" and meta["copied_from"] == f"first/{source.name}"
    assert not (copy / "ckpt").exists()
    again = repro("run", str(second), "--smoke")
    assert "copied" not in again.stdout and f"cache hit   second/INL_kb0.5_biped_stepping_s0_smoke: 1,024 steps in {copy}" in again.stdout


def test_a_variant_trains_once_per_setting_and_reuses_an_identical_run_of_another_name(tmp_path: Path, repro) -> None:
    """[variants.NAME] runs carry the variant in their name; one whose settings equal another figure's run
    (here: float32, the default) is copied from it by key, the other one trains."""
    plain, study = tmp_path / "plain.toml", tmp_path / "study.toml"
    plain.write_text(SPEC.format(steps=1024))
    study.write_text(SPEC.format(steps=1024) + '\n[variants.float32]\nmatmul_precision = "float32"\n'
                     '\n[variants.lr1e-4]\nlearning_rate = 1e-4\n')
    assert repro("run", str(plain), "--smoke").returncode == 0
    result = repro("run", str(study), "--smoke")
    assert result.returncode == 0 and "2 runs: 1 cache hit, 1 trained" in result.stdout, result.stdout
    (source,) = (run_dir(c) for c in expand(load_spec(str(plain)), smoke=True))
    same, other = expand(load_spec(str(study)), smoke=True)
    assert (same.name, other.name) == ("INL_kb0.5_biped_stepping_float32_s0_smoke", "INL_kb0.5_biped_stepping_lr1e-4_s0_smoke")
    assert f"cache hit   study/{same.name}: copied from {source}" in result.stdout
    recorded = json.loads((run_dir(same) / "config.json").read_text())["config"]
    assert RunSettings.from_dict(recorded) == same  # the copy carries its own figure, name and variant
    assert (run_dir(same) / "curve.csv").read_text() == (source / "curve.csv").read_text()
    trained = json.loads((run_dir(other) / "config.json").read_text())["config"]
    assert trained["variant"] == "lr1e-4" and trained["ppo"]["learning_rate"] == 1e-4
    plotted = repro("plot", str(study), "--smoke")
    assert plotted.returncode == 0, plotted.stdout + plotted.stderr
    assert [g.label for g in load_curves(load_spec(str(study)), smoke=True).groups] == ["float32", "lr1e-4"]


def test_one_launch_trains_a_run_two_figures_share_once(tmp_path: Path, repro) -> None:
    """Both figures in one command: the shared run trains under the first and is copied to the second."""
    first, second = tmp_path / "first.toml", tmp_path / "second.toml"
    for spec in (first, second):
        spec.write_text(SPEC.format(steps=1024))
    result = repro("run", str(first), str(second), "--smoke")
    assert result.returncode == 0 and "2 runs: 1 cache hit, 1 trained" in result.stdout, result.stdout
    assert result.stdout.count("start ") == 1 and "second/INL_kb0.5_biped_stepping_s0_smoke: copied from" in result.stdout
    status = repro("status").stdout
    assert status.count("done  [smoke]") == 2 and "stale" not in status
    assert repro("clean", str(second), "--stale").stdout.endswith("second: removed 0 run folder(s)\n")
    (old,) = (run_dir(c) for c in expand(load_spec(str(first)), smoke=True))
    config = json.loads((old / "config.json").read_text())
    config["config"]["ppo"]["gamma"] = 0.9  # as if trained with settings (or code) of another checkout
    (old / "config.json").write_text(json.dumps(config))
    assert "[stale: other settings]" in repro("status").stdout
    cleaned = repro("clean", str(first), "--stale")
    assert cleaned.stdout.endswith(f"removed {old}\nfirst: removed 1 run folder(s)\n") and not old.exists()


def test_clean_stale_fig12_removes_only_ranges_whose_source_run_is_gone(tmp_path: Path, repro) -> None:
    results = tmp_path / "results"
    kept, orphan = "INL_kb0.5_biped_walk_s0_smoke-000000000001", "INL_kb0.5_biped_walk_s0_smoke-000000000000"
    (results / "fig8" / kept).mkdir(parents=True)
    for name in (kept, orphan):
        (results / "fig12" / name).mkdir(parents=True)
        (results / "fig12" / name / "range.csv").write_text("knob,low,high\n")
    result = repro("clean", "fig12", "--stale", results=results)
    assert result.returncode == 0 and result.stdout.endswith(f"removed {results / 'fig12' / orphan}\nfig12: removed 1 range folder(s)\n")
    assert (results / "fig12" / kept / "range.csv").exists() and not (results / "fig12" / orphan).exists()
    assert repro("clean", "fig12", results=results).stdout.endswith("fig12: removed 1 range folder(s)\n")


def test_plot_takes_several_figures_like_run(repro, tmp_path: Path) -> None:
    done = repro("plot", "fig5", "experiments/studies/noise_biped.toml", "--smoke", results=tmp_path / "results")
    assert done.returncode == 0, done.stderr
    figures = tmp_path / "figures"
    for stem in ("fig5_smoke", "noise_biped_smoke"):
        assert f"wrote {figures / stem}.png" in done.stdout and (figures / f"{stem}.pdf").is_file()


RENAMED_POLICY = ROOT / "results" / "fig9" / "INL_kb0.5_a1_trot_s0-2c1adf278a19" / "policy.zip"


def test_a_committed_policy_pickled_under_the_module_path_before_layers_still_loads(repro) -> None:
    """14 committed policies pickle their class as repro.train.InstructionPolicy, the module path
    before the package had layers; repro/__init__.py's _RenamedModule gives repro.rl.train under
    that name, so `repro evaluate` loads one in a fresh interpreter and plays it to the end."""
    with zipfile.ZipFile(RENAMED_POLICY) as archive:
        assert b"repro.train" in archive.read("data")  # the old path, as the file was saved
    result = repro("evaluate", "a1_trot", "--policy", str(RENAMED_POLICY))
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr
    (episode,) = [line.split() for line in result.stdout.splitlines() if line.split()[:1] == ["0"]]
    assert episode[1:3] == ["1000", "no"], result.stdout  # a trained trot: the whole episode, no fall

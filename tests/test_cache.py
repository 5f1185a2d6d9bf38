"""Cache keys, atomic writes, run-state detection and per-run locks."""

import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from helpers import CONFIG, CURVE_HEADER, curve_text, run_folder, write_zip
from hypothesis import given, settings
from hypothesis import strategies as st

from repro import paths
from repro.files import atomic_write_bytes, atomic_write_json
from repro.harness import cache
from repro.harness.cache import (
    RunBusy,
    find_twin,
    lock_holder,
    remove_run,
    run_dir,
    run_key,
    run_lock,
    run_state,
)
from repro.harness.spec import expand, load_spec
from repro.harness.worker import git_state
from repro.paths import ROOT

# --- keys ----------------------------------------------------------------------------------------

def test_same_config_same_key_and_labels_do_not_count() -> None:
    again = expand(load_spec("fig7"), smoke=True)[0]
    assert run_key(again) == run_key(CONFIG)
    relabelled = dataclasses.replace(CONFIG, figure="mine", name="renamed", variant="float32")
    assert run_key(relabelled) == run_key(CONFIG)
    assert run_dir(CONFIG).name == f"{CONFIG.name}-{run_key(CONFIG)[:12]}"


CHANGES = {
    "robot": "a1", "gait": "biped_walk", "method": "INL-RO", "k_b": 0.5000001, "reward": "walk", "steps": 4096,
    "seed": 7, "smoke": False, "checkpoint_every": 2048,
}


@pytest.mark.parametrize("field", sorted(CHANGES))
def test_any_config_change_changes_the_key(field: str) -> None:
    assert run_key(dataclasses.replace(CONFIG, **{field: CHANGES[field]})) != run_key(CONFIG)


@settings(max_examples=30, deadline=None)
@given(key=st.sampled_from(sorted(CONFIG.ppo)), bump=st.integers(1, 1000))
def test_any_ppo_change_changes_the_key(key: str, bump: int) -> None:
    value = CONFIG.ppo[key]
    changed = (not value if isinstance(value, bool) else value + bump if isinstance(value, (int, float))
               else value + "x" if isinstance(value, str) else value + [bump])
    assert run_key(dataclasses.replace(CONFIG, ppo={**CONFIG.ppo, key: changed})) != run_key(CONFIG)


def test_behaviour_and_library_versions_enter_the_key(monkeypatch: pytest.MonkeyPatch) -> None:
    before = run_key(CONFIG)
    monkeypatch.setattr(cache, "BEHAVIOUR", cache.BEHAVIOUR + 1)
    with_other_behaviour = run_key(CONFIG)
    versions = {**cache.library_versions(), "torch": "9.9"}
    monkeypatch.setattr(cache, "library_versions", lambda: versions)
    assert len({before, with_other_behaviour, run_key(CONFIG)}) == 3


def _data_copy(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The package's data files in a scratch folder that the keys then read."""
    data = tmp_path / "data"
    shutil.copytree(paths.DATA_DIR, data)
    for name, folder in (("DATA_DIR", data), ("GAITS_DIR", data / "gaits"), ("ROBOTS_DIR", data / "robots")):
        monkeypatch.setattr(paths, name, folder)
    return data


def test_the_key_reads_the_parsed_data_of_the_run_alone(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    data = _data_copy(tmp_path, monkeypatch)
    base = run_key(CONFIG)
    gait = data / "gaits" / f"{CONFIG.gait}.toml"
    text = gait.read_text()
    assert "period_s = 0.8\nreward = \"stepping\"\n" in text
    gait.write_text("# a comment\n" + text.replace("period_s = 0.8\nreward = \"stepping\"\n",
                                                   "reward = \"stepping\"   # moved\nperiod_s = 0.80\n"))
    assert run_key(CONFIG) == base, "a comment and reordered keys are the same gait"
    (data / "gaits" / "new_gait.toml").write_text((data / "gaits" / "a1_trot.toml").read_text())
    rewards = data / "rewards.toml"
    rewards.write_text(rewards.read_text() + "\n[my_new_mix]\nalive = 1.0\n")
    (data / "robots" / "a1.toml").write_text((data / "robots" / "a1.toml").read_text() + "\n# edited\n")
    assert run_key(CONFIG) == base, "another gait, a new reward mix or another robot's file changes no key"
    rewards.write_text(rewards.read_text().replace("[stepping]", "[stepping]\nsync = 1.0", 1))
    assert CONFIG.reward == "stepping" and run_key(CONFIG) != base, "the run's own mix decides its key"


def test_an_edit_of_a_gaits_value_or_its_robots_table_changes_the_key(tmp_path: Path,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    data = _data_copy(tmp_path, monkeypatch)
    base = run_key(CONFIG)
    robot = data / "robots" / f"{CONFIG.robot}.toml"
    robot.write_text(robot.read_text().replace("torque_limit_nm = 200.0", "torque_limit_nm = 199.0"))
    assert run_key(CONFIG) != base
    assert cache.data_content(expand(load_spec("fig6"), smoke=True)[0]) != cache.data_content(CONFIG)


def test_an_option_at_its_baseline_leaves_the_key_any_other_value_enters_it(monkeypatch: pytest.MonkeyPatch) -> None:
    """A new option declares the value that reproduces the behaviour from before it existed."""
    before = run_key(CONFIG)
    monkeypatch.setitem(cache.BASELINES, "ppo.dummy_option", 0.0)
    assert run_key(dataclasses.replace(CONFIG, ppo={**CONFIG.ppo, "dummy_option": 0.0})) == before
    assert run_key(dataclasses.replace(CONFIG, ppo={**CONFIG.ppo, "dummy_option": 0})) == before
    assert run_key(dataclasses.replace(CONFIG, ppo={**CONFIG.ppo, "dummy_option": 0.5})) != before
    monkeypatch.setitem(cache.BASELINES, "ppo.gamma", 0.99)  # an option whose default moved off its baseline
    assert run_key(dataclasses.replace(CONFIG, ppo={**CONFIG.ppo, "gamma": 0.999})) != before


KEYS_OF_EVERY_SPEC = """
import json, sys
from repro.harness.cache import run_key
from repro.harness.spec import expand, figure_names, load_spec
keys = {}
for figure in figure_names():
    spec = load_spec(figure)
    if spec.kind == "curves":
        for smoke in (False, True):
            keys.update({f"{figure}/{c.name}": run_key(c) for c in expand(spec, smoke=smoke)})
print(json.dumps(keys))
"""


def test_a_comment_and_a_private_rename_in_the_code_leave_every_key(tmp_path: Path) -> None:
    """The code enters a key only through the behaviour version: editing env.py's comments or
    renaming a private function of the training code keeps every run of every spec cached."""
    def keys(root: Path) -> dict[str, str]:
        out = subprocess.run([sys.executable, "-c", KEYS_OF_EVERY_SPEC], cwd=root, capture_output=True, text=True,
                             env={**os.environ, "PYTHONPATH": str(root)}, check=True)
        return json.loads(out.stdout)

    copy = tmp_path / "checkout"
    for part in ("repro", "urdf", "experiments"):
        shutil.copytree(ROOT / part, copy / part, ignore=shutil.ignore_patterns("__pycache__"))
    env_py = copy / "repro" / "sim" / "env.py"
    env_py.write_text(env_py.read_text().replace('"""The instruction-learning', '# edited\n"""The instruction-learning'))
    train_py = copy / "repro" / "rl" / "train.py"
    assert "_end_episode(" in train_py.read_text()
    train_py.write_text(train_py.read_text().replace("_end_episode(", "_record_finished_episode("))
    original = keys(ROOT)
    assert len(original) > 80 and keys(copy) == original


def test_every_committed_run_of_the_current_behaviour_is_a_cache_hit_on_a_fresh_clone(
        repro, monkeypatch: pytest.MonkeyPatch) -> None:
    """The committed results under results/ that record this behaviour version are found by their
    specs: `repro list` on them (not a copy) shows Figs. 5-7 done, and no folder claims a key it lacks."""
    committed = ROOT / "results"
    monkeypatch.setenv("REPRO_RESULTS", str(committed))
    for folder in cache.run_folders():
        record = json.loads((folder / "config.json").read_text())
        if record.get("behaviour") == cache.BEHAVIOUR and record.get("versions") == cache.library_versions():
            config = cache.RunSettings.from_dict(record["config"])
            assert folder.name.endswith(run_key(config)[:12]) and record["key"] == run_key(config), folder
    listed = repro("list", "fig5", "fig6", "fig7", results=committed).stdout
    assert [line.split(":")[1].strip() for line in listed.splitlines() if " runs: " in line] == \
        ["21 done", "12 done", "18 done"], listed


def test_a_run_keyed_before_behaviour_versions_is_stale_with_that_reason(tmp_path: Path, repro) -> None:
    """A folder whose config.json hashed the source code (no behaviour version) is never this
    checkout's run: `repro status` shows it stale, saying why, and `repro rekey` no longer exists."""
    results = tmp_path / "results"
    settings = {k: v for k, v in CONFIG.to_dict().items() if k not in cache.LABELS}
    ingredients = {"config": settings, "code": "f" * 64, "data": "0" * 64, "versions": cache.library_versions()}
    key = cache.hashlib.sha256(cache.canonical_json(ingredients).encode()).hexdigest()
    folder = results / CONFIG.figure / f"{CONFIG.name}-{key[:12]}"
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps({"key": key, **ingredients, "config": CONFIG.to_dict()}))
    (folder / "curve.csv").write_text(CURVE_HEADER + "1024,1.5,0.1,12.0,3,0,1.0,1000.0\n2048,1.5,0.1,12.0,3,0,2.0,1000.0\n")
    (folder / "meta.json").write_text('{"status": "complete"}\n')
    status = repro("status", results=results).stdout
    assert "[smoke]  [unverified]  [stale: keyed by source code, before behaviour versions]" in status, status
    retired = repro("rekey", results=results)
    assert retired.returncode == 2 and "invalid choice: 'rekey'" in retired.stderr, retired.stderr


def test_a_bumped_behaviour_version_shows_every_run_stale_with_that_reason(tmp_path: Path,
                                                                           monkeypatch: pytest.MonkeyPatch,
                                                                           capsys: pytest.CaptureFixture) -> None:
    from repro import cli

    folder = run_dir(CONFIG)
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps(cache.config_record(CONFIG)))
    (folder / "curve.csv").write_text(CURVE_HEADER + "1024,1.5,0.1,12.0,3,0,1.0,1000.0\n")
    (folder / "meta.json").write_text('{"status": "complete"}\n')
    assert cli.main(["status"]) == 0 and "stale" not in capsys.readouterr().out
    monkeypatch.setattr(cache, "BEHAVIOUR", cache.BEHAVIOUR + 1)
    assert cli.main(["status"]) == 0
    assert f"[stale: behaviour version {cache.BEHAVIOUR - 1}, the code is at {cache.BEHAVIOUR}]" in capsys.readouterr().out


# --- atomic writes -------------------------------------------------------------------------------

def test_atomic_write_failure_keeps_the_old_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "meta.json"
    atomic_write_json(path, {"status": "running"})
    monkeypatch.setattr(os, "replace", lambda *a: (_ for _ in ()).throw(OSError("disk full")))
    with pytest.raises(OSError):
        atomic_write_json(path, {"status": "complete"})
    assert json.loads(path.read_text()) == {"status": "running"}
    assert [p.name for p in tmp_path.iterdir()] == ["meta.json"], "no temp file left behind"


def test_kill_9_during_writes_never_leaves_half_a_file(tmp_path: Path) -> None:
    path = tmp_path / "big.bin"
    atomic_write_bytes(path, b"a" * 2_000_000)
    writer = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        from repro.harness.cache import atomic_write_bytes
        print("go", flush=True)
        while True:
            for c in b"ab":
                atomic_write_bytes({str(path)!r}, bytes([c]) * 2_000_000)
    """)], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    assert writer.stdout.readline() == "go\n"
    for _ in range(20):
        data = path.read_bytes()
        assert data in (b"a" * 2_000_000, b"b" * 2_000_000)
    writer.send_signal(signal.SIGKILL)
    writer.wait()
    assert path.read_bytes() in (b"a" * 2_000_000, b"b" * 2_000_000)


# --- run states ----------------------------------------------------------------------------------

def test_missing(tmp_path: Path) -> None:
    assert run_state(tmp_path / "nope").state == "missing"
    assert run_state(run_folder(tmp_path, **{"meta.json": '{"status": "running"}'})).state == "missing"


def test_done_needs_complete_meta_and_curve_not_the_policy_git_does_not_keep(tmp_path: Path) -> None:
    folder = run_folder(tmp_path, **{"meta.json": '{"status": "running"}', "curve.csv": curve_text(2)})
    write_zip(folder / "policy.zip")
    assert run_state(folder).describe() == f"partial at 2,048 of {CONFIG.steps:,} steps"
    (folder / "meta.json").write_text('{"status": "complete"}')
    state = run_state(folder)
    assert (state.state, state.steps, state.smoke, state.config) == ("done", 2048, True, CONFIG)
    (folder / "policy.zip").unlink()  # a fresh clone of a run whose policy is git-ignored
    assert run_state(folder).state == "done"


def test_partial_steps_from_curve_or_checkpoint(tmp_path: Path) -> None:
    folder = run_folder(tmp_path, **{"meta.json": '{"status": "interrupted"}', "curve.csv": curve_text(3)})
    assert run_state(folder).describe() == f"partial at 3,072 of {CONFIG.steps:,} steps (interrupted)"
    (folder / "ckpt").mkdir()
    write_zip(folder / "ckpt" / "model_4096.zip")
    (folder / "ckpt" / "state.json").write_text('{"timesteps": 4096, "rows": 4, "model": "model_4096.zip"}')
    assert run_state(folder).steps == 4096


@pytest.mark.parametrize(
    ("files", "problem"),
    [
        ({"curve.csv": curve_text(3)[:-9]}, "curve.csv: last line is cut off"),
        ({"curve.csv": curve_text(3)[:-9] + "\n"}, "curve.csv: line 4 has"),
        ({"curve.csv": "timesteps\n1024\n"}, "curve.csv: header"),
        ({"curve.csv": curve_text(1) + curve_text(1).splitlines()[1] + "\n"}, "do not increase"),
        ({"meta.json": '{"status": "comp'}, "meta.json"),
        ({"progress.json": ""}, "progress.json"),
        ({"policy.zip": "PK\x03\x04 truncated"}, "policy.zip"),
        ({"ckpt__state.json": '{"timesteps": 1024, "rows": 1, "model": "model_1024.zip"}'}, "ckpt/state.json"),
    ],
)
def test_corrupt_files_are_reported(tmp_path: Path, files: dict[str, str], problem: str) -> None:
    state = run_state(run_folder(tmp_path, **files))
    assert state.state == "corrupt"
    assert problem in state.describe()


def test_a_truncated_real_zip_is_corrupt(tmp_path: Path) -> None:
    folder = run_folder(tmp_path, **{"meta.json": '{"status": "complete"}', "curve.csv": curve_text(1)})
    write_zip(folder / "policy.zip")
    data = (folder / "policy.zip").read_bytes()
    (folder / "policy.zip").write_bytes(data[: len(data) // 2])
    assert run_state(folder).state == "corrupt"


# --- locks ---------------------------------------------------------------------------------------

def test_second_process_sees_the_lock_and_a_killed_holders_lock_is_taken_over(tmp_path: Path, hold_lock) -> None:
    folder = tmp_path / "fig7" / "run"
    holder = hold_lock(folder)
    assert lock_holder(folder) == holder.pid
    with pytest.raises(RunBusy, match=f"running elsewhere \\(pid {holder.pid}\\)"):
        with run_lock(folder):
            pass
    with pytest.raises(RunBusy):
        remove_run(folder)
    assert folder.is_dir()
    holder.send_signal(signal.SIGKILL)
    holder.wait()
    assert lock_holder(folder) is None
    with run_lock(folder):
        assert lock_holder(folder) == os.getpid()
    assert lock_holder(folder) is None


def test_a_twin_is_a_finished_run_with_the_whole_key_never_a_range_folder_named_after_one(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("REPRO_RESULTS", str(tmp_path))
    key = "0123456789ab" + "c" * 52
    here = tmp_path / "fig7" / f"INL_s0-{key[:12]}"

    def folder(figure: str, full_key: str, **files: str) -> Path:
        path = tmp_path / figure / f"INL_s0-{key[:12]}"
        path.mkdir(parents=True)
        (path / "config.json").write_text(json.dumps({"config": CONFIG.to_dict(), "key": full_key}))
        for name, text in files.items():
            (path / name).write_text(text)
        return path

    folder("fig12", key, **{"range.csv": "factor,fell\n1.0,0\n"})  # fig12's output for that run: not a run
    folder("other", key[:12] + "d" * 52, **{"meta.json": '{"status": "complete"}', "curve.csv": curve_text(2)})
    unfinished = folder("fig6", key, **{"meta.json": '{"status": "running"}', "curve.csv": curve_text(2)})
    assert find_twin(here, key) is None  # same 12 characters, other key; unfinished; a range folder
    (unfinished / "meta.json").write_text('{"status": "complete"}')
    assert find_twin(here, key) == unfinished
    assert find_twin(unfinished, key) is None  # never itself


def test_remove_run_leaves_nothing_behind(tmp_path: Path) -> None:
    folder = run_folder(tmp_path, **{"curve.csv": curve_text(1)})
    remove_run(folder)
    assert list(folder.parent.iterdir()) == []


def test_a_rewritten_result_or_figure_leaves_the_tree_clean_and_a_code_edit_does_not(tmp_path: Path) -> None:
    def git(*args: str) -> None:
        subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args], cwd=tmp_path, check=True,
                       capture_output=True)

    for name in ("repro.py", "results/fig5/curve.csv", "paper_figures/REPORT.md"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text("1\n")
    git("init", "-q")
    git("add", "-A")
    git("commit", "-qm", "first")
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=tmp_path, capture_output=True, text=True).stdout.strip()
    assert git_state(tmp_path) == (head, False)
    (tmp_path / "results/fig5/curve.csv").write_text("2\n")
    (tmp_path / "paper_figures/REPORT.md").write_text("2\n")
    assert git_state(tmp_path) == (head, False), "a replay rewriting a committed CSV is not an edit of the code"
    (tmp_path / "repro.py").write_text("2\n")
    assert git_state(tmp_path) == (head, True)

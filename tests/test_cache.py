"""Cache keys, atomic writes, run-state detection and per-run locks."""

import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from repro import cache, paths
from repro.cache import (
    FINGERPRINT_MODULES, RunBusy, atomic_write_bytes, atomic_write_json, code_fingerprint, data_fingerprint,
    find_twin, lock_holder, remove_run, run_dir, run_key, run_lock, run_state,
)
from repro.paths import ROOT
from repro.spec import expand, load_spec

CONFIG = expand(load_spec("fig7"), smoke=True)[0]
CURVE_HEADER = "timesteps,ep_rew_mean,ep_rew_std,ep_len_mean,episodes,failures,wall_s,steps_per_s\n"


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


def test_code_and_library_versions_enter_the_key(monkeypatch: pytest.MonkeyPatch) -> None:
    before = run_key(CONFIG)
    monkeypatch.setattr(cache, "code_fingerprint", lambda: "0" * 64)
    with_other_code = run_key(CONFIG)
    versions = {**cache.library_versions(), "torch": "9.9"}
    monkeypatch.setattr(cache, "library_versions", lambda: versions)
    assert len({before, with_other_code, run_key(CONFIG)}) == 3


def test_key_tracks_the_runs_own_data_files_only(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    run = expand(load_spec("fig7"), smoke=True)[0]
    gaits = tmp_path / "gaits"
    shutil.copytree(paths.GAITS_DIR, gaits)
    monkeypatch.setattr(paths, "GAITS_DIR", gaits)
    base = run_key(run)
    (gaits / "new_gait.toml").write_text((gaits / "a1_trot.toml").read_text())
    assert run_key(run) == base, "adding a gait must not retrain other gaits' runs"
    own = gaits / f"{run.gait}.toml"
    own.write_text(own.read_text() + "\n# edited\n")
    assert run_key(run) != base, "editing the run's own gait file must change its key"
    a1_run = expand(load_spec("fig6"), smoke=True)[0]
    assert data_fingerprint(a1_run) != data_fingerprint(run)


def test_code_fingerprint_tracks_training_code_only(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    package = tmp_path / "repro"
    shutil.copytree(paths.PACKAGE_DIR, package, ignore=shutil.ignore_patterns("__pycache__", "data"))
    monkeypatch.setattr(paths, "PACKAGE_DIR", package)
    base = code_fingerprint.__wrapped__()
    (package / "plots.py").write_text("# not training code\n")
    assert code_fingerprint.__wrapped__() == base
    for module in FINGERPRINT_MODULES:
        original = (package / f"{module}.py").read_text()
        (package / f"{module}.py").write_text(original + "\n")
        assert code_fingerprint.__wrapped__() != base, module
        (package / f"{module}.py").write_text(original)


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
        from repro.cache import atomic_write_bytes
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

def _curve(rows: int) -> str:
    return CURVE_HEADER + "".join(f"{1024 * i},1.5,0.5,100.0,3,0,{i}.0,1000.0\n" for i in range(1, rows + 1))


def _zip(path: Path) -> None:
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("policy.pth", b"weights" * 100)


def _run_folder(tmp_path: Path, **files: str) -> Path:
    folder = tmp_path / "fig7" / "run-0123456789ab"
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps({"config": CONFIG.to_dict()}))
    for name, text in files.items():
        (folder / name.replace("__", "/")).parent.mkdir(parents=True, exist_ok=True)
        (folder / name.replace("__", "/")).write_text(text)
    return folder


def test_missing(tmp_path: Path) -> None:
    assert run_state(tmp_path / "nope").state == "missing"
    assert run_state(_run_folder(tmp_path, **{"meta.json": '{"status": "running"}'})).state == "missing"


def test_done_needs_complete_meta_and_curve_not_the_policy_git_does_not_keep(tmp_path: Path) -> None:
    folder = _run_folder(tmp_path, **{"meta.json": '{"status": "running"}', "curve.csv": _curve(2)})
    _zip(folder / "policy.zip")
    assert run_state(folder).describe() == f"partial at 2,048 of {CONFIG.steps:,} steps"
    (folder / "meta.json").write_text('{"status": "complete"}')
    state = run_state(folder)
    assert (state.state, state.steps, state.smoke, state.config) == ("done", 2048, True, CONFIG)
    (folder / "policy.zip").unlink()  # a fresh clone of a run whose policy is git-ignored
    assert run_state(folder).state == "done"


def test_partial_steps_from_curve_or_checkpoint(tmp_path: Path) -> None:
    folder = _run_folder(tmp_path, **{"meta.json": '{"status": "interrupted"}', "curve.csv": _curve(3)})
    assert run_state(folder).describe() == f"partial at 3,072 of {CONFIG.steps:,} steps (interrupted)"
    (folder / "ckpt").mkdir()
    _zip(folder / "ckpt" / "model_4096.zip")
    (folder / "ckpt" / "state.json").write_text('{"timesteps": 4096, "rows": 4, "model": "model_4096.zip"}')
    assert run_state(folder).steps == 4096


@pytest.mark.parametrize(
    ("files", "problem"),
    [
        ({"curve.csv": _curve(3)[:-9]}, "curve.csv: last line is cut off"),
        ({"curve.csv": _curve(3)[:-9] + "\n"}, "curve.csv: line 4 has"),
        ({"curve.csv": "timesteps\n1024\n"}, "curve.csv: header"),
        ({"curve.csv": _curve(1) + _curve(1).splitlines()[1] + "\n"}, "do not increase"),
        ({"meta.json": '{"status": "comp'}, "meta.json"),
        ({"progress.json": ""}, "progress.json"),
        ({"policy.zip": "PK\x03\x04 truncated"}, "policy.zip"),
        ({"ckpt__state.json": '{"timesteps": 1024, "rows": 1, "model": "model_1024.zip"}'}, "ckpt/state.json"),
    ],
)
def test_corrupt_files_are_reported(tmp_path: Path, files: dict[str, str], problem: str) -> None:
    state = run_state(_run_folder(tmp_path, **files))
    assert state.state == "corrupt"
    assert problem in state.describe()


def test_a_truncated_real_zip_is_corrupt(tmp_path: Path) -> None:
    folder = _run_folder(tmp_path, **{"meta.json": '{"status": "complete"}', "curve.csv": _curve(1)})
    _zip(folder / "policy.zip")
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
    folder("other", key[:12] + "d" * 52, **{"meta.json": '{"status": "complete"}', "curve.csv": _curve(2)})
    unfinished = folder("fig6", key, **{"meta.json": '{"status": "running"}', "curve.csv": _curve(1)})
    assert find_twin(here, key) is None  # same 12 characters, other key; unfinished; a range folder
    (unfinished / "meta.json").write_text('{"status": "complete"}')
    assert find_twin(here, key) == unfinished
    assert find_twin(unfinished, key) is None  # never itself


def test_remove_run_leaves_nothing_behind(tmp_path: Path) -> None:
    folder = _run_folder(tmp_path, **{"curve.csv": _curve(1)})
    remove_run(folder)
    assert list(folder.parent.iterdir()) == []

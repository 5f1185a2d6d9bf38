"""Robustness: bad input, crashes, concurrent use, numerical failure.

Each guarantee of docs/robustness.md is tested the way a user or a crash meets it: the real CLI in
a fresh process, real kill -9s, real training. Spec-file cases live in test_spec.py (the BAD table).
"""

import json
import math
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from helpers import (
    SPEC,
    curve_text,
    run_folder,
    start_and_wait_for_a_checkpoint,
    write_run,
    write_zip,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from repro import cli, paths
from repro.errors import ReproError
from repro.files import (
    CKPT_DIR,
    CKPT_STATE,
    CURVE_FILE,
    META_FILE,
    POLICY_FILE,
    atomic_write_json,
    read_curve,
    read_json,
)
from repro.harness import worker
from repro.harness.cache import lock_holder, run_dir, run_state
from repro.harness.rollback import roll_back
from repro.harness.spec import K_B_RANGE, METHODS, expand, load_ppo_defaults, load_spec
from repro.paths import ROOT
from repro.sim.feedforward import gait_names, load_gait
from repro.sim.robots import load_robot

BUFFER = 1024  # SPEC's smoke buffer_size: one curve row and (smoke) one checkpoint per 1024 steps


def _spec(tmp_path: Path, name: str, steps: int, k_b: str = "[0.5]") -> tuple[Path, list[Path]]:
    """A user spec of biped stepping smoke runs and the run folders it expands to."""
    path = tmp_path / f"{name}.toml"
    path.write_text(SPEC.format(steps=steps).replace("k_b = [0.5]", f"k_b = {k_b}"))
    return path, [run_dir(config) for config in expand(load_spec(str(path)), smoke=True)]


def _popen_run(spec: Path, *flags: str, python_path: tuple[Path, ...] = ()) -> subprocess.Popen:
    """`repro run SPEC --smoke` in its own session (a terminal's process group), output captured;
    `python_path` goes before the repo on the launcher's and workers' module path."""
    return subprocess.Popen(
        [sys.executable, "-m", "repro.cli", "run", str(spec), "--smoke", *flags], cwd=ROOT,
        env=dict(os.environ, PYTHONPATH=os.pathsep.join(map(str, (*python_path, ROOT)))),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )


def _steps(folder: Path) -> list[int]:
    return [int(row["timesteps"]) for row in read_curve(folder / CURVE_FILE)]


def _wait(condition: Callable[[], bool], what: str, timeout: float = 120.0, poll: float = 0.02) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(poll)


# --- bad input: gait and robot files, unreadable specs, CLI misuse --------------------------------

@pytest.fixture
def data_copy(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Callable[[str, str, str, str], Path]:
    """Edit a copy of one robot or gait file (paths redirected to the copies, loader caches cleared)."""
    for attr in ("ROBOTS_DIR", "GAITS_DIR"):
        copy = tmp_path / attr.lower()
        shutil.copytree(getattr(paths, attr), copy)
        monkeypatch.setattr(paths, attr, copy)
    load_robot.cache_clear()
    load_gait.cache_clear()

    def edit(attr: str, name: str, old: str, new: str) -> Path:
        path = tmp_path / attr.lower() / f"{name}.toml"
        text = path.read_text()
        assert old in text
        path.write_text(text.replace(old, new, 1))
        return path

    yield edit
    load_robot.cache_clear()
    load_gait.cache_clear()


def _main(capsys: pytest.CaptureFixture, *args: str) -> tuple[int, str]:
    """The CLI's own main() in this process (the data folders can be redirected here): code, stderr."""
    code = cli.main(list(args))
    return code, capsys.readouterr().err.strip()


DATA_CASES = {
    "gait syntax": ("GAITS_DIR", "biped_walk", "period_s = 0.8", "period_s = = 0.8", ["TOML syntax error", "line 11"]),
    "gait unknown key": ("GAITS_DIR", "biped_walk", "period_s = 0.8", "perod_s = 0.8",
                         ["unknown key 'perod_s'", "did you mean 'period_s'", "allowed keys"]),
    "gait period zero": ("GAITS_DIR", "biped_walk", "period_s = 0.8", "period_s = 0", ["'period_s' = 0", "> 0"]),
    "gait period not a number": ("GAITS_DIR", "biped_walk", "period_s = 0.8", 'period_s = "slow"',
                                 ["'period_s'", "'slow'", "a finite number"]),
    "gait unknown reward": ("GAITS_DIR", "biped_walk", 'reward = "walk"', 'reward = "wakl"',
                            ["'reward'", "'wakl'", "did you mean 'walk'", "hop_pronk"]),
    "gait outside joint range": ("GAITS_DIR", "biped_walk", "delta_deg = 20.0", "delta_deg = 90.0",
                                 ["joint 'L_knee'", "-180.0", "outside its range [-170.0, 10.0]"]),
    "robot unknown key": ("ROBOTS_DIR", "biped", "kp_nm_per_rad = 2000.0", "kp = 2000.0",
                          ["unknown key 'kp'", "allowed keys"]),
    "robot gain not a number": ("ROBOTS_DIR", "biped", "kp_nm_per_rad = 2000.0", 'kp_nm_per_rad = "stiff"',
                                ["'kp_nm_per_rad'", "'stiff'", "a finite number"]),
    "robot range without zero": ("ROBOTS_DIR", "biped", "lower_deg = -30.0,  upper_deg = 30.0",
                                 "lower_deg = 5.0,  upper_deg = 30.0", ["joints[0]", "[5.0, 30.0]", "zero"]),
    "robot physics step": ("ROBOTS_DIR", "biped", "physics_dt_s = 0.001", "physics_dt_s = 0.003",
                           ["'physics_dt_s' = 0.003", "allowed: a step that divides the 0.01 s control step"]),
    "robot missing urdf": ("ROBOTS_DIR", "biped", 'urdf = "ranger_max.urdf"', 'urdf = "nope.urdf"',
                           ["'urdf' = 'nope.urdf'", "no such file"]),
}


@pytest.mark.parametrize("case", sorted(DATA_CASES))
def test_bad_gait_and_robot_files_exit_2_naming_file_key_value(case: str, data_copy, capsys) -> None:
    attr, name, old, new, expected = DATA_CASES[case]
    path = data_copy(attr, name, old, new)
    code, message = _main(capsys, "gait", "list")
    assert code == 2 and "\n" not in message and message.startswith("repro: error: ")
    for part in [str(path), *expected]:
        assert part in message, f"{part!r} not in {message!r}"


@pytest.mark.parametrize(("old", "new", "expected"), [
    ("velocity_walk = 1.0", "velocity_wlak = 1.0", ["[walk]", "unknown term 'velocity_wlak'", "did you mean 'velocity_walk'",
                                                    "terms: mimic, alive, balance"]),
    ("velocity_walk = 1.0", 'velocity_walk = "high"', ["[walk]", "'velocity_walk'", "'high'", "a finite number"]),
    ("velocity_walk = 1.0", "velocity_walk = nan", ["[walk]", "'velocity_walk'", "nan", "a finite number"]),
], ids=["unknown term", "weight not a number", "weight nan"])
def test_a_bad_reward_mix_file_exits_2_naming_file_mix_and_term(old: str, new: str, expected: list[str], tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    from repro.sim import rewards

    copy = tmp_path / "rewards.toml"
    text = rewards.REWARDS_FILE.read_text()
    assert old in text
    copy.write_text(text.replace(old, new, 1))
    monkeypatch.setattr(rewards, "REWARDS_FILE", copy)
    rewards._mixes.cache_clear()
    load_gait.cache_clear()
    try:
        code, message = _main(capsys, "gait", "list")
    finally:
        rewards._mixes.cache_clear()
        load_gait.cache_clear()
    assert code == 2 and "\n" not in message and message.startswith(f"repro: error: {copy}: ")
    for part in expected:
        assert part in message, f"{part!r} not in {message!r}"


def test_a_spec_using_a_bad_gait_file_names_the_spec_and_the_gait_file(data_copy, tmp_path: Path, capsys) -> None:
    gait = data_copy("GAITS_DIR", "biped_stepping", "period_s = ", "period_s = -")
    spec = tmp_path / "uses_bad_gait.toml"
    spec.write_text(SPEC.format(steps=BUFFER))
    code, message = _main(capsys, "run", str(spec), "--smoke")
    assert code == 2 and "\n" not in message
    assert f"{spec}: key 'gaits' has value 'biped_stepping', whose gait file is invalid: {gait}: " in message
    assert "key 'period_s' = -0.8; allowed: a number > 0.0" in message
    assert not (tmp_path / "results").exists()


WRONG_ROBOT_AND_GAIT_VALUES = {  # case: (folder, file, old text, new text, words the message must hold)
    "robot urdf not a string": ("ROBOTS_DIR", "biped", 'urdf = "ranger_max.urdf"', "urdf = 3",
                                ["biped.toml", "key 'urdf' = 3; allowed: a non-empty string"]),
    "robot sync pair not a list": ("ROBOTS_DIR", "biped", 'sync_pairs = [["L_hip_pitch", "R_hip_pitch"],',
                                   "sync_pairs = [1,", ["biped.toml", "key 'sync_pairs[0]' = 1; allowed: a list ([joint, joint] pairs"]),
    "robot feet a string": ("ROBOTS_DIR", "biped", 'feet = ["L_foot", "R_foot"]', 'feet = "L_foot"',
                            ["biped.toml", "key 'feet' = 'L_foot'; allowed: a list (the URDF links that touch the ground"]),
    "robot number nan": ("ROBOTS_DIR", "biped", "kp_nm_per_rad = 2000.0", "kp_nm_per_rad = nan",
                         ["biped.toml", "key 'kp_nm_per_rad' = nan; allowed: a finite number"]),
    "robot joint not a table": ("ROBOTS_DIR", "biped", '  { name = "L_hip_yaw", ', '  3, { name = "L_hip_yaw", ',
                                ["biped.toml: key 'joints[0]' = 3; allowed: a table (key = value lines)"]),
    "gait robot not a string": ("GAITS_DIR", "biped_walk", 'robot = "biped"', 'robot = ["biped"]',
                                ["biped_walk.toml", "key 'robot' = ['biped']; allowed: a non-empty string"]),
    "gait robot a number": ("GAITS_DIR", "biped_walk", 'robot = "biped"', "robot = 3",
                            ["biped_walk.toml", "key 'robot' = 3; allowed: a non-empty string"]),
    "gait period inf": ("GAITS_DIR", "biped_walk", "period_s = 0.8", "period_s = inf",
                        ["biped_walk.toml", "key 'period_s' = inf; allowed: a finite number (seconds per gait cycle)"]),
    "gait shape a number": ("GAITS_DIR", "biped_walk", 'shape = "sine"', "shape = 1",
                            ["biped_walk.toml", "segments[", "key 'shape' = 1", "allowed: sine, ramp"]),
}


@pytest.mark.parametrize("case", sorted(WRONG_ROBOT_AND_GAIT_VALUES))
def test_wrong_types_in_robot_and_gait_files_are_repro_errors(case: str, data_copy) -> None:
    *edit, words = WRONG_ROBOT_AND_GAIT_VALUES[case]
    data_copy(*edit)
    with pytest.raises(ReproError) as caught:
        load_gait("biped_walk")
    message = str(caught.value)
    assert all(w in message for w in words) and "\n" not in message, message


DECLARED_CHECKS = {  # case: (folder, file, old text, new text, the message after the file's path)
    "gait unknown robot": ("GAITS_DIR", "biped_walk", 'robot = "biped"', 'robot = "bipd"',
                           "key 'robot' = 'bipd' (did you mean 'biped'?); allowed (robots): a1, biped, light_biped, "),
    "gait name not the file's": ("GAITS_DIR", "biped_walk", 'name = "biped_walk"', 'name = "biped_wal"',
                                 "key 'name' = 'biped_wal'; allowed: the file name 'biped_walk'"),
    "gait missing key": ("GAITS_DIR", "biped_walk", "period_s = 0.8", "", "missing required key 'period_s'"),
    "gait feedback weight above 1": ("GAITS_DIR", "biped_walk", 'reward = "walk"',
                                     'reward = "walk"\nfeedback_weights = { L_knee = 1.5 }',
                                     "key 'feedback_weights.L_knee' = 1.5; allowed: a number <= 1.0 (joint = weight in [0, 1]"),
    "segment key typo, and the key it misses": (
        "GAITS_DIR", "biped_walk", "duration = 0.5", "duraton = 0.5",
        ("segments[0]: unknown key 'duraton' (did you mean 'duration'?); allowed keys: delta_deg, duration, joints, "
         "repeat, shape, start (and 1 more problem)")),
    "segment past its period": ("GAITS_DIR", "biped_walk", "start = 0.5", "start = 0.6",
                                "segments[1]: start + duration = 0.6 + 0.5: must be <= 1 (one period) for a repeating"),
    "robot sync pair unknown joint": ("ROBOTS_DIR", "biped", '["L_knee", "R_knee"]', '["L_knee", "R_kne"]',
                                      ("key 'sync_pairs[1][1]' = 'R_kne' (did you mean 'R_knee'?); "
                                       "allowed (joints of this robot): L_hip_yaw, L_hip_roll, ")),
    "robot joint named twice": ("ROBOTS_DIR", "biped", '{ name = "R_ankle_roll", ', '{ name = "L_ankle_roll", ',
                                "key 'joints' names joint(s) L_ankle_roll twice; joint names must be unique"),
    "robot foot twice": ("ROBOTS_DIR", "biped", 'feet = ["L_foot", "R_foot"]', 'feet = ["L_foot", "L_foot"]',
                         "key 'feet' = ['L_foot', 'L_foot']; allowed: distinct names"),
}


@pytest.mark.parametrize("case", sorted(DECLARED_CHECKS))
def test_declared_checks_name_the_table_key_value_and_what_is_allowed(case: str, data_copy) -> None:
    folder, name, old, new, said = DECLARED_CHECKS[case]
    path = data_copy(folder, name, old, new)
    with pytest.raises(ReproError) as caught:
        load_gait("biped_walk")
    assert str(caught.value).startswith(f"{path}: {said}"), str(caught.value)


def test_a_robot_file_that_is_not_utf8_is_a_repro_error(data_copy) -> None:
    path = data_copy("ROBOTS_DIR", "biped", 'name = "biped"', 'name = "biped"')
    path.write_bytes(path.read_bytes() + b'\nx = "\xff"\n')
    with pytest.raises(ReproError, match=r"biped.toml: cannot be read as a TOML file .* allowed: a UTF-8 text file"):
        load_gait("biped_walk")


def test_a_foot_the_urdf_lacks_is_named_with_the_links_it_has(data_copy) -> None:
    from repro.sim.physics import Simulation

    data_copy("ROBOTS_DIR", "biped", 'feet = ["L_foot", "R_foot"]', 'feet = ["L_foot", "R_toe"]')
    with pytest.raises(ReproError, match=r"biped.toml: keys 'urdf_joint'/'feet' name \['R_toe'\].*links: .*R_foot"):
        Simulation(load_robot("biped"))


@pytest.mark.parametrize(
    ("make", "expected"),
    [
        (lambda d: (d / "binary.toml").write_bytes(b'title = "\xff\xfe"\n') and str(d / "binary.toml"),
         ["binary.toml: cannot be read as a TOML spec", "allowed: a UTF-8 text file"]),
        (lambda d: (d / "dir.toml").mkdir() or str(d / "dir.toml"), ["dir.toml: spec file not found"]),
        (lambda d: "f" * 300, ["unknown figure 'fff", "figures: fig5"]),
        (lambda d: (d / "far.toml").write_text(f'title = "x"\nkind = "snapshots"\nsource = "{"s" * 300}"\n')
         and str(d / "far.toml"), ["far.toml: key 'source' = 'sss", "unknown figure"]),
    ],
    ids=["not UTF-8", "a directory", "name too long", "source name too long"],
)
def test_unreadable_specs_and_impossible_names_exit_2(make, expected: list[str], tmp_path: Path, repro_main) -> None:
    result = repro_main("run", make(tmp_path), "--smoke")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    message = result.stderr.strip()
    assert "\n" not in message
    for part in expected:
        assert part in message


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["plot", "fig55"], "unknown figure 'fig55' (did you mean 'fig5'?)"),
        (["list", "fig122"], "unknown figure 'fig122' (did you mean 'fig12'?)"),
        (["run", "fig7", "--jobs", "two"], "argument --jobs: must be a whole number >= 1, got 'two'"),
        (["run", "fig7", "--seeds", "0"], "argument --seeds: must be a whole number >= 1, got '0'"),
        (["run", "fig7", "--smoke", "--smoke=yes"], "--smoke: ignored explicit argument 'yes'"),
        (["clean", "fig7", "fig8"], "unrecognized arguments: fig8"),
        (["render", "biped_wakl"], "unknown gait 'biped_wakl' (did you mean 'biped_walk'?)"),
    ],
)
def test_cli_misuse_exits_2_with_one_line(args: list[str], message: str, repro_main) -> None:
    result = repro_main(*args)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if not line.startswith("pybullet build time")]
    assert len(lines) == 1 and message in lines[0]


# --- the spec loader, fuzzed ---------------------------------------------------------------------

NAMES = ["curves", "adaptation", "snapshots", "biped", "a1", "fig8", "walk", "stepping", "k_b", "method", *METHODS,
         *gait_names()[:4]]
KEYS = ["title", "kind", "robot", "gaits", "methods", "k_b", "reward", "steps", "seeds", "ppo", "plot", "smoke",
        "source", "curve_by", "smoothing", "panels", "buffer_size", "batch_size", "n_envs", "learning_rate", "gamma",
        "actor_hidden", "activation", "normalize_observations"]
EDGES = [math.nan, math.inf, -math.inf, 10**400, -(10**400), 0, -1, 1, 2, 2.5, 1e-300, 1e300, 1024, 256, 1000, 1001]
SCALARS = st.one_of(
    st.booleans(), st.integers(-3, 5000), st.integers(-(10**30), 10**30), st.floats(allow_nan=True, allow_infinity=True),
    st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=8), st.sampled_from(NAMES),
    st.sampled_from(EDGES),
)
VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(
    st.sampled_from(KEYS) | st.text(max_size=5), inner, max_size=3), max_leaves=8)
PPO_KEYS = sorted(load_ppo_defaults())
PLACES = ([("", k) for k in KEYS] + [("ppo", k) for k in PPO_KEYS] + [("smoke.ppo", k) for k in PPO_KEYS]
          + [("smoke", k) for k in ("steps", "seeds", "ppo")] + [("plot", k) for k in ("curve_by", "smoothing", "panels")])
EDITS = st.tuples(st.sampled_from(PLACES) | st.tuples(st.sampled_from(["", "ppo", "smoke"]), st.text(max_size=6)),
                  VALUES | st.sampled_from(EDGES) | st.lists(st.sampled_from(EDGES) | SCALARS, min_size=1, max_size=3))
BASE = {
    "title": "fuzzed", "kind": "curves", "robot": "biped", "gaits": ["biped_walk"], "methods": ["INL"], "k_b": [0.5],
    "steps": 20480, "seeds": 1, "ppo": {"n_epochs": 3}, "plot": {"curve_by": "k_b"},
    "smoke": {"steps": 1024, "ppo": {"buffer_size": 1024, "batch_size": 256}},
}


def _toml(value: object) -> str:
    """A value as TOML (inline tables and arrays): enough to write any fuzzed spec."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{" + ", ".join(f"{json.dumps(k, ensure_ascii=False)} = {_toml(v)}" for k, v in value.items()) + "}"


def test_the_fuzzers_base_spec_is_valid(tmp_path: Path) -> None:
    path = tmp_path / "base.toml"
    path.write_text("".join(f"{k} = {_toml(v)}\n" for k, v in BASE.items()))
    assert len(expand(load_spec(str(path)), smoke=True)) == 1


def _loads_or_repro_error(path: Path) -> None:
    """The property: a valid spec whose runs are sound, or a ReproError with a one-paragraph message."""
    try:
        spec = load_spec(str(path))
    except ReproError as exc:
        assert str(exc).strip() and "Traceback" not in str(exc)
        return
    for smoke in (False, True):
        try:
            runs = expand(spec, smoke=smoke)
        except ReproError as exc:  # e.g. full-length steps below one PPO update: checked when full runs expand
            assert str(exc).strip() and "Traceback" not in str(exc)
            continue
        for run in runs:
            assert K_B_RANGE[0] <= run.k_b <= K_B_RANGE[1] and run.method in METHODS
            assert run.steps >= run.ppo["buffer_size"] >= run.ppo["batch_size"] >= 2
            assert all(math.isfinite(v) for v in run.ppo.values() if isinstance(v, float))


FUZZ = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
TOMLISH = st.text(st.sampled_from('abdegiklmnoprstw_= "[]{}.,\n#0125-\'') | st.characters(codec="utf-8"), max_size=120)


@settings(FUZZ, max_examples=150)
@given(data=TOMLISH.map(str.encode) | st.binary(max_size=60))
def test_any_text_is_a_valid_spec_or_a_repro_error(data: bytes, tmp_path_factory: pytest.TempPathFactory) -> None:
    path = tmp_path_factory.getbasetemp() / "fuzz_text.toml"
    path.write_bytes(data)
    _loads_or_repro_error(path)


@settings(FUZZ, max_examples=300)
@given(drop=st.sets(st.sampled_from(sorted(BASE)), max_size=1),
       edits=st.lists(EDITS, min_size=1, max_size=3))
def test_any_structured_spec_is_valid_or_a_repro_error(drop: set[str], edits: list, tmp_path_factory) -> None:
    """A valid spec with a few keys dropped, replaced or added, anywhere (a whole table too)."""
    spec = json.loads(json.dumps({k: v for k, v in BASE.items() if k not in drop}))
    for (table, key), value in edits:
        where = spec
        for part in filter(None, table.split(".")):
            where = where.get(part) if isinstance(where.get(part), dict) else {}
        where[key] = value
    path = tmp_path_factory.getbasetemp() / "fuzz_dict.toml"
    path.write_text("".join(f"{json.dumps(k, ensure_ascii=False)} = {_toml(v)}\n" for k, v in spec.items()))
    _loads_or_repro_error(path)


# --- crashes: kill -9 at random moments ----------------------------------------------------------

KILL_PHASES = ["start-up", "training", "training", "training", "training", "training",
               "model file being written", "model file being written", "model written, pointer not yet",
               "model written, pointer not yet"]


def _pointed_steps(folder: Path) -> int:
    """The steps of the checkpoint ckpt/state.json points to (0 while there is none)."""
    try:
        return int(read_json(folder / CKPT_DIR / CKPT_STATE)["timesteps"])
    except (OSError, ValueError, KeyError):
        return 0


def _checkpoint_event(folder: Path, phase: str) -> bool:
    """Whether `phase` is happening now: a checkpoint's model temp file exists, or a new model file
    exists that ckpt/state.json does not point to yet."""
    try:
        names = os.listdir(folder / CKPT_DIR)
    except FileNotFoundError:
        return False
    if phase == "model file being written":
        return any(name.startswith(".model_") and name.endswith(".tmp") for name in names)
    pointed = _pointed_steps(folder)
    return any(name.startswith("model_") and int(name[6:-4]) > pointed for name in names if name.endswith(".zip"))


SLOW_FSYNC = """\
import os
import time

_fsync = os.fsync


def _slow_fsync(fd: int) -> None:
    time.sleep(0.05)
    _fsync(fd)


os.fsync = _slow_fsync
"""


def _slow_fsync_path(tmp_path: Path) -> Path:
    """A folder whose sitecustomize makes every os.fsync of the processes that import it 50 ms
    slower. Each checkpoint file is fsynced before it is renamed, so both checkpoint windows (model
    temp file present; model renamed, pointer not yet) last >= 50 ms instead of about a millisecond:
    a 2 ms poll then lands a kill inside them on any machine, not only on a slow disk."""
    folder = tmp_path / "slow_fsync"
    folder.mkdir()
    (folder / "sitecustomize.py").write_text(SLOW_FSYNC)
    return folder


def _nan_safe(rows: list[dict]) -> list[dict]:
    """Curve rows with NaN (an iteration in which no episode ended) as None, so that == compares them."""
    return [{k: None if isinstance(v, float) and math.isnan(v) else v for k, v in row.items()} for row in rows]


def test_kill_9_at_random_moments_never_loses_or_corrupts_a_run(tmp_path: Path, repro) -> None:
    """Ten kill -9s of `repro run` (the launcher and its worker), each in a different phase of a
    run that checkpoints every update; after each, everything parses, no checkpointed step is lost,
    and the next run resumes; the finished curve has every row exactly once."""
    total = 16 * BUFFER  # the 5 training kills each pass >= 1 checkpoint (at most ~2 on a fast machine)
    spec, (folder,) = _spec(tmp_path, "kills", total)
    rng = random.Random(20241214)
    phases = rng.sample(KILL_PHASES, len(KILL_PHASES))
    workers: set[int] = set()
    caught_in: list[str] = []  # phases whose traces a kill left: a model temp file, a model without its pointer
    before = run_state(folder)
    kept_rows: list[dict] = []
    slow_fsync = (_slow_fsync_path(tmp_path),)
    for phase in phases:
        runner = _popen_run(spec, "--jobs", "1", python_path=slow_fsync)
        if phase == "start-up":
            time.sleep(rng.uniform(0.5, 3.0))
        else:
            def worker_started() -> bool:
                try:
                    return read_json(folder / META_FILE)["pid"] not in workers
                except (OSError, ValueError, KeyError):
                    return False

            _wait(worker_started, f"a worker ({phase})")
            workers.add(read_json(folder / META_FILE)["pid"])
            if phase == "training":
                # Past the next checkpoint first: on a slow machine a bare sleep can land every kill
                # before the first checkpoint, and then no kill tests a resume.
                _wait(lambda: _pointed_steps(folder) > before.resumes_at or runner.poll() is not None, phase)
                time.sleep(rng.uniform(0.0, 1.5))
            else:
                _wait(lambda: _checkpoint_event(folder, phase) or runner.poll() is not None, phase, poll=0.002)
        assert runner.poll() is None, f"the run ended before the kill ({phase})"
        os.killpg(runner.pid, signal.SIGKILL)
        out, _ = runner.communicate()
        _wait(lambda: lock_holder(folder) is None, "the killed worker's lock to go")
        if before.resumes_at and phase != "start-up":
            assert f"(resuming at {before.resumes_at:,} steps)" in out, out
        if phase.startswith("model") and _checkpoint_event(folder, phase):
            caught_in.append(phase)
        if (folder / META_FILE).exists():  # a start-up kill may or may not have reached the worker
            workers.add(read_json(folder / META_FILE)["pid"])
        state = run_state(folder)
        assert state.state in ("partial", "missing"), f"after a kill during {phase}: {state.describe()}"
        assert state.resumes_at >= before.resumes_at, f"a kill during {phase} lost checkpointed steps"
        rows = read_curve(folder / CURVE_FILE) if (folder / CURVE_FILE).exists() else []
        assert _nan_safe(rows[: len(kept_rows)]) == _nan_safe(kept_rows), f"a kill during {phase} changed checkpointed curve rows"
        kept_rows = [row for row in rows if row["timesteps"] <= state.resumes_at]
        before = state

    assert 0 < before.resumes_at < total, "the kills landed after a checkpoint and before the run's end"
    assert set(caught_in) == {"model file being written", "model written, pointer not yet"}, caught_in
    assert f"partial at {before.steps:,} of {total:,} steps" in repro("list", str(spec)).stdout
    final = repro("run", str(spec), "--smoke", "--jobs", "1")
    assert final.returncode == 0, final.stdout + final.stderr
    assert f"(resuming at {before.resumes_at:,} steps)" in final.stdout
    assert run_state(folder).state == "done"
    assert _steps(folder) == list(range(BUFFER, total + 1, BUFFER)), "no duplicate or missing rows"
    assert _nan_safe(read_curve(folder / CURVE_FILE)[: len(kept_rows)]) == _nan_safe(kept_rows)
    assert not list(folder.rglob("*.tmp")), "temp files of cut-off writes are cleaned up"
    meta = read_json(folder / META_FILE)
    assert meta["status"] == "complete" and meta["resumed_from_steps"] == before.resumes_at
    assert {attempt["status"] for attempt in meta["previous_attempts"]} == {"running"}
    assert len(meta["previous_attempts"]) == len(workers)


# --- crashes: torn files rolled back -------------------------------------------------------------

def _checkpoint(folder: Path, steps: int, rows: int) -> None:
    (folder / CKPT_DIR).mkdir(exist_ok=True)
    write_zip(folder / CKPT_DIR / f"model_{steps}.zip")
    atomic_write_json(folder / CKPT_DIR / CKPT_STATE, {"timesteps": steps, "rows": rows, "model": f"model_{steps}.zip"})


def _partial(tmp_path: Path, curve: str, checkpoint: tuple[int, int] | None = (2048, 2)) -> Path:
    folder = run_folder(tmp_path, **{"meta.json": '{"status": "running"}', "curve.csv": curve})
    if checkpoint:
        _checkpoint(folder, *checkpoint)
    return folder


def test_a_torn_row_after_the_checkpoint_is_dropped_and_the_run_resumes(tmp_path: Path) -> None:
    folder = _partial(tmp_path, curve_text(2) + "3072,1.5,0.")
    assert run_state(folder).state == "corrupt"
    assert roll_back(folder) == ["curve.csv: dropped its torn last line '3072,1.5,0.', kept its 2 complete row(s)"]
    assert (folder / CURVE_FILE).read_text() == curve_text(2)
    state = run_state(folder)
    assert (state.state, state.steps, state.resumes_at) == ("partial", 2048, 2048)


def test_a_torn_row_the_checkpoint_needs_restarts_the_run(tmp_path: Path) -> None:
    folder = _partial(tmp_path, curve_text(2)[:-6])
    assert roll_back(folder) == [
        "curve.csv: dropped its torn last line '2048,1.5,0.5,100.0,3,0,2.0,1', kept its 1 complete row(s)",
        "ckpt/state.json: the checkpoint at 2,048 steps belongs to 2 curve rows, curve.csv has 1; "
        "removed the checkpoint, so the run restarts from 0 steps",
    ]
    assert not (folder / CKPT_DIR).exists() and (folder / CURVE_FILE).read_text() == curve_text(1)
    assert run_state(folder).resumes_at == 0  # train discards the rows it cannot match to a checkpoint


@pytest.mark.parametrize(
    ("damage", "problem"),
    [
        (lambda f: (f / "ckpt/model_2048.zip").write_bytes((f / "ckpt/model_2048.zip").read_bytes()[:100]),
         "unreadable (File is not a zip file)"),
        (lambda f: (f / "ckpt/state.json").write_text('{"timesteps": 20'), "unreadable (Expecting"),
        (lambda f: (f / "ckpt/model_2048.zip").unlink(), "unreadable ([Errno 2] No such file or directory"),
    ],
    ids=["model zip cut off", "state.json cut off", "model missing"],
)
def test_a_checkpoint_that_does_not_load_is_removed_and_the_run_restarts(damage, problem: str, tmp_path: Path) -> None:
    folder = _partial(tmp_path, curve_text(2))
    damage(folder)
    assert run_state(folder).state == "corrupt"
    (note,) = roll_back(folder)
    assert note.startswith(f"ckpt/state.json: {problem}") and note.endswith("the run restarts from 0 steps")
    assert not (folder / CKPT_DIR).exists() and (folder / CURVE_FILE).read_text() == curve_text(2)
    assert run_state(folder).state == "partial"


def test_unreadable_files_training_rewrites_and_temp_files_are_removed(tmp_path: Path) -> None:
    folder = _partial(tmp_path, curve_text(2))
    (folder / "progress.json").write_text('{"timesteps": 2048, "to')
    (folder / "meta.json").write_text("[1, 2]")
    (folder / "ckpt" / ".model_3072.zip.abc.tmp").write_bytes(b"half")
    notes = roll_back(folder)
    assert notes == ["removed 1 temp file(s) of writes cut off by a crash",
                     "meta.json: not a JSON object: list; removed it (the run writes it anew)",
                     "progress.json: Unterminated string starting at: line 1 column 21 (char 20); "
                     "removed it (the run writes it anew)"]
    assert sorted(p.name for p in folder.iterdir()) == ["ckpt", "config.json", "curve.csv"]
    assert run_state(folder).resumes_at == 2048 and roll_back(folder) == []


@pytest.mark.parametrize(
    ("files", "why"),
    [
        ({"curve.csv": curve_text(2).replace("2048,1.5", "2048,x"), "meta.json": '{"status": "running"}'},
         "a malformed complete line is no crash's doing"),
        ({"curve.csv": curve_text(2)[:-6], "meta.json": '{"status": "complete"}'}, "a finished run is a result"),
        ({"curve.csv": curve_text(2)[:-6], "meta.json": '{"status": "comp'}, "a policy and no readable meta"),
    ],
)
def test_what_is_not_a_crash_or_is_finished_is_never_rolled_back(files: dict, why: str, tmp_path: Path) -> None:
    folder = run_folder(tmp_path, **files)
    if "running" not in files["meta.json"]:
        write_zip(folder / POLICY_FILE)
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    assert roll_back(folder) == [], why
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before
    assert run_state(folder).state == "corrupt"


@pytest.fixture(scope="module")
def killed_at_first_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A real 2-update smoke run kill -9ed right after its first checkpoint: (spec, results)."""
    base = tmp_path_factory.mktemp("killed")
    results = base / "results"
    with pytest.MonkeyPatch.context() as env:
        env.setenv("REPRO_RESULTS", str(results))
        spec, (folder,) = _spec(base, "torn", 2 * BUFFER)
        runner = start_and_wait_for_a_checkpoint(spec, folder)
        os.killpg(runner.pid, signal.SIGKILL)
        runner.communicate()
        _wait(lambda: lock_holder(folder) is None, "the killed worker's lock to go")
        assert run_state(folder).resumes_at == BUFFER
    return spec, results


@pytest.mark.parametrize(
    ("damage", "said", "resumed"),
    [
        (lambda f: (f / CURVE_FILE).write_text((f / CURVE_FILE).read_text() + "2048,-3.2,0."),
         ("curve.csv: dropped its torn last line '2048,-3.2,0.', kept its 1 complete row(s); ",
          "; resumed from checkpoint at 1024 steps"), BUFFER),
        (lambda f: (f / CKPT_DIR / f"model_{BUFFER}.zip").write_bytes(b"PK\x03\x04"),
         ("removed the checkpoint, so the run restarts from 0 steps; no checkpoint: discarded 1 curve rows",), 0),
    ],
    ids=["torn curve line", "cut-off checkpoint"],
)
@pytest.mark.parametrize("backend", ["local", "ray"])
def test_repro_run_rolls_back_torn_files_says_so_and_records_it(damage, said: tuple[str, ...], resumed: int, backend: str,
                                                                tmp_path: Path, killed_at_first_checkpoint,
                                                                repro) -> None:
    """The Ray driver rolls back the real folder as the local launcher does, before it ships it.

    The kill may also have cut off a write (a temp file, whose removal is noted first), so the
    notes are checked piece by piece."""
    if backend == "ray":
        pytest.importorskip("ray", reason="Ray is not installed (pip install -e '.[ray]')")
    spec, results = killed_at_first_checkpoint
    shutil.copytree(results, tmp_path / "results")
    (folder,) = (run_dir(c) for c in expand(load_spec(str(spec)), smoke=True))
    first_row = read_curve(folder / CURVE_FILE)[0]
    damage(folder)
    assert "corrupt" in repro("status").stdout
    result = repro("run", str(spec), "--smoke", "--jobs", "1", "--backend", backend)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "rolled back " in result.stdout and all(piece in result.stdout for piece in said), result.stdout
    assert _steps(folder) == [BUFFER, 2 * BUFFER] and run_state(folder).state == "done"
    if resumed:
        assert read_curve(folder / CURVE_FILE)[0] == first_row, "the complete rows are kept"
    meta = read_json(folder / META_FILE)
    assert meta["resumed_from_steps"] == resumed and meta["rolled_back"]
    assert all(note in result.stdout for note in meta["rolled_back"])


# --- Ctrl-C --------------------------------------------------------------------------------------

@pytest.fixture
def worker_here(monkeypatch: pytest.MonkeyPatch) -> dict:
    """launch's worker side in this process; the worker sends its stdout/stderr to worker.log, so
    the test's own are put back afterwards."""
    saved = os.dup(1), os.dup(2)
    state = {"in_run": False, "interrupted": False}
    monkeypatch.setattr(worker, "_worker", state)
    yield state
    for fd, copy in zip((1, 2), saved):
        os.dup2(copy, fd)
        os.close(copy)


def test_ctrl_c_while_a_run_is_set_up_stops_it_before_training(tmp_path: Path, worker_here: dict,
                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C between the worker's start and train() (roll_back, config and meta writes) used to be
    noted and then ignored, so the run trained to its end while the launcher waited for it."""
    spec, (folder,) = _spec(tmp_path, "ctrlc_setup", 4 * BUFFER)
    config = expand(load_spec(str(spec)), smoke=True)[0]

    def ctrl_c_now(run: Path) -> list[str]:
        worker_here["interrupted"] = True  # what _on_sigint does outside a run
        return []

    monkeypatch.setattr(worker, "roll_back", ctrl_c_now)
    outcome = worker.train_one(config.to_dict(), str(folder), {}, False)
    assert (outcome["status"], outcome["message"]) == ("interrupted", "stopped at 0 steps")
    assert read_json(folder / META_FILE)["status"] == "interrupted"
    assert not (folder / CURVE_FILE).exists(), "nothing trained"


# --- corrupt files: reported, never plotted, never deleted silently ------------------------------

def test_corrupt_finished_runs_are_reported_never_plotted_and_kept(tmp_path: Path, repro) -> None:
    spec, folders = _spec(tmp_path, "damaged", 2 * BUFFER, k_b="[0.5, 1.0, 1.5]")
    for config in expand(load_spec(str(spec)), smoke=True):
        write_run(config, [10.0, 20.0])
    torn, garbage, good = folders
    (torn / CURVE_FILE).write_text((torn / CURVE_FILE).read_text()[:-9])
    (garbage / META_FILE).write_text("\x00\x00garbage")
    before = {p: p.read_bytes() for f in folders for p in f.rglob("*")  if p.is_file()}

    status = repro("status").stdout
    lines = {line.split()[0]: line for line in status.splitlines() if line.startswith("damaged/")}
    assert set(lines) == {f"damaged/{f.name}" for f in folders}
    assert len({line.index(line.split()[1]) for line in lines.values()}) == 1, "the states form one column"
    assert lines[f"damaged/{torn.name}"].split(None, 1)[1].startswith("corrupt (curve.csv: last line is cut off)")
    assert lines[f"damaged/{garbage.name}"].split(None, 1)[1].startswith("corrupt (meta.json: Expecting value")
    assert lines[f"damaged/{good.name}"].split(None, 1)[1].startswith("done")

    plot = repro("plot", str(spec), "--smoke")
    assert plot.returncode == 0, plot.stderr
    assert "damaged: 2 run(s) not plotted:" in plot.stdout
    assert "INL_kb0.5_biped_stepping_s0_smoke (corrupt (curve.csv: last line is cut off))" in plot.stdout
    assert "INL_kb1_biped_stepping_s0_smoke (corrupt (meta.json: Expecting value" in plot.stdout
    assert (tmp_path / "figures" / "damaged_smoke.png").is_file()

    run = repro("run", str(spec), "--smoke")
    assert run.returncode == 1 and "start " not in run.stdout
    assert run.stdout.count("rerun with --force to retrain it") == 2
    assert {p: p.read_bytes() for f in folders for p in f.rglob("*") if p.is_file()} == before, "nothing deleted"


# --- concurrent use ------------------------------------------------------------------------------

@pytest.mark.slow  # starts the CLI in a subprocess
def test_two_concurrent_repro_runs_train_each_run_once(tmp_path: Path) -> None:
    spec, folders = _spec(tmp_path, "together", BUFFER, k_b="[0.5, 1.0, 1.5]")
    runners = [_popen_run(spec, "--jobs", "2") for _ in range(2)]
    outputs = [runner.communicate(timeout=300)[0] for runner in runners]
    assert [runner.returncode for runner in runners] == [0, 0], outputs
    for folder in folders:
        name = folder.name.rsplit("-", 1)[0]
        meta = read_json(folder / META_FILE)
        assert run_state(folder).state == "done" and _steps(folder) == [BUFFER]
        assert meta["previous_attempts"] == [] and meta["resumed_from_steps"] == 0, "trained once, in one go"
        trained = [out for out in outputs if f"done        together/{name}:" in out]
        assert len(trained) == 1, f"{name} trained by {len(trained)} processes"
        (skipped,) = [line for line in outputs[1 - outputs.index(trained[0])].splitlines()
                      if line.startswith((f"busy        together/{name}:", f"cache hit   together/{name}:"))]
        assert "running elsewhere (pid" in skipped or "finished elsewhere meanwhile" in skipped, skipped


# --- numerical failure ---------------------------------------------------------------------------

@pytest.mark.parametrize(
    ("blow_up", "failure"),
    [
        (lambda env, p: p.applyExternalForce(env.sim.robot_id, -1, [1e7, 0, 0], [0, 0, 0], p.LINK_FRAME,
                                             physicsClientId=env.sim.client), "base speed beyond 20.0 m/s"),
        (lambda env, p: p.resetBaseVelocity(env.sim.robot_id, [math.nan] * 3, [0, 0, 0],
                                            physicsClientId=env.sim.client), "non-finite observation"),
        (None, "non-finite observation"),  # a NaN action
    ],
    ids=["huge external force", "NaN state", "NaN action"],
)
def test_a_simulator_blow_up_ends_the_episode_with_a_reason(blow_up, failure: str) -> None:
    import pybullet as p

    from repro.sim.env import InstructionEnv

    env = InstructionEnv("biped_stepping", method="INL", k_b=0.5)
    try:
        env.reset(seed=0)
        action = np.zeros(12)
        if blow_up is None:
            action[:] = np.nan
        else:
            blow_up(env, p)
        obs, reward, terminated, truncated, info = env.step(action)
        assert terminated and not truncated and info["failure"] == failure
        assert np.all(np.isfinite(obs)) and reward == 0.0, "nothing non-finite reaches the learner"
        obs, _ = env.reset(seed=0)
        obs, reward, terminated, _, info = env.step(np.zeros(12))
        assert info["failure"] is None and not terminated and np.all(np.isfinite(obs)), "a reset recovers"
    finally:
        env.close()


def test_a_diverged_training_is_recorded_as_diverged_with_its_step_and_cause(
    tmp_path: Path, worker_here: dict, monkeypatch: pytest.MonkeyPatch, repro,
) -> None:
    """Non-finite weights after an update: the run ends as diverged (not a bug), kept like a
    finished run: status and list say where and why, and the next launch does not retrain it."""
    from repro.rl.train import InstructionPPO

    spec, (folder,) = _spec(tmp_path, "diverges", 2 * BUFFER)
    config = expand(load_spec(str(spec)), smoke=True)[0]
    update = InstructionPPO.train

    def diverging_update(self: InstructionPPO) -> None:
        update(self)
        next(self.policy.parameters()).data.fill_(math.nan)

    monkeypatch.setattr(InstructionPPO, "train", diverging_update)
    outcome = worker.train_one(config.to_dict(), str(folder), {}, False)
    message = f"training diverged at {BUFFER:,} steps: non-finite values in network parameter 'log_std'"
    assert (outcome["status"], outcome["message"]) == ("diverged", message)
    meta = read_json(folder / META_FILE)
    assert meta["status"] == "diverged" and meta["error"] == message and "traceback" not in meta
    assert meta["diverged"] == {"steps": BUFFER, "cause": "non-finite values in network parameter 'log_std'"}
    assert f"{folder.name}  {message}  [smoke]\n" in repro("status").stdout
    again = repro("run", str(spec), "--smoke")
    assert again.returncode == 0 and f"cache hit   diverges/{config.name}: {message}" in again.stdout, again.stdout


def test_an_absurd_learning_rate_ends_the_run_as_diverged_in_one_line(tmp_path: Path, repro) -> None:
    """The real thing: lr 1e3 (the largest allowed) blows the losses to NaN in the first update; train.py stops the
    run with TrainingDiverged naming the loss and the step, recorded in meta.json."""
    spec, _ = _spec(tmp_path, "lr", 2 * BUFFER)
    spec.write_text(spec.read_text().replace("batch_size = 256", "batch_size = 256\nlearning_rate = 1e3"))
    (folder,) = (run_dir(c) for c in expand(load_spec(str(spec)), smoke=True))
    result = repro("run", str(spec), "--smoke", "--jobs", "1")
    assert result.returncode == 0 and "Traceback" not in result.stdout + result.stderr
    (line,) = [line for line in result.stdout.splitlines() if line.startswith("diverged")]
    assert line.endswith(f"training diverged at {BUFFER:,} steps: loss = nan after the update"), line
    meta = read_json(folder / META_FILE)
    assert meta["status"] == "diverged" and meta["error"] in line and meta["diverged"]["steps"] == BUFFER
    assert meta["error"] in repro("status").stdout



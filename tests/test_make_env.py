"""repro.sim.build.make_env: every committed run's env observes and acts as its policy does; an
evaluator changes only what it may; `repro evaluate` replays a Fig. 16 (onboard, per-joint k_b) policy;
and validating a spec starts no simulator."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from repro.errors import ReproError
from repro.paths import ROOT
from repro.settings import RunSettings
from repro.sim.build import EVALUATOR_KEYWORDS, gait_env, make_env, make_online_env

RESULTS = ROOT / "results"


def _committed_runs() -> list[tuple[Path, RunSettings]]:
    """(folder, settings) of every run folder under results/: its config.json holds them under "config"
    (a derived result's, such as Fig. 12's ranges, holds none and is left out)."""
    runs = []
    for path in sorted(RESULTS.rglob("config.json")):
        stored = json.loads(path.read_text())
        if "config" in stored:
            runs.append((path.parent, RunSettings.from_dict(stored["config"])))
    return runs


def _env_settings(settings: RunSettings) -> tuple:
    """What make_env reads: runs that agree on these share one env in the test."""
    return (settings.gait, settings.robot, settings.method, settings.k_b, tuple(sorted(settings.k_b_joints.items())),
            settings.reward, settings.action_origin, settings.observation)


def _policy_spaces(policy: Path) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The observation and action shapes a policy.zip was trained on, read as SB3 reads them."""
    from stable_baselines3.common.save_util import load_from_zip_file

    data, _, _ = load_from_zip_file(policy, device="cpu")
    return data["observation_space"].shape, data["action_space"].shape


def test_every_committed_runs_env_observes_and_acts_as_its_policy() -> None:
    """Each distinct env of the committed runs is built once (a few dozen for some 250 runs; seconds)
    and checked against the spaces of every policy.zip that runs on it."""
    runs = _committed_runs()
    assert len(runs) >= 200, f"only {len(runs)} run folders under {RESULTS}"
    shapes = {}
    for _, settings in runs:
        key = _env_settings(settings)
        if key not in shapes:
            env = make_env(settings)
            try:
                assert (env.gait.name, env.robot.name, env.method.name, env.reward_mix.name, env.observation) == (
                    settings.gait, settings.robot, settings.method, settings.reward, settings.observation)
                shapes[key] = (env.observation_space.shape, env.action_space.shape)
            finally:
                env.close()
    checked = []
    for folder, settings in runs:
        if (folder / "policy.zip").is_file():
            assert _policy_spaces(folder / "policy.zip") == shapes[_env_settings(settings)], folder
            checked.append(settings)
    assert len(checked) >= 70
    # the runs whose envs differ from the defaults are among them: Fig. 16's onboard observation, 29 values
    assert {shapes[_env_settings(s)][0] for s in checked if s.observation == "onboard"} == {(29,)}
    assert any(s.k_b_joints for s in checked)


def _fig16_forward() -> tuple[Path, RunSettings]:
    return next((folder, s) for folder, s in _committed_runs()
                if s.figure == "fig16" and s.variant == "forward" and (folder / "policy.zip").is_file())


def test_make_env_takes_every_setting_that_changes_what_a_policy_meets() -> None:
    _, settings = _fig16_forward()  # INL on a1_trot, k_b 0.07, hip roll 0, onboard observation
    env = make_env(settings, max_steps=7, period_scale=1.5)
    try:
        assert settings.k_b == 0.07 and settings.k_b_joints == {"hip_roll": 0.0}
        gain = env.actions.gain / env.gait.feedback_weights
        roll = [j for j, name in enumerate(env.robot.joint_names) if name.endswith("_hip_roll")]
        assert len(roll) == 4 and np.all(gain[roll] == 0.0)
        assert np.allclose(np.delete(gain, roll), 0.07)
        assert env.observation_space.shape == (29,) and env.reward_mix.name == "online_forward"
        assert (env.max_steps, env.period_scale) == (7, 1.5)
    finally:
        env.close()
    iml = RunSettings(**{**settings.to_dict(), "method": "IML", "action_origin": "reset_pose", "observation": "paper"})
    env = make_env(iml)
    try:  # a = a_pose + a_fb: at a_fb = 0 the command is the reset pose, not the range middle
        assert env.observation_space.shape == (34,)
        assert np.allclose(env.actions.origin, env.step(np.zeros(12))[4]["a"])
    finally:
        env.close()


def test_an_evaluator_may_not_change_a_runs_settings() -> None:
    _, settings = _fig16_forward()
    for key, value in (("method", "IML"), ("k_b", 0.5), ("observation", "paper"), ("k_b_joints", {})):
        with pytest.raises(TypeError, match=f"'{key}' is a run's setting, not an evaluator's; allowed overrides: "
                                            + ", ".join(EVALUATOR_KEYWORDS)):
            make_env(settings, **{key: value})
    with pytest.raises(TypeError, match="'reward' is a run's setting"):
        gait_env("a1_trot", reward="walk")


def test_an_online_runs_robot_has_its_episode_and_no_step_limit() -> None:
    _, settings = _fig16_forward()
    robot = make_online_env(settings)
    try:
        assert robot.env.max_steps is None and robot.env.observation == "onboard"
        assert robot.schedule.learn_steps == settings.online["learn_steps"] == 330
        robot.reset(seed=0)
        assert robot.step(np.zeros(12))[3] is False  # one step of 330 learning steps
    finally:
        robot.close()
    episodic = RunSettings(**{**settings.to_dict(), "online": {}})
    with pytest.raises(ReproError, match="not an online run"):
        make_online_env(episodic)


def test_repro_evaluate_replays_a_fig16_policy_in_its_runs_env() -> None:
    """Through the console script: the policy observes 29 values (onboard), as the env of its run gives."""
    folder, _ = _fig16_forward()
    done = subprocess.run([sys.executable, "-m", "repro.cli", "evaluate", "a1_trot", "--policy",
                           str(folder / "policy.zip"), "--max-steps", "60"], capture_output=True, text=True,
                          timeout=180)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith(f"a1_trot: policy {folder / 'policy.zip'}, deterministic actions")
    row = lines[2].split()
    assert row[0] == "0" and (row[1], row[2]) in {("60", "no")} | {(str(n), "yes") for n in range(1, 60)}
    assert "leg_sweep" in lines[1]  # the run's reward mix (online_forward), not the gait's walk


def test_validating_a_spec_with_joint_ratios_loads_no_simulator() -> None:
    """The harness validates k_b_joints against the robot's joints from the data alone."""
    code = ("import sys\nfrom repro.harness.spec import expand, load_spec\n"
            "expand(load_spec('fig16'))\n"
            "print(sorted(m for m in sys.modules if m == 'pybullet' or m == 'repro.sim.env'))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"

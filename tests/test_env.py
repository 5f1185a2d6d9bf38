"""The gymnasium env: API, equations seen from outside through `info`, falls, standing, determinism."""

import gymnasium as gym
import numpy as np
import pybullet as p
import pytest
from gymnasium.utils.env_checker import check_env
from helpers import zero_action_episode

import repro  # noqa: F401  (registers the ids)
from repro.sim.env import InstructionEnv
from repro.sim.feedforward import action_to_angle, angle_to_action

METHODS = ["IML", "IML-RO", "INL", "INL-RO"]


@pytest.mark.parametrize("env_id", ["repro/A1-v0", "repro/Biped-v0"])
@pytest.mark.parametrize("method", METHODS)
def test_check_env_and_observation_size(env_id, method):
    env = gym.make(env_id, method=method)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    assert obs.shape == ((46,) if method.endswith("-RO") else (34,))  # Eq. (4) 34, Eq. (5) + 12
    env.close()


def test_info_reproduces_eqs_7_8_and_the_mimic_reward():
    env = InstructionEnv("a1_stepping", method="INL", k_b=0.5)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    a_fb = np.zeros(12)
    robot = env.robot
    for _ in range(20):
        a_nn = rng.uniform(-1, 1, 12)
        _, reward, _, _, info = env.step(a_nn)
        a_fb = 0.9 * a_fb + 0.1 * a_nn
        assert info["a_fb"] == pytest.approx(a_fb)
        assert info["a"] == pytest.approx(np.clip(info["a_ff"] + 0.5 * a_fb, -1, 1))
        assert info["theta_cmd"] == pytest.approx(action_to_angle(info["a"], robot.lower_rad, robot.upper_rad))
        r_m = 1.2 - 0.02 * np.abs(np.degrees(info["theta"] - info["theta_ref"])).sum()
        assert info["r_mimic"] == pytest.approx(r_m)
        parts = info["r_mimic"] + info["r_alive"] + info["r_balance"] + info["r_velocity_step"]
        assert reward == pytest.approx(parts)
    env.close()


def test_imitation_feedforward_enters_only_the_observation():
    env = InstructionEnv("a1_stepping", method="IML-RO")
    obs, info = env.reset(seed=0)
    for _ in range(15):
        commanded_ref = info["theta_ref"]  # the step acts on the reference of the current time
        obs, _, _, _, info = env.step(np.zeros(12))
        assert info["a"] == pytest.approx(np.zeros(12))  # a = a_fb: no a_ff in the action
        assert obs[-12:] == pytest.approx(info["theta_ref"].astype(np.float32))  # Eq. (5), next time
        a_ff = angle_to_action(commanded_ref, env.robot.lower_rad, env.robot.upper_rad)
        assert np.abs(info["a_ff"] - a_ff).max() < 1e-12
    env.close()


@pytest.mark.parametrize("period_scale,amplitude_scale", [(1.0, 1.0), (1.3, 0.6)])
def test_theta_ref_is_the_gaits_reference_at_every_step_even_past_truncation(period_scale, amplitude_scale):
    """The env tabulates theta_ref per step; it must equal Gait.reference at t = step * 10 ms,
    with the Fig. 12 scales, including steps beyond the episode's limit (computed on demand)."""
    env = InstructionEnv("a1_stepping", method="INL-RO", period_scale=period_scale,
                         amplitude_scale=amplitude_scale, max_steps=40)
    _, info = env.reset(seed=0)
    for step in range(1, 61):
        commanded = info["theta_ref"]
        _, _, _, truncated, info = env.step(np.zeros(12))
        want = env.gait.reference(step * 0.01, period_scale, amplitude_scale)
        assert np.abs(info["theta_ref"] - want).max() < 1e-12, step
        assert np.abs(info["a_ff"] - angle_to_action(commanded, env.robot.lower_rad, env.robot.upper_rad)).max() < 1e-12
        assert truncated is (step >= 40)
    _, info = env.reset()
    info["theta_ref"][:] = 9.0  # what a consumer does with info must not reach the next episode
    assert np.abs(env.reset()[1]["theta_ref"] - env.gait.reference(0.0, period_scale, amplitude_scale)).max() < 1e-12
    env.close()


@pytest.mark.parametrize("gait", ["a1_stand", "biped_stand", "narrow_biped_stand"])
def test_robot_stands_for_two_seconds_on_a_constant_feedforward(gait):
    env = InstructionEnv(gait, method="INL", k_b=0.5)
    env.reset(seed=0)
    start_z = env.sim.state().base_pos[2]
    for _ in range(200):  # 2 s at 100 Hz, zero feedback
        _, _, terminated, truncated, info = env.step(np.zeros(12))
        assert not terminated and not truncated
    assert np.abs(info["rpy_deg"][:2]).max() < 1.0
    assert abs(info["base_pos"][2] - start_z) < 0.01
    assert info["feet_contact"].all()
    assert np.abs(info["theta"]).max() < np.radians(1.0)
    env.close()


@pytest.mark.parametrize("tilt_deg,falls", [(9.0, False), (11.0, True)])
def test_tilt_past_ten_degrees_terminates(tilt_deg, falls):
    env = InstructionEnv("a1_stand", method="INL", k_b=0.0)
    env.reset(seed=0)
    sim = env.sim
    pos = sim.state().base_pos
    quat = p.getQuaternionFromEuler([np.radians(tilt_deg), 0.0, 0.0])
    p.resetBasePositionAndOrientation(sim.robot_id, pos + [0, 0, 0.05], quat, physicsClientId=sim.client)
    _, _, terminated, truncated, info = env.step(np.zeros(12))
    assert terminated is falls and not truncated
    assert info["r_alive"] == (0.0 if falls else 1.0)
    env.close()


def test_episode_truncates_at_1000_steps():
    env = InstructionEnv("biped_stand", method="INL", k_b=0.0)
    env.reset(seed=0)
    for step in range(1, 1001):
        _, _, terminated, truncated, _ = env.step(np.zeros(12))
        assert not terminated
        assert truncated is (step == 1000)
    env.close()


@pytest.mark.parametrize("gait,method", [("a1_stepping", "INL"), ("biped_stepping", "IML-RO")])
def test_same_seed_same_trajectory_bit_for_bit(gait, method):
    actions = np.random.default_rng(1).uniform(-1, 1, (150, 12))

    def rollout(env: InstructionEnv) -> np.ndarray:
        obs = [env.reset(seed=7)[0]]
        for a in actions:
            o, _, terminated, truncated, _ = env.step(a)
            obs.append(o)
            if terminated or truncated:
                obs.append(env.reset(seed=7)[0])
        return np.array(obs)

    first = InstructionEnv(gait, method=method)
    a = rollout(first)
    b = rollout(first)  # same env again: reset restores the start state exactly
    second = InstructionEnv(gait, method=method)
    c = rollout(second)
    assert np.array_equal(a, b) and np.array_equal(a, c)
    first.close()
    second.close()


def test_feedforward_alone_steps_in_place_on_the_ground():
    """Stepping with zero feedback: feet alternate (A1 diagonal pairs) without falling for 3 s."""
    env = InstructionEnv("a1_stepping", method="INL", k_b=0.5)
    env.reset(seed=0)
    contacts = []
    for _ in range(300):
        _, _, terminated, _, info = env.step(np.zeros(12))
        assert not terminated
        contacts.append(info["feet_contact"])
    contacts = np.array(contacts[60:])  # FR, FL, RR, RL
    lifted = ~contacts
    assert lifted[:, 0].mean() > 0.2 and lifted[:, 1].mean() > 0.2
    assert not np.any(lifted[:, 0] & lifted[:, 1])  # FR and FL never both in the air
    assert np.corrcoef(lifted[:, 0], lifted[:, 3])[0, 1] > 0.4  # FR with RL (0.51 measured)
    env.close()


@pytest.mark.parametrize(("gait", "falls_by_step"), [("biped_stepping", None), ("narrow_biped_stepping", 200)])
def test_the_stepping_feedforward_alone_falls_on_narrow_soles_only(gait: str, falls_by_step: int | None) -> None:
    """Paper V.A: the stepping feedforward "will fall when put on the ground". On the biped's 0.11 m
    soles it does not (the whole episode); on the 0.06 m soles of narrow_biped it tips over sideways
    on one foot (step 131 measured), a roll fall, while the same robot stands on a constant pose."""
    env = InstructionEnv(gait, method="INL", k_b=0.5)
    step, terminated, info = zero_action_episode(env)
    env.close()
    if falls_by_step is None:
        assert not terminated and step == 1000 and np.abs(info["rpy_deg"][:2]).max() < 10.0
    else:
        assert terminated and 50 < step <= falls_by_step, f"fell at step {step}"
        roll, pitch = np.abs(info["rpy_deg"][:2])
        assert roll > 10.0 and pitch < 5.0, f"roll {roll:.1f}, pitch {pitch:.1f} deg"


@pytest.mark.parametrize(("keywords", "message"), [
    ({"k_b": [0.5] * 3}, "k_b has 3 values; allowed: one number, or one per joint of robot 'biped' (12: L_hip_yaw"),
    ({"k_b": {"hip_roll": 0.5}}, "k_b = {'hip_roll': 0.5}; allowed: a finite number"),
    ({"reward": {"walk": 1.0}}, "reward = {'walk': 1.0}; allowed: a name (a string) or None"),
    ({"gait": 5}, "gait = 5; allowed: a name (a string)"),
    ({"k_b": "0.5"}, "k_b = '0.5'; allowed: a finite number"),
    ({"k_b": True}, "k_b = True; allowed: a finite number"),
    ({"k_b": None}, "k_b = None; allowed: a finite number"),
    ({"k_b": [0.5, float("nan")]}, "k_b = nan; allowed: a finite number"),
    ({"k_b": 2.5}, "k_b = 2.5; allowed: a finite number in [0.0, 2.0] (paper Eq. 7)"),
    ({"k_b_joints": {"hip_roll": "x"}}, "k_b_joints['hip_roll'] = 'x'; allowed: a finite number in [0.0, 2.0]"),
    ({"k_b_joints": {"hip_roll": 2.5}}, "k_b_joints['hip_roll'] = 2.5; allowed: a finite number in [0.0, 2.0]"),
    ({"k_b_joints": [0.5]}, "k_b_joints = [0.5]; allowed: None or a dict"),
    ({"max_steps": 10**12}, "max_steps = 1000000000000; allowed: None or a whole number in [1, 1000000]"),
    ({"max_steps": 0}, "max_steps = 0; allowed"),
    ({"period_scale": float("inf")}, "period_scale = inf; allowed: a finite number in (0, 1000]"),
    ({"fixed_base": "yes"}, "fixed_base = 'yes'; allowed: True or False"),
    ({"kb": 0.5}, "unknown keyword 'kb' (did you mean 'k_b'?)"),
    ({"robot": 5}, "robot = 5; allowed: a name (a string) or None"),
    ({"robot": "a2"}, "unknown robot 'a2'; robots: a1, biped"),
    ({"robot": "a1", "gait": "biped_walk"}, "gait 'biped_walk' is for robot 'biped', not 'a1'; leave robot out"),
])
def test_gymnasium_make_keywords_are_checked_with_the_projects_errors(keywords: dict, message: str) -> None:
    from repro.errors import ReproError

    with pytest.raises(ReproError) as raised:
        gym.make("repro/Biped-v0", **keywords)
    assert message in str(raised.value)


@pytest.mark.parametrize("k_b", [0.5, np.float32(0.5), 1, [0.5] * 12, np.full(12, 0.5), (0.5,)])
def test_every_way_of_giving_k_b_that_means_a_number_per_joint_works(k_b: object) -> None:
    env = gym.make("repro/Biped-v0", k_b=k_b)
    try:
        assert np.allclose(env.unwrapped.actions.gain / env.unwrapped.gait.feedback_weights, float(np.ravel(k_b)[0]))
    finally:
        env.close()

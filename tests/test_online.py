"""Online learning without resets (paper Sec. VI.B, Fig. 16): the rewards, the onboard observation,
per-joint feedback ratios, the never-reset world, falls, resuming, and the kind through the CLI."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from repro.errors import ReproError
from repro.harness.cache import run_dir
from repro.harness.spec import expand, load_spec
from repro.sim.env import InstructionEnv, swinging
from repro.sim.robots import joint_ratios
from repro.sim.online import OnlineEnv, Schedule
from repro.sim.rewards import RewardInputs, leg_sweep, load_mix, yaw_rate_left
from repro.sim.robots import CONTROL_DT_S, load_robot

SCHEDULE = Schedule(learn_steps=30, update_steps=10, recover_steps=10, start_steps=20)


def _inputs(**kwargs: object) -> RewardInputs:
    base = {"theta_deg": np.zeros(12), "theta_ref_deg": np.zeros(12), "rpy_deg": np.zeros(3), "v_heading": np.zeros(3),
            "sync_pairs": (), "fallen": False}
    return RewardInputs(**{**base, **kwargs})


def _env(**kwargs: object) -> InstructionEnv:
    settings = {"gait": "a1_trot", "k_b": 0.07, "k_b_joints": {"hip_roll": 0.0}, "reward": "online_forward",
                "observation": "onboard", "max_steps": None}
    return InstructionEnv(**{**settings, **kwargs})


# --- the rewards -----------------------------------------------------------------------------------

def test_leg_sweep_is_support_legs_minus_swing_legs() -> None:
    """r = w_sp1 + w_sp2 - w_sw1 - w_sw2: FR and RL swing, FL and RR support."""
    x = _inputs(leg_omega=np.array([0.5, 2.0, -1.0, 3.0]), leg_swing=np.array([True, False, False, True]))
    assert leg_sweep(x) == pytest.approx((2.0 - 1.0) - (0.5 + 3.0))
    assert load_mix("online_forward")(x) == (pytest.approx(-2.5), {"r_leg_sweep": pytest.approx(-2.5)})


def test_leg_angle_and_its_angular_velocity_per_step() -> None:
    """theta_leg = theta_hip_pitch + theta_knee / 2; w_leg = (theta_leg(k+1) - theta_leg(k)) / 0.01 s."""
    env = _env()
    theta = np.zeros(12)
    theta[[1, 2, 4, 5]] = [0.2, -0.1, 0.0, -0.4]  # FR: 0.2 - 0.05, FL: 0 - 0.2
    assert env.leg_angles(theta) == pytest.approx([0.15, -0.2, 0.0, 0.0])
    _, info = env.reset()
    before = env.leg_angles(info["theta"])
    _, _, _, _, info = env.step(np.zeros(12))
    omega = (env.leg_angles(info["theta"]) - before) / CONTROL_DT_S
    swing = swinging(env.gait, env.robot, np.array([0.0]))[0]
    assert list(swing) == [True, False, False, True]  # the trot's first half swings FR and RL
    assert info["r_leg_sweep"] == pytest.approx(omega[~swing].sum() - omega[swing].sum())
    env.close()


def test_a_positive_leg_angle_puts_the_foot_behind_the_hip() -> None:
    """The sign behind the reward, on the hung robot: theta_leg > 0 moves the FR toe backward (-x)."""
    env = InstructionEnv("a1_trot", fixed_base=True, max_steps=None)
    sim = env.sim

    def toe_x(hip_pitch: float, knee: float) -> float:
        theta = np.zeros(12)
        theta[1], theta[2] = hip_pitch, knee
        for joint_id, angle in zip(sim.joint_ids, theta + sim.robot.urdf_offset_rad):
            p.resetJointState(sim.robot_id, joint_id, float(angle), 0.0, physicsClientId=sim.client)
        return p.getLinkState(sim.robot_id, sim.foot_ids[0], computeForwardKinematics=1, physicsClientId=sim.client)[0][0]

    zero = toe_x(0.0, 0.0)
    assert toe_x(0.3, 0.0) < zero - 0.05 and toe_x(0.0, -0.3) > zero + 0.03  # theta_leg 0.3, -0.15
    assert toe_x(0.3, -0.6) == pytest.approx(zero, abs=0.005)  # theta_leg 0: the toe rises straight up
    env.close()


@pytest.mark.parametrize(("sign", "forward"), [(1.0, True), (-1.0, False)])
def test_sweeping_support_legs_back_walks_forward_and_earns_the_walking_reward(sign: float, forward: bool) -> None:
    """Hip pitch feedback +1 on the support legs and -1 on the swing legs walks the robot forward with
    a positive leg_sweep return; the opposite pattern walks it backward with a negative one."""
    env = _env()
    _, info = env.reset()
    x0, total = info["base_pos"][0], 0.0
    for _ in range(150):
        action = np.zeros(12)
        swing = swinging(env.gait, env.robot, np.array([env.steps * CONTROL_DT_S]))[0]
        for (_, hip, _), swings in zip(env.legs, swing):
            action[hip] = sign * (-1.0 if swings else 1.0)
        _, reward, _, _, info = env.step(action)
        total += reward
    moved = info["base_pos"][0] - x0
    assert (moved > 0.03 and total > 300.0) if forward else (moved < -0.1 and total < -300.0)
    env.close()


def test_a_robot_turning_left_earns_the_turning_reward() -> None:
    """The IMU's yaw rate, left (counter-clockwise from above) positive: spun left, the robot's yaw
    grows and each step pays about the yaw rate in rad/s."""
    env = _env(reward="online_turn", k_b=0.0, k_b_joints={"hip_roll": 0.15})
    _, info = env.reset()
    sim = env.sim
    p.resetBaseVelocity(sim.robot_id, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], physicsClientId=sim.client)
    _, reward, _, _, info = env.step(np.zeros(12))
    assert info["rpy_deg"][2] > 0.2 and 0.3 < reward < 1.2 and reward == pytest.approx(info["omega_world"][2])
    assert yaw_rate_left(_inputs(yaw_rate=-0.4)) == -0.4
    env.close()


# --- the observation and the feedback ratios -------------------------------------------------------

def test_the_onboard_observation_has_roll_pitch_and_no_linear_velocity() -> None:
    """Sec. VI: 2 + 3 + 12 + 12 = 29 values (41 with theta_ref); roll and pitch read the same at any heading."""
    paper, onboard = _env(observation="paper"), _env()
    assert onboard.observation_space.shape == (29,) and _env(method="INL-RO").observation_space.shape == (41,)
    for env in (paper, onboard):
        env.reset()
    rows = []
    for yaw in (0.0, 2.0):
        for env in (paper, onboard):
            p.resetBasePositionAndOrientation(env.sim.robot_id, [0.0, 0.0, 0.5], p.getQuaternionFromEuler((0.1, -0.05, yaw)),
                                              physicsClientId=env.sim.client)
            p.resetBaseVelocity(env.sim.robot_id, [0.3, 0.0, 0.0], [0.0, 0.0, 0.2], physicsClientId=env.sim.client)
        (obs_paper, _), (obs_onboard, _) = paper.observe(), onboard.observe()
        assert obs_onboard[:2] == pytest.approx([0.1, -0.05], abs=1e-6)
        assert obs_onboard[2:5] == pytest.approx(obs_paper[4:7]) and obs_onboard[5:] == pytest.approx(obs_paper[10:])
        assert np.abs(obs_paper[7:10]).max() > 0.2  # the linear velocity the onboard observation leaves out
        rows.append(obs_onboard)
    assert rows[0] == pytest.approx(rows[1], abs=1e-6)
    for env in (paper, onboard):
        env.close()


def test_joint_ratios_by_kind_and_name_over_k_b() -> None:
    robot = load_robot("a1")
    ratios = joint_ratios(robot, 0.07, {"hip_roll": 0.0, "FR_hip_roll": 0.2})
    assert list(ratios[[0, 1, 2, 3, 6, 9]]) == pytest.approx([0.2, 0.07, 0.07, 0.0, 0.0, 0.0])
    assert list(joint_ratios(robot, 0.5, None)) == [0.5] * 12
    with pytest.raises(ReproError, match=r"no joint or joint kind 'hip_rol' \(did you mean 'hip_roll'\?\); allowed: "
                                         r"hip_roll, hip_pitch, knee, FR_hip_roll"):
        joint_ratios(robot, 0.5, {"hip_rol": 0.1})


def test_joints_with_ratio_0_follow_the_feedforward_exactly() -> None:
    """Turning's ratios (hip roll 0.15, the others 0): only the hip roll commands differ from a_ff."""
    env = _env(reward="online_turn", k_b=0.0, k_b_joints={"hip_roll": 0.15})
    env.reset()
    rng = np.random.default_rng(0)
    roll = [0, 3, 6, 9]
    others = [j for j in range(12) if j not in roll]
    for _ in range(20):
        _, _, _, _, info = env.step(rng.uniform(-1.0, 1.0, 12))
        assert np.array_equal(info["a"][others], info["a_ff"][others])
        assert info["a"][roll] == pytest.approx(info["a_ff"][roll] + 0.15 * info["a_fb"][roll])
        assert np.abs(info["a"][roll] - info["a_ff"][roll]).min() > 0.0
    env.close()


# --- the world that is never reset -----------------------------------------------------------------

def test_episodes_continue_the_world_the_feedforward_alone_would_have_walked() -> None:
    """With zero feedback the online robot is the plain env stepped on without a reset: after two
    episodes and their feedforward stretches it is where, bit for bit, an uninterrupted walk puts it."""
    online = OnlineEnv(_env(), SCHEDULE)
    plain = _env()
    online.reset(seed=0)
    for _ in range(2):
        for _ in range(SCHEDULE.learn_steps - 1):
            assert online.step(np.zeros(12))[3] is False
        _, _, terminated, truncated, _ = online.step(np.zeros(12))
        assert (terminated, truncated) == (False, True)
        _, info = online.reset()
    _, expected = plain.reset(seed=0)
    for _ in range(SCHEDULE.start_steps + 2 * (SCHEDULE.learn_steps + SCHEDULE.feedforward_steps)):
        _, _, _, _, expected = plain.step(np.zeros(12))
    assert np.array_equal(info["base_pos"], expected["base_pos"]) and np.array_equal(info["theta"], expected["theta"])
    assert abs(info["base_pos"][0]) + abs(info["base_pos"][1]) > 0.01  # it has moved: no reset to the origin
    assert online.sim_steps == online.env.steps == 20 + 2 * (30 + 20) and len(online.finished) == 2
    assert [e.steps for e in online.finished] == [30, 30] and online.falls == 0
    online.close()
    plain.close()


def test_a_fall_is_counted_and_the_robot_set_upright_where_it_was() -> None:
    online = OnlineEnv(_env(), SCHEDULE)
    online.reset()
    sim = online.env.sim
    p.resetBasePositionAndOrientation(sim.robot_id, [0.4, -0.2, 0.3], p.getQuaternionFromEuler((0.6, 0.0, 1.0)),
                                      physicsClientId=sim.client)
    _, _, terminated, truncated, info = online.step(np.zeros(12))
    assert (terminated, truncated) == (False, False) and online.falls == 1 and online.episode.falls_learning == 1
    assert np.abs(info["rpy_deg"][:2]).max() < 1e-6 and info["rpy_deg"][2] == pytest.approx(np.degrees(1.0), abs=0.5)
    assert info["base_pos"][:2] == pytest.approx([0.4, -0.2], abs=0.01)
    assert info["theta"] == pytest.approx(online.env.reset_pose, abs=1e-9)
    for _ in range(50):  # it stands and goes on stepping
        _, _, terminated, _, info = online.step(np.zeros(12))
        assert not terminated
    assert online.falls == 1 and np.abs(info["rpy_deg"][:2]).max() < 10.0
    online.close()


def test_a_fall_on_an_episodes_last_step_keeps_the_steps_info_and_trains_on(tmp_path: Path) -> None:
    """The step that falls also ends the episode: its info still has what training reads there."""
    online = OnlineEnv(_env(), SCHEDULE)
    online.reset()
    for _ in range(SCHEDULE.learn_steps - 1):
        online.step(np.zeros(12))
    sim = online.env.sim
    p.resetBasePositionAndOrientation(sim.robot_id, [0.0, 0.0, 0.3], p.getQuaternionFromEuler((0.6, 0.0, 0.0)),
                                      physicsClientId=sim.client)
    _, _, terminated, truncated, info = online.step(np.zeros(12))
    assert (terminated, truncated) == (False, True) and online.falls == 1
    assert info["failure"] is None and "a_fb" in info and np.abs(info["rpy_deg"][:2]).max() < 1e-6
    online.close()


def test_a_restored_world_is_the_saved_robot() -> None:
    """What a resumed run starts from: the saved pose, velocities, gait phase and falls."""
    first = OnlineEnv(_env(), SCHEDULE)
    first.reset()
    for _ in range(SCHEDULE.learn_steps):
        first.step(np.full(12, 0.5))
    obs, _ = first.reset()
    world = json.loads(json.dumps(dataclasses.asdict(first.world())))  # through JSON, as a checkpoint holds it
    second = OnlineEnv(_env(), SCHEDULE)
    restored = second.restore(type(first.world())(**world))
    assert restored == pytest.approx(obs, abs=1e-9)
    assert (second.env.steps, second.sim_steps, second.falls) == (first.env.steps, first.sim_steps, first.falls)
    first.close()
    second.close()


# --- the kind, trained ------------------------------------------------------------------------------

@pytest.mark.slow
def test_an_online_run_resumes_from_its_checkpoint_with_the_robot_where_it_was(tmp_path: Path) -> None:
    from repro.files import read_curve
    from repro.rl.online import train_online

    config = expand(load_spec("fig16"), smoke=True)[0]
    one = dataclasses.replace(config, steps=config.online["learn_steps"])
    assert train_online(one, tmp_path) == "fresh start"
    assert train_online(config, tmp_path).startswith("resumed from checkpoint at 330 steps, the robot as it was there")
    rows = read_curve(tmp_path / "curve.csv")
    assert [r["episode"] for r in rows] == [1, 2] and [r["timesteps"] for r in rows] == [330, 660]
    assert rows[1]["sim_minutes"] == pytest.approx(rows[0]["sim_minutes"] + 550 * CONTROL_DT_S / 60, abs=1e-6)
    assert sorted(p.name for p in (tmp_path / "ckpt").iterdir()) == ["model_660.zip", "state.json", "world_660.json"]


def test_the_smoke_runs_through_the_cli(repro, tmp_path: Path) -> None:
    results = tmp_path / "results"
    run = repro("run", "fig16", "--smoke", "--jobs", "2", results=results)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "2 runs: 2 trained" in run.stdout
    listing = repro("list", "fig16", "--smoke", results=results)
    assert "2 runs: 2 done" in listing.stdout and "INL_a1_trot_turn_s0_smoke" in listing.stdout
    plot = repro("plot", "fig16", "--smoke", results=results)
    assert plot.returncode == 0 and (tmp_path / "figures" / "fig16_smoke.png").stat().st_size > 10_000
    report = repro("report", "fig16", "--smoke", results=results)
    assert report.returncode == 0 and "| turn | 1 | 0 |" in report.stdout and "| forward | 1 | 0 |" in report.stdout
    configs = expand(load_spec("fig16"), smoke=True)
    curve = (results / "fig16" / run_dir(configs[0]).name / "curve.csv").read_text().splitlines()
    assert len(curve) == 3 and curve[0].endswith("episode,sim_minutes,yaw_rate_mean,forward_m,falls,falls_learning,"
                                                 "falls_feedforward")
    policy = results / "fig16" / run_dir(configs[0]).name / "policy.zip"
    film = repro("render", "a1_trot", "--policy", str(policy), "--seconds", "3.3", "--out", str(tmp_path / "turn.png"))
    assert film.returncode == 0 and (tmp_path / "turn.png").stat().st_size > 10_000
    assert "kind 'online'" in repro("replay", "fig16", "--smoke", results=results).stderr

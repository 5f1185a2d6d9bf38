"""Eqs. (6)-(8) and the four methods, step by step against hand-computed numbers."""

import numpy as np
import pytest
from helpers import zero_action_episode

from repro.errors import ReproError
from repro.sim.action import ActionPath, feedback_gain, get_method

LOW, HIGH = np.radians([-90.0, -30.0]), np.radians([210.0, 30.0])


def path(method: str, k_b) -> ActionPath:
    m = get_method(method)
    return ActionPath(m, feedback_gain(m, k_b, 2), LOW, HIGH)


def test_eq6_filter_and_eq7_sum_for_instruction_learning():
    inl = path("INL", 0.5)
    a_ff = np.array([0.2, -0.1])
    a, _ = inl.step(np.array([1.0, -1.0]), a_ff)
    assert inl.a_fb == pytest.approx([0.1, -0.1])  # 0.9 * 0 + 0.1 * a_nn
    assert a == pytest.approx([0.25, -0.15])  # a_ff + 0.5 a_fb
    a, _ = inl.step(np.array([1.0, -1.0]), a_ff)
    assert inl.a_fb == pytest.approx([0.19, -0.19])  # 0.9 * 0.1 + 0.1
    assert a == pytest.approx([0.295, -0.195])


def test_imitation_learning_ignores_the_feedforward():
    iml = path("IML-RO", 0.5)
    a, theta_cmd = iml.step(np.array([1.0, 1.0]), np.array([0.9, 0.9]))
    assert a == pytest.approx([0.1, 0.1])  # a = a_fb, gain 1, no a_ff
    # Eq. (8): theta = low + (0.1 + 1)/2 (high - low) -> -90 + 0.55 * 300 = 75 deg
    assert np.degrees(theta_cmd[0]) == pytest.approx(75.0)


def test_eq8_saturates_the_sum_and_actor_output_is_clipped():
    inl = path("INL", 2.0)
    inl.a_fb = np.array([0.9, 0.9])
    a, theta_cmd = inl.step(np.array([5.0, 5.0]), np.array([0.5, -0.5]))
    assert inl.a_fb == pytest.approx([0.91, 0.91])  # a_nn clipped to 1 before the filter
    assert a == pytest.approx([1.0, 1.0])  # 0.5 + 1.82 and -0.5 + 1.82 saturate / stay inside
    assert np.degrees(theta_cmd) == pytest.approx([210.0, 30.0])


def test_per_joint_k_b_and_reset():
    inl = path("INL", [0.0, 1.0])
    a, _ = inl.step(np.array([1.0, 1.0]), np.zeros(2))
    assert a == pytest.approx([0.0, 0.1])
    inl.reset()
    assert inl.a_fb == pytest.approx([0.0, 0.0])


@pytest.mark.parametrize("bad", [-0.1, 2.5, [0.5, 3.0], float("nan")])
def test_k_b_outside_0_2_is_refused(bad):
    with pytest.raises(ReproError, match=r"k_b"):
        feedback_gain(get_method("INL"), bad, 2)


def test_unknown_method_suggests_the_closest():
    with pytest.raises(ReproError, match="did you mean 'INL-RO'"):
        get_method("INL_RO")


def test_an_iml_action_origin_at_the_reset_pose_adds_the_poses_action() -> None:
    """a = sat(a_pose + a_fb): the untrained (zero) actor holds the pose; Eq. (8) maps it back."""
    m = get_method("IML")
    origin = np.array([-0.4, 0.5])  # Eq. (3): the actions of 0 deg in -90..210 and 15 deg in -30..30
    iml = ActionPath(m, feedback_gain(m, 1.0, 2), LOW, HIGH, origin)
    a, theta = iml.step(np.zeros(2), np.array([0.9, 0.9]))  # the feedforward plays no part
    assert np.allclose(a, origin) and np.allclose(np.degrees(theta), [0.0, 15.0])
    a, _ = iml.step(np.array([1.0, 1.0]), np.zeros(2))
    assert np.allclose(a, [-0.4 + 0.1, 0.5 + 0.1])  # a_fb = 0.9 * 0 + 0.1 * 1
    a, _ = iml.step(np.full(2, 1.0), np.zeros(2))
    assert a[1] == pytest.approx(0.5 + 0.19)  # a_fb = 0.9 * 0.1 + 0.1 * 1


def test_the_reset_pose_origin_keeps_an_untrained_iml_robot_standing() -> None:
    """Physics: zero actions from the reset stand 1000 steps with the origin at the pose; the
    literal range-middle origin crouches the biped over in a dozen steps."""
    from repro.sim.env import InstructionEnv

    lengths = {}
    for origin in ("range_middle", "reset_pose"):
        env = InstructionEnv("biped_stepping", method="IML", action_origin=origin)
        lengths[origin] = zero_action_episode(env)[:2]
        env.close()
    assert lengths == {"range_middle": (12, True), "reset_pose": (1000, False)}
    with pytest.raises(ReproError, match="action_origin 'reset_pose' is for IML and IML-RO"):
        InstructionEnv("biped_stepping", method="INL", action_origin="reset_pose")

"""Eqs. (1)-(3) and (8) against hand-computed numbers; gaits evaluate as declared."""

import numpy as np
import pytest

from repro.sim.feedforward import (
    action_to_angle,
    angle_to_action,
    load_gait,
    ramp,
    sine_bump,
)
from repro.sim.robots import load_robot


def test_sine_bump_is_eq1_inside_its_window_and_zero_outside():
    # Eq. (1) with theta0 = 0, delta = 1, T = 0.4: t = 0.1 -> (1 - cos(pi/2))/2 = 0.5; t = 0.2 -> 1.
    assert sine_bump(0.1, 0.4) == pytest.approx(0.5)
    assert sine_bump(0.2, 0.4) == pytest.approx(1.0)
    assert sine_bump(0.05, 0.4) == pytest.approx((1 - np.cos(np.pi / 4)) / 2)
    assert sine_bump(-0.01, 0.4) == 0.0 and sine_bump(0.4, 0.4) == 0.0


def test_ramp_is_eq2_then_holds():
    assert ramp(0.1, 0.4) == pytest.approx(0.25)  # t / T
    assert ramp(0.5, 0.4) == 1.0 and ramp(-0.1, 0.4) == 0.0


def test_eq3_maps_range_ends_and_a1_zero_pose():
    a1 = load_robot("a1")
    assert angle_to_action(a1.lower_rad, a1.lower_rad, a1.upper_rad) == pytest.approx(-np.ones(12))
    assert angle_to_action(a1.upper_rad, a1.lower_rad, a1.upper_rad) == pytest.approx(np.ones(12))
    # hip pitch range -90..210 deg: 0 deg -> 2 * 90/300 - 1 = -0.4; knee -94.5..7.5: 2 * 94.5/102 - 1
    a_zero = angle_to_action(np.zeros(12), a1.lower_rad, a1.upper_rad)
    assert a_zero[1] == pytest.approx(-0.4)
    assert a_zero[2] == pytest.approx(2 * 94.5 / 102 - 1)
    assert a_zero[0] == pytest.approx(0.0)


def test_eq8_saturates_and_inverts_eq3():
    a1 = load_robot("a1")
    theta = np.radians([10.0, 45.0, -30.0] * 4)
    a = angle_to_action(theta, a1.lower_rad, a1.upper_rad)
    assert action_to_angle(a, a1.lower_rad, a1.upper_rad) == pytest.approx(theta)
    beyond = action_to_angle(np.full(12, 3.0), a1.lower_rad, a1.upper_rad)
    assert beyond == pytest.approx(a1.upper_rad)
    # a = 0 commands the middle of the range: hip pitch (-90 + 210)/2 = 60 deg
    assert np.degrees(action_to_angle(np.zeros(12), a1.lower_rad, a1.upper_rad))[1] == pytest.approx(60.0)


def test_a1_stepping_swings_diagonal_pairs_in_alternate_half_cycles():
    gait = load_gait("a1_stepping")  # 0.6 s cycle, peak 10 deg hip pitch, -20 deg knee
    quarter = np.degrees(gait.reference(0.15))
    assert quarter[[1, 2, 10, 11]] == pytest.approx([10, -20, 10, -20])  # FR and RL at their peak
    assert quarter[[4, 5, 7, 8]] == pytest.approx([0, 0, 0, 0])  # FL and RR in stance
    three_quarters = np.degrees(gait.reference(0.45))
    assert three_quarters[[4, 5, 7, 8]] == pytest.approx([10, -20, 10, -20])
    assert np.degrees(gait.reference(0.6 + 0.15)) == pytest.approx(quarter)  # periodic


def test_adaptation_knobs_rescale_period_and_amplitude():
    gait = load_gait("a1_stepping")
    # twice the period: the first peak moves from 0.15 s to 0.3 s; half the amplitude: 5 deg
    assert np.degrees(gait.reference(0.3, period_scale=2.0))[1] == pytest.approx(10.0)
    assert np.degrees(gait.reference(0.15, amplitude_scale=0.5))[1] == pytest.approx(5.0)


def test_biped_stepping_keeps_the_sole_parallel_to_the_ground():
    gait = load_gait("biped_stepping")
    biped = load_robot("biped")
    theta = gait.reference(np.linspace(0, 1.6, 161))
    for side in ("L", "R"):
        hip, knee, ankle = (biped.joint_index(f"{side}_{j}") for j in ("hip_pitch", "knee", "ankle_pitch"))
        assert np.abs(theta[:, hip] + theta[:, knee] + theta[:, ankle]).max() < 1e-12
        assert np.degrees(theta[:, hip]).max() == pytest.approx(20.0, abs=0.1)

"""Behaviour measures on scripted motions: standing, stepping in place, walking, falling, hopping."""

import numpy as np
import pytest

from repro.analysis.measures import Trajectory, alternation, distance_m, measure_all, touchdowns

DT = 0.01
STEPS = 1000


def scripted(steps: int = STEPS, speed: float = 0.0, heading_deg: float = 0.0, step_period_s: float | None = None,
             lift_m: float = 0.05, fell: bool = False, flight: bool = False) -> Trajectory:
    """A biped: feet at z 0.02 on the ground; with a step period, each foot swings (z up by lift_m, off the
    ground) for 40% of the period, the two half a period apart (or together, with flight)."""
    t = np.arange(steps) * DT
    heading = np.radians(heading_deg)
    xy = np.outer(speed * t, [np.cos(heading), np.sin(heading)])
    feet_z = np.full((steps, 2), 0.02)
    contact = np.ones((steps, 2), dtype=bool)
    if step_period_s:
        for foot, offset in enumerate((0.0, 0.0 if flight else 0.5)):
            phase = (t / step_period_s + offset) % 1.0
            swing = phase < 0.4
            contact[:, foot] = ~swing
            feet_z[:, foot] += np.where(swing, lift_m * np.sin(np.pi * phase / 0.4), 0.0)
    return Trajectory(DT, xy, np.full(steps, heading), feet_z, contact, fell)


def test_standing_still_has_no_lift_no_flight_no_steps_and_goes_nowhere() -> None:
    m = measure_all(scripted())
    assert m == {"length": 1000.0, "distance_m": 0.0, "foot_lift_cm": 0.0, "flight_pct": 0.0,
                 "min_foot_air_pct": 0.0, "touchdown_hz": 0.0, "alternation": pytest.approx(np.nan, nan_ok=True)}


def test_stepping_in_place_alternates_at_the_step_frequency() -> None:
    m = measure_all(scripted(step_period_s=0.5))
    # 10 s at 2 Hz: each foot lands 20 times, less the first swing of the foot that starts in the air
    assert m["touchdown_hz"] == pytest.approx(2.0, abs=0.1)
    assert m["alternation"] == 1.0  # left, right, left, ...
    assert m["flight_pct"] == 0.0  # one foot is always down (each is up 40% of the period, half a period apart)
    # the 95th percentile of a sine bump swinging 40% of the time is near its top: 0.05 m -> ~4.9 cm
    assert 4.5 < m["foot_lift_cm"] <= 5.0
    assert m["distance_m"] == 0.0 and m["length"] == 1000.0
    assert m["min_foot_air_pct"] == pytest.approx(40.0, abs=0.5)  # each foot swings 40% of the period


def test_walking_is_measured_along_its_own_heading_not_the_initial_x() -> None:
    walk = scripted(speed=0.3, heading_deg=40.0, step_period_s=0.5)
    assert distance_m(walk) == pytest.approx(0.3 * 9.99, rel=1e-9)  # 2.997 m along 40 degrees
    assert walk.base_xy[-1, 0] == pytest.approx(2.997 * np.cos(np.radians(40)))  # x alone says 2.30 m
    sideways = Trajectory(DT, walk.base_xy, np.full(STEPS, np.radians(130.0)), walk.feet_z, walk.contact, False)
    assert abs(distance_m(sideways)) < 1e-9  # drifting at right angles to where the body faces is no walk


def test_falling_ends_the_episode_early() -> None:
    fall = scripted(steps=120, step_period_s=0.5, fell=True)
    m = measure_all(fall)
    assert m["length"] == 120.0 and fall.fell
    assert m["touchdown_hz"] == pytest.approx(2 / 1.2, abs=0.01)  # 2 touchdowns of the slower foot in 1.2 s


def test_a_hop_with_both_feet_has_flight_and_tapping_one_foot_is_no_alternation() -> None:
    hop = scripted(step_period_s=0.5, flight=True)
    assert measure_all(hop)["flight_pct"] == pytest.approx(40.0, abs=0.5)
    tap = scripted(step_period_s=0.5)
    tap.contact[:, 1] = True  # the right foot stands
    assert alternation(tap) == 0.0 and measure_all(tap)["touchdown_hz"] == 0.0


def test_contact_chatter_is_no_touchdown() -> None:
    chatter = scripted()
    chatter.contact[100:102, 0] = False  # 2 steps off the ground: below MIN_AIR_STEPS
    assert touchdowns(chatter) == []

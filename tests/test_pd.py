"""PD tracking on the hung (fixed-base) robot: the paper's gains, our physics step and PD scheme.

Each joint follows a 1 Hz (1 - cos) sinusoid of the stepping amplitude, commanded at 100 Hz. With
kp and kd as in the paper, even a massless joint lags by kd/kp (44 ms A1, 50 ms biped); the test
computes that ideal-PD error floor with the same command timing and bounds our excess over it,
and bounds chatter (joint-velocity noise about its 5-sample moving average).
"""

import numpy as np
import pytest

from repro.sim.physics import Simulation
from repro.sim.robots import CONTROL_DT_S, load_robot, robot_names

# (1 - cos) peak amplitude per joint, degrees: the stepping gaits' hip pitch / knee swings, 10 deg elsewhere
AMPLITUDE_DEG = {
    "a1": {"hip_roll": 10.0, "hip_pitch": 10.0, "knee": -20.0},
    "biped": {"hip_yaw": 10.0, "hip_roll": 10.0, "hip_pitch": 20.0, "knee": -40.0, "ankle_roll": 10.0, "ankle_pitch": 20.0},
}
AMPLITUDE_DEG["narrow_biped"] = AMPLITUDE_DEG["biped"]  # the same legs; only the soles are narrower
AMPLITUDE_DEG["round_biped"] = AMPLITUDE_DEG["biped"]  # the same legs; only the soles are rounded
AMPLITUDE_DEG["light_biped"] = AMPLITUDE_DEG["biped"]  # the same legs, 0.15x mass and inertia
AMPLITUDE_DEG["torsion_biped"] = AMPLITUDE_DEG["biped"]  # the same legs; only the sole friction differs
AMPLITUDE_DEG["narrow_torsion_biped"] = AMPLITUDE_DEG["biped"]  # the same legs; narrower soles that grip in torsion
SECONDS = 2.0
MAX_EXCESS_DEG = 0.3  # RMS error above the ideal-PD floor (measured: A1 0.05, biped 0.05 deg)
MAX_NOISE_RAD_S = 0.05


def amplitudes(robot_name: str) -> np.ndarray:
    robot = load_robot(robot_name)
    table = AMPLITUDE_DEG[robot_name]
    return np.radians([next(v for k, v in table.items() if name.endswith(k)) for name in robot.joint_names])


def command(t: float, amplitude: np.ndarray) -> np.ndarray:
    return amplitude * (1.0 - np.cos(2.0 * np.pi * t)) / 2.0


def ideal_pd_error(robot_name: str, amplitude: np.ndarray) -> np.ndarray:
    """RMS error of a massless joint under the same PD and command timing: kp (cmd - q) = kd qdot."""
    robot = load_robot(robot_name)
    rate = robot.kp_nm_per_rad / robot.kd_nms_per_rad
    q, errors = np.zeros_like(amplitude), []
    for k in range(int(SECONDS / CONTROL_DT_S)):
        cmd = command(k * CONTROL_DT_S, amplitude)
        for _ in range(robot.substeps):
            q = q + robot.physics_dt_s * rate * (cmd - q)
        errors.append(q - command((k + 1) * CONTROL_DT_S, amplitude))
    return np.sqrt(np.mean(np.square(errors[25:]), axis=0))


def track(robot_name: str, amplitude: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    sim = Simulation(load_robot(robot_name), fixed_base=True)
    errors, speeds = [], []
    for k in range(int(SECONDS / CONTROL_DT_S)):
        sim.step(command(k * CONTROL_DT_S, amplitude))
        state = sim.state()
        errors.append(state.theta - command((k + 1) * CONTROL_DT_S, amplitude))
        speeds.append(state.theta_dot)
    sim.close()
    speeds = np.array(speeds)
    smooth = np.apply_along_axis(lambda s: np.convolve(s, np.ones(5) / 5, mode="same"), 0, speeds)
    noise = np.sqrt(np.mean(np.square((speeds - smooth)[25:-3]), axis=0))
    return np.sqrt(np.mean(np.square(errors[25:]), axis=0)), noise


@pytest.mark.parametrize("robot_name", robot_names())
def test_every_joint_tracks_a_1hz_sinusoid_without_chatter(robot_name):
    amplitude = amplitudes(robot_name)
    rms, noise = track(robot_name, amplitude)
    floor = ideal_pd_error(robot_name, amplitude)
    excess_deg = np.degrees(rms - floor)
    names = load_robot(robot_name).joint_names
    report = {n: (round(float(np.degrees(r)), 2), round(float(np.degrees(f)), 2)) for n, r, f in zip(names, rms, floor)}
    assert excess_deg.max() < MAX_EXCESS_DEG, f"RMS error (ours, ideal) in deg: {report}"
    assert noise.max() < MAX_NOISE_RAD_S, f"velocity noise rad/s: {dict(zip(names, noise.round(4)))}"


def test_floor_is_the_kd_over_kp_lag():
    """Sanity of the reference model: a first-order lag tau = kd/kp on a 1 Hz swing of amplitude A/2."""
    amplitude = np.radians([20.0])
    floor = ideal_pd_error("biped", amplitude)[0]
    tau = 100.0 / 2000.0
    # steady state of a (1 - cos) command: error amplitude (A/2) * |1 - 1/(1 + j w tau)|, delayed by one step
    w = 2 * np.pi
    lag = (amplitude[0] / 2) * abs(1 - np.exp(-1j * w * CONTROL_DT_S) / (1 + 1j * w * tau)) / np.sqrt(2)
    assert floor == pytest.approx(lag, rel=0.1)

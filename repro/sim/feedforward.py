"""Feedforward instructions: the paper's Eqs. (1)-(3) and gaits declared as data.

A gait (repro/data/gaits/<name>.toml) is a period, a posture theta0 per joint and a list of segments.
Each segment is one primitive over a window of the cycle, driving a weighted set of joints:
  sine (Eq. 1):  delta * (1 - cos(2*pi*tau/D)) / 2   for tau in [0, D), 0 outside (a bump)
  ramp (Eq. 2):  delta * tau / D                      for tau in [0, D), delta after the window
where tau = time since the segment's start and D its duration. Repeating segments restart every
period (their ramps must net zero per joint, so the reference is periodic); `repeat = false`
segments run once from the episode start (a point-to-point move into a held pose, e.g. the hop's
raised leg). theta_ref = theta0 + sum over segments of weight_j * (primitive). Angles in the paper's
joint frame, degrees in files, radians in code.
"""

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from repro import paths
from repro.errors import ReproError
from repro.sim.robots import Robot, load_robot
from repro.tomlfile import check_keys, closest, expect_number, expect_string, read_toml

SHAPES = ("sine", "ramp")
_GAIT_KEYS = {"name", "robot", "period_s", "reward", "segments"}
_GAIT_OPTIONAL = {"description", "theta0_deg", "feedback_weights", "design", "hung_lift_cm"}
_SEGMENT_KEYS = {"shape", "start", "duration", "delta_deg", "joints"}
_SEGMENT_OPTIONAL = {"repeat"}


def sine_bump(tau: np.ndarray | float, duration: float) -> np.ndarray:
    """Eq. (1) without theta0 and delta: (1 - cos(2 pi tau / T)) / 2 inside [0, T), 0 outside."""
    tau = np.asarray(tau, dtype=float)
    inside = (tau >= 0.0) & (tau < duration)
    return np.where(inside, (1.0 - np.cos(2.0 * np.pi * tau / duration)) / 2.0, 0.0)


def ramp(tau: np.ndarray | float, duration: float) -> np.ndarray:
    """Eq. (2) without theta0 and delta: tau / T inside [0, T), 1 after it, 0 before it."""
    tau = np.asarray(tau, dtype=float)
    return np.clip(tau / duration, 0.0, 1.0)


def angle_to_action(theta: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Eq. (3): map a joint angle to [-1, 1] over the joint's range."""
    return 2.0 * (theta - lower) / (upper - lower) - 1.0


def action_to_angle(action: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Eq. (8): saturate an action to [-1, 1] and map it back to the commanded angle."""
    return lower + (np.clip(action, -1.0, 1.0) + 1.0) / 2.0 * (upper - lower)


@dataclass(frozen=True)
class Segment:
    """One primitive over a window of the cycle; times are fractions of the period."""

    shape: str
    start: float
    duration: float
    delta_rad: float
    weights: np.ndarray  # per joint, in robot joint order
    repeat: bool


@dataclass(frozen=True)
class Gait:
    """A feedforward instruction for one robot."""

    name: str
    robot: str
    description: str
    design: str
    period_s: float
    reward: str
    theta0_rad: np.ndarray
    segments: tuple[Segment, ...]
    feedback_weights: np.ndarray  # multiplies the experiment's k_b per joint (default 1)
    hung_lift_cm: dict[str, float]  # the design's promise: peak lift per foot, hung robot, k_b = 0

    @property
    def one_off_end_s(self) -> float:
        """When the one-off segments (a ramp into a pose, the hop's raised leg) are over; 0 without any."""
        return max(((s.start + s.duration) * self.period_s for s in self.segments if not s.repeat), default=0.0)

    def reference(self, t: float | np.ndarray, period_scale: float = 1.0, amplitude_scale: float = 1.0) -> np.ndarray:
        """theta_ref (rad) at time(s) t seconds; shape (n_joints,) or (len(t), n_joints).

        `period_scale` and `amplitude_scale` are the Fig. 12 adaptation knobs: the same gait with a
        longer/shorter cycle or larger/smaller swings, applied at run time without retraining.
        """
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        period = self.period_s * period_scale
        theta = np.tile(self.theta0_rad, (t_arr.size, 1))
        phase_time = np.mod(t_arr, period)
        for seg in self.segments:
            tau = (phase_time if seg.repeat else t_arr) - seg.start * period
            duration = seg.duration * period
            profile = sine_bump(tau, duration) if seg.shape == "sine" else ramp(tau, duration)
            theta += np.outer(profile, seg.weights) * (seg.delta_rad * amplitude_scale)
        return theta[0] if np.ndim(t) == 0 else theta


def gait_names() -> list[str]:
    """Every gait declared in repro/data/gaits/."""
    return sorted(p.stem for p in paths.GAITS_DIR.glob("*.toml"))


def _joint_vector(where: str, key: str, table: Any, robot: Robot, default: float, scale: float) -> np.ndarray:
    """A per-joint table {joint: value} as a vector in robot joint order."""
    if not isinstance(table, dict):
        raise ReproError(f"{where}: key '{key}' must be a table of joint = value, got {table!r}")
    vector = np.full(robot.n_joints, default, dtype=float)
    for joint, value in table.items():
        if joint not in robot.joint_names:
            raise ReproError(
                f"{where}: key '{key}': robot '{robot.name}' has no joint '{joint}'"
                f"{closest(joint, robot.joint_names)}; joints: {', '.join(robot.joint_names)}"
            )
        vector[robot.joint_names.index(joint)] = expect_number(where, f"{key}.{joint}", value) * scale
    return vector


def _parse_segment(where: str, raw: Any, robot: Robot) -> Segment:
    if not isinstance(raw, dict):
        raise ReproError(f"{where}: each segment must be a table, got {raw!r}")
    check_keys(where, raw, _SEGMENT_KEYS, _SEGMENT_OPTIONAL)
    if not isinstance(raw["shape"], str) or raw["shape"] not in SHAPES:
        raise ReproError(f"{where}: key 'shape' = {raw['shape']!r}{closest(str(raw['shape']), SHAPES)}; allowed: sine, ramp")
    repeat = raw.get("repeat", True)
    if not isinstance(repeat, bool):
        raise ReproError(f"{where}: key 'repeat' must be true or false, got {repeat!r}")
    start = expect_number(where, "start", raw["start"], low=0.0, high=1.0 if repeat else None)
    duration = expect_number(where, "duration", raw["duration"], low=0.0)
    if duration <= 0.0 or (repeat and start + duration > 1.0 + 1e-9):
        raise ReproError(
            f"{where}: key 'duration' = {duration}: must be > 0 and, for a repeating segment, "
            f"start + duration <= 1 (one period); here start = {start}"
        )
    weights = _joint_vector(where, "joints", raw["joints"], robot, 0.0, 1.0)
    delta = np.radians(expect_number(where, "delta_deg", raw["delta_deg"]))
    return Segment(raw["shape"], start, duration, float(delta), weights, repeat)


@lru_cache(maxsize=None)
def load_gait(name: str) -> Gait:
    """Load and validate a gait; the reference must stay inside every joint range."""
    if name not in gait_names():
        raise ReproError(f"unknown gait '{name}'{closest(name, gait_names())}; gaits: {', '.join(gait_names())}")
    path = paths.GAITS_DIR / f"{name}.toml"
    raw = read_toml(path)
    where = str(path)
    check_keys(where, raw, _GAIT_KEYS, _GAIT_OPTIONAL)
    for key in ("name", "robot", "reward", *(k for k in ("description", "design") if k in raw)):
        expect_string(where, key, raw[key])
    if raw["name"] != name:
        raise ReproError(f"{where}: key 'name' = {raw['name']!r} must equal the file name '{name}'")
    robot = load_robot(raw["robot"])
    period = expect_number(where, "period_s", raw["period_s"])
    if period <= 0.0:
        raise ReproError(f"{where}: key 'period_s' = {period} must be > 0 (seconds per gait cycle)")
    from repro.sim.rewards import (
        mix_names,  # local: rewards imports nothing from here, keep it so
    )

    if raw["reward"] not in mix_names():
        raise ReproError(
            f"{where}: key 'reward' = {raw['reward']!r}{closest(str(raw['reward']), mix_names())}; "
            f"allowed: {', '.join(mix_names())}"
        )
    segments_raw = raw["segments"]
    if not isinstance(segments_raw, list):
        raise ReproError(f"{where}: key 'segments' must be a list of segment tables")
    segments = tuple(_parse_segment(f"{where}: segments[{i}]", s, robot) for i, s in enumerate(segments_raw))
    for j, joint in enumerate(robot.joint_names):
        net = sum(s.delta_rad * s.weights[j] for s in segments if s.shape == "ramp" and s.repeat)
        if abs(net) > 1e-9:
            raise ReproError(
                f"{where}: repeating ramp segments of joint '{joint}' add up to {np.degrees(net):.3g} deg per cycle; "
                "they must net 0 so the reference is periodic (use repeat = false for a one-off move)"
            )
    feedback = raw.get("feedback_weights", {})
    gait = Gait(
        name=name,
        robot=robot.name,
        description=raw.get("description", ""),
        design=raw.get("design", ""),
        period_s=period,
        reward=raw["reward"],
        theta0_rad=_joint_vector(where, "theta0_deg", raw.get("theta0_deg", {}), robot, 0.0, np.pi / 180.0),
        segments=segments,
        feedback_weights=_joint_vector(where, "feedback_weights", feedback, robot, 1.0, 1.0),
        hung_lift_cm=_hung_lift(where, raw.get("hung_lift_cm", {}), robot, bool(segments)),
    )
    if np.any((gait.feedback_weights < 0.0) | (gait.feedback_weights > 1.0)):
        raise ReproError(f"{where}: key 'feedback_weights': each weight must be in [0, 1] (it scales k_b per joint)")
    _check_inside_range(where, gait, robot)
    return gait


def _hung_lift(where: str, table: Any, robot: Robot, moves: bool) -> dict[str, float]:
    """Every foot's promised lift (cm) for a gait that moves; none for one that does not."""
    if not isinstance(table, dict):
        raise ReproError(f"{where}: key 'hung_lift_cm' must be a table of foot = centimetres, got {table!r}")
    if not moves:
        if table:
            raise ReproError(f"{where}: key 'hung_lift_cm': a gait without segments cannot lift a foot")
        return {}
    if sorted(table) != sorted(robot.feet):
        raise ReproError(
            f"{where}: key 'hung_lift_cm' = {table!r} must give each foot of robot '{robot.name}' "
            f"exactly once: {', '.join(robot.feet)}"
        )
    return {foot: expect_number(where, f"hung_lift_cm.{foot}", cm, low=0.0) for foot, cm in table.items()}


def _check_inside_range(where: str, gait: Gait, robot: Robot) -> None:
    """Sample three cycles (one-off segments included) and reject angles outside the joint ranges."""
    t = np.arange(0.0, gait.one_off_end_s + 3.0 * gait.period_s, 0.005)
    theta = gait.reference(t)
    for j, joint in enumerate(robot.joint_names):
        lo, hi = theta[:, j].min(), theta[:, j].max()
        if lo < robot.lower_rad[j] - 1e-9 or hi > robot.upper_rad[j] + 1e-9:
            raise ReproError(
                f"{where}: joint '{joint}' reference spans [{np.degrees(lo):.1f}, {np.degrees(hi):.1f}] deg, "
                f"outside its range [{np.degrees(robot.lower_rad[j]):.1f}, {np.degrees(robot.upper_rad[j]):.1f}] deg"
            )

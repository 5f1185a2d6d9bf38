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
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    Field,
    ValidationInfo,
    field_validator,
    model_validator,
)

from repro import paths
from repro.errors import ReproError
from repro.schema import DataFile, NonNegative, Number, Table, Text, load_table, one_of
from repro.sim.robots import Robot, load_robot, robot_names
from repro.tomlfile import closest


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


def _robots_joint(name: str, info: ValidationInfo) -> str:
    """A joint of the gait's robot (in the context once the gait's `robot` key is valid)."""
    robot = info.context.get("robot")
    return one_of(name, robot.joint_names, f"joints of robot '{robot.name}'") if robot else name


def _reward_mix(name: str) -> str:
    from repro.sim.rewards import (
        mix_names,  # local: rewards imports nothing from here, keep it so
    )

    return one_of(name, mix_names())


JointName = Annotated[str, AfterValidator(_robots_joint)]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]


class SegmentTable(Table):
    """One [[segments]] table: times are fractions of the period."""

    shape: Literal["sine", "ramp"]
    start: NonNegative
    duration: Positive
    delta_deg: Number
    joints: dict[JointName, Number] = Field(description="joint = weight of delta")
    repeat: bool = True

    @model_validator(mode="after")
    def _within_one_period(self) -> "SegmentTable":
        if self.repeat and self.start + self.duration > 1.0 + 1e-9:
            raise ValueError(f"start + duration = {self.start} + {self.duration}: must be <= 1 (one period) for a "
                             "repeating segment; repeat = false runs it once")
        return self


class GaitFile(DataFile):
    """repro/data/gaits/<name>.toml as written; `robot` comes first, the joints and feet below are its."""

    robot: str
    description: Text = ""
    design: Text = ""
    period_s: Positive = Field(description="seconds per gait cycle")
    reward: Annotated[str, AfterValidator(_reward_mix)]
    theta0_deg: dict[JointName, Number] = Field({}, description="joint = posture angle in degrees")
    segments: list[SegmentTable]
    feedback_weights: dict[JointName, Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]] = Field(
        {}, description="joint = weight in [0, 1] that scales k_b")
    hung_lift_cm: dict[Text, NonNegative] = Field(
        {}, validate_default=True, description="foot = peak lift in cm, hung robot, feedforward alone")

    @field_validator("robot")
    @classmethod
    def _known_robot(cls, name: str, info: ValidationInfo) -> str:
        info.context["robot"] = load_robot(one_of(name, robot_names(), "robots"))
        return name

    @field_validator("hung_lift_cm")
    @classmethod
    def _each_foot_once(cls, lift: dict[str, float], info: ValidationInfo) -> dict[str, float]:
        """The design's promise, every foot of a gait that moves; none of one that does not."""
        robot, segments = info.context.get("robot"), info.data.get("segments")
        if robot and segments is not None and sorted(lift) != sorted(robot.feet if segments else []):
            raise ValueError(f"each foot of robot '{robot.name}' exactly once: {', '.join(robot.feet)}" if segments
                             else "no foot: a gait without segments lifts none")
        return lift


def _joint_vector(table: dict[str, float], robot: Robot, default: float, scale: float) -> np.ndarray:
    """A per-joint table {joint: value} as a vector in robot joint order."""
    vector = np.full(robot.n_joints, default, dtype=float)
    for joint, value in table.items():
        vector[robot.joint_index(joint)] = value * scale
    return vector


@lru_cache(maxsize=None)
def load_gait(name: str) -> Gait:
    """Load and validate a gait; the reference must stay inside every joint range."""
    if name not in gait_names():
        raise ReproError(f"unknown gait '{name}'{closest(name, gait_names())}; gaits: {', '.join(gait_names())}")
    path = paths.GAITS_DIR / f"{name}.toml"
    table = load_table(GaitFile, path)
    robot = load_robot(table.robot)
    gait = Gait(
        **table.model_dump(include={"name", "robot", "description", "design", "period_s", "reward", "hung_lift_cm"}),
        theta0_rad=_joint_vector(table.theta0_deg, robot, 0.0, np.pi / 180.0),
        segments=tuple(Segment(s.shape, s.start, s.duration, float(np.radians(s.delta_deg)),
                               _joint_vector(s.joints, robot, 0.0, 1.0), s.repeat) for s in table.segments),
        feedback_weights=_joint_vector(table.feedback_weights, robot, 1.0, 1.0),
    )
    _check_reference(path, gait, robot)
    return gait


def _check_reference(path: Path, gait: Gait, robot: Robot) -> None:
    """Periodic (repeating ramps net 0 per joint) and inside every joint range over three cycles,
    one-off segments included."""
    for j, joint in enumerate(robot.joint_names):
        net = sum(s.delta_rad * s.weights[j] for s in gait.segments if s.shape == "ramp" and s.repeat)
        if abs(net) > 1e-9:
            raise ReproError(
                f"{path}: repeating ramp segments of joint '{joint}' add up to {np.degrees(net):.3g} deg per cycle; "
                "they must net 0 so the reference is periodic (use repeat = false for a one-off move)"
            )
    theta = gait.reference(np.arange(0.0, gait.one_off_end_s + 3.0 * gait.period_s, 0.005))
    for j, joint in enumerate(robot.joint_names):
        lo, hi = theta[:, j].min(), theta[:, j].max()
        if lo < robot.lower_rad[j] - 1e-9 or hi > robot.upper_rad[j] + 1e-9:
            raise ReproError(
                f"{path}: joint '{joint}' reference spans [{np.degrees(lo):.1f}, {np.degrees(hi):.1f}] deg, "
                f"outside its range [{np.degrees(robot.lower_rad[j]):.1f}, {np.degrees(robot.upper_rad[j]):.1f}] deg"
            )

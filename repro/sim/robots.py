"""Robots as data: a URDF (in repro/data/urdf/, or pybullet_data's) plus a table in repro/data/robots/<name>.toml.

All angles a user sees are in the paper's joint frame (zero = the standing pose of the paper's
Fig. 4); the table's `urdf_offset_deg` converts: urdf angle = paper angle + offset. Joint ranges
are written once, here, and every equation (Eqs. 3 and 8, the mimic reward) reads them from here.
"""

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import AfterValidator, Field, ValidationInfo, model_validator

from repro import paths
from repro.errors import ReproError
from repro.schema import (
    DataFile,
    Names,
    NonNegative,
    Number,
    Table,
    Text,
    load_table,
    one_of,
)
from repro.tomlfile import closest

CONTROL_DT_S = 0.01  # the paper's action period: 100 Hz control


@dataclass(frozen=True)
class Robot:
    """A legged robot's table entry; arrays are in observation/action joint order."""

    name: str
    description: str
    urdf_path: Path
    kp_nm_per_rad: float
    kd_nms_per_rad: float
    torque_limit_nm: float
    stand_base_height_m: float
    hung_base_height_m: float
    physics_dt_s: float
    foot_lateral_friction: float
    cone_friction: bool
    feet: tuple[str, ...]
    joint_names: tuple[str, ...]
    urdf_joints: tuple[str, ...]
    lower_rad: np.ndarray
    upper_rad: np.ndarray
    urdf_offset_rad: np.ndarray
    sync_pairs: tuple[tuple[int, int], ...]

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def substeps(self) -> int:
        """Physics steps per 10 ms control step."""
        return int(round(CONTROL_DT_S / self.physics_dt_s))

    @property
    def joint_kinds(self) -> tuple[str, ...]:
        """Each kind of joint once, in joint order (A1: hip_roll, hip_pitch, knee)."""
        return tuple(dict.fromkeys(joint_kind(name) for name in self.joint_names))

    @property
    def joint_keys(self) -> tuple[str, ...]:
        """What a table of per-joint feedback ratios (k_b_joints) may name: each joint kind, which sets
        that joint of every leg, then each joint name, which sets one joint and wins over its kind."""
        return (*self.joint_kinds, *self.joint_names)

    def joint_index(self, joint: str) -> int:
        try:
            return self.joint_names.index(joint)
        except ValueError:
            raise ReproError(
                f"robot '{self.name}' has no joint '{joint}'{closest(joint, self.joint_names)}; "
                f"joints: {', '.join(self.joint_names)}"
            ) from None


def joint_kind(name: str) -> str:
    """FR_hip_roll -> hip_roll: what a joint is, without which leg it belongs to."""
    return name.split("_", 1)[-1]


def joint_ratios(robot: Robot, k_b: float | list[float], k_b_joints: dict[str, float] | None) -> np.ndarray:
    """The feedback ratio of each joint: `k_b` (one number or one per joint) broadcast, then each joint
    kind of `k_b_joints`, then each joint name of it; a key that is neither is a ReproError."""
    ratios = np.broadcast_to(np.asarray(k_b, dtype=float), (robot.n_joints,)).copy()
    table = k_b_joints or {}
    for key in table:
        if key not in robot.joint_keys:
            raise ReproError(f"k_b_joints: robot '{robot.name}' has no joint or joint kind '{key}'"
                             f"{closest(key, robot.joint_keys)}; allowed: {', '.join(robot.joint_keys)}")
    for j, name in enumerate(robot.joint_names):
        ratios[j] = table.get(name, table.get(joint_kind(name), ratios[j]))
    return ratios


def robot_names() -> list[str]:
    """Every robot with a table in repro/data/robots/."""
    return sorted(p.stem for p in paths.ROBOTS_DIR.glob("*.toml"))


def _urdf_path(spec: str) -> Path:
    if spec.startswith("pybullet_data:"):
        import pybullet_data

        return Path(pybullet_data.getDataPath()) / spec.removeprefix("pybullet_data:")
    return paths.URDF_DIR / spec


def _urdf_exists(spec: str) -> str:
    if not _urdf_path(spec).is_file():
        raise ValueError(f"a file in {paths.URDF_DIR} or 'pybullet_data:' + a file of pybullet_data; "
                         f"no such file {_urdf_path(spec)}")
    return spec


def _divides_control_step(dt: float) -> float:
    if abs(CONTROL_DT_S / dt - round(CONTROL_DT_S / dt)) > 1e-6:
        raise ValueError("a step that divides the 0.01 s control step")
    return dt


def _this_robots_joint(name: str, info: ValidationInfo) -> str:
    return one_of(name, [j.name for j in info.data["joints"]], "joints of this robot") if "joints" in info.data else name


JointOfThisRobot = Annotated[str, AfterValidator(_this_robots_joint)]


class JointTable(Table):
    """One joint: its range in the paper's frame and the URDF joint it drives."""

    name: Text
    urdf_joint: Text
    lower_deg: Number
    upper_deg: Number
    urdf_offset_deg: Number

    @model_validator(mode="after")
    def _zero_inside(self) -> "JointTable":
        if not self.lower_deg < 0.0 < self.upper_deg:
            raise ValueError(f"range [{self.lower_deg}, {self.upper_deg}] must contain the zero (standing) pose strictly inside")
        return self


class RobotFile(DataFile):
    """repro/data/robots/<name>.toml as written; `joints` comes before `sync_pairs`, which names them."""

    description: Text = ""
    urdf: Annotated[Text, AfterValidator(_urdf_exists)]  # "pybullet_data:" = inside pybullet_data, else repro/data/urdf/
    kp_nm_per_rad: NonNegative
    kd_nms_per_rad: NonNegative
    torque_limit_nm: NonNegative
    stand_base_height_m: NonNegative
    hung_base_height_m: NonNegative
    physics_dt_s: Annotated[float, Field(ge=1e-5, le=CONTROL_DT_S, allow_inf_nan=False), AfterValidator(_divides_control_step)]
    foot_lateral_friction: NonNegative = 1.0
    cone_friction: bool = Field(False, description="Bullet's friction cone instead of its default pyramid; "
                                "only with it does Bullet apply a URDF's spinning (torsional) friction")
    feet: Names = Field(description="the URDF links that touch the ground, each once")
    joints: Annotated[list[JointTable], Field(min_length=1, description="one table per joint, in action order")]
    sync_pairs: list[Annotated[list[JointOfThisRobot], Field(min_length=2, max_length=2)]] = Field(
        [], description="[joint, joint] pairs that the sync reward term keeps equal")

    @model_validator(mode="after")
    def _joint_names_unique(self) -> "RobotFile":
        names = [j.name for j in self.joints]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f"key 'joints' names joint(s) {', '.join(twice)} twice; joint names must be unique")
        return self


@lru_cache(maxsize=None)
def load_robot(name: str) -> Robot:
    """Load and validate a robot table; errors name the file and key."""
    if name not in robot_names():
        raise ReproError(f"unknown robot '{name}'{closest(name, robot_names())}; robots: {', '.join(robot_names())}")
    table = load_table(RobotFile, paths.ROBOTS_DIR / f"{name}.toml")
    names = [j.name for j in table.joints]
    return Robot(
        **table.model_dump(exclude={"urdf", "feet", "joints", "sync_pairs"}),
        urdf_path=_urdf_path(table.urdf),
        feet=tuple(table.feet),
        joint_names=tuple(names),
        urdf_joints=tuple(j.urdf_joint for j in table.joints),
        lower_rad=np.radians([j.lower_deg for j in table.joints]),
        upper_rad=np.radians([j.upper_deg for j in table.joints]),
        urdf_offset_rad=np.radians([j.urdf_offset_deg for j in table.joints]),
        sync_pairs=tuple((names.index(a), names.index(b)) for a, b in table.sync_pairs),
    )

"""Robots as data: a URDF (in repro/data/urdf/, or pybullet_data's) plus a table in repro/data/robots/<name>.toml.

All angles a user sees are in the paper's joint frame (zero = the standing pose of the paper's
Fig. 4); the table's `urdf_offset_deg` converts: urdf angle = paper angle + offset. Joint ranges
are written once, here, and every equation (Eqs. 3 and 8, the mimic reward) reads them from here.
"""

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from repro import paths
from repro.errors import ReproError
from repro.tomlfile import (
    check_keys,
    closest,
    expect_names,
    expect_number,
    expect_string,
    read_toml,
)

_ROBOT_KEYS = {
    "name", "description", "urdf", "kp_nm_per_rad", "kd_nms_per_rad", "torque_limit_nm",
    "stand_base_height_m", "hung_base_height_m", "feet", "sync_pairs", "physics_dt_s", "joints",
    "foot_lateral_friction",
}
_JOINT_KEYS = {"name", "urdf_joint", "lower_deg", "upper_deg", "urdf_offset_deg"}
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

    def joint_index(self, joint: str) -> int:
        try:
            return self.joint_names.index(joint)
        except ValueError:
            raise ReproError(
                f"robot '{self.name}' has no joint '{joint}'{closest(joint, self.joint_names)}; "
                f"joints: {', '.join(self.joint_names)}"
            ) from None


def robot_names() -> list[str]:
    """Every robot with a table in repro/data/robots/."""
    return sorted(p.stem for p in paths.ROBOTS_DIR.glob("*.toml"))


def _resolve_urdf(where: str, spec: str) -> Path:
    spec = expect_string(where, "urdf", spec)
    if spec.startswith("pybullet_data:"):
        import pybullet_data

        path = Path(pybullet_data.getDataPath()) / spec.removeprefix("pybullet_data:")
    else:
        path = paths.URDF_DIR / spec
    if not path.is_file():
        raise ReproError(f"{where}: key 'urdf' = {spec!r}: no such file {path}")
    return path


@lru_cache(maxsize=None)
def load_robot(name: str) -> Robot:
    """Load and validate a robot table; errors name the file and key."""
    if name not in robot_names():
        raise ReproError(f"unknown robot '{name}'{closest(name, robot_names())}; robots: {', '.join(robot_names())}")
    path = paths.ROBOTS_DIR / f"{name}.toml"
    raw = read_toml(path)
    where = str(path)
    optional = {"description", "sync_pairs", "foot_lateral_friction"}
    check_keys(where, raw, _ROBOT_KEYS - optional, optional)
    for key in ("name", "urdf", *(("description",) if "description" in raw else ())):
        expect_string(where, key, raw[key])
    if raw["name"] != name:
        raise ReproError(f"{where}: key 'name' = {raw['name']!r} must equal the file name '{name}'")
    joints = raw["joints"]
    if not isinstance(joints, list) or not joints:
        raise ReproError(f"{where}: key 'joints' must be a non-empty list of joint tables")
    lower, upper, offset, names, urdf_joints = [], [], [], [], []
    for i, joint in enumerate(joints):
        jwhere = f"{where}: joints[{i}]"
        check_keys(jwhere, joint, _JOINT_KEYS)
        expect_string(jwhere, "name", joint["name"])
        expect_string(jwhere, "urdf_joint", joint["urdf_joint"])
        lo = expect_number(jwhere, "lower_deg", joint["lower_deg"])
        hi = expect_number(jwhere, "upper_deg", joint["upper_deg"])
        if not lo < 0.0 < hi:
            raise ReproError(f"{jwhere}: range [{lo}, {hi}] must contain the zero (standing) pose strictly inside")
        names.append(joint["name"])
        urdf_joints.append(joint["urdf_joint"])
        lower.append(lo)
        upper.append(hi)
        offset.append(expect_number(jwhere, "urdf_offset_deg", joint["urdf_offset_deg"]))
    if len(set(names)) != len(names):
        raise ReproError(f"{where}: joint names must be unique")
    for key in ("kp_nm_per_rad", "kd_nms_per_rad", "torque_limit_nm", "stand_base_height_m", "hung_base_height_m"):
        expect_number(where, key, raw[key], low=0.0)
    dt = expect_number(where, "physics_dt_s", raw["physics_dt_s"], low=1e-5, high=CONTROL_DT_S)
    if abs(CONTROL_DT_S / dt - round(CONTROL_DT_S / dt)) > 1e-6:
        raise ReproError(f"{where}: key 'physics_dt_s' = {dt} must divide the 0.01 s control step")
    pairs = []
    sync_pairs = raw.get("sync_pairs", [])
    if not isinstance(sync_pairs, list):
        raise ReproError(f"{where}: key 'sync_pairs' must be a list of [joint, joint] pairs, got {sync_pairs!r}")
    for pair in sync_pairs:
        expect_names(where, "sync_pairs", pair, length=2)
        if any(j not in names for j in pair):
            raise ReproError(f"{where}: key 'sync_pairs' entry {pair!r} must name two joints of this robot")
        pairs.append((names.index(pair[0]), names.index(pair[1])))
    return Robot(
        name=raw["name"],
        description=raw.get("description", ""),
        urdf_path=_resolve_urdf(where, raw["urdf"]),
        kp_nm_per_rad=float(raw["kp_nm_per_rad"]),
        kd_nms_per_rad=float(raw["kd_nms_per_rad"]),
        torque_limit_nm=float(raw["torque_limit_nm"]),
        stand_base_height_m=float(raw["stand_base_height_m"]),
        hung_base_height_m=float(raw["hung_base_height_m"]),
        physics_dt_s=dt,
        foot_lateral_friction=expect_number(where, "foot_lateral_friction", raw.get("foot_lateral_friction", 1.0), low=0.0),
        feet=tuple(expect_names(where, "feet", raw["feet"])),
        joint_names=tuple(names),
        urdf_joints=tuple(urdf_joints),
        lower_rad=np.radians(lower),
        upper_rad=np.radians(upper),
        urdf_offset_rad=np.radians(offset),
        sync_pairs=tuple(pairs),
    )

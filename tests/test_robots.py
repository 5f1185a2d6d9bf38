"""Robot data that is copied, not derived: narrow_biped must stay the biped but for its soles.

narrow_biped (docs/robots.md, "The narrow-feet variant") is a copy of the biped's URDF, robot table
and three gait files. An edit to the biped's legs, gains or gaits made in one copy only would turn
the narrow-feet studies into a comparison of two different robots; these tests fail first.
"""

import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from repro import paths
from repro.paths import ROOT

URDF_DIR = ROOT / "urdf"
FEET = ("L_foot", "R_foot")
WIDE_SOLE_M, NARROW_SOLE_M = 0.11, 0.06  # the soles' width (y), docs/robots.md


def _toml(path: Path) -> dict:
    with path.open("rb") as handle:
        return tomllib.load(handle)


def _differences(wide: ET.Element, narrow: ET.Element, where: str = "") -> list[tuple[str, str, str, str]]:
    """(element path, attribute, wide value, narrow value) wherever the two trees differ; the trees
    must have the same elements in the same order."""
    here = f"{where}/{wide.tag}[{wide.get('name', '')}]"
    assert narrow.tag == wide.tag and len(narrow) == len(wide), f"structure differs at {here}"
    found = [(here, key, wide.get(key, ""), narrow.get(key, ""))
             for key in sorted(set(wide.attrib) | set(narrow.attrib)) if wide.get(key) != narrow.get(key)]
    for a, b in zip(wide, narrow):
        found += _differences(a, b, here)
    return found


def test_the_narrow_feet_urdf_differs_from_the_bipeds_only_in_the_soles() -> None:
    wide = ET.parse(URDF_DIR / "ranger_max.urdf").getroot()
    narrow = ET.parse(URDF_DIR / "ranger_max_narrow_feet.urdf").getroot()
    differences = _differences(wide, narrow)
    assert ("/robot[ranger_max]", "name", "ranger_max", "ranger_max_narrow_feet") in differences
    in_feet = [d for d in differences if any(f"/link[{foot}]/" in d[0] for foot in FEET)]
    assert len(in_feet) == len(differences) - 1, f"outside the feet: {set(differences) - set(in_feet)}"

    boxes = {(d[2], d[3]) for d in in_feet if d[1] == "size"}
    assert boxes == {("0.2400 0.1100 0.0400", "0.2400 0.0600 0.0400")}  # visual and collision, both feet
    assert sum(d[1] == "size" for d in in_feet) == 4
    inertia = {d[1]: (float(d[2]), float(d[3])) for d in in_feet if d[0].endswith("/inertia[]")}
    assert set(inertia) == {"ixx", "izz"}  # iyy has no width term: it is about the sole's width axis
    for foot in FEET:
        mass = float(wide.find(f"link[@name='{foot}']/inertial/mass").get("value"))
        # a box's ixx = m (w^2 + h^2) / 12 and izz = m (l^2 + w^2) / 12: narrowing w changes both alike
        # (1.2 kg: 1.2 / 12 * (0.11^2 - 0.06^2) = 0.00085 kg m^2)
        expected = mass / 12 * (WIDE_SOLE_M**2 - NARROW_SOLE_M**2)
        for axis in ("ixx", "izz"):
            assert inertia[axis][0] - inertia[axis][1] == pytest.approx(expected, abs=1e-6)


def test_the_narrow_biped_table_is_the_bipeds_but_for_name_and_urdf() -> None:
    robots = paths.DATA_DIR / "robots"
    wide, narrow = _toml(robots / "biped.toml"), _toml(robots / "narrow_biped.toml")
    assert set(wide) == set(narrow)
    differ = {key for key in wide if wide[key] != narrow[key]}
    assert differ == {"name", "description", "urdf"}
    assert narrow["urdf"] == "ranger_max_narrow_feet.urdf"


@pytest.mark.parametrize("gait", ["stand", "stepping", "walk"])
def test_each_narrow_biped_gait_is_the_bipeds_on_the_other_robot(gait: str) -> None:
    gaits = paths.DATA_DIR / "gaits"
    wide, narrow = _toml(gaits / f"biped_{gait}.toml"), _toml(gaits / f"narrow_biped_{gait}.toml")
    assert (narrow["name"], narrow["robot"]) == (f"narrow_biped_{gait}", "narrow_biped")
    assert {k: v for k, v in narrow.items() if k not in ("name", "robot")} == \
        {k: v for k, v in wide.items() if k not in ("name", "robot")}


# --- round_biped and light_biped (hypothesis H4, "our biped is a statue"; docs/fidelity.md) ---------
# Two more copies of the biped, each changed in one declared way: round_biped's soles are cylinders
# along the foot's forward axis (a sideways rocker), light_biped has every mass and inertia x 0.15
# (a Ranger-like 7.86 kg) and, because of it, a shorter physics step. Each test below fails on an
# edit made to the biped or to one copy only, or on a physics change that moves the measured numbers.

import dataclasses  # noqa: E402

import numpy as np  # noqa: E402
import pybullet as p  # noqa: E402

from repro.sim.env import InstructionEnv  # noqa: E402
from repro.sim.physics import Simulation  # noqa: E402
from repro.sim.robots import CONTROL_DT_S, Robot, load_robot  # noqa: E402

ROUND_RADIUS_M, SOLE_LENGTH_M, SOLE_HEIGHT_M = 0.055, 0.24, 0.04
LIGHT_SCALE, LIGHT_TARGET_KG = 0.15, 8.0  # Cornell's Ranger: about 5-8.4 kg
LIGHT_DT_S = 0.0002  # light_biped.toml's physics step (the biped's 0.001 chatters on it)


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split()]


def _shape_inertia_box(mass: float, size: list[float]) -> np.ndarray:
    l, w, h = size
    return mass / 12 * np.array([w**2 + h**2, l**2 + h**2, l**2 + w**2])


def _inertia(link: ET.Element) -> np.ndarray:
    element = link.find("inertial/inertia")
    assert all(float(element.get(k)) == 0.0 for k in ("ixy", "ixz", "iyz"))
    return np.array([float(element.get(k)) for k in ("ixx", "iyy", "izz")])


def _same_but_feet(biped: ET.Element, other: ET.Element) -> list[ET.Element]:
    """Every element of the robot but the foot links is the biped's; returns the two foot links."""
    assert [(e.tag, e.get("name")) for e in biped] == [(e.tag, e.get("name")) for e in other]
    feet = []
    for a, b in zip(biped, other):
        if a.tag == "link" and a.get("name") in FEET:
            feet.append((a, b))
        else:
            assert _differences(a, b) == [], f"{a.tag} {a.get('name')} differs"
    assert len(feet) == 2
    return feet


def test_the_round_feet_urdf_differs_from_the_bipeds_only_in_the_soles() -> None:
    """Cylinder soles along x: the box's length, width (2 r = 0.11 m) and lowest point, the same
    1.2 kg, its shape inertia recomputed for the cylinder about its centre, the armature kept."""
    biped = ET.parse(URDF_DIR / "ranger_max.urdf").getroot()
    round_ = ET.parse(URDF_DIR / "round_biped.urdf").getroot()
    assert (biped.get("name"), round_.get("name")) == ("ranger_max", "ranger_max_round_feet")
    for box_foot, foot in _same_but_feet(biped, round_):
        mass = float(foot.find("inertial/mass").get("value"))
        assert mass == float(box_foot.find("inertial/mass").get("value")) == 1.2
        box = _floats(box_foot.find("collision/geometry/box").get("size"))
        box_centre = _floats(box_foot.find("collision/origin").get("xyz"))
        assert box == [SOLE_LENGTH_M, WIDE_SOLE_M, SOLE_HEIGHT_M]
        for part in ("visual", "collision"):
            cylinder = foot.find(f"{part}/geometry/cylinder")
            r, length = float(cylinder.get("radius")), float(cylinder.get("length"))
            assert (2 * r, length) == pytest.approx((box[1], box[0]))  # the same plan footprint, 0.24 x 0.11 m
            origin = foot.find(f"{part}/origin")
            assert _floats(origin.get("rpy")) == pytest.approx([0.0, np.pi / 2, 0.0], abs=1e-6)  # axis along x
            centre = _floats(origin.get("xyz"))
            assert centre[:2] == box_centre[:2]
            assert centre[2] - r == pytest.approx(box_centre[2] - box[2] / 2)  # the sole's lowest point: -0.065 m
        assert _floats(foot.find("inertial/origin").get("xyz")) == centre  # COM at the cylinder's centre
        armature = _inertia(box_foot) - _shape_inertia_box(mass, box)
        assert armature == pytest.approx([0.075, 0.15, 0.075], abs=1e-6)  # ankle pitch 0.15 (y), half on x, z
        cylinder_inertia = mass * np.array([r**2 / 2, (3 * r**2 + length**2) / 12, (3 * r**2 + length**2) / 12])
        assert _inertia(foot) == pytest.approx(armature + cylinder_inertia, abs=1e-6)
        assert foot.find("contact/lateral_friction").get("value") == box_foot.find("contact/lateral_friction").get("value")


def test_the_light_urdf_is_the_bipeds_with_every_mass_and_inertia_scaled() -> None:
    biped = ET.parse(URDF_DIR / "ranger_max.urdf").getroot()
    light = ET.parse(URDF_DIR / "light_biped.urdf").getroot()
    differences = _differences(biped, light)
    assert ("/robot[ranger_max]", "name", "ranger_max", "ranger_max_light") in differences
    scaled = [d for d in differences if d[0].endswith(("/mass[]", "/inertia[]"))]
    assert len(scaled) == len(differences) - 1, f"not a mass or inertia: {set(differences) - set(scaled)}"
    for where, key, old, new in scaled:
        assert key in ("value", "ixx", "iyy", "izz"), (where, key)
        assert float(new) == pytest.approx(LIGHT_SCALE * float(old), rel=1e-9), (where, key)
    masses = [float(m.get("value")) for m in light.iter("mass")]
    assert len([d for d in scaled if d[1] == "value"]) == len(masses) == 13  # every link's mass scaled
    total = sum(masses)
    assert total == pytest.approx(LIGHT_SCALE * 52.4) == pytest.approx(7.86)
    assert abs(total - LIGHT_TARGET_KG) / LIGHT_TARGET_KG < 0.05


def test_pybullet_loads_the_light_bipeds_mass() -> None:
    sim = Simulation(load_robot("light_biped"))  # free base: a fixed base reports mass 0
    try:
        links = range(-1, p.getNumJoints(sim.robot_id, physicsClientId=sim.client))
        total = sum(p.getDynamicsInfo(sim.robot_id, i, physicsClientId=sim.client)[0] for i in links)
    finally:
        sim.close()
    assert total == pytest.approx(7.86, abs=1e-6)


@pytest.mark.parametrize(("robot", "urdf", "also"), [
    ("round_biped", "round_biped.urdf", set()),
    ("light_biped", "light_biped.urdf", {"physics_dt_s"}),
])
def test_the_round_and_light_tables_are_the_bipeds_but_for_the_declared_keys(robot: str, urdf: str, also: set) -> None:
    robots = paths.DATA_DIR / "robots"
    biped, other = _toml(robots / "biped.toml"), _toml(robots / f"{robot}.toml")
    assert set(biped) == set(other)
    assert {key for key in biped if biped[key] != other[key]} == {"name", "description", "urdf"} | also
    assert (other["name"], other["urdf"]) == (robot, urdf)
    if also:
        assert (biped["physics_dt_s"], other["physics_dt_s"]) == (0.001, LIGHT_DT_S)


@pytest.mark.parametrize("robot", ["round_biped", "light_biped"])
@pytest.mark.parametrize("gait", ["stand", "stepping", "walk"])
def test_each_round_and_light_gait_is_the_bipeds_on_the_other_robot(robot: str, gait: str) -> None:
    """Only the robot, and the hung foot lift the test of the gaits measures (prose: no run key)."""
    gaits = paths.DATA_DIR / "gaits"
    biped, other = _toml(gaits / f"biped_{gait}.toml"), _toml(gaits / f"{robot}_{gait}.toml")
    assert (other["name"], other["robot"]) == (f"{robot}_{gait}", robot)
    skip = ("name", "robot", "hung_lift_cm")
    assert {k: v for k, v in other.items() if k not in skip} == {k: v for k, v in biped.items() if k not in skip}
    if gait == "stand":
        assert "hung_lift_cm" not in other
    else:  # measured on the hung robot: 3.88 cm biped and round_biped, 3.85 cm light_biped
        lift = 3.8 if robot == "light_biped" else 3.9
        assert biped["hung_lift_cm"] == {"L_foot": 3.9, "R_foot": 3.9}
        assert other["hung_lift_cm"] == {"L_foot": lift, "R_foot": lift}


def _feedforward_episode(gait: str) -> tuple[int, bool, np.ndarray]:
    """Feedforward alone (zero policy actions), reset seed 0: (steps, fell, [abs(roll), abs(pitch)] deg at the end)."""
    env = InstructionEnv(gait, method="INL", k_b=0.5)
    env.reset(seed=0)
    try:
        for step in range(1, 1001):
            _, _, terminated, truncated, info = env.step(np.zeros(12))
            if terminated or truncated:
                break
    finally:
        env.close()
    return step, terminated, np.abs(info["rpy_deg"][:2])


def test_round_soles_stand_but_the_stepping_feedforward_alone_tips_over_sideways() -> None:
    """On both line contacts (0.20 m apart) round_biped stands like the biped; on one it cannot push
    against a roll, and the stepping feedforward alone tips it over by roll at step 81 (measured;
    narrow_biped 131, biped never)."""
    step, fell, _ = _feedforward_episode("round_biped_stand")
    assert (step, fell) == (1000, False)
    step, fell, (roll, pitch) = _feedforward_episode("round_biped_stepping")
    assert fell and 60 <= step <= 100, f"fell: {fell} at step {step}"
    assert roll > 10.0 and pitch < 5.0, f"roll {roll:.1f}, pitch {pitch:.1f} deg"


def test_the_light_biped_is_a_statue_too() -> None:
    """Seven times lighter, same geometry and gains: the stepping feedforward alone still steps for
    the whole episode (measured: return 1,341, mean |roll| 1.2 deg), like the 52.4 kg biped."""
    step, fell, (roll, pitch) = _feedforward_episode("light_biped_stepping")
    assert (step, fell) == (1000, False) and max(roll, pitch) < 10.0


# PD tracking of the hung robot as tests/test_pd.py checks it (a 1 Hz (1 - cos) swing of the stepping
# amplitudes: 20 deg hip and ankle pitch, -40 knee, 10 elsewhere), on a Robot object so that the
# light biped can be run at the step its table refuses.
_AMPLITUDE_DEG = {"hip_yaw": 10.0, "hip_roll": 10.0, "hip_pitch": 20.0, "knee": -40.0, "ankle_roll": 10.0, "ankle_pitch": 20.0}


def _command(t: float, amplitude: np.ndarray) -> np.ndarray:
    return amplitude * (1.0 - np.cos(2.0 * np.pi * t)) / 2.0


def _pd_run(robot: Robot) -> dict[str, np.ndarray | float]:
    amplitude = np.radians([next(v for k, v in _AMPLITUDE_DEG.items() if n.endswith(k)) for n in robot.joint_names])
    rate, q, floor_errors = robot.kp_nm_per_rad / robot.kd_nms_per_rad, np.zeros(robot.n_joints), []
    sim = Simulation(robot, fixed_base=True)
    try:
        mass_matrix = np.array(p.calculateMassMatrix(sim.robot_id, [0.0] * robot.n_joints, physicsClientId=sim.client))
        errors, speeds, torque = [], [], 0.0
        for k in range(200):
            cmd = _command(k * CONTROL_DT_S, amplitude)
            sim.step(cmd)
            for _ in range(robot.substeps):  # the ideal massless PD: kp (cmd - q) = kd qdot
                q = q + robot.physics_dt_s * rate * (cmd - q)
            target = _command((k + 1) * CONTROL_DT_S, amplitude)
            state = sim.state()
            errors.append(state.theta - target)
            floor_errors.append(q - target)
            speeds.append(state.theta_dot)
            torque = max(torque, float(np.abs(sim.torque).max()))
    finally:
        sim.close()
    speeds = np.array(speeds)
    smooth = np.apply_along_axis(lambda s: np.convolve(s, np.ones(5) / 5, mode="same"), 0, speeds)
    rms = lambda e: np.sqrt(np.mean(np.square(np.array(e)[25:]), axis=0))  # noqa: E731
    return {"excess_deg": float(np.degrees(rms(errors) - rms(floor_errors)).max()),
            "noise": float(np.sqrt(np.mean(np.square((speeds - smooth)[25:-3]), axis=0)).max()),
            "max_torque": torque, "lambda_min": float(np.linalg.eigvalsh(mass_matrix).min())}


def _stable_inertia(robot: Robot) -> float:
    """The explicit PD is stable while lambda > (2 dt kd + dt^2 kp) / 4 (docs/robots.md)."""
    dt = robot.physics_dt_s
    return (2 * dt * robot.kd_nms_per_rad + dt**2 * robot.kp_nm_per_rad) / 4


@pytest.mark.parametrize("name", ["round_biped", "light_biped"])
def test_the_round_and_light_bipeds_track_a_step_on_the_pd_lag_floor(name: str) -> None:
    """At their tables' physics step both track within 0.3 deg RMS of the ideal PD (measured
    0.04 deg round_biped, 0.001 light_biped) without chatter (velocity noise < 0.05 rad/s) and far
    from the torque limit."""
    robot = load_robot(name)
    run = _pd_run(robot)
    assert run["excess_deg"] < 0.3 and run["noise"] < 0.05 and run["max_torque"] < 50.0, run
    assert run["lambda_min"] > 1.4 * _stable_inertia(robot), run  # margins: round 1.91, light 1.41


def test_the_papers_gains_chatter_on_the_light_biped_at_the_bipeds_physics_step() -> None:
    """Why light_biped.toml's physics_dt_s is 0.2 ms: inertia x 0.15 brings lambda_min to 0.0141
    kg m^2 (biped 0.094), under the 0.0505 that kp 2000 / kd 100 need at 1 ms; there the torques
    saturate and the ankle pitch error is 12 deg above the PD floor (measured 14.7 deg RMS)."""
    light = load_robot("light_biped")
    at_1ms = dataclasses.replace(light, physics_dt_s=0.001)
    run = _pd_run(at_1ms)
    assert run["lambda_min"] == pytest.approx(LIGHT_SCALE * 0.0943, rel=0.02)
    assert run["lambda_min"] < 0.3 * _stable_inertia(at_1ms)
    assert run["excess_deg"] > 5.0 and run["max_torque"] == light.torque_limit_nm, run


# --- torsion_biped (the yaw drift; docs/robots.md) ------------------------------------------------
# The biped with torsional friction at its soles: spinning friction 0.05 m on each foot (URDF) and
# Bullet's friction cone on (its table), without which Bullet ignores spinning friction.

from repro.analysis.evaluate import evaluate  # noqa: E402

SPINNING_FRICTION_M = 0.05
YAW_TORQUE_NM = 76.0  # on the standing pelvis: between what the biped's soles hold and what torsion_biped's hold


def _without_spinning_friction(urdf: str) -> tuple[ET.Element, dict[str, float]]:
    """The URDF's tree with its spinning_friction elements taken out, and what they were per link."""
    root = ET.parse(URDF_DIR / urdf).getroot()
    taken = {}
    for link in root.iter("link"):
        contact = link.find("contact")
        if contact is not None and contact.find("spinning_friction") is not None:
            taken[link.get("name")] = float(contact.find("spinning_friction").get("value"))
            contact.remove(contact.find("spinning_friction"))
    return root, taken


@pytest.mark.parametrize("base, urdf, name", [
    ("ranger_max.urdf", "torsion_biped.urdf", "ranger_max_torsion_feet"),
    ("ranger_max_narrow_feet.urdf", "narrow_torsion_biped.urdf", "ranger_max_narrow_torsion_feet"),
])
def test_a_torsion_urdf_is_its_base_with_spinning_friction_at_the_soles(base: str, urdf: str, name: str) -> None:
    base_root = ET.parse(URDF_DIR / base).getroot()
    torsion, taken = _without_spinning_friction(urdf)
    assert taken == {foot: SPINNING_FRICTION_M for foot in FEET}
    base_name = base_root.get("name")
    assert _differences(base_root, torsion) == [(f"/robot[{base_name}]", "name", base_name, name)]


@pytest.mark.parametrize("base, robot", [("biped", "torsion_biped"), ("narrow_biped", "narrow_torsion_biped")])
def test_a_torsion_table_is_its_bases_with_the_friction_cone(base: str, robot: str) -> None:
    robots = paths.DATA_DIR / "robots"
    wide, torsion = _toml(robots / f"{base}.toml"), _toml(robots / f"{robot}.toml")
    assert set(torsion) == set(wide) | {"cone_friction"} and "cone_friction" not in wide
    assert {key for key in wide if wide[key] != torsion[key]} == {"name", "description", "urdf"}
    assert (torsion["name"], torsion["urdf"], torsion["cone_friction"]) == (robot, f"{robot}.urdf", True)
    assert load_robot(base).cone_friction is False  # the default: Bullet's friction pyramid, as before


@pytest.mark.parametrize("robot, gait", [
    *(("torsion_biped", gait) for gait in ("stand", "stepping", "walk", "level_walk", "march_walk", "jump", "hop")),
    *(("narrow_torsion_biped", gait) for gait in ("stand", "stepping", "walk")),
])
def test_each_torsion_gait_is_the_bipeds_on_the_other_robot(robot: str, gait: str) -> None:
    gaits = paths.DATA_DIR / "gaits"
    biped, torsion = _toml(gaits / f"biped_{gait}.toml"), _toml(gaits / f"{robot}_{gait}.toml")
    assert (torsion["name"], torsion["robot"]) == (f"{robot}_{gait}", robot)
    assert {k: v for k, v in torsion.items() if k not in ("name", "robot")} == \
        {k: v for k, v in biped.items() if k not in ("name", "robot")}


def _yaw_after_torque(robot: Robot, torque_nm: float, seconds: float = 0.5) -> float:
    """Body yaw (deg) after a constant torque about z on the pelvis of the robot standing on its zero
    pose, the PD holding the joints as Simulation.step does."""
    sim = Simulation(robot)
    c, kp, kd, limit = sim.client, robot.kp_nm_per_rad, robot.kd_nms_per_rad, robot.torque_limit_nm
    try:
        for _ in range(int(round(seconds / robot.physics_dt_s))):
            states = p.getJointStates(sim.robot_id, sim.joint_ids, physicsClientId=c)
            torque = [min(max(-kp * s[0] - kd * s[1], -limit), limit) for s in states]
            p.setJointMotorControlArray(sim.robot_id, sim.joint_ids, p.TORQUE_CONTROL, forces=torque, physicsClientId=c)
            p.applyExternalTorque(sim.robot_id, -1, [0.0, 0.0, torque_nm], p.WORLD_FRAME, physicsClientId=c)
            p.stepSimulation(physicsClientId=c)
        quat = p.getBasePositionAndOrientation(sim.robot_id, physicsClientId=c)[1]
        return float(np.degrees(p.getEulerFromQuaternion(quat)[2]))
    finally:
        sim.close()


def test_spinning_friction_in_the_cone_holds_a_yaw_torque_that_turns_the_biped() -> None:
    """76 N m for 0.5 s turns the standing biped on the ground (measured 85.6 deg); torsion_biped
    holds it (1.1 deg: 0.05 m x 514 N adds about 26 N m of torsion). Without the cone its spinning
    friction does nothing (the biped's 85.6 exactly), and the cone alone turns it more (115 deg)."""
    biped, torsion = load_robot("biped"), load_robot("torsion_biped")
    biped_yaw = _yaw_after_torque(biped, YAW_TORQUE_NM)
    assert abs(biped_yaw) > 45.0, biped_yaw
    assert abs(_yaw_after_torque(torsion, YAW_TORQUE_NM)) < 2.0
    assert _yaw_after_torque(dataclasses.replace(torsion, cone_friction=False), YAW_TORQUE_NM) == biped_yaw
    assert abs(_yaw_after_torque(dataclasses.replace(biped, cone_friction=True), YAW_TORQUE_NM)) > abs(biped_yaw)


@pytest.mark.parametrize("gait", ["stand", "stepping"])
def test_the_untrained_policy_does_not_turn_torsion_biped_and_falls_no_sooner(gait: str) -> None:
    """`repro evaluate GAIT --noise --episodes 3` (INL, k_b 0.5, std 0.2): exploration turns the
    biped on the ground (end yaw stand 16.3, 23.5, -4.8 deg; stepping -4.7, 7.2, 6.6) but not
    torsion_biped (stand 5.6, -0.9, 0.5; stepping 0.9, -0.6, 1.4), whose episodes are no shorter
    on average (stand 541, 521, 682 vs 562, 352, 125; stepping 118, 184, 565 vs 215, 95, 342)."""
    biped, torsion = (evaluate(f"{robot}_{gait}", episodes=3, noise=True) for robot in ("biped", "torsion_biped"))
    assert max(abs(e.end_yaw_deg[0]) for e in biped) > 6.5
    for episode in torsion:
        assert abs(episode.end_yaw_deg[0]) < 6.0 and abs(episode.end_yaw_deg[1]) < 6.0, episode
    assert np.mean([e.length for e in torsion]) >= np.mean([e.length for e in biped])


def test_on_narrow_torsion_soles_the_stepping_feedforward_falls_and_exploration_does_not_turn_the_robot() -> None:
    """The two variants' effects add up: the feedforward alone falls by roll as on the narrow soles
    (both at step 131), and the untrained policy's exploration turns narrow_biped on the ground
    (end yaw 11.3, 17.7, -9.1 deg) but not narrow_torsion_biped (2.9, 0.0, -0.8)."""
    for robot in ("narrow_biped", "narrow_torsion_biped"):
        (alone,) = evaluate(f"{robot}_stepping")
        assert alone.length == 131, (robot, alone)
    narrow, both = (evaluate(f"{robot}_stepping", episodes=3, noise=True) for robot in ("narrow_biped", "narrow_torsion_biped"))
    assert max(abs(e.end_yaw_deg[0]) for e in narrow) > 9.0
    assert max(abs(e.end_yaw_deg[0]) for e in both) < 4.0, both

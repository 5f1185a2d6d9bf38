"""The PyBullet world: a plane, one robot, and the paper's joint PD loop.

PD scheme: explicit PD in Python, tau = clip(kp (q_cmd - q) - kd qdot, +-torque_limit), re-sent as
TORQUE_CONTROL before every physics substep (PyBullet applies torques for one step only and ignores
URDF effort limits). The physics step comes from the robot table (1 ms: 10 substeps per 10 ms
control step); docs/pd.md has the stability and tracking measurements behind that choice.
Resets restore a saved state (bit-exact, with deterministicOverlappingPairs) instead of reloading.
"""

from dataclasses import dataclass

import numpy as np
import pybullet as p
import pybullet_data

from repro import paths
from repro.errors import ReproError
from repro.sim.robots import Robot

GRAVITY_M_S2 = 9.81
PLANE_LATERAL_FRICTION = 1.0


@dataclass
class State:
    """Robot state after a control step, joint angles in the paper frame (rad)."""

    base_pos: np.ndarray
    base_quat: np.ndarray  # x, y, z, w (PyBullet order)
    base_lin_vel_world: np.ndarray
    base_ang_vel_world: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray


class Simulation:
    """One physics client holding one robot; every call goes through its client id."""

    def __init__(self, robot: Robot, fixed_base: bool = False, start_pose_rad: np.ndarray | None = None) -> None:
        """`start_pose_rad` (paper frame; default the zero pose) is where every episode starts, at
        rest; standing, the base is lowered or raised so the feet are as high as in the zero pose."""
        self.robot = robot
        self.fixed_base = fixed_base
        self.client = p.connect(p.DIRECT)
        c = self.client
        p.setPhysicsEngineParameter(
            fixedTimeStep=robot.physics_dt_s,
            numSubSteps=0,
            deterministicOverlappingPairs=1,  # makes restoreState bit-exact (without it resets differ by 1e-6..1e-4)
            enableConeFriction=int(robot.cone_friction),  # Bullet solves spinning friction only inside the cone
            physicsClientId=c,
        )
        p.setGravity(0, 0, -GRAVITY_M_S2, physicsClientId=c)
        self.plane_id = p.loadURDF(f"{pybullet_data.getDataPath()}/plane.urdf", physicsClientId=c)
        p.changeDynamics(self.plane_id, -1, lateralFriction=PLANE_LATERAL_FRICTION, physicsClientId=c)
        height = robot.hung_base_height_m if fixed_base else robot.stand_base_height_m
        self.robot_id = p.loadURDF(
            str(robot.urdf_path),
            [0.0, 0.0, height],
            useFixedBase=fixed_base,
            flags=p.URDF_USE_INERTIA_FROM_FILE | p.URDF_USE_IMPLICIT_CYLINDER,
            physicsClientId=c,
        )
        by_joint, by_link = {}, {}
        for index in range(p.getNumJoints(self.robot_id, physicsClientId=c)):
            info = p.getJointInfo(self.robot_id, index, physicsClientId=c)
            by_joint[info[1].decode()] = index
            by_link[info[12].decode()] = index
        missing = [j for j in robot.urdf_joints if j not in by_joint] + [f for f in robot.feet if f not in by_link]
        if missing:
            p.disconnect(physicsClientId=c)
            raise ReproError(
                f"{paths.ROBOTS_DIR / (robot.name + '.toml')}: keys 'urdf_joint'/'feet' name {missing}, which "
                f"{robot.urdf_path.name} does not have; its joints: {', '.join(by_joint)}; links: {', '.join(by_link)}"
            )
        self.joint_ids = [by_joint[j] for j in robot.urdf_joints]
        self.foot_ids = [by_link[f] for f in robot.feet]
        for foot in self.foot_ids:
            p.changeDynamics(self.robot_id, foot, lateralFriction=robot.foot_lateral_friction, physicsClientId=c)
        p.setJointMotorControlArray(
            self.robot_id, self.joint_ids, p.VELOCITY_CONTROL, forces=[0.0] * len(self.joint_ids), physicsClientId=c
        )
        zero_feet_z = self._set_pose(np.zeros(robot.n_joints))
        if start_pose_rad is not None:
            drop = zero_feet_z - self._set_pose(start_pose_rad)
            if not fixed_base:
                pos, quat = p.getBasePositionAndOrientation(self.robot_id, physicsClientId=c)
                p.resetBasePositionAndOrientation(self.robot_id, [pos[0], pos[1], pos[2] + drop], quat, physicsClientId=c)
        self._initial = p.saveState(physicsClientId=c)
        self.torque = np.zeros(robot.n_joints)

    def _set_pose(self, theta: np.ndarray) -> float:
        """Put the joints at `theta` (paper frame) at rest; returns the lowest foot link's z."""
        c = self.client
        for joint_id, angle in zip(self.joint_ids, theta + self.robot.urdf_offset_rad):
            p.resetJointState(self.robot_id, joint_id, float(angle), 0.0, physicsClientId=c)
        links = p.getLinkStates(self.robot_id, self.foot_ids, computeForwardKinematics=1, physicsClientId=c)
        return min(link[0][2] for link in links)

    def reset(self) -> None:
        """Back to the standing zero pose at rest, bit for bit."""
        p.restoreState(self._initial, physicsClientId=self.client)
        self.torque[:] = 0.0

    def _joint_angles(self) -> tuple[np.ndarray, np.ndarray]:
        states = p.getJointStates(self.robot_id, self.joint_ids, physicsClientId=self.client)
        q = np.fromiter((s[0] for s in states), float, len(states)) - self.robot.urdf_offset_rad
        qd = np.fromiter((s[1] for s in states), float, len(states))
        return q, qd

    def step(self, theta_cmd: np.ndarray) -> None:
        """Hold theta_cmd (paper frame, rad) for one control step with the PD loop.

        The per-substep loop is plain Python floats: for 12 joints that is a third cheaper than
        numpy's per-call overhead, and this loop runs 10-16 times per env step (docs/performance.md).
        """
        robot, c, body, joints = self.robot, self.client, self.robot_id, self.joint_ids
        kp, kd, limit = robot.kp_nm_per_rad, robot.kd_nms_per_rad, robot.torque_limit_nm
        target_urdf = (theta_cmd + robot.urdf_offset_rad).tolist()
        for _ in range(robot.substeps):
            states = p.getJointStates(body, joints, physicsClientId=c)
            torque = [min(max(kp * (t - s[0]) - kd * s[1], -limit), limit) for t, s in zip(target_urdf, states)]
            p.setJointMotorControlArray(body, joints, p.TORQUE_CONTROL, forces=torque, physicsClientId=c)
            p.stepSimulation(physicsClientId=c)
        self.torque = np.array(torque)

    def state(self) -> State:
        c = self.client
        pos, quat = p.getBasePositionAndOrientation(self.robot_id, physicsClientId=c)
        lin, ang = p.getBaseVelocity(self.robot_id, physicsClientId=c)
        q, qd = self._joint_angles()
        return State(np.array(pos), np.array(quat), np.array(lin), np.array(ang), q, qd)

    def feet(self) -> tuple[np.ndarray, np.ndarray]:
        """World z of each foot link (m) and whether it touches the ground."""
        c = self.client
        links = p.getLinkStates(self.robot_id, self.foot_ids, physicsClientId=c)
        z = np.array([link[0][2] for link in links])
        touching = {pt[3] for pt in p.getContactPoints(self.robot_id, self.plane_id, physicsClientId=c)}
        return z, np.array([foot in touching for foot in self.foot_ids])

    def feet_yaw(self) -> np.ndarray:
        """World yaw of each foot link (rad): feet that turned with the body slipped in rotation."""
        links = p.getLinkStates(self.robot_id, self.foot_ids, physicsClientId=self.client)
        return np.array([p.getEulerFromQuaternion(link[1])[2] for link in links])

    def close(self) -> None:
        if p.isConnected(self.client):
            p.disconnect(self.client)

"""Pictures of the simulation, for `repro render` and the env's render modes; never on the training path.

`Camera` renders a side view following the robot with PyBullet's TinyRenderer (DIRECT mode, no
display needed, ~40 ms a frame). `GuiMirror` shows the robot in PyBullet's GUI window: a second,
GUI-connected client that only copies the pose of the DIRECT simulation, so watching an episode
changes none of its physics.
"""

import os
import sys

import gymnasium as gym
import numpy as np
import pybullet as p
import pybullet_data

from repro.sim.physics import Simulation

FRAME_W, FRAME_H = 320, 240


class Camera:
    """Side view following the base along the ground; sized to the robot's standing height."""

    def __init__(self, sim: Simulation) -> None:
        self.client, self.robot_id = sim.client, sim.robot_id
        height = sim.robot.stand_base_height_m
        self.distance = 1.2 * height + 0.5  # fits the 0.6 m long A1 and the 1.45 m tall biped
        self.target_z = 0.6 * height
        self.projection = p.computeProjectionMatrixFOV(60.0, FRAME_W / FRAME_H, 0.05, 20.0, physicsClientId=self.client)

    def frame(self) -> np.ndarray:
        """The current view, FRAME_H x FRAME_W x 3 uint8."""
        (x, y, _), _ = p.getBasePositionAndOrientation(self.robot_id, physicsClientId=self.client)
        view = p.computeViewMatrixFromYawPitchRoll(
            [x, y, self.target_z], self.distance, yaw=0.0, pitch=-8.0, roll=0.0, upAxisIndex=2,
            physicsClientId=self.client,
        )
        _, _, rgba, _, _ = p.getCameraImage(
            FRAME_W, FRAME_H, view, self.projection, renderer=p.ER_TINY_RENDERER, shadow=0,
            physicsClientId=self.client,
        )
        return np.reshape(np.asarray(rgba, dtype=np.uint8), (FRAME_H, FRAME_W, 4))[:, :, :3]


def has_display() -> bool:
    """Whether a GUI window can open here (X11 or Wayland on Linux; macOS and Windows always)."""
    return sys.platform in ("darwin", "win32") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class GuiMirror:
    """PyBullet's GUI showing the robot of `sim` as it moves (render_mode 'human'). Without a display
    it warns once and shows nothing, so a script written for a desktop (the zoo's `enjoy`,
    Gymnasium's checker) still runs on a headless machine."""

    def __init__(self, sim: Simulation) -> None:
        self.sim = sim
        self.client: int | None = None
        if not has_display():
            gym.logger.warn("render_mode 'human' opens PyBullet's GUI, which needs a display (DISPLAY and "
                            "WAYLAND_DISPLAY are unset): nothing is shown; render_mode 'rgb_array' gives frames")
            return
        self.client = p.connect(p.GUI)
        p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=self.client)
        p.loadURDF(f"{pybullet_data.getDataPath()}/plane.urdf", physicsClientId=self.client)
        self.robot_id = p.loadURDF(str(sim.robot.urdf_path), useFixedBase=sim.fixed_base,
                                   flags=p.URDF_USE_IMPLICIT_CYLINDER, physicsClientId=self.client)

    def show(self) -> None:
        """Copy the base pose and joint angles of the simulation; the camera follows the base."""
        if self.client is None:
            return
        pos, quat = p.getBasePositionAndOrientation(self.sim.robot_id, physicsClientId=self.sim.client)
        p.resetBasePositionAndOrientation(self.robot_id, pos, quat, physicsClientId=self.client)
        states = p.getJointStates(self.sim.robot_id, self.sim.joint_ids, physicsClientId=self.sim.client)
        for joint_id, state in zip(self.sim.joint_ids, states):
            p.resetJointState(self.robot_id, joint_id, state[0], physicsClientId=self.client)
        height = self.sim.robot.stand_base_height_m
        p.resetDebugVisualizerCamera(1.2 * height + 0.5, 0.0, -8.0, [pos[0], pos[1], 0.6 * height],
                                     physicsClientId=self.client)

    def close(self) -> None:
        if self.client is not None and p.isConnected(self.client):
            p.disconnect(self.client)

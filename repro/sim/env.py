"""The instruction-learning gymnasium env: robot + gait + method + k_b + reward mix.

Observation (Eq. 4), float32, SI units, no normalisation: body quaternion (x, y, z, w), body-frame
angular velocity (rad/s), body-frame linear velocity (m/s), joint angles (rad, paper frame), joint
velocities (rad/s) = 34 values; the "-RO" methods append theta_ref (rad) (Eq. 5) = 46.
Action: the actor output a_nn in [-1, 1]^12 (clipped). Episodes start at rest in the gait's first
reference pose (the zero pose for most gaits; the bound's crouch), feet on the ground;
they terminate when |pitch| or |roll| exceeds 10 deg (or on a numerical blow-up, flagged in
info["failure"]) and truncate at 1000 steps: the env's own `max_steps`, or, for the registered ids
(`gymnasium.make("repro/A1-v0")`, made with max_steps=None), Gymnasium's TimeLimit, alone.
Rendering (render_mode "rgb_array": a camera following the robot; "human": PyBullet's GUI) costs
nothing unless asked for: training makes its envs without a render_mode.
"""

from typing import Any

import gymnasium as gym
import numpy as np
import pybullet as p

from repro import MAX_EPISODE_STEPS
from repro.errors import ReproError
from repro.sim.action import ACTION_ORIGINS, ActionPath, feedback_gain, get_method
from repro.sim.feedforward import angle_to_action, load_gait
from repro.sim.physics import Simulation
from repro.sim.rewards import RewardInputs, load_mix
from repro.sim.robots import CONTROL_DT_S, load_robot

FALL_DEG = 10.0
# Beyond these the simulation has blown up; no gait of either robot comes near them.
MAX_JOINT_SPEED_RAD_S = 100.0
MAX_BASE_SPEED_M_S = 20.0
HEADING_FOLLOW = 0.01  # per control step: the yaw_heading term's heading follows yaw with a 1 s time constant


def _wrap_deg(angle: float) -> float:
    return (angle + 180.0) % 360.0 - 180.0


def heading_frame(vector_world: np.ndarray, yaw: float) -> np.ndarray:
    """World vector -> (forward, lateral, vertical) along the body's yaw heading."""
    c, s = np.cos(yaw), np.sin(yaw)
    x, y, z = vector_world
    return np.array([c * x + s * y, -s * x + c * y, z])


class InstructionEnv(gym.Env):
    """a = a_ff + k_b a_fb on a PyBullet legged robot (or a = a_fb for imitation learning)."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": round(1.0 / CONTROL_DT_S)}  # 100 Hz control

    def __init__(
        self,
        gait: str,
        method: str = "INL",
        k_b: float | list[float] = 0.5,
        reward: str | None = None,
        period_scale: float = 1.0,
        amplitude_scale: float = 1.0,
        fixed_base: bool = False,
        max_steps: int | None = MAX_EPISODE_STEPS,
        robot: str | None = None,
        action_origin: str = "range_middle",
        render_mode: str | None = None,
    ) -> None:
        """max_steps None: no step limit of its own (a TimeLimit wrapper truncates, as for the registered ids)."""
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ReproError(f"render_mode {render_mode!r}; allowed: {', '.join(self.metadata['render_modes'])} (or None)")
        self.render_mode = render_mode
        self.gait = load_gait(gait)
        if robot is not None and robot != self.gait.robot:
            raise ReproError(f"gait '{gait}' is for robot '{self.gait.robot}', not '{robot}'")
        self.robot = load_robot(self.gait.robot)
        self.method = get_method(method)
        self.reward_mix = load_mix(reward or self.gait.reward)
        if period_scale <= 0.0 or amplitude_scale < 0.0:
            raise ReproError(f"period_scale must be > 0 and amplitude_scale >= 0, got {period_scale}, {amplitude_scale}")
        self.period_scale = period_scale
        self.amplitude_scale = amplitude_scale
        self.max_steps = max_steps
        n = self.robot.n_joints
        k_b_joint = feedback_gain(self.method, k_b, n)
        if self.method.uses_feedforward:
            k_b_joint = k_b_joint * self.gait.feedback_weights
        # theta_ref of every step of an episode, computed once: each step needs it twice (its own
        # feedforward, the next observation's), ~10 % of a training step when evaluated each time
        table_steps = MAX_EPISODE_STEPS if max_steps is None else max_steps
        self._reference_table = self.gait.reference(np.arange(table_steps + 1) * CONTROL_DT_S, period_scale, amplitude_scale)
        self.actions = ActionPath(self.method, k_b_joint, self.robot.lower_rad, self.robot.upper_rad,
                                  self._action_origin(action_origin))
        self._heading_deg = 0.0
        self.sim = Simulation(self.robot, fixed_base=fixed_base, start_pose_rad=self._reference(0))
        obs_size = 10 + 2 * n + (n if self.method.reference_in_observation else 0)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_size,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (n,), np.float32)
        self.steps = 0
        self._viewer: Any = None  # a Camera or a GuiMirror (repro.sim.camera), made at the first render

    def _action_origin(self, action_origin: str) -> np.ndarray | None:
        if action_origin not in ACTION_ORIGINS:
            raise ReproError(f"action_origin {action_origin!r}; allowed: {', '.join(ACTION_ORIGINS)}")
        if action_origin == "range_middle":
            return None
        if self.method.uses_feedforward:
            raise ReproError("action_origin 'reset_pose' is for IML and IML-RO (INL's a_fb = 0 is the feedforward)")
        return angle_to_action(self._reference(0), self.robot.lower_rad, self.robot.upper_rad)

    def _reference(self, step: int) -> np.ndarray:
        if step < len(self._reference_table):
            return self._reference_table[step].copy()  # a fresh array: it goes out in info (gymnasium's rule)
        return self.gait.reference(step * CONTROL_DT_S, self.period_scale, self.amplitude_scale)  # stepped past truncation

    def _observe(self, theta_ref: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
        state = self.sim.state()
        rotation = np.array(p.getMatrixFromQuaternion(state.base_quat)).reshape(3, 3)
        omega_body = rotation.T @ state.base_ang_vel_world
        v_body = rotation.T @ state.base_lin_vel_world
        parts = [state.base_quat, omega_body, v_body, state.theta, state.theta_dot]
        if self.method.reference_in_observation:
            parts.append(theta_ref)
        obs = np.concatenate(parts).astype(np.float32)
        rpy_deg = np.degrees(p.getEulerFromQuaternion(state.base_quat))
        feet_z, feet_contact = self.sim.feet()
        info = {
            "theta": state.theta,
            "theta_dot": state.theta_dot,
            "theta_ref": theta_ref,
            "rpy_deg": rpy_deg,
            "v_body": v_body,
            "v_heading": heading_frame(state.base_lin_vel_world, np.radians(rpy_deg[2])),
            "base_pos": state.base_pos,
            "omega_world": state.base_ang_vel_world,
            "feet_z": feet_z,
            "feet_contact": feet_contact,
        }
        return obs, info

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """Standing zero pose, filter state and gait phase at 0; the start is deterministic."""
        super().reset(seed=seed)
        self.sim.reset()
        self.actions.reset()
        self.steps = 0
        self._heading_deg = 0.0
        if self.render_mode == "human":
            self.render()
        return self._observe(self._reference(0))

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        theta_ref_now = self._reference(self.steps)
        a_ff = angle_to_action(theta_ref_now, self.robot.lower_rad, self.robot.upper_rad)
        a, theta_cmd = self.actions.step(np.asarray(action, dtype=float), a_ff)
        self.sim.step(theta_cmd)
        self.steps += 1
        obs, info = self._observe(self._reference(self.steps))
        failure = self._failure(obs, info)
        fallen = failure is not None or bool(np.any(np.abs(info["rpy_deg"][:2]) > FALL_DEG))
        yaw = float(info["rpy_deg"][2])
        self._heading_deg += HEADING_FOLLOW * _wrap_deg(yaw - self._heading_deg)
        reward, terms = self.reward_mix(
            RewardInputs(
                theta_deg=np.degrees(info["theta"]),
                theta_ref_deg=np.degrees(info["theta_ref"]),
                rpy_deg=info["rpy_deg"],
                v_heading=info["v_heading"],
                sync_pairs=self.robot.sync_pairs,
                fallen=fallen,
                yaw_rate=float(info["omega_world"][2]),
                yaw_from_heading_deg=_wrap_deg(yaw - self._heading_deg),
            )
        )
        if failure is not None:
            obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)
            reward = 0.0
        info.update(terms, a_ff=a_ff, a_fb=self.actions.a_fb.copy(), a=a, theta_cmd=theta_cmd,
                    torque=self.sim.torque.copy(), failure=failure)
        truncated = not fallen and self.max_steps is not None and self.steps >= self.max_steps
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), fallen, truncated, info

    @staticmethod
    def _failure(obs: np.ndarray, info: dict[str, Any]) -> str | None:
        """A numerical blow-up ends the episode with a reason instead of a garbage curve."""
        if not np.all(np.isfinite(obs)):
            return "non-finite observation"
        if np.max(np.abs(info["theta_dot"])) > MAX_JOINT_SPEED_RAD_S:
            return f"joint speed beyond {MAX_JOINT_SPEED_RAD_S} rad/s"
        if np.linalg.norm(info["v_body"]) > MAX_BASE_SPEED_M_S:
            return f"base speed beyond {MAX_BASE_SPEED_M_S} m/s"
        return None

    def render(self) -> np.ndarray | None:
        """rgb_array: the current frame (H x W x 3 uint8) of a camera following the robot; human:
        PyBullet's GUI shows the robot (updated on every step too); no render_mode: nothing."""
        if self.render_mode is None:
            return None
        from repro.sim import (
            camera,  # local: an env that never renders loads no camera code
        )

        if self._viewer is None:
            self._viewer = camera.Camera(self.sim) if self.render_mode == "rgb_array" else camera.GuiMirror(self.sim)
        if self.render_mode == "rgb_array":
            return self._viewer.frame()
        self._viewer.show()
        return None

    def close(self) -> None:
        if self._viewer is not None and hasattr(self._viewer, "close"):
            self._viewer.close()
        self.sim.close()


def make_a1(gait: str | None = None, max_steps: int | None = None, **kwargs: Any) -> InstructionEnv:
    """Entry point of repro/A1-v0 (registered in repro/__init__.py; default gait a1_stepping):
    InstructionEnv's keywords. Its episodes end by the TimeLimit of the registered max_episode_steps
    alone, so `gymnasium.make(..., max_episode_steps=N)` sets their length; max_steps adds the env's own."""
    return InstructionEnv(gait=gait or "a1_stepping", robot="a1", max_steps=max_steps, **kwargs)


def make_biped(gait: str | None = None, max_steps: int | None = None, **kwargs: Any) -> InstructionEnv:
    """Entry point of repro/Biped-v0 (default gait biped_stepping), as make_a1."""
    return InstructionEnv(gait=gait or "biped_stepping", robot="biped", max_steps=max_steps, **kwargs)

"""The instruction-learning gymnasium env: robot + gait + method + k_b + reward mix.

Observation (Eq. 4), float32, SI units, no normalisation: body quaternion (x, y, z, w), body-frame
angular velocity (rad/s), body-frame linear velocity (m/s), joint angles (rad, paper frame), joint
velocities (rad/s) = 34 values; the "-RO" methods append theta_ref (rad) (Eq. 5) = 46. The
"onboard" observation (paper Sec. VI, what the real robot measures well) drops the linear velocity
and replaces the quaternion by body roll and pitch (rad), so that it reads the same whatever the
heading: 29 values (41 with theta_ref).
Feedback ratios: `k_b` (one number, or one per joint) and, over it, `k_b_joints` = {joint kind or
joint name: ratio}; a joint's kind is its name after the leg prefix (FR_hip_roll: hip_roll), so
{"hip_roll": 0.15} sets every hip roll joint (paper Sec. VI.B) and a joint name wins over its kind
(repro.sim.robots.joint_ratios). The gain per joint on a_fb is those ratios times the gait's
feedback weights for INL, 1 for IML (repro.sim.action.feedback_gain).
Robot: the gait's (every gait is written for one robot, repro/data/gaits/); `robot`, if given, must
be that one. The registered ids `repro/A1-v0` and `repro/Biped-v0` differ only in what they make
without a gait: a1_stepping and biped_stepping, or, with `robot=NAME`, NAME_stepping; a gait of any
robot of repro/data/robots/ is made under either id (make_a1).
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
from repro.tomlfile import closest
from repro.sim.action import (
    ACTION_ORIGINS,
    K_B_ALLOWED,
    OBSERVATIONS,
    ActionPath,
    feedback_gain,
    feedback_ratio,
    get_method,
)
from repro.sim.feedforward import Gait, angle_to_action, gait_names, load_gait
from repro.sim.physics import Simulation
from repro.sim.rewards import RewardInputs, load_mix
from repro.sim.robots import CONTROL_DT_S, Robot, joint_ratios, load_robot, robot_names

FALL_DEG = 10.0
# Beyond these the simulation has blown up; no gait of either robot comes near them.
MAX_JOINT_SPEED_RAD_S = 100.0
MAX_BASE_SPEED_M_S = 20.0
HEADING_FOLLOW = 0.01  # per control step: the yaw_heading term's heading follows yaw with a 1 s time constant


MAX_SCALE = 1e3  # period_scale and amplitude_scale: Fig. 12's ranges stay within x0.3-3
MAX_STEPS_LIMIT = 10**6  # max_steps: the env tabulates its reference for every step of an episode


def _number(key: str, value: Any, low: float, high: float, low_open: bool = False) -> float:
    """A real number (not a bool, not a string) in [low, high] (or (low, high]), else the project's error."""
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))
    number = float(value) if ok else float("nan")
    if not (np.isfinite(number) and (number > low if low_open else number >= low) and number <= high):
        within = f" in {'(' if low_open else '['}{low:g}, {high:g}]" if np.isfinite(low) else ""
        raise ReproError(f"{key} = {value!r}; allowed: a finite number{within}")
    return number


def _name(key: str, value: Any, optional: bool = False) -> None:
    if not (isinstance(value, str) or (optional and value is None)):
        raise ReproError(f"{key} = {value!r}; allowed: a name (a string){' or None' if optional else ''}")


def check_keywords(keywords: dict[str, Any]) -> None:
    """InstructionEnv's keywords, as gymnasium.make hands them in: each of its type and range, so that
    a wrong one is a ReproError naming it, never numpy's or PyBullet's error from deep inside."""
    for key in ("gait", "method", "action_origin", "observation"):
        _name(key, keywords[key])
    for key in ("reward", "robot", "render_mode"):
        _name(key, keywords[key], optional=True)
    _number("period_scale", keywords["period_scale"], 0.0, MAX_SCALE, low_open=True)
    _number("amplitude_scale", keywords["amplitude_scale"], 0.0, MAX_SCALE)
    if not isinstance(keywords["fixed_base"], (bool, np.bool_)):
        raise ReproError(f"fixed_base = {keywords['fixed_base']!r}; allowed: True or False")
    steps = keywords["max_steps"]
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, (int, np.integer))
                              or not 1 <= steps <= MAX_STEPS_LIMIT):
        raise ReproError(f"max_steps = {steps!r}; allowed: None or a whole number in [1, {MAX_STEPS_LIMIT}]")
    k_b = keywords["k_b"]
    values = list(k_b) if isinstance(k_b, (list, tuple, np.ndarray)) else [k_b]
    if not values or (isinstance(k_b, np.ndarray) and k_b.ndim != 1):
        raise ReproError(f"k_b = {k_b!r}; allowed: {K_B_ALLOWED}, or a list of one per joint")
    for value in values:  # its range is feedback_gain's to check (IML's gain is 1 whatever its k_b)
        _number("k_b", value, -np.inf, np.inf)
    table = keywords["k_b_joints"]
    if table is not None and not isinstance(table, dict):
        raise ReproError(f"k_b_joints = {table!r}; allowed: None or a dict of joint kind or joint name -> ratio")
    for key, value in (table or {}).items():
        _name("a key of k_b_joints", key)
        try:
            feedback_ratio(value)
        except ValueError:
            raise ReproError(f"k_b_joints[{key!r}] = {value!r}; allowed: {K_B_ALLOWED}") from None


def legs(robot: Robot) -> tuple[tuple[str, int, int], ...]:
    """(leg prefix, hip pitch index, knee index) of every leg with both joints (A1: FR, FL, RR, RL)."""
    names = robot.joint_names
    return tuple((name.removesuffix("_hip_pitch"), j, names.index(name.removesuffix("_hip_pitch") + "_knee"))
                 for j, name in enumerate(names)
                 if name.endswith("_hip_pitch") and name.removesuffix("_hip_pitch") + "_knee" in names)


def swinging(gait: Gait, robot: Robot, t: np.ndarray, period_scale: float = 1.0) -> np.ndarray:
    """(len(t), legs) bool: whether the feedforward swings each leg at times t (s), i.e. a segment
    that moves a joint of the leg is active (the segments' windows as Gait.reference times them)."""
    period = gait.period_s * period_scale
    prefixes = [prefix for prefix, _, _ in legs(robot)]
    swing = np.zeros((len(t), len(prefixes)), dtype=bool)
    for segment in gait.segments:
        tau = (np.mod(t, period) if segment.repeat else t) - segment.start * period
        active = (tau >= 0.0) & (tau < segment.duration * period)
        moved = [any(segment.weights[j] != 0.0 for j, name in enumerate(robot.joint_names)
                     if name.startswith(prefix + "_")) for prefix in prefixes]
        swing |= np.outer(active, moved)
    return swing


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
        observation: str = "paper",
        k_b_joints: dict[str, float] | None = None,
    ) -> None:
        """max_steps None: no step limit of its own (a TimeLimit wrapper truncates, as for the registered ids)."""
        check_keywords(locals())
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ReproError(f"render_mode {render_mode!r}; allowed: {', '.join(self.metadata['render_modes'])} (or None)")
        self.render_mode = render_mode
        self.gait = load_gait(gait)
        if robot is not None and robot != self.gait.robot:
            mine = [g for g in gait_names() if robot in robot_names() and load_gait(g).robot == robot]
            raise ReproError(f"gait '{gait}' is for robot '{self.gait.robot}', not '{robot}'; leave robot out (the "
                             f"robot follows the gait) or pass a gait of '{robot}'{': ' + ', '.join(mine) if mine else ''}")
        self.robot = load_robot(self.gait.robot)
        self.method = get_method(method)
        self.reward_mix = load_mix(reward or self.gait.reward)
        if period_scale <= 0.0 or amplitude_scale < 0.0:
            raise ReproError(f"period_scale must be > 0 and amplitude_scale >= 0, got {period_scale}, {amplitude_scale}")
        self.period_scale = period_scale
        self.amplitude_scale = amplitude_scale
        self.max_steps = max_steps
        n = self.robot.n_joints
        if observation not in OBSERVATIONS:
            raise ReproError(f"observation {observation!r}{closest(observation, OBSERVATIONS)}; allowed: {', '.join(OBSERVATIONS)}")
        self.observation = observation
        if isinstance(k_b, (list, tuple, np.ndarray)) and len(k_b) not in (1, n):
            raise ReproError(f"k_b has {len(k_b)} values; allowed: one number, or one per joint of robot "
                             f"'{self.robot.name}' ({n}: {', '.join(self.robot.joint_names)})")
        gain = feedback_gain(self.method, joint_ratios(self.robot, k_b, k_b_joints), n)
        if self.method.uses_feedforward:
            gain = gain * self.gait.feedback_weights
        # theta_ref of every step of an episode, computed once: each step needs it twice (its own
        # feedforward, the next observation's), ~10 % of a training step when evaluated each time
        table_steps = MAX_EPISODE_STEPS if max_steps is None else max_steps
        self._reference_table = self.gait.reference(np.arange(table_steps + 1) * CONTROL_DT_S, period_scale, amplitude_scale)
        self.legs = legs(self.robot)
        self._hip_pitch = [hip for _, hip, _ in self.legs]
        self._knee = [knee for _, _, knee in self.legs]
        self._swing_table = swinging(self.gait, self.robot, np.arange(table_steps + 1) * CONTROL_DT_S, period_scale)
        self._leg_angle = np.zeros(len(self.legs))
        self.actions = ActionPath(self.method, gain, self.robot.lower_rad, self.robot.upper_rad,
                                  self._action_origin(action_origin))
        self._heading_deg = 0.0
        self.sim = Simulation(self.robot, fixed_base=fixed_base, start_pose_rad=self._reference(0))
        obs_size = (10 if observation == "paper" else 5) + 2 * n + (n if self.method.reference_in_observation else 0)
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
        rpy = p.getEulerFromQuaternion(state.base_quat)
        body = [state.base_quat, omega_body, v_body] if self.observation == "paper" else [rpy[:2], omega_body]
        parts = [*body, state.theta, state.theta_dot]
        if self.method.reference_in_observation:
            parts.append(theta_ref)
        obs = np.concatenate(parts).astype(np.float32)
        rpy_deg = np.degrees(rpy)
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
        return self.observe()

    def observe(self) -> tuple[np.ndarray, dict[str, Any]]:
        """The observation of the world as it is now (also after something moved the robot from
        outside, as repro.sim.online does); the next step's leg angular velocity is measured from here."""
        obs, info = self._observe(self._reference(self.steps))
        self._leg_angle = self.leg_angles(info["theta"])
        return obs, info

    @property
    def reset_pose(self) -> np.ndarray:
        """Where every episode starts (paper frame, rad): the gait's first reference pose."""
        return self._reference(0)

    def leg_angles(self, theta: np.ndarray) -> np.ndarray:
        """theta_leg = theta_hip_pitch + theta_knee / 2 per leg (rad, paper frame): the pitch of the
        virtual leg from hip to foot, 0 with the foot under the hip, positive with it behind."""
        return theta[self._hip_pitch] + theta[self._knee] / 2.0

    def _swinging(self, step: int) -> np.ndarray:
        """Which legs the feedforward swings during control step `step` (from t = step dt)."""
        if step < len(self._swing_table):
            return self._swing_table[step]
        return swinging(self.gait, self.robot, np.array([step * CONTROL_DT_S]), self.period_scale)[0]

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        theta_ref_now = self._reference(self.steps)
        a_ff = angle_to_action(theta_ref_now, self.robot.lower_rad, self.robot.upper_rad)
        a, theta_cmd = self.actions.step(np.asarray(action, dtype=float), a_ff)
        self.sim.step(theta_cmd)
        swing = self._swinging(self.steps)
        self.steps += 1
        obs, info = self._observe(self._reference(self.steps))
        leg_angle = self.leg_angles(info["theta"])
        leg_omega = (leg_angle - self._leg_angle) / CONTROL_DT_S
        self._leg_angle = leg_angle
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
                leg_omega=leg_omega,
                leg_swing=swing,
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


def make_a1(gait: str | None = None, max_steps: int | None = None, robot: str | None = None,
            **kwargs: Any) -> InstructionEnv:
    """Entry point of repro/A1-v0 (registered in repro/__init__.py): InstructionEnv's keywords. The robot
    follows the gait; without a gait, `robot`'s stepping gait (default a1). Its episodes end by the
    TimeLimit of the registered max_episode_steps alone, so `gymnasium.make(..., max_episode_steps=N)`
    sets their length; max_steps adds the env's own."""
    return _registered("a1", gait, max_steps, robot, kwargs)


def make_biped(gait: str | None = None, max_steps: int | None = None, robot: str | None = None,
               **kwargs: Any) -> InstructionEnv:
    """Entry point of repro/Biped-v0: as make_a1, default robot biped."""
    return _registered("biped", gait, max_steps, robot, kwargs)


def _registered(default_robot: str, gait: str | None, max_steps: int | None, robot: str | None,
                kwargs: dict[str, Any]) -> InstructionEnv:
    """A registered id's env: only InstructionEnv's own keywords (a typo is named with the closest one,
    not a TypeError); without a gait, the stepping gait of `robot` (or of the id's robot)."""
    import inspect

    allowed = [name for name in inspect.signature(InstructionEnv).parameters if name not in ("gait", "max_steps")]
    for key in kwargs:
        if key not in allowed:
            raise ReproError(f"unknown keyword {key!r}{closest(str(key), allowed)}; allowed: gait, max_steps, "
                             f"{', '.join(allowed)}")
    if gait is None:
        _name("robot", robot, optional=True)
        gait = f"{robot or default_robot}_stepping"
        if robot is not None and gait not in gait_names():
            load_robot(robot)  # an unknown robot: named with the robots there are
            raise ReproError(f"robot '{robot}' has no gait '{gait}' to make without a gait; pass gait=, one of "
                             f"{', '.join(g for g in gait_names() if load_gait(g).robot == robot)}")
    return InstructionEnv(gait=gait, max_steps=max_steps, robot=robot, **kwargs)

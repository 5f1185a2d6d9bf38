"""Online learning without resets (paper Sec. VI.B): one robot, one world, intermittent episodes.

An episode is `learn_steps` control steps in which the policy acts (a = a_ff + k_b a_fb), then
`update_steps` + `recover_steps` on the feedforward alone (a_fb held at 0) while PPO updates and the
robot recovers. The world is never reset: reset() only advances it through that feedforward-only
stretch (before the first episode: `start_steps` of it from the standing pose, so learning starts
from stepping in place) and returns the observation there. step() truncates at `learn_steps` and
never terminates: a fall (|pitch| or |roll| beyond the env's FALL_DEG, or a numerical blow-up) is an
event, counted, and the robot is put back upright, at rest in its reset pose, where it was and facing
where it faced; the gait's phase runs on. Every control step, learning or not, is simulated time.
"""

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
import pybullet as p

from repro.sim.env import InstructionEnv
from repro.sim.robots import CONTROL_DT_S


@dataclass(frozen=True)
class Schedule:
    """One online episode in control steps (RunSettings.online; the spec states them in seconds)."""

    learn_steps: int
    update_steps: int
    recover_steps: int
    start_steps: int

    @property
    def feedforward_steps(self) -> int:
        """Between two learning stretches: the update, then the recovery."""
        return self.update_steps + self.recover_steps


@dataclass
class Episode:
    """What one episode measured: its learning stretch and the feedforward-only stretch after it."""

    reward: float = 0.0
    yaw_rate_sum: float = 0.0  # rad/s, summed over the learning steps (world z, left positive)
    start_xy: np.ndarray = field(default_factory=lambda: np.zeros(2))
    end_xy: np.ndarray = field(default_factory=lambda: np.zeros(2))
    steps: int = 0
    falls_learning: int = 0
    falls_feedforward: int = 0


@dataclass
class World:
    """The robot's state between episodes, what a resumed run restarts from (a checkpoint's world.json)."""

    base_pos: list[float]
    base_quat: list[float]
    base_lin_vel: list[float]
    base_ang_vel: list[float]
    joint_pos: list[float]  # URDF frame, as PyBullet holds them
    joint_vel: list[float]
    gait_step: int  # the feedforward's phase: control steps since the start
    sim_steps: int  # simulated control steps so far, learning or not
    falls: int
    heading0: float  # yaw at the start (rad): "forward" is along it
    start_xy: list[float]


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    return p.getQuaternionFromEuler((0.0, 0.0, yaw))


class OnlineEnv(gym.Env):
    """An InstructionEnv (made with max_steps=None) learned on without resets; see the module docstring."""

    def __init__(self, env: InstructionEnv, schedule: Schedule) -> None:
        if env.max_steps is not None:
            raise ValueError("OnlineEnv needs an InstructionEnv with max_steps=None: it keeps the time itself")
        self.env = env
        self.schedule = schedule
        self.observation_space, self.action_space = env.observation_space, env.action_space
        self.started = False
        self.falls = 0
        self.sim_steps = 0
        self.heading0 = 0.0
        self.origin_xy = np.zeros(2)
        self.episode = Episode()
        self.finished: list[Episode] = []  # episodes whose feedforward stretch is over, drained by the trainer
        self._stand_z = 0.0
        self._zero = np.zeros(env.action_space.shape)

    # --- the gymnasium interface ---------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """The first call stands the robot up and steps it in place for start_steps; each later one
        walks it on the feedforward through the update and the recovery. Then a new episode starts."""
        if not self.started:
            obs, info = self.env.reset(seed=seed)
            self.started = True
            self._stand_z = float(info["base_pos"][2])
            self.heading0 = float(np.radians(info["rpy_deg"][2]))
            self.origin_xy = info["base_pos"][:2].copy()
            obs, info = self._feedforward(self.schedule.start_steps, None)
        else:
            obs, info = self._feedforward(self.schedule.feedforward_steps, self.episode)
            self.finished.append(self.episode)
        self.env.actions.reset()  # the feedback starts from 0, as it has been during the feedforward stretch
        self.episode = Episode(start_xy=info["base_pos"][:2].copy())
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, fallen, _, info = self.env.step(action)
        self.sim_steps += 1
        episode = self.episode
        episode.steps += 1
        episode.reward += reward
        episode.yaw_rate_sum += float(info["omega_world"][2])
        if fallen:
            episode.falls_learning += 1
            obs, upright = self._set_upright(info)
            info = {**info, **upright}  # the step's own keys (failure, terms, a) stay: training reads them at an episode's end
        episode.end_xy = info["base_pos"][:2].copy()
        return obs, reward, False, episode.steps >= self.schedule.learn_steps, info

    def close(self) -> None:
        self.env.close()

    # --- what happens between episodes ---------------------------------------------------------

    def _feedforward(self, steps: int, episode: Episode | None) -> tuple[np.ndarray, dict[str, Any]]:
        """`steps` control steps with a_fb at 0 (the filter reset, then fed zeros: it stays 0)."""
        self.env.actions.reset()
        obs, info = self.env.observe()
        for _ in range(steps):
            obs, _, fallen, _, info = self.env.step(self._zero)
            self.sim_steps += 1
            if fallen:
                if episode is not None:
                    episode.falls_feedforward += 1
                obs, info = self._set_upright(info)
        return obs, info

    def _set_upright(self, info: dict[str, Any]) -> tuple[np.ndarray, dict[str, Any]]:
        """Count a fall; put the robot back at rest in its reset pose, upright, at its x, y and heading."""
        self.falls += 1
        sim = self.env.sim
        x, y = info["base_pos"][:2]
        yaw = float(np.radians(info["rpy_deg"][2]))
        reset_pose = self.env.reset_pose + sim.robot.urdf_offset_rad
        for joint_id, angle in zip(sim.joint_ids, reset_pose):
            p.resetJointState(sim.robot_id, joint_id, float(angle), 0.0, physicsClientId=sim.client)
        p.resetBasePositionAndOrientation(sim.robot_id, [x, y, self._stand_z], yaw_quaternion(yaw),
                                          physicsClientId=sim.client)
        p.resetBaseVelocity(sim.robot_id, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=sim.client)
        self.env.actions.reset()
        return self.env.observe()

    # --- measuring and resuming -----------------------------------------------------------------

    def forward_m(self, episode: Episode) -> float:
        """The episode's displacement while learning along the heading the run started with (m)."""
        heading = np.array([np.cos(self.heading0), np.sin(self.heading0)])
        return float((episode.end_xy - episode.start_xy) @ heading)

    def world(self) -> World:
        sim = self.env.sim
        c = sim.client
        pos, quat = p.getBasePositionAndOrientation(sim.robot_id, physicsClientId=c)
        lin, ang = p.getBaseVelocity(sim.robot_id, physicsClientId=c)
        joints = p.getJointStates(sim.robot_id, sim.joint_ids, physicsClientId=c)
        return World(list(pos), list(quat), list(lin), list(ang), [s[0] for s in joints], [s[1] for s in joints],
                     self.env.steps, self.sim_steps, self.falls, self.heading0, self.episode.start_xy.tolist())

    def restore(self, world: World) -> np.ndarray:
        """Continue from a saved world: the robot's pose, velocities and gait phase as they were (the
        contact solver's warm start is not saved, so the continuation is close to, not bit for bit,
        the uninterrupted run's). Returns the observation there, the next episode's first."""
        if not self.started:
            _, info = self.env.reset()
            self._stand_z = float(info["base_pos"][2])
            self.started = True
        sim = self.env.sim
        c = sim.client
        p.resetBasePositionAndOrientation(sim.robot_id, world.base_pos, world.base_quat, physicsClientId=c)
        p.resetBaseVelocity(sim.robot_id, world.base_lin_vel, world.base_ang_vel, physicsClientId=c)
        for joint_id, angle, speed in zip(sim.joint_ids, world.joint_pos, world.joint_vel):
            p.resetJointState(sim.robot_id, joint_id, angle, speed, physicsClientId=c)
        self.env.steps, self.sim_steps, self.falls, self.heading0 = world.gait_step, world.sim_steps, world.falls, world.heading0
        self.env.actions.reset()
        self.episode = Episode(start_xy=np.array(world.start_xy))
        return self.env.observe()[0]

    @property
    def sim_minutes(self) -> float:
        return self.sim_steps * CONTROL_DT_S / 60.0

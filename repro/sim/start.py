"""Varied starts for replays: the reset pose with each joint moved by a small seeded amount.

The environment always starts from the same pose (InstructionEnv.reset), which is what training and
the run keys rely on; a replay that measures what a policy learned should not hang on that one
start, so repro.analysis.evaluate can move the joints after the reset, from outside, as
repro.sim.online moves a fallen robot. The environment itself is unchanged.
"""

from typing import Any

import numpy as np
import pybullet as p

from repro.sim.env import InstructionEnv


def vary_start(env: InstructionEnv, seed: int, spread_rad: float) -> tuple[np.ndarray, dict[str, Any]]:
    """Move every joint of the just-reset robot by U(-spread, +spread) rad (seeded), at rest, and return
    the observation of that start. Seed and spread fix the start: replays stay reproducible."""
    sim = env.sim
    rng = np.random.default_rng(seed)
    pose = env.reset_pose + rng.uniform(-spread_rad, spread_rad, len(sim.joint_ids)) + sim.robot.urdf_offset_rad
    for joint_id, angle in zip(sim.joint_ids, pose):
        p.resetJointState(sim.robot_id, joint_id, float(angle), 0.0, physicsClientId=sim.client)
    return env.observe()

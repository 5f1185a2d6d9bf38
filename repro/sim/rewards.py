"""Reward terms of the paper (Section IV.D) and the named mixes of Table I (repro/data/rewards.toml).

Angles enter in degrees where the paper says so; velocities in m/s in the robot's heading frame
(forward = along the body's yaw heading, lateral = left, vertical = world up). The online-learning
terms (paper Sec. VI.B) read only what the real robot measures: the IMU's yaw rate and the legs'
encoder angles.
"""

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Callable

import numpy as np

from repro import paths
from repro.errors import ReproError
from repro.tomlfile import closest, expect_number, read_toml

REWARDS_FILE = paths.DATA_DIR / "rewards.toml"
ONLY_POSITIVE = "only_positive"  # a mix's setting, not a term


@dataclass(frozen=True)
class RewardInputs:
    """What the terms read after one control step."""

    theta_deg: np.ndarray
    theta_ref_deg: np.ndarray
    rpy_deg: np.ndarray  # roll, pitch, yaw
    v_heading: np.ndarray  # forward, lateral, vertical (m/s)
    sync_pairs: tuple[tuple[int, int], ...]
    fallen: bool
    yaw_rate: float = 0.0  # world z angular velocity (rad/s)
    yaw_from_heading_deg: float = 0.0  # yaw minus a heading that follows it slowly (env.HEADING_FOLLOW)
    # per leg (env.legs order): d(theta_hip_pitch + theta_knee / 2)/dt over the step (rad/s), and
    # whether the feedforward swings the leg during it (a gait segment moving its joints is active)
    leg_omega: np.ndarray = field(default_factory=lambda: np.zeros(0))
    leg_swing: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))


def mimic(x: RewardInputs) -> float:
    return 1.2 - 0.02 * float(np.abs(x.theta_deg - x.theta_ref_deg).sum())


def alive(x: RewardInputs) -> float:
    return 0.0 if x.fallen else 1.0


def balance(x: RewardInputs) -> float:
    return -0.1 * float(np.abs(x.rpy_deg).sum())


def balance_pitch_roll(x: RewardInputs) -> float:
    """The balance term without yaw: nothing terminates yaw, so an absolute yaw penalty charges a
    drift that grows with episode age (docs/fidelity.md)."""
    roll, pitch, _ = x.rpy_deg
    return -0.1 * (abs(float(roll)) + abs(float(pitch)))


def yaw_heading(x: RewardInputs) -> float:
    """Yaw relative to a heading that follows it slowly: punishes turning, not having turned."""
    return -0.1 * abs(x.yaw_from_heading_deg)


def yaw_rate(x: RewardInputs) -> float:
    return -abs(x.yaw_rate)


def yaw_rate_left(x: RewardInputs) -> float:
    """Sec. VI.B's turning reward: the yaw rate the IMU measures (rad/s, left = counter-clockwise positive)."""
    return x.yaw_rate


def leg_sweep(x: RewardInputs) -> float:
    """Sec. VI.B's walking reward without velocity: r = w_sp1 + w_sp2 - w_sw1 - w_sw2 (rad/s), the
    leg angular velocities of the supporting legs minus those of the swinging legs. A positive
    w_leg moves the foot backward, so support legs sweeping back and swing legs reaching forward
    walk the body forward."""
    return float(x.leg_omega[~x.leg_swing].sum() - x.leg_omega[x.leg_swing].sum())


def fall(x: RewardInputs) -> float:
    """A termination penalty: -1 on the step that falls (its weight sets the size)."""
    return -1.0 if x.fallen else 0.0


def velocity_step(x: RewardInputs) -> float:
    forward, lateral, vertical = x.v_heading
    return -abs(forward) - abs(lateral) - abs(vertical)


def velocity_walk(x: RewardInputs) -> float:
    forward, lateral, vertical = x.v_heading
    return forward - abs(lateral) - abs(vertical)


def velocity_jump(x: RewardInputs) -> float:
    forward, lateral, vertical = x.v_heading
    return forward - abs(lateral) + abs(vertical)


def sync(x: RewardInputs) -> float:
    return -0.05 * float(sum(abs(x.theta_deg[left] - x.theta_deg[right]) for left, right in x.sync_pairs))


TERMS: dict[str, Callable[[RewardInputs], float]] = {
    f.__name__: f for f in (mimic, alive, balance, velocity_step, velocity_walk, velocity_jump, sync,
                            balance_pitch_roll, yaw_heading, yaw_rate, fall, yaw_rate_left, leg_sweep)
}


@dataclass(frozen=True)
class RewardMix:
    """A named weighted sum of terms."""

    name: str
    weights: tuple[tuple[str, float], ...]
    only_positive: bool = False  # the total clipped at 0 (legged_gym's only_positive_rewards)

    def __call__(self, x: RewardInputs) -> tuple[float, dict[str, float]]:
        """Total reward and each term's (unweighted) value, keyed 'r_<term>'."""
        terms = {f"r_{name}": TERMS[name](x) for name, _ in self.weights}
        total = sum(weight * terms[f"r_{name}"] for name, weight in self.weights)
        return (max(total, 0.0) if self.only_positive else total), terms


@lru_cache(maxsize=1)
def _mixes() -> dict[str, RewardMix]:
    raw = read_toml(REWARDS_FILE)
    mixes = {}
    for name, table in raw.items():
        where = f"{REWARDS_FILE}: [{name}]"
        if not isinstance(table, dict) or not table:
            raise ReproError(f"{where}: a mix must be a non-empty table of term = weight")
        table = dict(table)
        only_positive = table.pop(ONLY_POSITIVE, False)
        if not isinstance(only_positive, bool):
            raise ReproError(f"{where}: key '{ONLY_POSITIVE}' = {only_positive!r}; allowed: true or false")
        for term, weight in table.items():
            if term not in TERMS:
                raise ReproError(f"{where}: unknown term '{term}'{closest(term, TERMS)}; terms: {', '.join(TERMS)}")
            expect_number(where, term, weight)
        mixes[name] = RewardMix(name, tuple((term, float(w)) for term, w in table.items()), only_positive)
    return mixes


def mix_names() -> list[str]:
    return sorted(_mixes())


def load_mix(name: str) -> RewardMix:
    mixes = _mixes()
    if name not in mixes:
        raise ReproError(f"unknown reward mix '{name}'{closest(name, mixes)}; mixes: {', '.join(sorted(mixes))}")
    return mixes[name]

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
from pydantic import ConfigDict, model_validator

from repro import paths
from repro.errors import ReproError
from repro.schema import Number, Table, load_table
from repro.tomlfile import closest

REWARDS_FILE = paths.DATA_DIR / "rewards.toml"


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


class MixTable(Table):
    """One [NAME] table of rewards.toml: term = weight, for terms of TERMS, summed in the order written."""

    model_config = ConfigDict(extra="allow")
    __pydantic_extra__: dict[str, Number]
    only_positive: bool = False

    @model_validator(mode="after")
    def _known_terms(self) -> "MixTable":
        terms = self.model_extra or {}
        unknown = [term for term in terms if term not in TERMS]
        if unknown or not terms:
            said = f"unknown term '{unknown[0]}'{closest(unknown[0], TERMS)}" if unknown else "no term"
            raise ValueError(f"{said}; terms: {', '.join(TERMS)} (term = weight)")
        return self


class MixesFile(Table):
    """repro/data/rewards.toml: one table a mix, its name the table's."""

    model_config = ConfigDict(extra="allow")
    __pydantic_extra__: dict[str, MixTable]


@lru_cache(maxsize=1)
def _mixes() -> dict[str, RewardMix]:
    mixes: dict[str, MixTable] = load_table(MixesFile, REWARDS_FILE).model_extra or {}
    return {name: RewardMix(name, tuple((mix.model_extra or {}).items()), mix.only_positive) for name, mix in mixes.items()}


def mix_names() -> list[str]:
    return sorted(_mixes())


def load_mix(name: str) -> RewardMix:
    mixes = _mixes()
    if name not in mixes:
        raise ReproError(f"unknown reward mix '{name}'{closest(name, mixes)}; mixes: {', '.join(sorted(mixes))}")
    return mixes[name]

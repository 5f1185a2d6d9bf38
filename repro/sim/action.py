"""The action path of the paper (Eqs. 6-8) and the four methods as settings, not classes.

IML / IML-RO:  a = a_fb                    (feedforward only in the mimic reward; with the action
                                           origin at the reset pose, a = a_pose + a_fb)
INL / INL-RO:  a = a_ff + k_b * a_fb       (k_b scalar or per joint, in [0, 2])
"-RO" adds theta_ref to the observation (Eq. 5). a_fb is the low-pass filtered actor output (Eq. 6),
reset to 0 at every episode start; the saturated action maps to the commanded angle (Eq. 8).
Names: a feedback ratio (k_b) is what a run sets, one number or one per joint, some of them by joint
kind or name (k_b_joints, repro.sim.robots.joint_ratios); the gain per joint is what multiplies a_fb
here: the ratios (times the gait's feedback weights) for INL, 1 for IML, whose action is a_fb itself.
"""

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from repro.errors import ReproError
from repro.sim.feedforward import action_to_angle
from repro.tomlfile import closest

FILTER_KEEP = 0.9  # Eq. (6): a_fb = 0.9 a_fb_last + 0.1 a_nn
# Where IML's a_fb = 0 points: Eq. (8)'s middle of every joint range (the paper as written), or the
# reset pose, so that an untrained IML policy holds the pose it starts in (legged_gym's default
# joint positions). The paper does not say; docs/fidelity.md.
ACTION_ORIGINS = ("range_middle", "reset_pose")
OBSERVATIONS = ("paper", "onboard")  # Eq. (4) as in Secs. IV-V; Sec. VI's for the real robot (roll, pitch, no linear velocity)
K_B_RANGE = (0.0, 2.0)  # paper Sec. IV.C: a_ff and a_fb are both in [-1, 1], so k_b in [0, 2]
K_B_ALLOWED = f"a finite number in [{K_B_RANGE[0]}, {K_B_RANGE[1]}] (paper Eq. 7)"


@dataclass(frozen=True)
class Method:
    """How the action and observation are formed."""

    name: str
    uses_feedforward: bool
    reference_in_observation: bool


METHODS = {
    "IML": Method("IML", uses_feedforward=False, reference_in_observation=False),
    "IML-RO": Method("IML-RO", uses_feedforward=False, reference_in_observation=True),
    "INL": Method("INL", uses_feedforward=True, reference_in_observation=False),
    "INL-RO": Method("INL-RO", uses_feedforward=True, reference_in_observation=True),
}


def get_method(name: str) -> Method:
    if name not in METHODS:
        raise ReproError(f"unknown method '{name}'{closest(name, METHODS)}; methods: {', '.join(METHODS)}")
    return METHODS[name]


def feedback_ratio(value: Any) -> float:
    """`value` as a feedback ratio k_b of Eq. (7): a real number (not a bool, not a string) in K_B_RANGE;
    else ValueError saying what is allowed. The one statement of the range: specs, the env's keywords
    and the gains below all check with it."""
    real = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))
    try:  # a whole number beyond float's range is no finite number
        number = float(value) if real else math.nan
    except OverflowError:
        number = math.inf
    if not (math.isfinite(number) and K_B_RANGE[0] <= number <= K_B_RANGE[1]):
        raise ValueError(K_B_ALLOWED)
    return number


def feedback_gain(method: Method, ratios: float | np.ndarray, n_joints: int) -> np.ndarray:
    """The gain per joint that multiplies a_fb (Eq. 7): the feedback ratios for INL, each in K_B_RANGE;
    1 for IML, whose action is a_fb itself (its ratios play no part)."""
    if not method.uses_feedforward:
        return np.ones(n_joints)
    gain = np.broadcast_to(np.asarray(ratios, dtype=float), (n_joints,)).copy()
    for value in dict.fromkeys(gain.tolist()):  # named by value, not as the per-joint array the env hands in
        try:
            feedback_ratio(value)
        except ValueError:
            raise ReproError(f"k_b = {value:g}; allowed: {K_B_ALLOWED}") from None
    return gain


class ActionPath:
    """Stateful Eqs. (6)-(8): call `reset()` at episode start, `step()` once per control step."""

    def __init__(self, method: Method, gain: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 origin: np.ndarray | None = None) -> None:
        self.method = method
        self.gain = gain  # per joint, on a_fb (feedback_gain)
        self.lower = lower
        self.upper = upper
        self.a_fb = np.zeros_like(lower)
        self.origin = np.zeros_like(lower) if origin is None else origin  # IML's a at a_fb = 0

    def reset(self) -> None:
        self.a_fb = np.zeros_like(self.lower)

    def step(self, a_nn: np.ndarray, a_ff: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Filter the actor output, combine with the feedforward; returns (saturated a, theta_cmd)."""
        self.a_fb = FILTER_KEEP * self.a_fb + (1.0 - FILTER_KEEP) * np.clip(a_nn, -1.0, 1.0)
        a = self.gain * self.a_fb + (a_ff if self.method.uses_feedforward else self.origin)
        a = np.clip(a, -1.0, 1.0)
        return a, action_to_angle(a, self.lower, self.upper)

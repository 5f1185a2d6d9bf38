"""The action path of the paper (Eqs. 6-8) and the four methods as settings, not classes.

IML / IML-RO:  a = a_fb                    (feedforward only in the mimic reward; with the action
                                           origin at the reset pose, a = a_pose + a_fb)
INL / INL-RO:  a = a_ff + k_b * a_fb       (k_b scalar or per joint, in [0, 2])
"-RO" adds theta_ref to the observation (Eq. 5). a_fb is the low-pass filtered actor output (Eq. 6),
reset to 0 at every episode start; the saturated action maps to the commanded angle (Eq. 8).
"""

from dataclasses import dataclass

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


def feedback_gain(method: Method, k_b: float | np.ndarray, n_joints: int) -> np.ndarray:
    """Per-joint k_b of Eq. (7); IML's action is a_fb itself, i.e. gain 1."""
    gain = np.broadcast_to(np.asarray(k_b, dtype=float), (n_joints,)).copy() if method.uses_feedforward else np.ones(n_joints)
    low, high = K_B_RANGE
    bad = [float(g) for g in gain if not (np.isfinite(g) and low <= g <= high)]
    if bad:  # named by value, not as the per-joint array the env hands in
        shown = ", ".join(f"{b:g}" for b in dict.fromkeys(bad))
        raise ReproError(f"k_b = {shown} is outside the allowed range [0, 2] (paper Eq. 7)")
    return gain


class ActionPath:
    """Stateful Eqs. (6)-(8): call `reset()` at episode start, `step()` once per control step."""

    def __init__(self, method: Method, k_b: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 origin: np.ndarray | None = None) -> None:
        self.method = method
        self.k_b = k_b
        self.lower = lower
        self.upper = upper
        self.a_fb = np.zeros_like(lower)
        self.origin = np.zeros_like(lower) if origin is None else origin  # IML's a at a_fb = 0

    def reset(self) -> None:
        self.a_fb = np.zeros_like(self.lower)

    def step(self, a_nn: np.ndarray, a_ff: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Filter the actor output, combine with the feedforward; returns (saturated a, theta_cmd)."""
        self.a_fb = FILTER_KEEP * self.a_fb + (1.0 - FILTER_KEEP) * np.clip(a_nn, -1.0, 1.0)
        a = self.k_b * self.a_fb + (a_ff if self.method.uses_feedforward else self.origin)
        a = np.clip(a, -1.0, 1.0)
        return a, action_to_angle(a, self.lower, self.upper)

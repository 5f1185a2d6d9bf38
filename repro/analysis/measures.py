"""What a replayed episode did, from its per-step trajectory: the behaviour measures the claims use.

A training curve's reward mixes what the robot does with the exploration noise it was trained
under; these numbers say what it does. Each is a plain function of arrays logged every control step
(base position and yaw, each foot's height and contact), so tests/test_measures.py checks each on
scripted motions (standing, stepping in place, walking, falling). The claims file
(repro/data/claims.toml) names them by the keys of `MEASURES`.
"""

from dataclasses import dataclass

import numpy as np

MIN_AIR_STEPS = 3  # a touchdown counts after >= 3 control steps (30 ms) off the ground: contact chatter is no step


@dataclass(frozen=True)
class Trajectory:
    """One episode, one row per control step."""

    dt_s: float
    base_xy: np.ndarray  # (T, 2) world x, y of the base (m); row 0 is the start, before the first step
    yaw_rad: np.ndarray  # (T,) body yaw
    feet_z: np.ndarray  # (T, F) world z of each foot (m)
    contact: np.ndarray  # (T, F) bool: the foot touches the ground
    fell: bool  # the episode ended by a fall (not by its time limit)

    @property
    def length(self) -> int:
        return len(self.yaw_rad)


def own_heading(t: Trajectory) -> float:
    """The episode's own heading: the circular mean of the body yaw over its steps (rad)."""
    return float(np.arctan2(np.sin(t.yaw_rad).mean(), np.cos(t.yaw_rad).mean()))


def distance_m(t: Trajectory) -> float:
    """Base displacement from start to end along the episode's own heading (m): a robot that turned
    and walks straight on is measured along where it walks, one that only drifts sideways gets ~0."""
    heading = own_heading(t)
    return float((t.base_xy[-1] - t.base_xy[0]) @ np.array([np.cos(heading), np.sin(heading)]))


def foot_lift_cm(t: Trajectory) -> float:
    """Mean over the feet of each foot's height range (95th - 5th percentile), cm: steps or stands."""
    spread = np.percentile(t.feet_z, 95, axis=0) - np.percentile(t.feet_z, 5, axis=0)
    return 100.0 * float(spread.mean())


def flight_pct(t: Trajectory) -> float:
    """Share of steps with no foot on the ground (%): a jump, hop or pronk has flight, a walk none."""
    return 100.0 * float(np.mean(~np.asarray(t.contact, dtype=bool).any(axis=1)))


def min_foot_air_pct(t: Trajectory) -> float:
    """Share of steps off the ground of the foot that is off it least (%): 0 when one foot never lifts
    (standing still), 30-48% for the stepping feedforward."""
    return 100.0 * float(np.min(np.mean(~np.asarray(t.contact, dtype=bool), axis=0)))


def touchdowns(t: Trajectory) -> list[tuple[int, int]]:
    """(step, foot) of every touchdown after at least MIN_AIR_STEPS steps in the air, in time order."""
    contact = np.asarray(t.contact, dtype=bool)
    events = []
    for foot in range(contact.shape[1]):
        air = 0
        for step, down in enumerate(contact[:, foot]):
            if down and air >= MIN_AIR_STEPS:
                events.append((step, foot))
            air = 0 if down else air + 1
    return sorted(events)


def touchdown_hz(t: Trajectory) -> float:
    """Touchdowns per second of the foot that steps least: 0 when any foot never lifts and lands
    (standing still, or dragging one leg); about 1 / period for every foot of a gait that steps."""
    counts = np.zeros(np.shape(t.contact)[1])
    for _, foot in touchdowns(t):
        counts[foot] += 1
    return float(counts.min() / (t.length * t.dt_s))


def alternation(t: Trajectory) -> float:
    """Share of touchdowns whose previous touchdown was by another foot (0-1; nan with fewer than 2):
    1 for a biped stepping left-right, 0 for one foot tapping while the other stands."""
    feet = [foot for _, foot in touchdowns(t)]
    if len(feet) < 2:
        return float("nan")
    return float(np.mean([a != b for a, b in zip(feet, feet[1:])]))


MEASURES = {  # name in the claims file and replay CSV -> (function, what it is)
    "length": (lambda t: float(t.length), "episode length in control steps (falls end it early)"),
    "distance_m": (distance_m, "base displacement along the episode's own heading (m)"),
    "foot_lift_cm": (foot_lift_cm, "mean over feet of the foot's height range, 95th - 5th percentile (cm)"),
    "flight_pct": (flight_pct, "share of steps with no foot on the ground (%)"),
    "min_foot_air_pct": (min_foot_air_pct, "share of steps in the air of the least-lifted foot (%)"),
    "touchdown_hz": (touchdown_hz, "touchdowns per second of the foot that steps least (Hz)"),
    "alternation": (alternation, "share of touchdowns following another foot's (0-1)"),
}


def measure_all(t: Trajectory) -> dict[str, float]:
    """Every measure of one episode, by name."""
    return {name: fn(t) for name, (fn, _) in MEASURES.items()}

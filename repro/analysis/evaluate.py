"""`repro evaluate`: what one episode of a gait earns, term by term, with or without a policy.

The training curves say how the return moved; this says why. It replays a gait (its feedforward
alone, or a trained policy.zip in the env of its run) and prints each episode's
length, whether it fell, its return split into the reward terms, and the distance walked.
`noise` draws actions as training explores (the policy's own Gaussian; without a policy, the
untrained policy's: INL at k_b 0.5 or `k_b`, feedback of mean 0 and the initial std of
repro/data/ppo.toml or `std`), which shows whether the per-step reward under exploration is
negative, so that a shorter episode pays more.
"""

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from repro.analysis.measures import Trajectory, measure_all
from repro.errors import ReproError
from repro.rl.policy import UNTRAINED, load_policy, run_settings
from repro.sim.build import gait_env, make_env
from repro.sim.env import InstructionEnv
from repro.sim.robots import CONTROL_DT_S


@dataclass(frozen=True)
class Episode:
    length: int
    fell: bool  # terminated (pitch or roll beyond 10 degrees), not truncated at max_steps
    episode_return: float
    terms: dict[str, float]  # the return split into the reward terms (their sums over the episode)
    mean_forward_speed_m_s: float  # along the gait's heading
    distance_m: float  # base displacement along x from the start
    mean_abs_rpy_deg: tuple[float, float, float]  # |roll|, |pitch|, |yaw| averaged over the steps: the balance term's parts
    foot_lift_cm: float  # median over the feet of each foot's height range (95th - 5th percentile): steps or stands
    flight_pct: float  # share of steps with no foot on the ground: a jump, a hop or a pronk has flight, a walk none
    min_foot_air_pct: float  # the share of steps off the ground of the foot that is off it least: 0 = one foot never lifts
    mean_joint_error_deg: float  # |theta - theta_ref| averaged over joints and steps: tracks the reference or not
    end_yaw_deg: tuple[float, float]  # body yaw and mean foot yaw at the end: feet turned with the body = slip
    measures: dict[str, float] = field(default_factory=dict)  # repro.analysis.measures of its trajectory


def run_episode(env: InstructionEnv, act: Callable[[np.ndarray], np.ndarray], seed: int = 0,
                start_spread_rad: float = 0.0) -> Episode:
    """One episode of `env` from reset(seed) with actions act(observation); with a start spread, from the
    reset pose with every joint moved by up to that much (repro.sim.start, seeded by `seed`)."""
    obs, info = env.reset(seed=seed)
    if start_spread_rad:
        from repro.sim.start import vary_start

        obs, info = vary_start(env, seed, start_spread_rad)
    start_x = float(info["base_pos"][0])
    total, length, terms, speeds, tilts, feet, contacts, errors = 0.0, 0, {}, [], [], [], [], []
    base_xy, yaws = [np.array(info["base_pos"][:2], dtype=float)], []
    while True:
        obs, reward, terminated, truncated, info = env.step(act(obs))
        total += reward
        length += 1
        for name, value in info.items():
            if name.startswith("r_"):
                terms[name[2:]] = terms.get(name[2:], 0.0) + float(value)
        speeds.append(info["v_heading"][0])
        tilts.append(np.abs(info["rpy_deg"]))
        feet.append(info["feet_z"])
        contacts.append(info["feet_contact"])
        errors.append(np.degrees(np.abs(info["theta"] - info["theta_ref"])).mean())
        base_xy.append(np.array(info["base_pos"][:2], dtype=float))
        yaws.append(np.radians(info["rpy_deg"][2]))
        if terminated or truncated:
            break
    roll, pitch, yaw = (float(v) for v in np.mean(tilts, axis=0))
    heights = np.asarray(feet)
    lift_cm = 100.0 * float(np.median(np.percentile(heights, 95, axis=0) - np.percentile(heights, 5, axis=0)))
    touching = np.asarray(contacts, dtype=bool)
    flight_pct = 100.0 * float(np.mean(~touching.any(axis=1)))
    min_foot_air_pct = 100.0 * float(np.min(np.mean(~touching, axis=0)))
    feet_yaw = float(np.degrees(np.mean(env.sim.feet_yaw())))
    trajectory = Trajectory(CONTROL_DT_S, np.array(base_xy), np.array(yaws), heights, touching, bool(terminated))
    return Episode(length, bool(terminated), total, terms, float(np.mean(speeds)),
                   float(info["base_pos"][0]) - start_x, (roll, pitch, yaw), lift_cm, flight_pct, min_foot_air_pct,
                   float(np.mean(errors)), (float(info["rpy_deg"][2]), feet_yaw), measure_all(trajectory))


def evaluate(gait: str, policy: Path | None = None, episodes: int = 1, noise: bool = False,
             max_steps: int | None = None, std: float | None = None, k_b: float | None = None,
             start_spread_rad: float = 0.0) -> list[Episode]:
    """`episodes` episodes (reset seeds 0, 1, ...) of the gait, deterministic unless `noise`;
    `std` and `k_b` set the untrained policy's exploration std (default: the initial std of
    ppo.toml) and feedback bound (default 0.5): how much its noise moves the robot. With a start
    spread, episode i starts from the reset pose moved by up to that much per joint (seed i)."""
    for flag, value, why in (("--std", std, "exploration noise"), ("--kb", k_b, "feedback bound")):
        if value is not None and (policy is not None or not noise):
            raise ReproError(f"{flag} {value:g} is the untrained policy's {why}: it needs --noise and no --policy "
                             "(a trained policy explores with its own std, within its run's k_b)")
    run = run_settings(gait, policy)
    overrides = {"max_steps": max_steps} if max_steps else {}
    if run is not None:
        env = make_env(run, **overrides)
    elif policy is not None or noise:
        env = gait_env(gait, **{**UNTRAINED, **({"k_b": k_b} if k_b is not None else {})}, **overrides)
    else:
        env = gait_env(gait, **overrides)  # the feedforward alone
    try:
        if policy is not None:
            model = load_policy(policy, env)
            model.set_random_seed(0)

            def act(obs: np.ndarray) -> np.ndarray:
                return model.predict(obs, deterministic=not noise)[0]
        elif noise:
            from repro.harness.spec import load_ppo_defaults

            std = float(np.exp(load_ppo_defaults()["log_std_init"])) if std is None else std
            rng = np.random.default_rng(0)

            def act(obs: np.ndarray) -> np.ndarray:
                return rng.normal(0.0, std, env.action_space.shape)
        else:
            def act(obs: np.ndarray) -> np.ndarray:
                return np.zeros(env.action_space.shape)
        return [run_episode(env, act, seed, start_spread_rad) for seed in range(episodes)]
    finally:
        env.close()


def table(episodes: list[Episode]) -> str:
    """Episodes as aligned text: one row each, the reward terms as columns (sum, and per step)."""
    names = sorted({name for e in episodes for name in e.terms})
    header = ["episode", "length", "fell", "return", *names, "distance_m", "speed_m_s", "|roll| |pitch| |yaw| deg",
              "foot_lift_cm", "flight_pct", "min_foot_air_pct", "joint_error_deg", "end yaw: body, feet deg"]
    rows = [[str(i), str(e.length), "yes" if e.fell else "no", f"{e.episode_return:.1f}",
             *(f"{e.terms.get(n, 0.0):.1f} ({e.terms.get(n, 0.0) / e.length:+.3f}/step)" for n in names),
             f"{e.distance_m:.2f}", f"{e.mean_forward_speed_m_s:.3f}",
             " ".join(f"{a:.1f}" for a in e.mean_abs_rpy_deg), f"{e.foot_lift_cm:.1f}", f"{e.flight_pct:.1f}",
             f"{e.min_foot_air_pct:.1f}", f"{e.mean_joint_error_deg:.1f}",
             " ".join(f"{a:.1f}" for a in e.end_yaw_deg)] for i, e in enumerate(episodes)]
    widths = [max(len(r[c]) for r in [header, *rows]) for c in range(len(header))]
    return "\n".join("  ".join(cell.rjust(w) for cell, w in zip(r, widths)) for r in [header, *rows])

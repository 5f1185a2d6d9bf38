"""The env of a run: the one place that turns a run's settings (RunSettings) into an InstructionEnv.

Training, online learning, replays, `repro evaluate`, the adaptation ranges, `repro render`, the
probe, the bench and the goldens build their envs here, so a setting that changes what a policy
observes or how its actions act (the observation, the per-joint ratios, the action origin) reaches
all of them, and a policy is replayed in the env it was trained in. What an evaluator may change
without changing what the policy meets is an override (EVALUATOR_KEYWORDS); a varied start is
made after reset (repro.sim.start). A gait played without a run has gait_env.
"""

from typing import Any

from repro.errors import ReproError
from repro.settings import RunSettings
from repro.sim.env import InstructionEnv
from repro.sim.online import OnlineEnv, Schedule

# how long an episode is, how it is shown, the feedforward's period and amplitude (Fig. 12), a hung robot
EVALUATOR_KEYWORDS = ("max_steps", "render_mode", "period_scale", "amplitude_scale", "fixed_base")


def _evaluator_overrides(overrides: dict[str, Any]) -> dict[str, Any]:
    """`overrides` if they are all EVALUATOR_KEYWORDS; a run's setting is a caller's bug (TypeError)."""
    for key in overrides:
        if key not in EVALUATOR_KEYWORDS:
            raise TypeError(f"{key!r} is a run's setting, not an evaluator's; allowed overrides: "
                            f"{', '.join(EVALUATOR_KEYWORDS)}")
    return overrides


def make_env(settings: RunSettings, **overrides: Any) -> InstructionEnv:
    """The env `settings` trained in, with `overrides` of EVALUATOR_KEYWORDS only; for an online run,
    its env played in episodes (an evaluator's look; make_online_env is the one it learned on)."""
    return InstructionEnv(gait=settings.gait, robot=settings.robot, method=settings.method, k_b=settings.k_b,
                          k_b_joints=settings.k_b_joints, reward=settings.reward,
                          action_origin=settings.action_origin, observation=settings.observation,
                          **_evaluator_overrides(overrides))


def make_online_env(settings: RunSettings) -> OnlineEnv:
    """An online run's one robot (RunSettings.online: its episode in control steps): its env without a
    step limit, learned on without resets."""
    if not settings.online:
        raise ReproError(f"run {settings.name}: not an online run (its settings have no online episode)")
    return OnlineEnv(make_env(settings, max_steps=None), Schedule(**settings.online))


def gait_env(gait: str, method: str = "INL", k_b: float = 0.0, **overrides: Any) -> InstructionEnv:
    """A gait played without a run: the feedforward alone (k_b 0), or what an untrained policy of
    `method` meets; every other setting is InstructionEnv's default, which is every run's default."""
    return InstructionEnv(gait=gait, method=method, k_b=k_b, **_evaluator_overrides(overrides))

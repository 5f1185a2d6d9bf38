"""A trained policy.zip and the run settings beside it (its config.json), for replaying it.

Shared by `repro render` and `repro evaluate`: both play a gait either with its feedforward alone
(k_b = 0) or with a policy's actions in the env of the run that trained it (repro.sim.build.make_env).
"""

import json
from pathlib import Path
from typing import Any

from repro.errors import ReproError
from repro.files import check_digest
from repro.settings import RunSettings
from repro.sim.env import InstructionEnv

# a policy.zip beside no config.json, and `repro evaluate --noise` without a policy: INL at k_b 0.5,
# as every INL run starts (repro.sim.build.gait_env's keywords)
UNTRAINED = {"method": "INL", "k_b": 0.5}


def run_settings(gait: str, policy: Path | None) -> RunSettings | None:
    """The settings of the run that trained `policy` (the config.json beside it), or None: no policy,
    or a policy.zip beside no config.json (replayed as an untrained policy's env would be)."""
    if policy is None:
        return None
    if not policy.is_file():
        raise ReproError(f"policy {policy}: file not found (expected a stable-baselines3 PPO .zip)")
    config_path = policy.with_name("config.json")
    if not config_path.is_file():
        return None
    try:
        stored = json.loads(config_path.read_text())
    except json.JSONDecodeError as exc:
        raise ReproError(f"{config_path}: not valid JSON: {exc}") from None
    config = stored.get("config") if isinstance(stored, dict) else None
    if not isinstance(config, dict):  # a run folder's config.json holds its RunSettings under "config"
        raise ReproError(f"{config_path}: key 'config' is missing or not a table: not a run folder's config.json "
                         "(move the policy.zip away from it to replay it as INL, k_b 0.5)")
    try:
        settings = RunSettings.from_dict(config)
    except (TypeError, ValueError) as exc:
        raise ReproError(f"{config_path}: key 'config' is not the settings of a run: {exc}") from None
    if settings.gait != gait:
        raise ReproError(f"{config_path}: key 'gait' = {settings.gait!r}: this policy was trained for another gait; "
                         f"allowed here: '{gait}' (pass that gait, or this gait's policy)")
    return settings


def load_policy(policy: Path, env: InstructionEnv) -> Any:
    """The PPO model in policy.zip; ReproError if it does not observe what `env` gives, or if its
    run recorded another sha256 for it. A policy.zip is a pickle: loading runs any code it carries."""
    from stable_baselines3 import PPO  # local: feedforward-only replays need no torch

    check_digest(policy)
    model = PPO.load(policy, device="cpu")
    if model.observation_space.shape != env.observation_space.shape:
        raise ReproError(f"policy {policy}: observes {model.observation_space.shape} values but method "
                         f"'{env.method.name}' with observation '{env.observation}' on '{env.gait.name}' gives "
                         f"{env.observation_space.shape}; check the method and observation in config.json beside it")
    return model

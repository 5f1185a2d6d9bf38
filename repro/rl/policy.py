"""A trained policy.zip and the run settings beside it (its config.json), for replaying it.

Shared by `repro render` and `repro evaluate`: both play a gait either with its feedforward alone
(k_b = 0) or with a policy's actions under the method and k_b it was trained with.
"""

import json
from pathlib import Path
from typing import Any

from repro.errors import ReproError
from repro.files import check_digest
from repro.sim.env import InstructionEnv

DEFAULT_RUN = {"method": "INL", "k_b": 0.5, "reward": None, "action_origin": "range_middle",  # no config.json beside it
               "observation": "paper", "k_b_joints": {}}
FEEDFORWARD_ONLY = {**DEFAULT_RUN, "k_b": 0.0}


def run_settings(gait: str, policy: Path | None) -> dict[str, Any]:
    """DEFAULT_RUN's keys (method, k_b, ...): from the policy's config.json when it has one, else the defaults."""
    if policy is None:
        return dict(FEEDFORWARD_ONLY)
    if not policy.is_file():
        raise ReproError(f"policy {policy}: file not found (expected a stable-baselines3 PPO .zip)")
    config_path = policy.with_name("config.json")
    if not config_path.is_file():
        return dict(DEFAULT_RUN)
    try:
        stored = json.loads(config_path.read_text())
    except json.JSONDecodeError as exc:
        raise ReproError(f"{config_path}: not valid JSON: {exc}") from None
    config = stored.get("config") if isinstance(stored, dict) else None
    if not isinstance(config, dict):  # a run folder's config.json holds its RunSettings under "config"
        raise ReproError(f"{config_path}: key 'config' is missing or not a table: not a run folder's config.json "
                         "(move the policy.zip away from it to replay it as INL, k_b 0.5)")
    if config.get("gait", gait) != gait:
        raise ReproError(f"{config_path}: key 'gait' = {config['gait']!r}: this policy was trained for another gait; "
                         f"allowed here: '{gait}' (pass that gait, or this gait's policy)")
    return {key: config.get(key, default) for key, default in DEFAULT_RUN.items()}


def load_policy(policy: Path, env: InstructionEnv, method: str) -> Any:
    """The PPO model in policy.zip; ReproError if it does not observe what `env` gives, or if its
    run recorded another sha256 for it. A policy.zip is a pickle: loading runs any code it carries."""
    from stable_baselines3 import PPO  # local: feedforward-only replays need no torch

    check_digest(policy)
    model = PPO.load(policy, device="cpu")
    if model.observation_space.shape != env.observation_space.shape:
        raise ReproError(f"policy {policy}: observes {model.observation_space.shape} values but method "
                         f"'{method}' on '{env.gait.name}' gives {env.observation_space.shape}; "
                         "check the method in config.json beside it")
    return model

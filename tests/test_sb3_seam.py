"""stable-baselines3's private members are used in one place, repro/rl/sb3.py (PPOInternals), and
the version they were read from is the one pyproject.toml pins."""

import ast
import importlib.metadata
import re
import tomllib
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from repro.paths import PACKAGE_DIR, ROOT

SEAM = PACKAGE_DIR / "rl" / "sb3.py"
# SB3's one hook for a policy's own constructor arguments (policy.save stores them): an override on
# the policy class, which PPOInternals cannot hold. test_a_scaled_policy_saves_and_loads_its_scale needs it.
POLICY_HOOK = (PACKAGE_DIR / "rl" / "train.py", "_get_constructor_parameters")


def sb3_private_names() -> set[str]:
    """Every single-underscore name SB3 defines on PPO and ActorCriticPolicy (methods and the attributes
    an instance carries); torch's own (nn.Module's _modules, _parameters, ...) are not SB3's."""
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", gym.make("Pendulum-v1"), n_steps=64, batch_size=64, device="cpu")
    names = set(vars(model)) | set(vars(model.policy)) - set(vars(torch.nn.Module()))
    for cls in (*type(model).__mro__, *type(model.policy).__mro__):
        if cls.__module__.startswith("stable_baselines3"):
            names |= set(vars(cls))
    return {name for name in names if re.fullmatch(r"_[a-z]\w*", name)}


def test_sb3s_private_members_are_named_only_in_the_seam() -> None:
    private = sb3_private_names()
    assert {"_last_obs", "_setup_learn", "_update_current_progress_remaining", "_n_updates"} <= private
    found = []
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            name = node.attr if isinstance(node, ast.Attribute) else node.name if isinstance(node, ast.FunctionDef) else None
            if name in private and path != SEAM and (path, name) != POLICY_HOOK:
                found.append(f"{path.relative_to(ROOT)}:{node.lineno} {name}")
    assert not found, f"stable-baselines3 private members outside {SEAM.relative_to(ROOT)}: {found}"


def test_stable_baselines3_is_pinned_to_the_installed_version_in_pyproject_and_constraints() -> None:
    installed = importlib.metadata.version("stable-baselines3")
    dependencies = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    assert f"stable-baselines3=={installed}" in dependencies
    assert f"stable-baselines3=={installed}" in (ROOT / "constraints.txt").read_text().splitlines()


def test_a_scaled_policy_saves_and_loads_its_scale(tmp_path: Path) -> None:
    """SB3's policy-only save (policy.save, ActorCriticPolicy.load) keeps action_mean_scale: the
    loaded actor's mean is the saved one's, a third of the linear layer's output."""
    from repro.rl.train import InstructionPolicy

    obs_space = gym.spaces.Box(-1.0, 1.0, (5,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    policy = InstructionPolicy(obs_space, action_space, lambda _: 3e-4, action_mean_scale=1 / 3)
    policy.save(tmp_path / "policy.pth")
    loaded = InstructionPolicy.load(tmp_path / "policy.pth", device="cpu")
    obs = torch.linspace(-1.0, 1.0, 5)[None]
    with torch.no_grad():
        latent = loaded.mlp_extractor.forward_actor(loaded.extract_features(obs))
        linear, _ = loaded.action_net
        torch.testing.assert_close(loaded.action_net(latent), linear(latent) / 3)
        torch.testing.assert_close(loaded.get_distribution(obs).distribution.mean, policy.get_distribution(obs).distribution.mean)

"""`repro export`: a trained policy as a TorchScript actor that needs torch alone, not this project.

A policy.zip pickles the project's policy class (repro.rl.train.InstructionPolicy), so
`stable_baselines3.PPO.load` fails where repro is not installed. The export keeps what acting needs:
the actor network, observation -> deterministic action (the Gaussian's mean), clipped to the action
space [-1, 1] as SB3's `predict(obs, deterministic=True)` clips it. It takes a (n_obs,) or a
(batch, n_obs) float tensor. The file also carries repro.json (torch.jit.load(..., _extra_files=...)):
the observation and action sizes and, for a run folder's policy, the run's settings (gait, method,
k_b, ...) that the observation and action belong to.

A policy.zip is a pickle: loading it runs any code it carries, so export only your own runs' or
trusted ones; a run's policy.zip whose sha256 differs from the one its run recorded is refused.
"""

import json
import zipfile
from pathlib import Path
from typing import Any

from repro.errors import ReproError
from repro.files import atomic_output, check_digest

EXTRA_FILE = "repro.json"


def policy_path(source: Path) -> Path:
    """The policy.zip of a run folder, or `source` itself when it is a .zip file."""
    if source.is_dir():
        source = source / "policy.zip"
        if not source.is_file():
            raise ReproError(f"{source.parent}: no policy.zip in this folder (a run folder holds one once its run is done)")
    elif not source.is_file():
        raise ReproError(f"{source}: no such file or folder (expected a run folder or a policy.zip)")
    if not zipfile.is_zipfile(source):
        raise ReproError(f"{source}: not a zip file (expected a stable-baselines3 policy.zip)")
    return source


def _run_settings(policy: Path) -> dict[str, Any]:
    """The RunSettings in the config.json beside a run folder's policy.zip; empty for a loose .zip."""
    config_path = policy.with_name("config.json")
    if not config_path.is_file():
        return {}
    try:
        stored = json.loads(config_path.read_text())
    except json.JSONDecodeError as exc:
        raise ReproError(f"{config_path}: not valid JSON: {exc}") from None
    config = stored.get("config") if isinstance(stored, dict) else None
    return config if isinstance(config, dict) else {}


def actor(model: Any) -> Any:
    """The scripted actor of an SB3 PPO model: features -> policy MLP -> action mean -> clip."""
    import torch

    policy = model.policy
    low = torch.as_tensor(model.action_space.low, dtype=torch.float32)
    high = torch.as_tensor(model.action_space.high, dtype=torch.float32)

    class Actor(torch.nn.Module):
        """observation -> the policy's deterministic action, as PPO.predict(obs, deterministic=True)."""

        def __init__(self) -> None:
            super().__init__()
            self.features = policy.pi_features_extractor
            self.latent = policy.mlp_extractor.policy_net
            self.mean = policy.action_net
            self.register_buffer("low", low)
            self.register_buffer("high", high)

        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            batch = obs.float().reshape(-1, obs.shape[-1])
            action = torch.clamp(self.mean(self.latent(self.features(batch))), self.low, self.high)
            return action.reshape(obs.shape[:-1] + action.shape[-1:])

    module = Actor().eval()
    module.requires_grad_(False)  # for acting only: outputs carry no autograd graph
    return torch.jit.script(module)


def export(source: Path, out: Path | None = None) -> Path:
    """Write the TorchScript actor of `source` (run folder or policy.zip) to `out` (default: beside
    the zip, as policy.pt); returns the file written."""
    import torch
    from stable_baselines3 import PPO

    policy = policy_path(source)
    out = _target(out if out is not None else policy.with_suffix(".pt"))
    check_digest(policy)
    try:
        model = PPO.load(policy, device="cpu")
    except (AssertionError, KeyError, ValueError, RuntimeError, zipfile.BadZipFile, EOFError) as exc:  # SB3 asserts on a zip without data
        raise ReproError(f"{policy}: not a stable-baselines3 PPO policy ({type(exc).__name__}: {exc})") from None
    out.parent.mkdir(parents=True, exist_ok=True)
    about = {"source": str(policy), "observation_size": int(model.observation_space.shape[0]),
             "action_size": int(model.action_space.shape[0]), "run": _run_settings(policy)}
    with atomic_output(out) as temp:
        torch.jit.save(actor(model), str(temp), _extra_files={EXTRA_FILE: json.dumps(about, indent=1)})
    return out


def _target(out: Path) -> Path:
    """Where the export goes: a .pt file that is not there yet or is an earlier export, which alone
    may be replaced; a folder or any other file is refused, never overwritten."""
    if out.is_dir():
        raise ReproError(f"--out {out}: is a folder; allowed: a file name ending in .pt")
    if out.suffix != ".pt":
        raise ReproError(f"--out {out}: allowed: a file name ending in .pt (a TorchScript file)")
    if out.exists() and not _is_export(out):
        raise ReproError(f"--out {out}: exists and is not an export of repro (no {EXTRA_FILE} in it); "
                         "refusing to overwrite it: give another file name, or remove it first")
    return out


def _is_export(path: Path) -> bool:
    """A TorchScript zip written by export: it carries EXTRA_FILE."""
    try:
        with zipfile.ZipFile(path) as archive:
            return any(name.endswith(f"/extra/{EXTRA_FILE}") for name in archive.namelist())
    except (OSError, zipfile.BadZipFile):
        return False

"""Golden digests of the numbers the simulation and the learner produce.

A run key names the behaviour version (repro.behaviour.BEHAVIOUR) instead of hashing source files,
so these digests are what keeps that version honest: any change to what an env step or a PPO update
computes changes a digest and fails tests/test_golden.py. Regenerate them, after bumping the
behaviour version on purpose, with

    python -m pytest tests/test_golden.py --update-goldens
"""

import hashlib
import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

GOLDENS_FILE = Path(__file__).with_name("goldens.json")
ROLLOUT_STEPS = 300
ROLLOUT_ROBOTS = ("a1", "biped", "narrow_biped")
METHODS = ("IML", "IML-RO", "INL", "INL-RO")
CURVE_NUMBERS = ("timesteps", "ep_rew_mean", "ep_rew_std", "ep_len_mean", "episodes", "failures")  # not wall time
# Two tiny trainings (two PPO updates each): one per robot, one with the feedforward, one without.
TRAININGS = {
    "a1_INL": {"robot": "a1", "gait": "a1_stepping", "method": "INL", "k_b": 0.5, "reward": "stepping"},
    "biped_IML-RO": {"robot": "biped", "gait": "biped_walk", "method": "IML-RO", "k_b": 1.0, "reward": "walk"},
}
TRAINING_PPO = {"buffer_size": 512, "batch_size": 128, "n_envs": 2, "actor_hidden": [64, 64], "critic_hidden": [32]}
TRAINING_STEPS = 1024


class Digest:
    """sha256 over a stream of arrays, each fed as float64 bytes with its shape."""

    def __init__(self) -> None:
        self._sha = hashlib.sha256()

    def add(self, value: Any) -> None:
        array = np.ascontiguousarray(np.asarray(value, dtype=np.float64))
        self._sha.update(str(array.shape).encode())
        self._sha.update(array.tobytes())

    def hexdigest(self) -> str:
        return self._sha.hexdigest()


def rollout(robot: str, method: str) -> dict[str, Any]:
    """A fixed action sequence through `robot`'s stepping env: observations, rewards, every reward
    term and both flags, across terminations and resets (the env resets itself as a user's loop would)."""
    from repro.sim.env import InstructionEnv

    env = InstructionEnv(gait=f"{robot}_stepping", method=method, k_b=0.5, robot=robot)
    rng = np.random.default_rng(20261217)
    digest, total, terminations = Digest(), 0.0, 0
    obs, _ = env.reset(seed=0)
    digest.add(obs)
    term_names: list[str] | None = None
    try:
        for _ in range(ROLLOUT_STEPS):
            action = rng.uniform(-1.0, 1.0, env.action_space.shape)
            obs, reward, terminated, truncated, info = env.step(action)
            term_names = term_names or [f"r_{name}" for name, _ in env.reward_mix.weights]
            digest.add(obs)
            digest.add([reward, terminated, truncated, *(info[name] for name in term_names)])
            total += reward
            if terminated or truncated:
                terminations += terminated
                obs, _ = env.reset()
                digest.add(obs)
    finally:
        env.close()
    return {"digest": digest.hexdigest(), "return": round(total, 6), "terminations": terminations}


def training(name: str, workdir: Path) -> dict[str, Any]:
    """Two PPO updates of a small network through repro.rl.train.train, as a launched run trains."""
    from repro.harness.spec import RunConfig, load_ppo_defaults
    from repro.rl.train import train

    settings = TRAININGS[name]
    config = RunConfig(figure="golden", name=name, steps=TRAINING_STEPS, seed=0, smoke=True,
                       checkpoint_every=10 * TRAINING_STEPS, ppo={**load_ppo_defaults(), **TRAINING_PPO}, **settings)
    folder = workdir / name
    train(config, folder)
    from repro.files import read_curve

    rows = read_curve(folder / "curve.csv")
    curve = Digest()
    for row in rows:
        curve.add([row[column] for column in CURVE_NUMBERS])
    weights = Digest()
    with zipfile.ZipFile(folder / "policy.zip") as archive:
        import torch

        state = torch.load(io.BytesIO(archive.read("policy.pth")), map_location="cpu", weights_only=True)
    for key in sorted(state):
        weights.add(state[key].double().numpy())
    return {"curve": curve.hexdigest(), "weights": weights.hexdigest(), "updates": len(rows),
            "last_row": {column: None if rows[-1][column] != rows[-1][column] else rows[-1][column]  # NaN: none ended
                         for column in CURVE_NUMBERS}}


def compute_all(workdir: Path) -> dict[str, Any]:
    return {
        "rollouts": {f"{robot}/{method}": rollout(robot, method) for robot in ROLLOUT_ROBOTS for method in METHODS},
        "trainings": {name: training(name, workdir) for name in TRAININGS},
    }


def load_goldens() -> dict[str, Any]:
    return json.loads(GOLDENS_FILE.read_text(encoding="utf-8"))


def write_goldens(goldens: dict[str, Any], behaviour: int) -> None:
    GOLDENS_FILE.write_text(json.dumps({"behaviour": behaviour, **goldens}, indent=2) + "\n", encoding="utf-8")

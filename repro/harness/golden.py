"""Golden numbers: fixed rollouts and two tiny trainings, the measure of an environment.

A run key names the behaviour version (repro.behaviour.BEHAVIOUR) instead of hashing source files,
so these numbers keep that version honest: tests/test_golden.py requires their digests
(tests/goldens.json) bit for bit, in the environment that made them. Another environment (other
library versions, another Python, pybullet compiled here) may differ in the last bits; `repro
doctor` then compares the same computations with the reference numbers beside the digests
(tests/golden_reference.json) within the tolerances below, and says which golden differs by how much.
Both files are regenerated, after bumping the behaviour version on purpose, with

    python -m pytest tests/test_golden.py --update-goldens
"""

import hashlib
import importlib.util
import io
import json
import math
import platform
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from repro import paths
from repro.errors import TRAINING_STACK, ReproError
from repro.files import META_FILE, read_curve, read_json
from repro.harness.cache import FINISHED, library_versions, run_folders, run_state
from repro.settings import RunSettings
from repro.harness.spec import load_ppo_defaults

GOLDENS_FILE = paths.ROOT / "tests" / "goldens.json"
REFERENCE_FILE = paths.ROOT / "tests" / "golden_reference.json"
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
TRAINING_NEEDS = tuple(TRAINING_STACK)  # a rollout needs only the simulator

# |measured - reference| <= ABS + REL * |reference|, per number. A rollout is float64 physics: an
# environment that rounds one operation differently stays within 1e-9 of the reference through 300
# steps and resets; a termination that moves by a step is a difference. A training adds float32
# torch kernels (sums in another order): 1e-4 of each weight tensor's sum and norm and of the curve.
TOLERANCES = {"rollouts": {"abs": 1e-9, "rel": 1e-9}, "trainings": {"abs": 1e-6, "rel": 1e-4}}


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
    term and both flags, across terminations and resets (the env resets itself as a user's loop would).
    The digest and return go to goldens.json; `values` (each step's reward and observation norm) to
    the reference numbers that another environment is compared with."""
    from repro.sim.build import gait_env

    env = gait_env(f"{robot}_stepping", method=method, k_b=0.5)
    rng = np.random.default_rng(20261217)
    digest, total, terminations = Digest(), 0.0, 0
    rewards, obs_norms = [], []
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
            rewards.append(float(reward))
            obs_norms.append(float(np.linalg.norm(obs)))
            if terminated or truncated:
                terminations += terminated
                obs, _ = env.reset()
                digest.add(obs)
    finally:
        env.close()
    return {"digest": digest.hexdigest(), "return": round(total, 6), "terminations": terminations,
            "values": {"reward": rewards, "obs_norm": obs_norms}}


def training(name: str, workdir: Path) -> dict[str, Any]:
    """Two PPO updates of a small network through repro.rl.train.train, as a launched run trains;
    `values` holds the curve's numbers and each weight tensor's sum and norm."""
    import torch

    from repro.rl.train import train

    config = RunSettings(figure="golden", name=name, steps=TRAINING_STEPS, seed=0, smoke=True,
                       checkpoint_every=10 * TRAINING_STEPS, ppo={**load_ppo_defaults(), **TRAINING_PPO},
                       **TRAININGS[name])
    folder = workdir / name
    train(config, folder)
    rows = read_curve(folder / "curve.csv")
    curve = Digest()
    for row in rows:
        curve.add([row[column] for column in CURVE_NUMBERS])
    weights = Digest()
    with zipfile.ZipFile(folder / "policy.zip") as archive:
        state = torch.load(io.BytesIO(archive.read("policy.pth")), map_location="cpu", weights_only=True)
    tensors = {key: state[key].double().numpy() for key in sorted(state)}
    for array in tensors.values():
        weights.add(array)
    return {"curve": curve.hexdigest(), "weights": weights.hexdigest(), "updates": len(rows),
            "last_row": {column: _number(rows[-1][column]) for column in CURVE_NUMBERS},
            "values": {"curve": [[_number(row[column]) for column in CURVE_NUMBERS] for row in rows],
                       **{f"{key} sum": float(a.sum()) for key, a in tensors.items()},
                       **{f"{key} norm": float(np.linalg.norm(a)) for key, a in tensors.items()}}}


def _number(value: float) -> float | None:
    """NaN (no episode ended in an update) as None, which JSON keeps."""
    return None if value != value else value


def can_train() -> bool:
    """Whether the trainings can run here: they need torch and stable-baselines3."""
    return all(importlib.util.find_spec(name) is not None for name in TRAINING_NEEDS)


def measure_all(workdir: Path, trainings: bool = True) -> dict[str, Any]:
    """Every golden computation in this environment, with its reference values."""
    return {
        "rollouts": {f"{robot}/{method}": rollout(robot, method) for robot in ROLLOUT_ROBOTS for method in METHODS},
        "trainings": {name: training(name, workdir) for name in TRAININGS} if trainings else {},
    }


def digests(measured: dict[str, Any]) -> dict[str, Any]:
    """What goldens.json holds: every case without its reference values."""
    return {kind: {case: {k: v for k, v in got.items() if k != "values"} for case, got in cases.items()}
            for kind, cases in measured.items()}


def reference(measured: dict[str, Any]) -> dict[str, Any]:
    """What golden_reference.json holds: the environment that made it and every case's values."""
    return {"environment": environment(),
            **{kind: {case: got["values"] for case, got in cases.items()} for kind, cases in measured.items()}}


def environment() -> dict[str, str]:
    """This machine's Python and the library versions that enter a run key."""
    return {"python": platform.python_version(), **library_versions()}


def made_the_goldens(recorded: dict[str, str]) -> bool:
    """Whether this is the environment that made the goldens (`recorded`, from golden_reference.json):
    the same library versions and Python minor version (a patch release changes no arithmetic)."""
    here = environment()
    return ({**recorded, "python": recorded["python"].rsplit(".", 1)[0]}
            == {**here, "python": here["python"].rsplit(".", 1)[0]})


def load(path: Path) -> dict[str, Any]:
    """goldens.json or golden_reference.json; outside a checkout, a message that says where they are."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ReproError(f"{path}: not found; the goldens live in a checkout of repro (tests/), which this "
                         f"installation ({paths.PACKAGE_DIR}) is not") from None
    except ValueError as exc:
        raise ReproError(f"{path}: not valid JSON ({exc}); restore it with git checkout") from None


def write(measured: dict[str, Any], behaviour: int) -> None:
    """Rewrite both files from `measured` (after a behaviour version bump, in the cache's environment)."""
    GOLDENS_FILE.write_text(json.dumps({"behaviour": behaviour, **digests(measured)}, indent=2) + "\n", encoding="utf-8")
    REFERENCE_FILE.write_text(json.dumps(reference(measured)) + "\n", encoding="utf-8")


@dataclass(frozen=True)
class Comparison:
    """One golden case here against its digest and reference: identical | within tolerance | different."""

    kind: str
    case: str
    verdict: str
    what: str = ""  # the number that differs most (relative to its tolerance), or why the case differs
    difference: float = 0.0
    tolerance: float = 0.0

    def text(self) -> str:
        if self.verdict == "identical":
            return f"{self.case}: identical"
        return f"{self.case}: {self.verdict}, {self.what} by {self.difference:.3g} (tolerance {self.tolerance:.3g})"


def compare(measured: dict[str, Any], goldens: dict[str, Any], ref: dict[str, Any]) -> list[Comparison]:
    """Each measured case against goldens.json (bit for bit) and golden_reference.json (within TOLERANCES)."""
    found = []
    for kind, cases in measured.items():
        bounds = TOLERANCES[kind]
        for case, got in cases.items():
            exact = {k: v for k, v in got.items() if k != "values"}
            if exact == goldens[kind][case]:
                found.append(Comparison(kind, case, "identical"))
                continue
            counts = [k for k in ("terminations", "updates") if k in exact and exact[k] != goldens[kind][case][k]]
            if counts:
                found.append(Comparison(kind, case, "different", f"{counts[0]} {exact[counts[0]]} "
                                        f"(reference {goldens[kind][case][counts[0]]})", math.inf, 0.0))
                continue
            found.append(_within(kind, case, got["values"], ref[kind][case], bounds))
    return found


def _within(kind: str, case: str, values: dict[str, Any], expected: dict[str, Any],
            bounds: dict[str, float]) -> Comparison:
    """The number furthest from its reference, relative to its tolerance, and the verdict it gives."""
    worst = ("", 0.0, 1.0, 0.0)  # what, difference, tolerance, difference / tolerance
    for name, want in expected.items():
        for index, (a, b) in enumerate(zip(_flat(values[name]), _flat(want), strict=True)):
            if a is None or b is None:
                if a is not b:
                    return Comparison(kind, case, "different", f"{name}[{index}] {a} (reference {b})", math.inf, 0.0)
                continue
            tolerance = bounds["abs"] + bounds["rel"] * abs(b)
            difference = abs(a - b)
            if difference / tolerance > worst[3]:
                worst = (f"{name}[{index}]", difference, tolerance, difference / tolerance)
    what, difference, tolerance, ratio = worst
    return Comparison(kind, case, "within tolerance" if ratio <= 1.0 else "different", what, difference, tolerance)


def _flat(value: Any) -> list[float | None]:
    if isinstance(value, list):
        return [x for item in value for x in _flat(item)]
    return [value]


def largest(comparisons: list[Comparison]) -> Comparison | None:
    """The case furthest from its reference, relative to its tolerance (None if all are identical)."""
    differing = [c for c in comparisons if c.verdict != "identical"]
    return max(differing, key=lambda c: math.inf if c.tolerance == 0 else c.difference / c.tolerance, default=None)


def verdict(comparisons: list[Comparison]) -> str:
    """The environment's verdict: the worst of its cases."""
    for word in ("different", "within tolerance"):
        if any(c.verdict == word for c in comparisons):
            return word
    return "identical"


def cache_environments() -> dict[str, int]:
    """How many finished runs under results/ each environment made ('python 3.11.7, torch ..., ...'),
    from their meta.json: the environments that this one is compared with."""
    counts: dict[str, int] = {}
    for folder in run_folders():
        if run_state(folder).state not in FINISHED:
            continue
        try:
            meta = read_json(folder / META_FILE)
        except (OSError, ValueError):
            continue
        made = {"python": meta.get("python", "?"), **meta.get("versions", {})}
        text = environment_text(made)
        counts[text] = counts.get(text, 0) + 1
    return dict(sorted(counts.items(), key=lambda item: -item[1]))


def environment_text(env: dict[str, str]) -> str:
    return ", ".join(f"{name} {version}" for name, version in env.items())

"""Training itself: same seed, same curve; the final policy loads with PPO.load and is weights-sized."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from repro.cache import read_curve
from repro.spec import expand, load_spec
from repro.train import train

TIME_COLUMNS = ("wall_s", "steps_per_s")


@pytest.fixture(scope="module")
def smoke_config():
    config = next(c for c in expand(load_spec("fig6"), smoke=True) if c.method == "IML-RO")  # falls early: episodes end
    return dataclasses.replace(config, steps=2048)


def _learned(rows):
    return [{k: v for k, v in row.items() if k not in TIME_COLUMNS} for row in rows]


def test_same_seed_gives_the_same_curve_and_another_seed_does_not(tmp_path: Path, smoke_config) -> None:
    for name, seed in (("a", 0), ("b", 0), ("c", 1)):
        train(dataclasses.replace(smoke_config, seed=seed), tmp_path / name)
    a, b, c = (_learned(read_curve(tmp_path / n / "curve.csv")) for n in "abc")
    assert [r["timesteps"] for r in a] == [1024, 2048]
    assert a == b
    assert a != c


def test_final_policy_loads_predicts_and_is_small(tmp_path: Path, smoke_config) -> None:
    from stable_baselines3 import PPO

    from repro.env import InstructionEnv

    train(smoke_config, tmp_path)
    policy_file = tmp_path / "policy.zip"
    assert policy_file.stat().st_size < 3_000_000  # weights only: no Adam moments
    model = PPO.load(policy_file, device="cpu")
    env = InstructionEnv(smoke_config.gait, method=smoke_config.method, k_b=smoke_config.k_b)
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (12,) and np.all(np.abs(action) <= 1.0)
    # the actor is the paper's 3 x 512, the critic 2 x 128
    widths = [layer.out_features for layer in model.policy.mlp_extractor.policy_net if hasattr(layer, "out_features")]
    assert widths == [512, 512, 512]
    widths = [layer.out_features for layer in model.policy.mlp_extractor.value_net if hasattr(layer, "out_features")]
    assert widths == [128, 128]
    env.close()


def test_serial_vec_env_steps_exactly_as_dummy_vec_env(smoke_config) -> None:
    """SerialVecEnv only drops DummyVecEnv's deepcopy of the infos: same observations, rewards,
    dones, auto-resets and terminal observations, step for step, over falls and resets."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from repro.train import SerialVecEnv, make_env

    config = dataclasses.replace(smoke_config, ppo={**smoke_config.ppo, "n_envs": 3})
    ours = make_env(config)
    theirs = DummyVecEnv([lambda env=env: env for env in make_env(config).envs])  # the same Monitor-wrapped envs
    assert isinstance(ours, SerialVecEnv) and type(theirs) is DummyVecEnv
    rng = np.random.default_rng(0)
    np.testing.assert_array_equal(ours.reset(), theirs.reset())
    ends = 0
    for _ in range(60):
        actions = rng.uniform(-1.0, 1.0, (3, 12))
        (obs_a, rew_a, done_a, info_a), (obs_b, rew_b, done_b, info_b) = ours.step(actions), theirs.step(actions)
        np.testing.assert_array_equal(obs_a, obs_b)
        np.testing.assert_array_equal(rew_a, rew_b)
        np.testing.assert_array_equal(done_a, done_b)
        for a, b in zip(info_a, info_b):
            assert a.keys() == b.keys() and a["TimeLimit.truncated"] == b["TimeLimit.truncated"]
            if "terminal_observation" in a:
                np.testing.assert_array_equal(a["terminal_observation"], b["terminal_observation"])
                assert (a["episode"]["r"], a["episode"]["l"]) == (b["episode"]["r"], b["episode"]["l"])  # "t" is wall time
        ends += int(done_a.sum())
    assert ends >= 3, "the test must cross falls and auto-resets"
    assert len({id(i) for i in info_a}) == 3, "each env hands on its own fresh info dict"
    ours.close()
    theirs.close()

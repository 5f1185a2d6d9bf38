"""Training itself: same seed, same curve; the final policy loads with PPO.load and is weights-sized."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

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


def test_our_rollout_loop_collects_exactly_what_sb3s_does(tmp_path: Path, smoke_config, monkeypatch) -> None:
    """InstructionPPO's rollout against SB3's own collect_rollouts (with Monitor-wrapped envs), same
    seed, two PPO iterations over falls, time-limit truncations (value bootstrap) and auto-resets:
    the buffer, GAE returns, the updated weights and the episode stats are identical."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from repro import train as train_module
    from repro.env import InstructionEnv

    config = dataclasses.replace(smoke_config, ppo={**smoke_config.ppo, "n_envs": 4})
    limit = 30  # IML-RO episodes last ~37 steps: some fall before 30, the others are truncated at 30

    def envs(wrap):
        return DummyVecEnv([lambda: wrap(InstructionEnv(config.gait, method=config.method, k_b=config.k_b,
                                                        max_steps=limit))] * 4)

    def trained(wrap):  # built and trained one after the other: the seed is set when a model is built
        model = train_module.build_model(config, envs(wrap), tmp_path / "tb")
        model.learn(total_timesteps=2 * int(config.ppo["buffer_size"]))
        return model

    ours = trained(lambda env: env)

    class StockRollouts(train_module.InstructionPPO):
        collect_rollouts = PPO.collect_rollouts

    monkeypatch.setattr(train_module, "InstructionPPO", StockRollouts)
    theirs = trained(Monitor)
    assert type(theirs).collect_rollouts is PPO.collect_rollouts and type(ours).collect_rollouts is not PPO.collect_rollouts
    for name in ("observations", "actions", "rewards", "episode_starts", "values", "log_probs", "advantages", "returns"):
        np.testing.assert_array_equal(getattr(ours.rollout_buffer, name), getattr(theirs.rollout_buffer, name), err_msg=name)
    for (name, a), b in zip(ours.policy.state_dict().items(), theirs.policy.state_dict().values()):
        assert torch.equal(a, b), name
    lengths = [info["l"] for info in ours.ep_info_buffer]
    assert lengths == [info["l"] for info in theirs.ep_info_buffer]
    np.testing.assert_allclose([i["r"] for i in ours.ep_info_buffer], [i["r"] for i in theirs.ep_info_buffer], atol=1e-6)  # Monitor rounds
    assert limit in lengths and min(lengths) < limit, "the test must cross both truncations and falls"
    assert [length for _, length, _ in ours.episodes] == lengths[-len(ours.episodes):]

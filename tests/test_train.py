"""Training itself: same seed, same curve; the final policy loads with PPO.load and is weights-sized."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from repro.files import read_curve
from repro.harness.spec import expand, load_spec
from repro.rl.train import train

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

    from repro.sim.env import InstructionEnv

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


def test_our_rollout_loop_and_update_do_exactly_what_sb3s_do(tmp_path: Path, smoke_config, monkeypatch) -> None:
    """InstructionPPO's rollout and update against SB3's own collect_rollouts (with Monitor-wrapped
    envs) and PPO.train, same seed, two PPO iterations over falls, time-limit truncations (value
    bootstrap) and auto-resets: the buffer, GAE returns, the updated weights, the logged losses and
    the episode stats are identical (in float32, SB3's precision; the bfloat16 update differs from it
    at bfloat16's precision, tested below)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from repro.rl import train as train_module
    from repro.sim.env import InstructionEnv

    config = dataclasses.replace(smoke_config, ppo={**smoke_config.ppo, "n_envs": 4, "matmul_precision": "float32"})
    limit = 30  # IML-RO episodes last ~37 steps: some fall before 30, the others are truncated at 30

    def envs(wrap):
        return DummyVecEnv([lambda: wrap(InstructionEnv(config.gait, method=config.method, k_b=config.k_b,
                                                        max_steps=limit))] * 4)

    def trained(wrap):  # built and trained one after the other: the seed is set when a model is built
        model = train_module.build_model(config, envs(wrap), tmp_path / "tb")
        model.learn(total_timesteps=2 * int(config.ppo["buffer_size"]))
        return model

    ours = trained(lambda env: env)

    class StockPPO(train_module.InstructionPPO):
        collect_rollouts = PPO.collect_rollouts
        train = PPO.train

    monkeypatch.setattr(train_module, "InstructionPPO", StockPPO)
    theirs = trained(Monitor)
    assert type(theirs).collect_rollouts is PPO.collect_rollouts and type(ours).collect_rollouts is not PPO.collect_rollouts
    assert type(theirs).train is PPO.train and type(ours).train is not PPO.train
    for name in ("loss", "value_loss", "policy_gradient_loss", "entropy_loss", "approx_kl", "clip_fraction", "std"):
        logged = ours.logger.name_to_value[f"train/{name}"]
        assert logged is not None and logged == theirs.logger.name_to_value[f"train/{name}"], name
    for name in ("observations", "actions", "rewards", "episode_starts", "values", "log_probs", "advantages", "returns"):
        np.testing.assert_array_equal(getattr(ours.rollout_buffer, name), getattr(theirs.rollout_buffer, name), err_msg=name)
    for (name, a), b in zip(ours.policy.state_dict().items(), theirs.policy.state_dict().values()):
        assert torch.equal(a, b), name
    lengths = [info["l"] for info in ours.ep_info_buffer]
    assert lengths == [info["l"] for info in theirs.ep_info_buffer]
    np.testing.assert_allclose([i["r"] for i in ours.ep_info_buffer], [i["r"] for i in theirs.ep_info_buffer], atol=1e-6)  # Monitor rounds
    assert limit in lengths and min(lengths) < limit, "the test must cross both truncations and falls"
    assert [length for _, length, _ in ours.episodes] == lengths[-len(ours.episodes):]


def test_surrogate_and_value_losses_against_hand_computed_values() -> None:
    from repro.rl.train import clipped_max_value_loss, clipped_surrogate_loss

    advantage = torch.tensor([2.0])
    # one ratio per dimension: min(2 * 1.5, 2 * 1.2) = 2.4 and min(2 * 0.9, 2 * 0.9) = 1.8, mean 2.1
    assert clipped_surrogate_loss(advantage.unsqueeze(1), torch.tensor([[1.5, 0.9]]), 0.2).item() == pytest.approx(-2.1)
    # the joint ratio of the same action, 1.5 * 0.9 = 1.35: min(2.7, 2.4)
    assert clipped_surrogate_loss(advantage, torch.tensor([1.35]), 0.2).item() == pytest.approx(-2.4)
    # a negative advantage takes the lower bound the other way: min(-1 * 0.5, -1 * 0.8) = -0.8
    assert clipped_surrogate_loss(torch.tensor([-1.0]), torch.tensor([0.5]), 0.2).item() == pytest.approx(0.8)

    def value_loss_and_grad(value: float) -> tuple[float, float]:
        v = torch.tensor([value], requires_grad=True)
        loss = clipped_max_value_loss(v, torch.tensor([1.0]), torch.tensor([10.0]), 0.2)
        loss.backward()
        return loss.item(), v.grad.item()

    # moved 4 towards the target 10 from the old value 1: the old value moved by 0.2 has the larger
    # error, (10 - 1.2)^2, and no gradient, so the critic stops there
    assert value_loss_and_grad(5.0) == pytest.approx((8.8**2, 0.0))
    # within the clip both errors are (10 - 1.1)^2; gradient -2 * 8.9
    assert value_loss_and_grad(1.1) == pytest.approx((8.9**2, -17.8))
    # moved away from the target: the unclipped error, (10 - 0)^2 > (10 - 0.8)^2, keeps its gradient
    assert value_loss_and_grad(0.0) == pytest.approx((100.0, -20.0))


MLAGENTS = {"ratio": "per_dim", "value_loss": "clipped_max", "entropy": "mean", "advantage_norm": "buffer",
            "action_mean_scale": 1 / 3, "log_std_init": -1.0986, "adam_eps": 1e-8, "max_grad_norm": 1e9}


def test_mlagents_variant_trains_keeps_its_settings_and_scales_the_mean(tmp_path: Path, smoke_config) -> None:
    """One iteration, one minibatch, one epoch: the only Adam step sees the policy that drew the
    actions, so every per-dimension ratio is 1 (clip fraction 0, KL 0) if the old log-probabilities
    come from that policy and line up with the samples."""
    from stable_baselines3 import PPO

    from repro.rl import train as train_module
    from repro.sim.env import InstructionEnv

    buffer = int(smoke_config.ppo["buffer_size"])
    config = dataclasses.replace(smoke_config, steps=buffer, ppo={
        **smoke_config.ppo, **MLAGENTS, "n_epochs": 1, "batch_size": buffer})
    env = train_module.make_env(config)
    model = train_module.build_model(config, env, tmp_path / "tb")
    model.learn(total_timesteps=buffer)
    logged = model.logger.name_to_value
    assert logged["train/clip_fraction"] == 0.0 and abs(logged["train/approx_kl"]) < 1e-6
    assert logged["train/entropy_loss"] == pytest.approx(-(0.5 + 0.5 * np.log(2 * np.pi) - 1.0986), abs=1e-3)  # mean, not sum
    train(dataclasses.replace(config, steps=2 * buffer), tmp_path / "run")
    loaded = PPO.load(tmp_path / "run" / "policy.zip", device="cpu")
    assert (loaded.ratio, loaded.value_loss, loaded.entropy, loaded.advantage_norm) == ("per_dim", "clipped_max", "mean", "buffer")
    assert loaded.policy.optimizer.defaults["eps"] == 1e-8
    linear, _ = loaded.policy.action_net
    obs, _ = InstructionEnv(config.gait, method=config.method).reset(seed=0)
    latent = loaded.policy.mlp_extractor.forward_actor(torch.as_tensor(obs[None]))
    torch.testing.assert_close(loaded.policy.action_net(latent), linear(latent) / 3)
    mlagents_curve = read_curve(tmp_path / "run" / "curve.csv")
    train(dataclasses.replace(smoke_config, steps=2 * buffer), tmp_path / "sb3")
    assert _learned(mlagents_curve) != _learned(read_curve(tmp_path / "sb3" / "curve.csv"))


def test_bfloat16_gradient_error_is_far_below_the_minibatch_noise_ppo_already_has(tmp_path: Path) -> None:
    """Why a bfloat16 update may learn as float32 does: through the real update, on a real rollout
    (biped stepping INL) at the paper's minibatch of 2048, bfloat16 turns each network's gradient by
    well under 1 % (bfloat16 keeps ~3 digits), and the actor's by under 5 % of the turn between two
    float32 minibatches' gradients, the sampling noise PPO already has (measured: ~0.5 % against
    ~110-145 %). The critic's minibatch gradients can agree closely (an untrained critic is off the
    same way on every sample), so for it only the first bound is asserted."""
    from repro.rl import train as train_module

    torch.set_num_threads(1)  # as train() runs: two threads beside other processes make the rollout 10x slower
    fig5 = next(c for c in expand(load_spec("fig5"), smoke=True) if c.method == "INL")
    buffer = 4 * 2048
    config = dataclasses.replace(fig5, steps=buffer, ppo={
        **fig5.ppo, "buffer_size": buffer, "batch_size": 2048, "n_epochs": 1, "learning_rate": 1e-12})
    model = train_module.build_model(config, train_module.make_env(config), tmp_path / "tb")
    _, callback = model.begin_learning(buffer)
    model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)
    critic = {name for name, _ in model.policy.named_parameters() if "value" in name}
    directions: dict[str, list[tuple[torch.Tensor, torch.Tensor]]] = {}

    def unit(grads: list[torch.Tensor]) -> torch.Tensor:
        grad = torch.cat([g.flatten() for g in grads])
        return grad / grad.norm()

    def record(optimizer: torch.optim.Optimizer, args: tuple, kwargs: dict) -> None:
        named = list(model.policy.named_parameters())
        directions[model.matmul_precision].append((unit([p.grad for n, p in named if n not in critic]),
                                                   unit([p.grad for n, p in named if n in critic])))

    model.policy.optimizer.register_step_pre_hook(record)
    for precision in ("float32", "bfloat16"):  # lr 1e-12: the weights stay put between minibatches
        model.matmul_precision, directions[precision] = precision, []
        np.random.seed(0)  # RolloutBuffer.get shuffles with numpy: the same minibatches for both
        model.train()
    for net in (0, 1):  # actor, critic
        exact, rounded = (torch.stack([d[net] for d in directions[p]]) for p in ("float32", "bfloat16"))
        rounding = (rounded - exact).norm(dim=1)
        assert len(exact) == 4 and (rounding > 0).all() and rounding.max() < 0.01, rounding
        if net == 0:
            sampling = (exact - exact.roll(1, dims=0)).norm(dim=1)  # minibatch i against minibatch i - 1
            assert rounding.max() < 0.05 * sampling.min(), (rounding, sampling)


def test_bfloat16_update_rounds_at_bfloat16_and_agrees_with_the_float32_rollout(tmp_path: Path, smoke_config) -> None:
    """matmul_precision bfloat16: the networks' outputs differ from float32 at bfloat16's precision
    (so autocast is on), and the float32 rollout and the bfloat16 update agree about the policy (one
    epoch, one minibatch: ratios 1 within bfloat16 noise, none clipped)."""
    from repro.rl import train as train_module

    buffer = int(smoke_config.ppo["buffer_size"])
    config = dataclasses.replace(smoke_config, steps=buffer, ppo={
        **smoke_config.ppo, "matmul_precision": "bfloat16", "n_epochs": 1, "batch_size": buffer})
    model = train_module.build_model(config, train_module.make_env(config), tmp_path / "tb")
    obs = torch.as_tensor(model.env.reset())
    with torch.no_grad():
        exact = model.policy.mlp_extractor.forward_actor(obs)
        with model._matmul_precision():
            rounded = model.policy.mlp_extractor.forward_actor(obs).float()
    assert rounded.dtype == torch.float32 and not torch.equal(exact, rounded)
    torch.testing.assert_close(rounded, exact, rtol=0.02, atol=0.02)  # bfloat16 keeps ~3 significant digits
    model.learn(total_timesteps=buffer)
    logged = model.logger.name_to_value
    assert logged["train/clip_fraction"] == 0.0 and 0.0 <= logged["train/approx_kl"] < 1e-4
    assert all(torch.isfinite(t).all() and t.dtype == torch.float32 for t in model.policy.state_dict().values())

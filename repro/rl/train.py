"""Train one run: stable-baselines3 PPO with the paper's settings, resumable, curve as CSV.

Every PPO iteration (one rollout of `buffer_size` samples, then `n_epochs` of minibatch updates)
appends one row to curve.csv: timesteps, the mean/std reward and mean length of the episodes that
ended during that rollout, failures (episodes ended by a numerical blow-up), wall seconds and
steps/s. Checkpoints (repro.rl.checkpoint: the model with its optimizer state and the curve rows it
belongs to) come so that the gap between two never exceeds `checkpoint_every` steps; a resumed run
rolls curve.csv back to its checkpoint and continues the same curve.
"""

import copy
import io
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.utils import explained_variance
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv
from torch.nn import functional as F

from repro.errors import TrainingDiverged
from repro.files import (
    CURVE_COLUMNS,
    CURVE_FILE,
    POLICY_FILE,
    PROGRESS_FILE,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
    csv_text,
)
from repro.rl import checkpoint
from repro.rl.sb3 import PPOInternals
from repro.sim import build
from repro.sim.env import InstructionEnv

ACTIVATIONS = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU, "silu": torch.nn.SiLU, "elu": torch.nn.ELU}


def clipped_surrogate_loss(advantages: torch.Tensor, ratio: torch.Tensor, clip_range: float) -> torch.Tensor:
    """PPO's policy loss, -mean(min(A r, A clip(r, 1 - eps, 1 + eps))), over every ratio given:
    one per sample (joint) or one per sample and action dimension (per_dim, A broadcast)."""
    return -torch.min(advantages * ratio, advantages * torch.clamp(ratio, 1 - clip_range, 1 + clip_range)).mean()


def clipped_max_value_loss(values: torch.Tensor, old_values: torch.Tensor, returns: torch.Tensor,
                           clip_range: float) -> torch.Tensor:
    """ML-Agents' critic loss: the larger of the new value's squared error and that of the old value
    moved towards the new by at most clip_range, so a value stops learning once it has moved that far."""
    moved = old_values + torch.clamp(values - old_values, -clip_range, clip_range)
    return torch.max((returns - values) ** 2, (returns - moved) ** 2).mean()


class Scale(torch.nn.Module):
    """Multiply by a constant: the last layer of a scaled actor mean."""

    def __init__(self, factor: float) -> None:
        super().__init__()
        self.factor = factor

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.factor


class InstructionPolicy(ActorCriticPolicy):
    """SB3's MlpPolicy, with the actor's mean output multiplied by `action_mean_scale`.

    ML-Agents (the paper's trainer) draws u ~ N(mu, sigma) and sends clamp(u, -3, 3) / 3: a Gaussian
    of mean mu/3 and std sigma/3 clipped to [-1, 1], which is this policy with action_mean_scale 1/3
    and log_std_init ln(1/3). The scale sets how far one optimizer step moves the action relative to
    the std (docs/findings.md); at 1 the network is MlpPolicy's, layer for layer.
    """

    def __init__(self, *args: Any, action_mean_scale: float = 1.0, **kwargs: Any) -> None:
        self.action_mean_scale = action_mean_scale
        super().__init__(*args, **kwargs)  # builds the networks and the optimizer, and initialises the weights
        if action_mean_scale != 1.0:  # no new parameters: the optimizer built above still holds them all
            self.action_net = torch.nn.Sequential(self.action_net, Scale(action_mean_scale))

    def _get_constructor_parameters(self) -> dict[str, Any]:
        """SB3's hook for a policy's own arguments, which `policy.save` stores (a model's save keeps policy_kwargs)."""
        return {**super()._get_constructor_parameters(), "action_mean_scale": self.action_mean_scale}


class InstructionPPO(PPOInternals):
    """SB3's PPO with a rollout loop of our own: the same samples, less work per policy call.

    SB3's collect_rollouts builds a torch.distributions.Normal, runs the callbacks and copies the
    infos on every step; here the action is drawn from the actor's mean and std directly (the same
    draw from torch's generator and the same arithmetic as Normal.rsample/log_prob, so the buffer is
    bit-identical: tests/test_train.py), envs are stepped in place and episodes tallied without
    Monitor. The update (`train`) is SB3's, written out so that ML-Agents' variants can be chosen
    (`ratio`, `value_loss`, `entropy`, `advantage_norm`: repro/data/ppo.toml); the buffer, GAE and
    saving are SB3's; the members of SB3's that this needs and SB3 keeps private, PPOInternals names.
    """

    unsaved = ("episodes", "episode_returns", "episode_lengths")  # tallies of this process's envs, reset on resume

    def __init__(self, *args: Any, ratio: str = "joint", value_loss: str = "mse", entropy: str = "sum",
                 advantage_norm: str = "minibatch", matmul_precision: str = "float32", **kwargs: Any) -> None:
        self.ratio, self.value_loss, self.entropy, self.advantage_norm = ratio, value_loss, entropy, advantage_norm
        self.matmul_precision = matmul_precision
        super().__init__(*args, **kwargs)
        self.episodes: list[tuple[float, int, bool]] = []  # (return, length, failed), drained by the curve
        self.episode_returns: np.ndarray | None = None  # per env, of the episode under way
        self.episode_lengths: np.ndarray | None = None

    def _matmul_precision(self) -> torch.autocast:
        """The update's matrix products in bfloat16 (fp32 accumulation, fp32 weights and losses) when
        asked: 3x faster on CPUs with AMX, at bfloat16's 3 significant digits; off (float32) by default.
        The rollout stays float32: at its batch of n_envs, autocast costs more than it saves."""
        return torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.matmul_precision == "bfloat16")

    def collect_rollouts(self, env: VecEnv, callback: BaseCallback, rollout_buffer: RolloutBuffer,
                         n_rollout_steps: int) -> bool:
        """Fill the buffer with n_rollout_steps steps of every env (callbacks: rollout start/end only)."""
        assert self.next_obs is not None and not self.use_sde
        policy, envs = self.policy, env.envs  # the bare InstructionEnvs of make_env's DummyVecEnv
        policy.set_training_mode(False)
        rollout_buffer.reset()
        callback.on_rollout_start()
        if self.episode_returns is None:  # learn() has just reset the envs
            self.episode_returns, self.episode_lengths = np.zeros(len(envs)), np.zeros(len(envs), dtype=int)
        low, high = self.action_space.low, self.action_space.high
        log_sqrt_2pi = math.log(math.sqrt(2 * math.pi))
        with torch.inference_mode():
            std = policy.log_std.exp()
            log_std, var = std.log(), std**2  # as Normal(mean, std) computes them
            for _ in range(n_rollout_steps):
                latent_pi, latent_vf = policy.mlp_extractor(policy.extract_features(torch.from_numpy(self.next_obs)))
                values = policy.value_net(latent_vf)
                mean = policy.action_net(latent_pi)
                actions = mean + torch.empty_like(mean).normal_() * std
                log_probs = (-((actions - mean) ** 2) / (2 * var) - log_std - log_sqrt_2pi).sum(dim=1)
                actions_np = actions.numpy()
                clipped = np.clip(actions_np, low, high)
                new_obs = np.empty_like(self.next_obs)
                rewards = np.empty(len(envs), dtype=np.float32)
                dones = np.empty(len(envs), dtype=bool)
                for i, instruction_env in enumerate(envs):
                    obs, reward, terminated, truncated, info = instruction_env.step(clipped[i])
                    rewards[i] = reward
                    self.episode_returns[i] += reward
                    self.episode_lengths[i] += 1
                    dones[i] = terminated or truncated
                    if dones[i]:
                        self._end_episode(i, failed=info["failure"] is not None)
                        if truncated and not terminated:  # time limit: bootstrap with the value (SB3 #633)
                            terminal_value = policy.predict_values(torch.from_numpy(obs[None]))[0]
                            rewards[i] += self.gamma * terminal_value
                        obs, _ = instruction_env.reset()
                    new_obs[i] = obs
                self.num_timesteps += len(envs)
                rollout_buffer.add(self.next_obs, actions_np, rewards, self.episode_starts, values, log_probs)
                self.advance_rollout(new_obs, dones)
            last_values = policy.predict_values(torch.from_numpy(new_obs))
        rollout_buffer.compute_returns_and_advantage(last_values=last_values, dones=dones)
        callback.on_rollout_end()
        return True

    def train(self) -> None:
        """One PPO update: n_epochs passes over the rollout in minibatches, one Adam step each.

        With the default settings this is SB3's PPO.train step for step (bit-identical:
        tests/test_train.py). The variants are ML-Agents' PPO, the trainer the paper used:
        - ratio "per_dim": one probability ratio per action dimension, each clipped on its own
          (ML-Agents keeps per-dimension log-probabilities); "joint": the ratio of the whole action;
        - value_loss "clipped_max": max of the squared errors of the new value and of the old value
          moved by at most clip_range; "mse": the plain squared error;
        - entropy "mean": the entropy averaged over action dimensions; "sum": summed (SB3);
        - advantage_norm "buffer": advantages normalised once over the whole rollout; "minibatch":
          per minibatch (SB3).
        """
        policy = self.policy
        policy.set_training_mode(True)
        self.update_learning_rate(policy.optimizer)
        clip_range = self.clip_range(self.progress_remaining)  # type: ignore[operator]
        if self.ratio == "per_dim":  # a frozen copy of the actor that drew the actions, for their per-dimension log-probs
            old_actor = torch.nn.Sequential(copy.deepcopy(policy.mlp_extractor.policy_net), copy.deepcopy(policy.action_net))
            old_std = policy.log_std.detach().exp()
        if self.advantage_norm == "buffer":
            advantages = self.rollout_buffer.advantages
            self.rollout_buffer.advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-10)
        entropy_losses, pg_losses, value_losses, clip_fractions = [], [], [], []
        for _ in range(self.n_epochs):
            approx_kl_divs = []
            for batch in self.rollout_buffer.get(self.batch_size):
                with self._matmul_precision():
                    latent_pi, latent_vf = policy.mlp_extractor(policy.extract_features(batch.observations))
                    mean = policy.action_net(latent_pi).float()
                    values = policy.value_net(latent_vf).float().flatten()
                distribution = policy.action_dist.proba_distribution(mean, policy.log_std)
                if self.ratio == "joint":
                    log_prob, old_log_prob = distribution.log_prob(batch.actions), batch.old_log_prob
                else:
                    log_prob = distribution.distribution.log_prob(batch.actions)  # Normal's, per dimension
                    with torch.no_grad(), self._matmul_precision():
                        old_mean = old_actor(policy.extract_features(batch.observations)).float()
                        old_log_prob = torch.distributions.Normal(old_mean, torch.ones_like(old_mean) * old_std).log_prob(batch.actions)
                entropy = distribution.entropy()
                if self.entropy == "mean":
                    entropy = entropy / batch.actions.shape[1]
                advantages = batch.advantages
                if self.advantage_norm == "minibatch" and len(advantages) > 1:
                    advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
                if self.ratio == "per_dim":
                    advantages = advantages.unsqueeze(1)  # one advantage for every dimension's ratio
                ratio = torch.exp(log_prob - old_log_prob)
                policy_loss = clipped_surrogate_loss(advantages, ratio, clip_range)
                if self.value_loss == "clipped_max":
                    value_loss = clipped_max_value_loss(values, batch.old_values, batch.returns, clip_range)
                else:
                    value_loss = F.mse_loss(batch.returns, values)
                entropy_loss = -torch.mean(entropy)
                loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss
                pg_losses.append(policy_loss.item())
                clip_fractions.append(torch.mean((torch.abs(ratio - 1) > clip_range).float()).item())
                value_losses.append(value_loss.item())
                entropy_losses.append(entropy_loss.item())
                with torch.no_grad():
                    log_ratio = log_prob - old_log_prob
                    approx_kl_divs.append(torch.mean((torch.exp(log_ratio) - 1) - log_ratio).cpu().numpy())
                policy.optimizer.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(policy.parameters(), self.max_grad_norm)
                policy.optimizer.step()
            self.count_update_epoch()
        for name, value in (
            ("entropy_loss", np.mean(entropy_losses)), ("policy_gradient_loss", np.mean(pg_losses)),
            ("value_loss", np.mean(value_losses)), ("approx_kl", np.mean(approx_kl_divs)),
            ("clip_fraction", np.mean(clip_fractions)), ("loss", loss.item()),
            ("explained_variance", explained_variance(self.rollout_buffer.values.flatten(), self.rollout_buffer.returns.flatten())),
            ("std", torch.exp(policy.log_std).mean().item()),
        ):
            self.logger.record(f"train/{name}", value)
        self.logger.record("train/n_updates", self.update_epochs, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)

    def _end_episode(self, i: int, failed: bool) -> None:
        """Record env i's finished episode (for the curve and SB3's tensorboard log) and restart its tally."""
        ret, length = float(self.episode_returns[i]), int(self.episode_lengths[i])
        self.episodes.append((ret, length, failed))
        self.ep_info_buffer.append({"r": ret, "l": length})
        self.episode_returns[i], self.episode_lengths[i] = 0.0, 0


def make_env(config: Any) -> DummyVecEnv:
    """`n_envs` envs in this process: one batched policy call serves them all (the speed lever).

    DummyVecEnv only holds them (SB3's learn() wants a VecEnv): InstructionPPO steps them itself."""
    def one() -> InstructionEnv:
        return build.make_env(config)

    return DummyVecEnv([one for _ in range(int(config.ppo["n_envs"]))])


def build_model(config: Any, env: DummyVecEnv, tb_dir: Path) -> InstructionPPO:
    """The paper's PPO (Section IV.C); settings come from config.ppo (repro/data/ppo.toml + spec),
    already validated by repro.harness.spec (choices, ranges, buffer_size a multiple of n_envs)."""
    ppo = config.ppo
    n_envs = int(ppo["n_envs"])
    lr = float(ppo["learning_rate"])
    schedule = (lambda remaining: lr * remaining) if ppo["lr_schedule"] == "linear" else lr
    return InstructionPPO(
        InstructionPolicy,
        env,
        learning_rate=schedule,
        n_steps=int(ppo["buffer_size"]) // n_envs,
        batch_size=int(ppo["batch_size"]),
        n_epochs=int(ppo["n_epochs"]),
        gamma=float(ppo["gamma"]),
        gae_lambda=float(ppo["gae_lambda"]),
        clip_range=float(ppo["clip_range"]),
        ent_coef=float(ppo["ent_coef"]),
        vf_coef=float(ppo["vf_coef"]),
        max_grad_norm=float(ppo["max_grad_norm"]),
        ratio=ppo["ratio"],
        value_loss=ppo["value_loss"],
        entropy=ppo["entropy"],
        advantage_norm=ppo["advantage_norm"],
        matmul_precision=ppo["matmul_precision"],
        policy_kwargs={
            "net_arch": {"pi": list(ppo["actor_hidden"]), "vf": list(ppo["critic_hidden"])},
            "activation_fn": ACTIVATIONS[ppo["activation"]],
            "log_std_init": float(ppo["log_std_init"]),
            "action_mean_scale": float(ppo["action_mean_scale"]),
            "optimizer_kwargs": {"eps": float(ppo["adam_eps"])},
        },
        tensorboard_log=str(tb_dir),
        seed=int(config.seed),
        device="cpu",
        verbose=0,
    )


class _CurveAndCheckpoints(BaseCallback):
    """After each update: a curve row from the rollout's episodes, and maybe a checkpoint."""

    def __init__(self, run_dir: Path, config: Any, rows: list[dict[str, Any]], wall_before: float) -> None:
        super().__init__()
        self.run_dir = run_dir
        self.config = config
        self.rows = rows
        self.wall_before = wall_before
        self.started = time.monotonic()
        self.last_row_time = self.started
        self.last_row_steps = int(rows[-1]["timesteps"]) if rows else 0
        self.last_ckpt_steps = self.last_row_steps
        self.pending = False

    def _on_step(self) -> bool:
        return True  # InstructionPPO's rollout calls no per-step callbacks

    def _on_rollout_end(self) -> None:
        self.pending = True

    def _on_rollout_start(self) -> None:
        if self.pending:  # the previous rollout's update has just finished
            self.finish_iteration()

    def finish_iteration(self) -> None:
        """Write the row of the iteration just trained; checkpoint if the next would exceed the gap."""
        self.pending = False
        now = time.monotonic()
        steps = int(self.model.num_timesteps)
        returns = [ret for ret, _, _ in self.model.episodes]
        lengths = [length for _, length, _ in self.model.episodes]
        self.rows.append({
            "timesteps": steps,
            "ep_rew_mean": float(np.mean(returns)) if returns else math.nan,
            "ep_rew_std": float(np.std(returns)) if returns else math.nan,
            "ep_len_mean": float(np.mean(lengths)) if returns else math.nan,
            "episodes": len(returns),
            "failures": sum(failed for _, _, failed in self.model.episodes),
            "wall_s": round(self.wall_before + now - self.started, 3),
            "steps_per_s": round((steps - self.last_row_steps) / max(now - self.last_row_time, 1e-9), 1),
        })
        self.model.episodes.clear()
        self.last_row_steps, self.last_row_time = steps, now
        try:
            check_finite(self.model)
        except TrainingDiverged:  # the rollout's row is measured before the update: keep it, then stop
            atomic_write_text(self.run_dir / CURVE_FILE, csv_text(self.rows, CURVE_COLUMNS))
            raise
        buffer = int(self.config.ppo["buffer_size"])
        last = steps >= int(self.config.steps)
        if last or steps + buffer - self.last_ckpt_steps > int(self.config.checkpoint_every):
            checkpoint.save(self.run_dir, self.model, self.rows, CURVE_COLUMNS)
            self.last_ckpt_steps = steps
        else:
            atomic_write_text(self.run_dir / CURVE_FILE, csv_text(self.rows, CURVE_COLUMNS))
        atomic_write_json(self.run_dir / PROGRESS_FILE, {
            "timesteps": steps, "total": int(self.config.steps),
            "steps_per_s": self.rows[-1]["steps_per_s"], "time": time.time(),
        })


LOG_STD_LIMIT = 2.0  # std e^2 = 7.4 on actions clipped to [-1, 1]: exploration is noise, the policy is lost;
# every committed policy stays below 0.11, an lr of 0.1 reaches 6 (docs/robustness.md)


def check_finite(model: InstructionPPO) -> None:
    """After each update: the losses SB3 logged and every network parameter must be finite, and the
    exploration must not have blown up (any action dimension's log_std above LOG_STD_LIMIT)."""
    logged = model.logger.name_to_value
    for name in ("train/loss", "train/value_loss", "train/policy_gradient_loss", "train/std"):
        value = logged.get(name)
        if value is not None and not (math.isfinite(value) and (value > 0.0 or name != "train/std")):
            raise TrainingDiverged(f"{name.removeprefix('train/')} = {value} after the update", model.num_timesteps)
    for name, tensor in model.policy.state_dict().items():
        if not torch.isfinite(tensor).all():
            raise TrainingDiverged(f"non-finite values in network parameter '{name}'", model.num_timesteps)
    log_std = float(model.policy.log_std.detach().max())
    if log_std > LOG_STD_LIMIT:
        raise TrainingDiverged(f"exploration blew up: log_std = {log_std:.2f} > {LOG_STD_LIMIT:g} (std {math.exp(log_std):.3g} "
                               "on actions in [-1, 1]) after the update", model.num_timesteps)


def train(config: Any, run_dir: Path) -> str:
    """Train `config` into `run_dir` (resuming if possible); returns a one-line note on how it started."""
    torch.set_num_threads(1)
    # torch.distributions re-checks every Normal's arguments on each policy call; skipping that
    # only changes how a diverged std is reported (TrainingDiverged after the update, not a ValueError)
    torch.distributions.Distribution.set_default_validate_args(False)
    run_dir.mkdir(parents=True, exist_ok=True)
    env = make_env(config)
    try:
        start = checkpoint.resume(run_dir, lambda path: InstructionPPO.load(path, env=env, device="cpu"))
        model, rows = start.model, start.rows
        if model is None:
            model = build_model(config, env, run_dir / "tb")
        else:
            model.tensorboard_log = str(run_dir / "tb")
        wall_before = float(rows[-1]["wall_s"]) if rows else 0.0
        callback = _CurveAndCheckpoints(run_dir, config, rows, wall_before)
        remaining = int(config.steps) - int(model.num_timesteps)
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=callback, reset_num_timesteps=False, tb_log_name="ppo")
            if callback.pending:
                callback.finish_iteration()
        save_policy(model, run_dir / POLICY_FILE)
        return start.note()
    finally:
        env.close()


def save_policy(model: InstructionPPO, path: Path) -> None:
    """The final policy without optimizer moments (a third of the size); still loads with PPO.load."""
    full_optimizer = model.policy.optimizer
    model.policy.optimizer = type(full_optimizer)(model.policy.parameters(), **full_optimizer.defaults)
    try:
        buffer = io.BytesIO()
        model.save(buffer)
        atomic_write_bytes(path, buffer.getvalue())
    finally:
        model.policy.optimizer = full_optimizer

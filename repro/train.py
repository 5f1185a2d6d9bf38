"""Train one run: stable-baselines3 PPO with the paper's settings, resumable, curve as CSV.

Every PPO iteration (one rollout of `buffer_size` samples, then `n_epochs` of minibatch updates)
appends one row to curve.csv: timesteps, the mean/std reward and mean length of the episodes that
ended during that rollout, failures (episodes ended by a numerical blow-up), wall seconds and
steps/s. Checkpoints (model with optimizer state + the curve length they belong to) are written
atomically so that the gap between two never exceeds `checkpoint_every` steps; a resumed run rolls
curve.csv back to its checkpoint and continues the same curve.
"""

import io
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from repro.cache import (
    CURVE_COLUMNS,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
    csv_text,
    read_curve,
)
from repro.env import InstructionEnv
from repro.errors import ReproError

ACTIVATIONS = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU, "silu": torch.nn.SiLU, "elu": torch.nn.ELU}


class TrainingDiverged(ReproError):
    """Non-finite network weights or losses: the run stops and says so in its metadata."""


class InstructionPPO(PPO):
    """SB3's PPO with a rollout loop of our own: the same samples, less work per policy call.

    SB3's collect_rollouts builds a torch.distributions.Normal, runs the callbacks and copies the
    infos on every step; here the action is drawn from the actor's mean and std directly (the same
    draw from torch's generator and the same arithmetic as Normal.rsample/log_prob, so the buffer is
    bit-identical: tests/test_train.py), envs are stepped in place and episodes tallied without
    Monitor. The update (`train`), the buffer, GAE and saving are SB3's, untouched.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.episodes: list[tuple[float, int, bool]] = []  # (return, length, failed), drained by the curve
        self.episode_returns: np.ndarray | None = None  # per env, of the episode under way
        self.episode_lengths: np.ndarray | None = None

    def _excluded_save_params(self) -> list[str]:
        """Episode tallies belong to this process's envs, which a resumed run resets."""
        return [*super()._excluded_save_params(), "episodes", "episode_returns", "episode_lengths"]

    def collect_rollouts(self, env: VecEnv, callback: BaseCallback, rollout_buffer: RolloutBuffer,
                         n_rollout_steps: int) -> bool:
        """Fill the buffer with n_rollout_steps steps of every env (callbacks: rollout start/end only)."""
        assert self._last_obs is not None and not self.use_sde
        policy, envs = self.policy, env.envs  # the bare InstructionEnvs of make_env's DummyVecEnv
        policy.set_training_mode(False)
        rollout_buffer.reset()
        callback.on_rollout_start()
        if self.episode_returns is None:  # learn() has just reset the envs
            self.episode_returns, self.episode_lengths = np.zeros(len(envs)), np.zeros(len(envs), dtype=int)
        low, high = self.action_space.low, self.action_space.high
        log_sqrt_2pi = math.log(math.sqrt(2 * math.pi))
        with torch.no_grad():
            std = policy.log_std.exp()
            log_std, var = std.log(), std**2  # as Normal(mean, std) computes them
            for _ in range(n_rollout_steps):
                latent_pi, latent_vf = policy.mlp_extractor(policy.extract_features(torch.from_numpy(self._last_obs)))
                values = policy.value_net(latent_vf)
                mean = policy.action_net(latent_pi)
                actions = mean + torch.empty_like(mean).normal_() * std
                log_probs = (-((actions - mean) ** 2) / (2 * var) - log_std - log_sqrt_2pi).sum(dim=1)
                actions_np = actions.numpy()
                clipped = np.clip(actions_np, low, high)
                new_obs = np.empty_like(self._last_obs)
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
                rollout_buffer.add(self._last_obs, actions_np, rewards, self._last_episode_starts, values, log_probs)
                self._last_obs, self._last_episode_starts = new_obs, dones
            last_values = policy.predict_values(torch.from_numpy(new_obs))
        rollout_buffer.compute_returns_and_advantage(last_values=last_values, dones=dones)
        callback.on_rollout_end()
        return True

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
        return InstructionEnv(gait=config.gait, method=config.method, k_b=config.k_b, reward=config.reward)

    return DummyVecEnv([one for _ in range(int(config.ppo["n_envs"]))])


def build_model(config: Any, env: DummyVecEnv, tb_dir: Path) -> InstructionPPO:
    """The paper's PPO (Section IV.C); settings come from config.ppo (repro/data/ppo.toml + spec),
    already validated by repro.spec (choices, ranges, buffer_size a multiple of n_envs)."""
    ppo = config.ppo
    n_envs = int(ppo["n_envs"])
    lr = float(ppo["learning_rate"])
    schedule = (lambda remaining: lr * remaining) if ppo["lr_schedule"] == "linear" else lr
    return InstructionPPO(
        "MlpPolicy",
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
        policy_kwargs={
            "net_arch": {"pi": list(ppo["actor_hidden"]), "vf": list(ppo["critic_hidden"])},
            "activation_fn": ACTIVATIONS[ppo["activation"]],
            "log_std_init": float(ppo["log_std_init"]),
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
        _check_finite(self.model)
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
        buffer = int(self.config.ppo["buffer_size"])
        last = steps >= int(self.config.steps)
        if last or steps + buffer - self.last_ckpt_steps > int(self.config.checkpoint_every):
            save_checkpoint(self.run_dir, self.model, self.rows)
            self.last_ckpt_steps = steps
        else:
            atomic_write_text(self.run_dir / "curve.csv", csv_text(self.rows, CURVE_COLUMNS))
        atomic_write_json(self.run_dir / "progress.json", {
            "timesteps": steps, "total": int(self.config.steps),
            "steps_per_s": self.rows[-1]["steps_per_s"], "time": time.time(),
        })


def _check_finite(model: PPO) -> None:
    """After each update: the losses SB3 logged and every network parameter must be finite."""
    logged = model.logger.name_to_value
    for name in ("train/loss", "train/value_loss", "train/policy_gradient_loss", "train/std"):
        value = logged.get(name)
        if value is not None and not (math.isfinite(value) and (value > 0.0 or name != "train/std")):
            raise TrainingDiverged(f"training diverged: {name.removeprefix('train/')} = {value} after the update")
    for name, tensor in model.policy.state_dict().items():
        if not torch.isfinite(tensor).all():
            raise TrainingDiverged(f"training diverged: non-finite values in network parameter '{name}'")


def save_checkpoint(run_dir: Path, model: PPO, rows: list[dict[str, Any]]) -> None:
    """Model file first, then the pointer that names it; a crash between leaves the old pair valid."""
    ckpt = run_dir / "ckpt"
    ckpt.mkdir(exist_ok=True)
    steps = int(model.num_timesteps)
    buffer = io.BytesIO()
    model.save(buffer)
    atomic_write_bytes(ckpt / f"model_{steps}.zip", buffer.getvalue())
    atomic_write_text(run_dir / "curve.csv", csv_text(rows, CURVE_COLUMNS))
    atomic_write_json(ckpt / "state.json", {"timesteps": steps, "rows": len(rows), "model": f"model_{steps}.zip"})
    for old in ckpt.glob("model_*.zip"):
        if old.name != f"model_{steps}.zip":
            old.unlink()


def _resume(run_dir: Path, env: DummyVecEnv) -> tuple[InstructionPPO | None, list[dict[str, Any]], str]:
    """Load the last checkpoint and the curve rows it belongs to; later rows are rolled back."""
    state_path = run_dir / "ckpt" / "state.json"
    rows: list[dict[str, Any]] = read_curve(run_dir / "curve.csv") if (run_dir / "curve.csv").exists() else []
    if not state_path.exists():
        return None, [], "fresh start" if not rows else f"no checkpoint: discarded {len(rows)} curve rows"
    state = json.loads(state_path.read_text())
    model = InstructionPPO.load(run_dir / "ckpt" / state["model"], env=env, device="cpu")
    kept = [r for r in rows if int(r["timesteps"]) <= state["timesteps"]]
    if len(kept) != state["rows"]:
        raise ReproError(
            f"{run_dir}: curve.csv has {len(kept)} rows up to the checkpoint at {state['timesteps']} steps, "
            f"expected {state['rows']}; delete the run with `repro clean` and rerun it"
        )
    note = f"resumed from checkpoint at {state['timesteps']} steps"
    if len(rows) > len(kept):
        note += f" (rolled back {len(rows) - len(kept)} curve rows written after it)"
    return model, kept, note


def train(config: Any, run_dir: Path) -> str:
    """Train `config` into `run_dir` (resuming if possible); returns a one-line note on how it started."""
    torch.set_num_threads(1)
    # torch.distributions re-checks every Normal's arguments on each policy call; skipping that
    # only changes how a diverged std is reported (TrainingDiverged after the update, not a ValueError)
    torch.distributions.Distribution.set_default_validate_args(False)
    run_dir.mkdir(parents=True, exist_ok=True)
    env = make_env(config)
    try:
        model, rows, note = _resume(run_dir, env)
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
        save_policy(model, run_dir / "policy.zip")
        return note
    finally:
        env.close()


def save_policy(model: PPO, path: Path) -> None:
    """The final policy without optimizer moments (a third of the size); still loads with PPO.load."""
    full_optimizer = model.policy.optimizer
    model.policy.optimizer = type(full_optimizer)(model.policy.parameters(), **full_optimizer.defaults)
    try:
        buffer = io.BytesIO()
        model.save(buffer)
        atomic_write_bytes(path, buffer.getvalue())
    finally:
        model.policy.optimizer = full_optimizer

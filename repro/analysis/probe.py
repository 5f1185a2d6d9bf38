"""`repro probe FIG RUN`: a run's first PPO update, one Adam step at a time.

PPO's clip bounds the surrogate objective, not the step: a sample whose probability ratio r has
left [1 - clip_range, 1 + clip_range] in the favoured direction stops contributing gradient, yet
Adam's momentum keeps moving the policy. A curve shows only the outcome of that (a good start
thrown away within an iteration, docs/findings.md); the probe shows the update itself. It builds
the run as `repro run` would (the spec, its [ppo] overrides, the seed), collects the first rollout,
and runs the first update with gradient and optimizer hooks that only read. After each Adam step it
measures, on the whole rollout:
- mean_abs_action_change: mean |change| of the policy's mean action (action units: [-1, 1] spans
  the joint range, Eq. 8);
- kl: KL(rollout policy || current policy), the estimate mean((r - 1) - log r) over the rollout's
  own actions (always >= 0);
- outside_clip: the fraction of the rollout's samples with |r - 1| > clip_range (of its samples'
  action dimensions for a run with ratio = "per_dim", which clips one ratio per dimension);
and, for that step's minibatch, the actor's and the critic's gradient norms before SB3 scales the
whole gradient down to max_grad_norm, and that scale.
Output: a table, and results/probes/<figure>_<run>-<key>.csv with a .json beside it (command,
commit, library versions, the rollout's episodes). Nothing of the run's cache is read or written.
"""

import difflib
import math
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from repro import paths
from repro.errors import ReproError
from repro.files import atomic_write_json, atomic_write_text, csv_text
from repro.harness.cache import run_key
from repro.settings import RunSettings
from repro.harness.spec import expand, load_spec
from repro.harness.worker import meta_base, single_torch_thread
from repro.rl.train import InstructionPPO, build_model, make_env

COLUMNS = ("step", "epoch", "minibatch", "mean_abs_action_change", "kl", "outside_clip",
           "actor_grad_norm", "critic_grad_norm", "grad_scale", "action_std")


@dataclass(frozen=True)
class Probe:
    config: RunSettings
    rows: list[dict[str, Any]]  # one per Adam step of the first update, COLUMNS
    episodes: list[tuple[float, int, bool]]  # the first rollout's finished episodes: (return, length, failed)
    policy: dict[str, torch.Tensor]  # the policy's state_dict after the update, as a run's first checkpoint holds it


def kl_estimate(log_ratio: torch.Tensor) -> float:
    """KL(old || new) from samples of the old policy, log_ratio = log p_new(a) - log p_old(a):
    mean((r - 1) - log r), unbiased and never negative (every term is >= 0)."""
    return float((torch.expm1(log_ratio) - log_ratio).mean())


def find_run(figure: str, run: str, smoke: bool = False) -> RunSettings:
    """The RunSettings a figure's spec gives the run named `run` (as `repro list` shows it)."""
    configs = {config.name: config for config in expand(load_spec(figure), smoke=smoke)}
    if run not in configs:
        close = difflib.get_close_matches(run, configs, n=1)
        hint = f"; did you mean {close[0]}?" if close else ""
        raise ReproError(f"{figure} has no run {run!r}{hint} Its runs{' (smoke)' if smoke else ''}: "
                         f"{', '.join(configs)}")
    return configs[run]


def _squared_norm_hooks(parameters: list[torch.nn.Parameter], total: list[float]) -> None:
    """Add each backward's squared gradient norm of `parameters` into total[0] (read only)."""
    def add(grad: torch.Tensor) -> None:
        total[0] += float(grad.square().sum())
    for parameter in parameters:
        parameter.register_hook(add)


def outside_clip(log_p_now: torch.Tensor, log_p_0: torch.Tensor, clip_range: float, per_dim: bool) -> float:
    """Share of the ratios the update clips that lie outside [1 - clip_range, 1 + clip_range]:
    one per sample (the joint ratio), or one per sample and action dimension (ratio = "per_dim").
    Arguments are per-dimension log-probabilities of the rollout's actions, now and at the start."""
    log_ratio = log_p_now - log_p_0 if per_dim else (log_p_now - log_p_0).sum(-1)
    return float((torch.expm1(log_ratio).abs() > clip_range).float().mean())


def _step_recorder(model: InstructionPPO, rows: list[dict[str, Any]]) -> Callable[..., None]:
    """An optimizer post-step hook that appends one row per Adam step."""
    policy, buffer = model.policy, model.rollout_buffer
    obs = torch.as_tensor(buffer.observations.reshape(-1, *buffer.obs_shape))
    actions = torch.as_tensor(buffer.actions.reshape(-1, buffer.action_dim))
    with torch.no_grad():
        start = policy.get_distribution(obs).distribution
        mean_0, log_p_0_dims = start.mean.clone(), start.log_prob(actions)
        log_p_0 = log_p_0_dims.sum(-1)
    per_epoch = math.ceil(buffer.buffer_size * buffer.n_envs / model.batch_size)
    clip_range = model.clip_range(1.0)
    actor = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters(), policy.log_std]
    critic = [*policy.mlp_extractor.value_net.parameters(), *policy.value_net.parameters()]
    actor_sq, critic_sq = [0.0], [0.0]
    _squared_norm_hooks(actor, actor_sq)
    _squared_norm_hooks(critic, critic_sq)

    def record(optimizer: torch.optim.Optimizer, args: Any, kwargs: Any) -> None:
        with torch.no_grad():
            now = policy.get_distribution(obs).distribution
            log_p_dims = now.log_prob(actions)
            log_ratio = log_p_dims.sum(-1) - log_p_0
            change = float((now.mean - mean_0).abs().mean())
            outside = outside_clip(log_p_dims, log_p_0_dims, clip_range, per_dim=model.ratio == "per_dim")
            std = float(policy.log_std.exp().mean())
        norm = math.sqrt(actor_sq[0] + critic_sq[0])
        step = len(rows)
        rows.append({
            "step": step + 1, "epoch": step // per_epoch + 1, "minibatch": step % per_epoch + 1,
            "mean_abs_action_change": change, "kl": kl_estimate(log_ratio), "outside_clip": outside,
            "actor_grad_norm": math.sqrt(actor_sq[0]), "critic_grad_norm": math.sqrt(critic_sq[0]),
            "grad_scale": min(1.0, model.max_grad_norm / (norm + 1e-6)),  # clip_grad_norm_'s factor
            "action_std": std,
        })
        actor_sq[0] = critic_sq[0] = 0.0

    return record


class _Nothing(BaseCallback):
    def _on_step(self) -> bool:
        return True


def probe(config: RunSettings) -> Probe:
    """The first rollout and first update of `config`'s run, as `repro run` trains it."""
    single_torch_thread()
    with tempfile.TemporaryDirectory() as tb_dir:
        env = make_env(config)
        model = build_model(config, env, Path(tb_dir))
        model.begin_learning(config.steps)
        callback = _Nothing()
        callback.init_callback(model)
        model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)
        model.advance_progress(config.steps)  # as learn() does
        rows: list[dict[str, Any]] = []
        model.policy.optimizer.register_step_post_hook(_step_recorder(model, rows))
        model.train()
        env.close()
    policy = {name: tensor.clone() for name, tensor in model.policy.state_dict().items()}
    return Probe(config, rows, list(model.episodes), policy)


def write(result: Probe) -> Path:
    """results/probes/<figure>_<run>-<key>.csv, and its .json: what was probed, with what code."""
    key = run_key(result.config)
    out = paths.results_dir() / "probes" / f"{result.config.figure}_{result.config.name}-{key[:12]}.csv"
    out.parent.mkdir(parents=True, exist_ok=True)
    episodes = [{"return": ret, "length": length, "failed": failed} for ret, length, failed in result.episodes]
    atomic_write_json(out.with_suffix(".json"), {
        **meta_base(), "run_key": key, "config": result.config.to_dict(), "rollout_episodes": episodes,
    })
    atomic_write_text(out, csv_text(result.rows, COLUMNS))
    return out


def table(result: Probe) -> str:
    """The rollout's episodes in one line, then every step of the update."""
    returns = [ret for ret, _, _ in result.episodes]
    lengths = [length for _, length, _ in result.episodes]
    rollout = (f"first rollout: {len(returns)} episodes ended, mean length {np.mean(lengths):.0f}, "
               f"mean return {np.mean(returns):.1f}" if returns else "first rollout: no episode ended")
    head = (f"{'step':>4} {'epoch':>5} {'|d mean action|':>15} {'KL':>10} {'outside clip':>12} "
            f"{'actor grad':>10} {'critic grad':>11} {'grad scale':>10} {'std':>6}")
    lines = [rollout, head]
    for row in result.rows:
        lines.append(
            f"{row['step']:>4} {row['epoch']:>5} {row['mean_abs_action_change']:>15.4f} {row['kl']:>10.4f} "
            f"{row['outside_clip']:>12.3f} {row['actor_grad_norm']:>10.3g} {row['critic_grad_norm']:>11.3g} "
            f"{row['grad_scale']:>10.3g} {row['action_std']:>6.4f}"
        )
    return "\n".join(lines)

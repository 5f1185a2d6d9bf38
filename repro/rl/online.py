"""Train one online run (paper Sec. VI.B): one robot, never reset, one PPO update after each episode.

The loop below is the whole method. SB3's PPO (InstructionPPO, the settings of repro/data/ppo.toml
and the spec) collects one rollout of `learn_steps` samples, which is exactly one episode of the
OnlineEnv (repro.sim.online): the robot learns for learn_steps, then at the episode's end the env's
reset() walks it on the feedforward alone through the update and the recovery, in simulated time.
Then PPO updates on that episode, and the episode's row goes into curve.csv: the columns every run
has (timesteps = learning steps so far, ep_rew_mean = this episode's reward) and ONLINE_COLUMNS.

Checkpoints (repro.rl.checkpoint) hold the model, the curve and the robot's state (world_N.json,
beside the model): a resumed run continues from the robot as it was at the checkpoint (pose,
velocities, gait phase, falls so far), not from the reset pose; contacts restart, so the
continuation is close to the uninterrupted run, not equal to it. Checkpoints come every
`checkpoint_every` learning steps.
"""

import dataclasses
import time
from pathlib import Path
from typing import Any

import torch
from stable_baselines3.common.vec_env import DummyVecEnv

from repro.files import (
    CURVE_COLUMNS,
    CURVE_FILE,
    POLICY_FILE,
    PROGRESS_FILE,
    atomic_write_json,
    atomic_write_text,
    csv_text,
)
from repro.rl import checkpoint
from repro.rl.train import InstructionPPO, build_model, check_finite, save_policy
from repro.sim import build
from repro.sim.online import OnlineEnv, World
from repro.sim.robots import CONTROL_DT_S

# per episode, after the columns of every curve: its number, simulated minutes at its end (after its
# feedforward stretch), the mean yaw rate while learning (rad/s, left positive), the displacement
# while learning along the run's initial heading (m), falls so far (the whole run), and this
# episode's falls while learning and while on the feedforward alone
ONLINE_COLUMNS = ("episode", "sim_minutes", "yaw_rate_mean", "forward_m", "falls", "falls_learning", "falls_feedforward")
COLUMNS = CURVE_COLUMNS + ONLINE_COLUMNS


def make_online_env(config: Any) -> DummyVecEnv:
    """The run's one robot: an InstructionEnv without a step limit inside an OnlineEnv."""
    def one() -> OnlineEnv:
        return build.make_online_env(config)

    return DummyVecEnv([one])


def train_online(config: Any, run_dir: Path) -> str:
    """Train `config` (an online RunSettings) into `run_dir`, resuming if possible; returns how it started."""
    torch.set_num_threads(1)
    torch.distributions.Distribution.set_default_validate_args(False)  # as repro.rl.train does
    run_dir.mkdir(parents=True, exist_ok=True)
    vec = make_online_env(config)
    robot: OnlineEnv = vec.envs[0]
    try:
        model, rows, note = _resume(run_dir, vec, robot)
        if model is None:
            model = build_model(config, vec, run_dir / "tb")
        model.tensorboard_log = str(run_dir / "tb")
        total, callback = model.begin_learning(int(config.steps) - model.num_timesteps, reset_num_timesteps=False,
                                               tb_log_name="ppo")  # resets a fresh run's robot: it starts stepping in place
        started, wall_before = time.monotonic(), float(rows[-1]["wall_s"]) if rows else 0.0
        last_ckpt = model.num_timesteps
        while model.num_timesteps < total:
            row_start, steps_before = time.monotonic(), model.num_timesteps
            model.collect_rollouts(vec, callback, model.rollout_buffer, model.n_steps)  # one episode, then its reset
            model.advance_progress(total)
            model.dump_logs(len(rows) + 1)  # the episode's return into tb/, as learn() logs it
            model.train()  # PPO on that episode, while (in simulated time) the robot walked on the feedforward
            check_finite(model)
            rows.append(_row(model, robot, len(rows) + 1, wall_before + time.monotonic() - started,
                             (model.num_timesteps - steps_before) / max(time.monotonic() - row_start, 1e-9)))
            if model.num_timesteps >= total or model.num_timesteps + model.n_steps - last_ckpt > config.checkpoint_every:
                checkpoint.save(run_dir, model, rows, COLUMNS, beside={"world": dataclasses.asdict(robot.world())})
                last_ckpt = model.num_timesteps
            else:
                atomic_write_text(run_dir / CURVE_FILE, csv_text(rows, COLUMNS))
            atomic_write_json(run_dir / PROGRESS_FILE, {"timesteps": model.num_timesteps, "total": int(config.steps),
                                                        "steps_per_s": rows[-1]["steps_per_s"], "time": time.time()})
        save_policy(model, run_dir / POLICY_FILE)
        return note
    finally:
        vec.close()


def _row(model: InstructionPPO, robot: OnlineEnv, number: int, wall_s: float, steps_per_s: float) -> dict[str, Any]:
    """The curve row of the episode just learned on (the one the env's reset has just finished)."""
    (episode,) = robot.finished
    robot.finished.clear()
    failures = sum(failed for _, _, failed in model.episodes)
    model.episodes.clear()
    return {
        "timesteps": int(model.num_timesteps), "ep_rew_mean": episode.reward, "ep_rew_std": 0.0,
        "ep_len_mean": float(episode.steps), "episodes": 1, "failures": failures, "wall_s": round(wall_s, 3),
        "steps_per_s": round(steps_per_s, 1), "episode": number, "sim_minutes": round(robot.sim_minutes, 6),
        "yaw_rate_mean": episode.yaw_rate_sum / episode.steps, "forward_m": robot.forward_m(episode),
        "falls": robot.falls, "falls_learning": episode.falls_learning, "falls_feedforward": episode.falls_feedforward,
    }


def _resume(run_dir: Path, vec: DummyVecEnv, robot: OnlineEnv) -> tuple[InstructionPPO | None, list[dict[str, Any]], str]:
    """The last checkpoint's model and curve rows, and the robot put back as it was there."""
    start = checkpoint.resume(run_dir, lambda path: InstructionPPO.load(path, env=vec, device="cpu"), beside=("world",))
    if start.model is None:
        return None, [], start.note()
    world = World(**start.beside["world"])
    start.model.start_from(robot.restore(world)[None])
    return start.model, start.rows, start.note(
        f", the robot as it was there ({world.sim_steps * CONTROL_DT_S / 60.0:.2f} simulated minutes, {world.falls} falls)")

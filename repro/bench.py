"""`repro bench`: physics, env and training throughput for both robots, measured side by side.

1. physics: raw `stepSimulation` calls/s at the robot's physics step (robot standing, one process);
2. env: steps/s of the env phase 3 trains in, with random actions drawn as the untrained policy draws them
   (Gaussian, the initial std of repro/data/ppo.toml), one process per core, summed over the cores;
   uniform actions would make the robot fall within ~20 steps and time mostly falls and resets,
   which training does not see;
3. training: PPO steps/s exactly as `repro run` trains (the fig5/fig6 INL config, paper settings),
   one run per core, summed; timed from each run's own curve (model set-up and imports excluded);
   then the same with the other `matmul_precision` (float32 <-> bfloat16 update), a second row per
   robot, so that the lever is measured side by side with the default.
The ratio 3/2 says how much of the simulator's speed training keeps. Its ceiling (what it would
be if the rollout cost nothing beyond env steps) is env step / (env step + update per sample): the
update, 3 epochs through the paper's 3x512 actor (~10 MFLOP per sample), does not shrink with a
faster rollout. Phases 2 and 3 alternate in rounds (3, or 1 with --quick), each training phase one
PPO iteration per run. Within training, the time in env.step and in PPO's update is clocked too
(the training processes only), so the CSV also says where training time goes, a split that machine
load cannot skew the way it skews two phases. Results go to results/bench/bench-<UTC time>.csv
with the commit (and whether the tree had edits: git_dirty) and machine beside them; a quick
bench's CSV (bench-<UTC time>-quick.csv) is git-ignored.
"""

import dataclasses
import os
import platform
import tempfile
import time
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from repro import paths
from repro.files import atomic_write_text, csv_text, read_curve
from repro.harness.cache import library_versions
from repro.harness.spec import PPO_CHOICES, load_ppo_defaults
from repro.harness.worker import git_state, single_torch_thread, worker_pool
from repro.settings import RunSettings

ROBOT_FIGURES = {"a1": "fig6", "biped": "fig5"}  # the stepping figures: INL run of each robot


def physics_rate(robot_name: str, seconds: float) -> float:
    """stepSimulation calls/s with the robot standing (no Python PD, no state reads)."""
    import pybullet as p

    from repro.sim.physics import Simulation
    from repro.sim.robots import load_robot

    sim = Simulation(load_robot(robot_name))
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(100):
            p.stepSimulation(physicsClientId=sim.client)
        calls += 100
    rate = calls / (time.perf_counter() - start)
    sim.close()
    return rate


def _bench_run(robot_name: str) -> RunSettings:
    """The run both the env and the training phases measure: the robot's stepping figure's INL run."""
    from repro.harness.spec import expand, load_spec

    return next(c for c in expand(load_spec(ROBOT_FIGURES[robot_name])) if c.method == "INL")


def _env_worker(robot_name: str, seconds: float) -> tuple[int, float]:
    single_torch_thread()
    from repro.harness.spec import load_ppo_defaults
    from repro.sim.build import make_env

    env = make_env(_bench_run(robot_name))  # the env the training phase trains in
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    std = float(np.exp(load_ppo_defaults()["log_std_init"]))
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        _, _, terminated, truncated, _ = env.step(rng.normal(0.0, std, env.robot.n_joints))
        steps += 1
        if terminated or truncated:
            env.reset()
    return steps, time.perf_counter() - start


def _time_calls(owner: type, method: str, totals: dict[str, float]) -> None:
    """Instrument owner.method (in this bench process only) to add its wall time to totals[method]."""
    original = getattr(owner, method)

    def timed(self: Any, *args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return original(self, *args, **kwargs)
        finally:
            totals[method] += time.perf_counter() - start

    setattr(owner, method, timed)


def _train_worker(robot_name: str, iterations: int, seed: int, precision: str) -> tuple[int, float, float, float]:
    """Steps, wall seconds, and the seconds spent in env.step and in PPO's update within them."""
    single_torch_thread()
    from repro.rl.train import InstructionPPO, train
    from repro.sim.env import InstructionEnv

    totals = {"step": 0.0, "train": 0.0}
    _time_calls(InstructionEnv, "step", totals)
    _time_calls(InstructionPPO, "train", totals)
    config = _bench_run(robot_name)
    config = dataclasses.replace(config, seed=seed, steps=iterations * int(config.ppo["buffer_size"]),
                                 ppo={**config.ppo, "matmul_precision": precision})
    with tempfile.TemporaryDirectory() as tmp:
        train(config, Path(tmp))
        last = read_curve(Path(tmp) / "curve.csv")[-1]
    return int(last["timesteps"]), float(last["wall_s"]), totals["step"], totals["train"]


def _parallel(fn: Callable[..., tuple], arg_lists: list[tuple]) -> list[tuple]:
    """One fresh process per argument tuple, running side by side; their results in order."""
    with worker_pool(len(arg_lists)) as pool:
        return list(pool.map(fn, *zip(*arg_lists)))


def _rate(results: list[tuple]) -> float:
    """Aggregate steps/s of processes that ran side by side: each one's (steps, wall, ...) summed."""
    return sum(r[0] / r[1] for r in results)


def main(quick: bool = False) -> int:
    """Env and training phases alternate in rounds (env, training in each precision, env, ...) so
    that a machine's changing load hits all alike; the ratio is their totals', each round's is printed."""
    output_path(quick, "")  # outside a workspace (and without REPRO_RESULTS) this fails now, not after the bench
    jobs = os.cpu_count() or 1
    physics_s, env_s, rounds = (3.0, 8.0, 1) if quick else (10.0, 15.0, 3)
    default = load_ppo_defaults()["matmul_precision"]
    precisions = (default, *(p for p in PPO_CHOICES["matmul_precision"] if p != default))  # the default first
    rows = []
    for robot_name in ROBOT_FIGURES:
        physics = physics_rate(robot_name, physics_s)
        env_rates: list[float] = []
        train_rates: dict[str, list[float]] = {p: [] for p in precisions}
        trainings: dict[str, list[tuple]] = {p: [] for p in precisions}
        for _ in range(rounds):
            env_rates.append(_rate(_parallel(_env_worker, [(robot_name, env_s)] * jobs)))
            for precision in precisions:
                runs = _parallel(_train_worker, [(robot_name, 1, seed, precision) for seed in range(jobs)])
                trainings[precision] += runs
                train_rates[precision].append(_rate(runs))
        for precision in precisions:
            rows.append(_row(robot_name, precision, jobs, rounds, physics, env_rates, train_rates[precision],
                             trainings[precision]))
            _print_row(rows[-1])
    commit, dirty = git_state()
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    out = output_path(quick, stamp)
    out.parent.mkdir(parents=True, exist_ok=True)
    extra = {
        "quick": quick, "commit": (commit or "unknown")[:10], "git_dirty": dirty, "machine": f"{platform.node()} {platform.processor() or platform.machine()}",
        "cpus": jobs, **{f"v_{k}": v for k, v in library_versions().items()},
    }
    atomic_write_text(out, csv_text([{**row, **extra} for row in rows], (*rows[0], *extra)))
    print(f"wrote {out}")
    return 0


def output_path(quick: bool, stamp: str) -> Path:
    """results/bench/bench-<stamp>.csv; a quick bench's name ends in -quick, which .gitignore keeps
    out of git (a check of the machine, not a measurement to commit)."""
    return paths.results_dir() / "bench" / f"bench-{stamp}{'-quick' if quick else ''}.csv"


def _row(robot_name: str, precision: str, jobs: int, rounds: int, physics: float, env_rates: list[float],
         train_rates: list[float], trainings: list[tuple]) -> dict[str, Any]:
    """One robot and precision: the ratio of the rounds' totals, and where training time went."""
    env, training = float(np.mean(env_rates)), float(np.mean(train_rates))
    wall, in_env, in_update = (sum(r[i] for r in trainings) for i in (1, 2, 3))
    env_ms = 1e3 * jobs / env  # one env step, in a process of its own
    update_ms = 1e3 * in_update / sum(r[0] for r in trainings)  # PPO's update, per sample
    return {
        "robot": robot_name, "matmul_precision": precision, "processes": jobs, "rounds": rounds,
        "physics_calls_per_s": round(physics),
        "env_steps_per_s": round(env), "train_steps_per_s": round(training),
        "train_over_env": round(training / env, 3),
        "round_ratios": " ".join(f"{t / e:.3f}" for t, e in zip(train_rates, env_rates)),
        "train_share_env": round(in_env / wall, 3), "train_share_update": round(in_update / wall, 3),
        "train_share_other": round(1.0 - (in_env + in_update) / wall, 3),
        "env_ms_per_step": round(env_ms, 4), "update_ms_per_sample": round(update_ms, 4),
        "ceiling_free_rollout": round(env_ms / (env_ms + update_ms), 3),
    }


def _print_row(row: dict[str, Any]) -> None:
    print(
        f"{row['robot']:6s} {row['matmul_precision']:8s} physics {row['physics_calls_per_s']:8.0f} calls/s (1 proc) | "
        f"env {row['env_steps_per_s']:6.0f} steps/s | training {row['train_steps_per_s']:6.0f} steps/s "
        f"({row['processes']} procs) | training/env {row['train_over_env']:.2f} "
        f"(rounds: {row['round_ratios']}) | training time: env.step {row['train_share_env']:.0%}, "
        f"update {row['train_share_update']:.0%}, rest of rollout {row['train_share_other']:.0%} | "
        f"ceiling with a free rollout {row['ceiling_free_rollout']:.2f}",
        flush=True,
    )

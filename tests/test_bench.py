"""`repro bench --quick` through its real entry point: what it prints and the CSV it writes.

Speeds themselves are not asserted (the machine is shared and noisy); the arithmetic is: the ratio
is training over env, the time split adds up, the ceiling is env step / (env step + update), and
the commit (with whether the tree had edits) and versions are recorded beside it. Each robot has a row for the default matmul
precision (printed first) and one for the other. The bench trains the workspace's fig5/fig6 INL run, so the test
runs it in a workspace whose specs update PPO every 1024 steps instead of the paper's 20480 (a few seconds of
training per process instead of a minute); the phases and the arithmetic are the same.
"""

import csv
from pathlib import Path

import pytest

from repro.bench import ROBOT_FIGURES
from repro.harness.spec import load_ppo_defaults
from repro.harness.worker import git_state
from repro.paths import init_workspace

SMALL_UPDATE = "\n[ppo]\nbuffer_size = 1024\nbatch_size = 256\n"  # one PPO iteration = 1024 steps


def test_quick_bench_writes_both_robots_with_consistent_columns(tmp_path: Path, repro) -> None:
    workspace, results = tmp_path / "workspace", tmp_path / "results"
    init_workspace(workspace)
    for figure in ROBOT_FIGURES.values():
        with (workspace / "experiments" / f"{figure}.toml").open("a") as spec:
            spec.write(SMALL_UPDATE)
    commit, dirty = git_state()
    done = repro("bench", "--quick", results=results, cwd=workspace, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    (out,) = (results / "bench").glob("bench-*-quick.csv")
    assert f"wrote {out}" in done.stdout
    rows = {(row["robot"], row["matmul_precision"]): row for row in csv.DictReader(out.open())}
    assert set(rows) == {(robot, precision) for robot in ("a1", "biped") for precision in ("float32", "bfloat16")}
    lines = [line for line in done.stdout.splitlines() if line.startswith(("a1 ", "biped "))]
    default = load_ppo_defaults()["matmul_precision"]
    other = next(p for p in ("float32", "bfloat16") if p != default)
    assert [line.split()[:2] for line in lines] == [[robot, p] for robot in ("a1", "biped") for p in (default, other)]
    for (robot, precision), row in rows.items():
        env, training = float(row["env_steps_per_s"]), float(row["train_steps_per_s"])
        assert float(row["physics_calls_per_s"]) > env > 0 and training > 0, row
        assert float(row["train_over_env"]) == pytest.approx(training / env, abs=2e-3)
        assert row["rounds"] == "1" and len(row["round_ratios"].split()) == 1 and row["quick"] == "True"
        shares = [float(row[f"train_share_{part}"]) for part in ("env", "update", "other")]
        assert all(0.0 < share < 1.0 for share in shares) and sum(shares) == pytest.approx(1.0, abs=2e-3)
        env_ms, update_ms = float(row["env_ms_per_step"]), float(row["update_ms_per_sample"])
        assert env_ms == pytest.approx(1e3 * int(row["processes"]) / env, rel=2e-3) and update_ms > 0
        assert float(row["ceiling_free_rollout"]) == pytest.approx(env_ms / (env_ms + update_ms), abs=2e-3)
        assert row["v_torch"] and row["v_pybullet"]
        assert (row["commit"], row["git_dirty"]) == (commit[:10], str(dirty)), "the tree this bench ran on"
        assert f"training/env {float(row['train_over_env']):.2f}" in next(
            line for line in lines if line.split()[:2] == [robot, precision])
    for robot in ("a1", "biped"):  # both precisions share the env rounds
        assert rows[robot, "float32"]["env_steps_per_s"] == rows[robot, "bfloat16"]["env_steps_per_s"]

"""`repro probe`: the first PPO update step by step, and proof that it is the run's own first update."""

import csv
import json
import math
from pathlib import Path

import pytest
import torch
from helpers import SPEC as ONE_RUN_SPEC
from stable_baselines3 import PPO

from repro.analysis.probe import COLUMNS, find_run, kl_estimate, outside_clip, probe
from repro.files import read_curve

SPEC = ONE_RUN_SPEC.format(steps=1024)  # one rollout and one update
RUN = "INL_kb0.5_biped_stepping_s0_smoke"


def test_kl_estimate_by_hand() -> None:
    # log ratios 0 and ln 2: terms (1 - 1 - 0) = 0 and (2 - 1 - ln 2) = 0.30685; mean 0.15343
    assert kl_estimate(torch.tensor([0.0, math.log(2.0)])) == pytest.approx((1 - math.log(2.0)) / 2, abs=1e-7)
    assert kl_estimate(torch.tensor([-3.0, 0.5, 2.0])) > 0  # never negative, whatever the signs


def test_outside_clip_counts_the_ratios_the_update_clips() -> None:
    # one sample, log ratios +0.3 and -0.3 per dimension: r = 1.350 and 0.741 (both outside [0.8, 1.2]);
    # jointly they cancel, r = 1 (inside); a second sample with r = 1.1 per dimension: 1.21 jointly (outside)
    now = torch.tensor([[0.3, -0.3], [math.log(1.1), math.log(1.1)]])
    start = torch.zeros_like(now)
    assert outside_clip(now, start, 0.2, per_dim=True) == pytest.approx(2 / 4)
    assert outside_clip(now, start, 0.2, per_dim=False) == pytest.approx(1 / 2)


def test_probe_is_the_first_update_of_the_run_repro_run_trains(tmp_path: Path, repro) -> None:
    spec = tmp_path / "probe1.toml"
    spec.write_text(SPEC)
    results = tmp_path / "results"
    trained = repro("run", str(spec), "--smoke", "--jobs", "1", results=results)
    assert trained.returncode == 0, trained.stderr
    probed = repro("probe", str(spec), RUN, "--smoke", results=results)
    assert probed.returncode == 0, probed.stderr
    assert "step epoch |d mean action|" in probed.stdout

    (out,) = (results / "probes").glob("probe1_INL_kb0.5_biped_stepping_s0_smoke-*.csv")
    with out.open() as f:
        written = list(csv.DictReader(f))
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["config"]["name"] == RUN and meta["versions"]["torch"] and "git_commit" in meta

    result = probe(find_run(str(spec), RUN, smoke=True))
    # 1024 samples in minibatches of 256 for 3 epochs: 12 Adam steps
    assert [(r["epoch"], r["minibatch"]) for r in result.rows] == [(e, m) for e in (1, 2, 3) for m in (1, 2, 3, 4)]
    assert [{k: str(r[k]) for k in COLUMNS} for r in result.rows] == written, "the CLI's probe is the same, seeded"
    for row in result.rows:
        assert row["kl"] >= 0 and 0 <= row["outside_clip"] <= 1 and 0 < row["grad_scale"] <= 1
        assert row["actor_grad_norm"] > 0 and row["critic_grad_norm"] > 0
    assert result.rows[0]["mean_abs_action_change"] > 0

    # the same rollout and the same update as the trained run: its curve row and its final policy
    (run_dir,) = (results / "probe1").glob(f"{RUN}-*")
    (row,) = read_curve(run_dir / "curve.csv")
    returns = [ret for ret, _, _ in result.episodes]
    assert row["episodes"] == len(returns) > 0
    assert row["ep_rew_mean"] == pytest.approx(sum(returns) / len(returns), rel=1e-12)
    trained_policy = PPO.load(run_dir / "policy.zip", device="cpu").policy.state_dict()
    assert trained_policy.keys() == result.policy.keys()
    assert all(torch.equal(trained_policy[name], result.policy[name]) for name in trained_policy), \
        "the probe's hooks only read: its update must equal the run's"


def test_an_unknown_run_names_the_closest_one(tmp_path: Path, repro) -> None:
    spec = tmp_path / "probe1.toml"
    spec.write_text(SPEC)
    result = repro("probe", str(spec), "INL_kb0.5_biped_steping_s0", results=tmp_path / "results")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "no run 'INL_kb0.5_biped_steping_s0'; did you mean INL_kb0.5_biped_stepping_s0?" in result.stderr

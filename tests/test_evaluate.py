"""`repro evaluate`: episode length, return and reward terms of a replayed gait, through the CLI."""

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from repro.analysis.evaluate import evaluate, run_episode
from repro.errors import ReproError
from repro.harness.spec import load_ppo_defaults
from repro.rl.policy import run_settings
from repro.sim.env import InstructionEnv


def test_an_episode_is_its_reward_terms_summed() -> None:
    env = InstructionEnv("biped_walk", method="INL", k_b=0.0, max_steps=150)
    episode = run_episode(env, lambda obs: np.zeros(env.action_space.shape))
    assert (episode.length, episode.fell) == (150, False)  # the walk feedforward alone stands for 150 steps
    assert set(episode.terms) == {"alive", "balance", "velocity_walk"}  # Table I row 2
    assert episode.terms["alive"] == 150.0  # +1 per step not fallen
    assert episode.episode_return == pytest.approx(sum(episode.terms.values()), abs=1e-9)
    assert episode.terms["balance"] < 0 and all(0 <= a < 10 for a in episode.mean_abs_rpy_deg[:2])


def test_noise_explores_like_the_untrained_policy_and_is_seeded() -> None:
    quiet = evaluate("a1_trot", max_steps=200)[0]
    noisy = evaluate("a1_trot", noise=True, max_steps=200, episodes=2)
    assert noisy[0].episode_return != quiet.episode_return, "without a policy, --noise must explore (k_b 0.5)"
    assert noisy[0] != noisy[1], "episodes 0 and 1 draw different noise"
    assert evaluate("a1_trot", noise=True, max_steps=200, episodes=2) == noisy, "seeded: the same numbers again"
    ppo_std = math.exp(load_ppo_defaults()["log_std_init"])  # 0.2
    assert evaluate("a1_trot", noise=True, max_steps=200, std=ppo_std) == noisy[:1], "the default std is ppo.toml's"
    assert evaluate("a1_trot", noise=True, max_steps=200, std=0.0) == [quiet], "std 0: the feedforward again"
    assert evaluate("a1_trot", noise=True, max_steps=200, k_b=0.0) == [quiet], "k_b 0: the noise moves nothing"
    assert evaluate("a1_trot", noise=True, max_steps=200, k_b=0.5) == noisy[:1], "the default k_b is the runs' 0.5"
    assert evaluate("a1_trot", noise=True, max_steps=200, k_b=0.1) != noisy[:1]


def test_run_settings_come_from_the_run_folder_config(tmp_path: Path) -> None:
    policy = tmp_path / "policy.zip"
    policy.write_bytes(b"")
    assert run_settings("biped_walk", policy) is None  # no config.json: replayed as an untrained INL policy
    assert run_settings("biped_walk", None) is None
    run = {"figure": "figx", "name": "IML_biped_walk_s2", "robot": "biped", "gait": "biped_walk", "method": "IML",
           "k_b": 1.0, "reward": "walk", "steps": 2048, "seed": 2, "ppo": {}, "smoke": False, "checkpoint_every": 1024}
    (tmp_path / "config.json").write_text(json.dumps({"key": "k", "config": run}))
    settings = run_settings("biped_walk", policy)  # a run from before the options: their defaults
    assert (settings.method, settings.k_b, settings.reward, settings.seed) == ("IML", 1.0, "walk", 2)
    assert (settings.action_origin, settings.observation, settings.k_b_joints) == ("range_middle", "paper", {})
    (tmp_path / "config.json").write_text(json.dumps({"key": "k", "config": {**run, "action_origin": "reset_pose"}}))
    assert run_settings("biped_walk", policy).action_origin == "reset_pose"
    with pytest.raises(ReproError, match="key 'gait' = 'biped_walk': this policy was trained for another gait"):
        run_settings("biped_stand", policy)
    (tmp_path / "config.json").write_text(json.dumps({"key": "k", "config": {**run, "colour": "red"}}))
    with pytest.raises(ReproError, match=r"config.json: key 'config' is not the settings of a run: .*'colour'"):
        run_settings("biped_walk", policy)
    (tmp_path / "config.json").write_text(json.dumps({"method": "IML"}))
    with pytest.raises(ReproError, match="key 'config' is missing or not a table"):
        run_settings("biped_walk", policy)


def test_cli_prints_one_row_per_episode(repro) -> None:
    done = repro("evaluate", "biped_walk", "--max-steps", "120", "--episodes", "2")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == "biped_walk: feedforward only (k_b = 0), deterministic actions; reward terms: sum (mean per step)"
    assert lines[1].split()[:7] == ["episode", "length", "fell", "return", "alive", "balance", "velocity_walk"]
    rows = [line.split() for line in lines[2:]]
    assert [r[:3] for r in rows] == [["0", "120", "no"], ["1", "120", "no"]]
    assert rows[0][4:6] == ["120.0", "(+1.000/step)"]
    sums = [float(x) for x in re.findall(r"(-?\d+\.\d) \(", lines[2])]
    assert float(rows[0][3]) == pytest.approx(sum(sums), abs=0.2)  # return = its terms (each rounded to 0.1)


def test_cli_names_the_untrained_policys_bound(repro) -> None:
    for extra, k_b in (([], "0.5"), (["--kb", "0.1"], "0.1")):
        done = repro("evaluate", "biped_walk", "--noise", "--max-steps", "50", *extra)
        assert done.returncode == 0, done.stderr
        assert done.stdout.startswith(f"biped_walk: the untrained policy (INL, k_b {k_b}), exploration noise as in training;")


@pytest.mark.parametrize(("args", "message"), [
    (["evaluate", "biped_wlak"], "unknown gait 'biped_wlak' (did you mean 'biped_walk'?)"),
    (["evaluate", "biped_walk", "--policy", "nothing.zip"], "nothing.zip: file not found"),
    (["evaluate", "biped_walk", "--episodes", "0"], "argument --episodes: must be a whole number >= 1"),
    (["evaluate", "biped_walk", "--std", "0.05"], "--std 0.05 is the untrained policy's exploration noise: it needs --noise"),
    (["evaluate", "biped_walk", "--kb", "0.1"], "--kb 0.1 is the untrained policy's feedback bound: it needs --noise"),
    (["evaluate", "biped_walk", "--noise", "--kb", "2.5"], "k_b = 2.5; allowed: a finite number in [0.0, 2.0] (paper Eq. 7)"),
])
def test_cli_bad_input_exits_2_without_a_traceback(args: list[str], message: str, repro) -> None:
    done = repro(*args)
    assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr


def test_contact_shares_tell_standing_from_stepping() -> None:
    stand = evaluate("biped_stand", max_steps=200)[0]
    assert (stand.flight_pct, stand.min_foot_air_pct) == (0.0, 0.0)  # both soles down on every step
    trot = evaluate("a1_trot", max_steps=300)[0]
    assert 40.0 < trot.min_foot_air_pct < 55.0  # duty factor 0.5: every foot swings about half of each cycle
    assert trot.flight_pct < 1.0  # a diagonal pair is always down (the reset's first steps drop onto the ground)


def test_varied_starts_differ_by_seed_and_repeat_exactly() -> None:
    """A start spread moves each joint of the reset pose by a seeded amount: episodes 0 and 1 start apart,
    and the same call gives the same episodes (replays stay reproducible)."""
    first = evaluate("biped_stepping", episodes=2, max_steps=200, start_spread_rad=0.05)
    again = evaluate("biped_stepping", episodes=2, max_steps=200, start_spread_rad=0.05)
    fixed = evaluate("biped_stepping", episodes=1, max_steps=200)
    assert [e.episode_return for e in first] == [e.episode_return for e in again]
    assert first[0].episode_return != first[1].episode_return != fixed[0].episode_return
    assert first[0].measures == again[0].measures and first[0].measures["length"] == 200.0

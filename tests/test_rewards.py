"""Table I terms against hand-computed values (angles in degrees, velocities in m/s)."""

import numpy as np
import pytest

from repro.errors import ReproError
from repro.sim.rewards import RewardInputs, load_mix, mix_names

X = RewardInputs(
    theta_deg=np.array([10.0, -5.0, 0.0, 2.0]),
    theta_ref_deg=np.array([8.0, -5.0, 3.0, 2.0]),
    rpy_deg=np.array([1.0, -2.0, 0.5]),
    v_heading=np.array([0.3, -0.1, 0.2]),
    sync_pairs=((0, 1), (2, 3)),
    fallen=False,
)


def test_each_term():
    _, terms = load_mix("jump")(X)
    assert terms["r_alive"] == 1.0
    assert terms["r_balance"] == pytest.approx(-0.1 * 3.5)
    assert terms["r_velocity_jump"] == pytest.approx(0.3 - 0.1 + 0.2)
    assert terms["r_sync"] == pytest.approx(-0.05 * (15.0 + 2.0))
    _, terms = load_mix("stepping")(X)
    assert terms["r_mimic"] == pytest.approx(1.2 - 0.02 * 5.0)
    assert terms["r_velocity_step"] == pytest.approx(-0.6)
    _, terms = load_mix("walk")(X)
    assert terms["r_velocity_walk"] == pytest.approx(0.3 - 0.1 - 0.2)


def test_table_one_rows_sum_their_terms():
    total, _ = load_mix("stepping")(X)
    assert total == pytest.approx((1.2 - 0.1) + 1.0 - 0.35 - 0.6)
    total, _ = load_mix("hop_pronk")(X)
    assert total == pytest.approx(1.0 - 0.35 + 0.4)
    assert mix_names() == ["hop_pronk", "jump", "online_forward", "online_turn", "stepping", "stepping_no_yaw", "walk",
                           "walk_fall_penalty", "walk_no_yaw", "walk_only_positive", "walk_yaw_heading", "walk_yaw_rate"]


def test_no_alive_reward_on_the_falling_step():
    fallen = RewardInputs(**{**X.__dict__, "fallen": True})
    assert load_mix("walk")(fallen)[1]["r_alive"] == 0.0


def test_unknown_mix():
    with pytest.raises(ReproError, match="did you mean 'walk'"):
        load_mix("wlak")


def test_the_fidelity_terms_and_only_positive_against_hand_computed_values() -> None:
    turning = RewardInputs(theta_deg=X.theta_deg, theta_ref_deg=X.theta_ref_deg, rpy_deg=np.array([1.0, -2.0, 30.0]),
                           v_heading=np.array([-0.5, 0.0, 0.0]), sync_pairs=X.sync_pairs, fallen=True,
                           yaw_rate=-0.4, yaw_from_heading_deg=-6.0)
    total, terms = load_mix("walk_yaw_heading")(turning)
    assert terms["r_balance_pitch_roll"] == pytest.approx(-0.1 * 3.0)  # the 30 deg of yaw left out
    assert terms["r_yaw_heading"] == pytest.approx(-0.6)
    assert total == pytest.approx(0.0 - 0.3 - 0.6 - 0.5)  # alive is 0 on the step that falls
    _, terms = load_mix("walk_yaw_rate")(turning)
    assert terms["r_yaw_rate"] == pytest.approx(-0.4)
    total, terms = load_mix("walk_fall_penalty")(turning)
    assert terms["r_fall"] == -1.0 and total == pytest.approx(-0.1 * 33.0 - 0.5 - 50.0)
    assert load_mix("walk_fall_penalty")(X)[1]["r_fall"] == 0.0
    total, terms = load_mix("walk_only_positive")(turning)
    assert total == 0.0 and terms["r_balance"] == pytest.approx(-3.3), "the total is clipped, each term is kept"
    assert load_mix("walk_only_positive")(X)[0] == pytest.approx(load_mix("walk")(X)[0])  # positive: unchanged


def test_only_positive_must_be_a_boolean(tmp_path, monkeypatch) -> None:
    from repro.sim import rewards

    path = tmp_path / "rewards.toml"
    path.write_text("[clipped]\nalive = 1.0\nonly_positive = 1\n")
    monkeypatch.setattr(rewards, "REWARDS_FILE", path)
    rewards._mixes.cache_clear()
    try:
        with pytest.raises(ReproError, match=r"\[clipped\]: key 'only_positive' = 1; allowed: true or false"):
            load_mix("clipped")
    finally:
        rewards._mixes.cache_clear()

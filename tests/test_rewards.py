"""Table I terms against hand-computed values (angles in degrees, velocities in m/s)."""

import numpy as np
import pytest

from repro.errors import ReproError
from repro.rewards import RewardInputs, load_mix, mix_names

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
    assert mix_names() == ["hop_pronk", "jump", "stepping", "walk"]


def test_no_alive_reward_on_the_falling_step():
    fallen = RewardInputs(**{**X.__dict__, "fallen": True})
    assert load_mix("walk")(fallen)[1]["r_alive"] == 0.0


def test_unknown_mix():
    with pytest.raises(ReproError, match="did you mean 'walk'"):
        load_mix("wlak")

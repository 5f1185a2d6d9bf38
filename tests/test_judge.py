"""The three-way rule on synthetic numbers, the seeds that would decide, the sensitivity, and the claims file."""

from pathlib import Path

import numpy as np
import pytest

from repro.analysis import judge
from repro.analysis.claims import CLAIMS_FILE, ClaimsFile, load_claims
from repro.analysis.judge import FAILS, HOLDS, UNDECIDED, Bound, Contrast
from repro.errors import ReproError
from repro.schema import load_table
from repro.tomlfile import read_toml

ABOVE_0, SAME_1 = Bound("above", 0.0), Bound(None, 1.0)


@pytest.mark.parametrize(("low", "high", "bound", "expected"), [
    (1.0, 2.0, ABOVE_0, HOLDS),  # wholly on the claimed side
    (-1.0, 2.0, ABOVE_0, UNDECIDED),  # straddles the bound: the runs cannot tell
    (-2.0, -1.0, ABOVE_0, FAILS),  # wholly on the other side
    (-2.0, -1.0, Bound("below", 0.0), HOLDS),
    (-0.5, 0.5, SAME_1, HOLDS),  # inside the margin of "the same"
    (-2.0, 0.5, SAME_1, UNDECIDED),  # reaches outside it
    (1.5, 3.0, SAME_1, FAILS),  # wholly outside it
    (-3.0, -1.5, SAME_1, FAILS),
])
def test_an_interval_holds_fails_or_leaves_a_check_undecided(low: float, high: float, bound: Bound,
                                                              expected: str) -> None:
    assert judge.outcome(low, high, bound) == expected


def test_a_censored_estimate_is_undecided_only_where_its_unknown_side_could_overturn_it() -> None:
    assert judge.outcome(1.0, 2.0, ABOVE_0, may_be_higher=True) == HOLDS  # higher still holds
    assert judge.outcome(1.0, 2.0, ABOVE_0, may_be_lower=True) == UNDECIDED
    assert judge.outcome(-2.0, -1.0, ABOVE_0, may_be_lower=True) == FAILS  # lower still fails
    assert judge.outcome(-2.0, -1.0, ABOVE_0, may_be_higher=True) == UNDECIDED
    assert judge.outcome(-0.5, 0.5, SAME_1, may_be_higher=True) == UNDECIDED


def test_seeds_needed_from_the_observed_spread() -> None:
    """Two curves of sd 1, a difference of 1 against a bound of 0: Welch's half-width at m seeds per
    curve is t(0.975, 2m - 2) sqrt(2 / m): 2.27 at 3, 1.07 at 8, 0.9993 at 9, so 9 decide it."""
    a, b = np.array([0.0, 1.0, 2.0]), np.array([-1.0, 0.0, 1.0])  # means 1 and 0, sd 1 each
    contrast = Contrast((a, b), (1.0, -1.0))
    result = judge.judged("reward", "a - b", "words", contrast, ABOVE_0, 0.95, 100, [0.5, 2.0])
    assert result.outcome == UNDECIDED and result.interval == pytest.approx((1 - 2.267, 1 + 2.267), abs=1e-3)
    assert result.seeds == 9
    assert result.seeds_text(100) == "9 seeds per curve would decide it (the estimate lies where it holds)"
    assert judge.seeds_needed(contrast, Bound("above", 0.99), 0.95, 100) is None  # 0.01 from the bound: > 100
    assert 100 < judge.seeds_needed(contrast, Bound("above", 0.9), 0.95, 1000) < 1000


def test_each_verdict_is_given_at_half_and_double_its_margin() -> None:
    contrast = Contrast((np.array([-0.2, 0.0, 0.2]),), (1.0,))  # mean 0, t half-width 0.497
    result = judge.judged("reward", "a - b", "words", contrast, Bound(None, 0.8), 0.95, 100, [0.5, 2.0])
    assert result.outcome == HOLDS and result.sensitivity == {0.5: UNDECIDED, 2.0: HOLDS}  # +-0.4 is too narrow
    fixed = Bound("above", 950.0, base=950.0)  # a behaviour check's fixed number has no margin to scale
    assert fixed.scaled(0.5) == fixed and Bound("above", 25.0).scaled(2.0).value == 50.0


def test_one_seed_gives_no_interval_and_an_undecided_check() -> None:
    result = judge.judged("behaviour", "length", "words", Contrast((np.array([1000.0]),), (1.0,)),
                          Bound("above", 950.0, 950.0), 0.95, 100, [0.5, 2.0])
    assert (result.outcome, result.interval, result.note) == (UNDECIDED, None, "1 seed: no interval")


@pytest.mark.parametrize(("outcomes", "verdict"), [
    ([HOLDS, HOLDS], judge.REPRODUCED), ([HOLDS, UNDECIDED], UNDECIDED), ([UNDECIDED, FAILS], judge.NOT_REPRODUCED),
    ([], None),
])
def test_a_part_is_reproduced_when_every_check_holds_and_not_when_any_fails(outcomes: list[str],
                                                                             verdict: str | None) -> None:
    assert judge.verdict(outcomes) == verdict


def test_the_combined_verdict_follows_the_same_rule_over_reward_and_behaviour() -> None:
    R, N = judge.REPRODUCED, judge.NOT_REPRODUCED
    assert judge.combined(R, R) == R and judge.combined(R, None) == R  # claim 6 has no reward part
    assert judge.combined(R, UNDECIDED) == UNDECIDED and judge.combined(UNDECIDED, N) == N


def test_the_claims_file_declares_one_margin_rule_and_the_words_of_every_check() -> None:
    claims = load_claims()
    assert (claims.degrees.same, claims.degrees.plain, claims.degrees.much) == (0.10, 0.0, 0.25)
    assert [c.number for c in claims.claims] == [1, 2, 3, 4, 5, 6]
    assert all(check.words for c in claims.claims for check in (*c.reward, *c.behaviour))
    assert all(c.behaviour for c in claims.claims)  # every skill claim has behaviour checks
    header = CLAIMS_FILE.read_text().split("[degrees]")[0]
    assert "ONE RULE" in header and "COMBINED" in header


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: d["claims"][0]["reward"][0].update(degree="roughly"),
     "claims[0].reward[0]: key 'degree' = 'roughly'; allowed: same, plain, much"),
    (lambda d: d["claims"][1]["behaviour"][0].update(measure="speed"), "key 'measure' = 'speed'"),
    (lambda d: d["claims"][1]["reward"][0].pop("side"), "needs side = \"above\" or \"below\""),
    (lambda d: d["degrees"].update(much=2.0), "key 'much' = 2.0; allowed: a finite number in [0.0, 1.0]"),
])
def test_a_bad_claims_file_says_which_key_and_what_is_allowed(tmp_path: Path, edit, message: str) -> None:
    data = read_toml(CLAIMS_FILE)
    edit(data)
    bad = tmp_path / "claims.toml"  # the message names the file the data came from
    with pytest.raises(ReproError) as error:
        load_table(ClaimsFile, bad, data)
    assert str(error.value).startswith(f"{bad}: ") and message in str(error.value), str(error.value)

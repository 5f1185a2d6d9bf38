"""The behaviour version's guard: fixed rollouts and two tiny trainings must reproduce their digests.

A run key trusts repro.behaviour.BEHAVIOUR to change whenever the numbers a run produces change;
these tests are what makes that trust earned. They compare exactly: PyBullet and torch's CPU kernels
reproduce bit for bit from one x86-64 machine of this project's kind to another (with the pinned
wheels), which is what lets a fresh clone reuse committed runs at all.
"""

import golden
import pytest

from repro.behaviour import BEHAVIOUR

HOW_TO_FIX = (
    "the numbers a run produces have changed. If that is a regression, fix it. If it is on purpose, "
    "bump BEHAVIOUR in repro/behaviour.py (with a changelog line: what changed, why, which runs it stales) "
    "and regenerate the goldens: python -m pytest tests/test_golden.py --update-goldens"
)


@pytest.fixture(scope="module")
def measured(tmp_path_factory: pytest.TempPathFactory) -> dict:
    return golden.compute_all(tmp_path_factory.mktemp("golden"))


@pytest.fixture(scope="module")
def expected(measured: dict, request: pytest.FixtureRequest) -> dict:
    if request.config.getoption("--update-goldens"):
        golden.write_goldens(measured, BEHAVIOUR)
    return golden.load_goldens()


def test_the_goldens_belong_to_the_current_behaviour_version(expected: dict) -> None:
    assert expected["behaviour"] == BEHAVIOUR, (
        f"tests/goldens.json was made at behaviour {expected['behaviour']}, the code declares {BEHAVIOUR}: "
        "regenerate them with python -m pytest tests/test_golden.py --update-goldens")


@pytest.mark.parametrize("case", [f"{r}/{m}" for r in golden.ROLLOUT_ROBOTS for m in golden.METHODS])
def test_a_fixed_action_sequence_reproduces_its_rollout(case: str, measured: dict, expected: dict) -> None:
    got, want = measured["rollouts"][case], expected["rollouts"][case]
    assert got["terminations"] >= 1, "the rollout must cross a termination and a reset"
    assert got == want, f"{case}: {HOW_TO_FIX} (return {got['return']} vs {want['return']}, " \
                        f"terminations {got['terminations']} vs {want['terminations']})"


@pytest.mark.parametrize("name", list(golden.TRAININGS))
def test_two_ppo_updates_reproduce_their_curve_and_weights(name: str, measured: dict, expected: dict) -> None:
    got, want = measured["trainings"][name], expected["trainings"][name]
    assert got["updates"] == 2
    assert got == want, f"{name}: {HOW_TO_FIX} (last curve row {got['last_row']} vs {want['last_row']})"


def test_the_golden_rollout_notices_a_one_ulp_change(monkeypatch: pytest.MonkeyPatch) -> None:
    """The digest is exact: the smallest change in one reward term changes it."""
    import numpy as np

    from repro.sim import rewards

    before = golden.rollout("a1", "INL")
    original = rewards.TERMS["alive"]
    monkeypatch.setitem(rewards.TERMS, "alive", lambda x: np.nextafter(original(x), 2.0))
    assert golden.rollout("a1", "INL")["digest"] != before["digest"]

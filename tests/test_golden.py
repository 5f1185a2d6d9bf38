"""The behaviour version's guard: fixed rollouts and two tiny trainings must reproduce their digests.

A run key trusts repro.behaviour.BEHAVIOUR to change whenever the numbers a run produces change;
these tests are what makes that trust earned. They compare exactly, in the environment that made the
goldens (golden_reference.json names it: the lock file's wheels on Python 3.11): PyBullet and torch's
CPU kernels reproduce bit for bit from one x86-64 machine of this project's kind to another. In any
other environment they are skipped, and `repro doctor` compares within tolerance instead
(tests/test_other_python.py runs it on Python 3.13).
"""

import pytest

from repro.behaviour import BEHAVIOUR
from repro.harness import golden

HOW_TO_FIX = (
    "the numbers a run produces have changed. If that is a regression, fix it. If it is on purpose, "
    "bump BEHAVIOUR in repro/behaviour.py (with a changelog line: what changed, why, which runs it stales) "
    "and regenerate the goldens: python -m pytest tests/test_golden.py --update-goldens"
)


@pytest.fixture(scope="module")
def measured_with_values(tmp_path_factory: pytest.TempPathFactory, request: pytest.FixtureRequest) -> dict:
    updating = request.config.getoption("--update-goldens")
    if not updating and not golden.made_the_goldens(golden.load(golden.REFERENCE_FILE)["environment"]):
        pytest.skip(f"bit for bit only where the goldens were made ({golden.load(golden.REFERENCE_FILE)['environment']}); "
                    f"here {golden.environment()}: `repro doctor` compares within tolerance")
    measured = golden.measure_all(tmp_path_factory.mktemp("golden"))
    if updating:
        golden.write(measured, BEHAVIOUR)
    return measured


@pytest.fixture(scope="module")
def measured(measured_with_values: dict) -> dict:
    return golden.digests(measured_with_values)


@pytest.fixture(scope="module")
def expected(measured: dict) -> dict:
    return golden.load(golden.GOLDENS_FILE)


def test_the_reference_numbers_are_those_of_the_digests(measured_with_values: dict) -> None:
    """golden_reference.json, which other environments are compared with, holds this environment's
    numbers exactly: the same computations as the digests, made together."""
    made, stored = golden.reference(measured_with_values), golden.load(golden.REFERENCE_FILE)
    assert {**made, "environment": None} == {**stored, "environment": None}, (
        "tests/golden_reference.json is not what the goldens' computations give here: regenerate both with "
        "python -m pytest tests/test_golden.py --update-goldens")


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
    after = golden.rollout("a1", "INL")
    assert after["digest"] != before["digest"]
    comparison = golden.compare({"rollouts": {"a1/INL": after}}, {"rollouts": {"a1/INL": before}},
                                {"rollouts": {"a1/INL": before["values"]}})[0]
    assert comparison.verdict == "within tolerance" and 0 < comparison.difference < 1e-12, comparison

"""`repro doctor`: this environment against the cache's, by the goldens.

The goldens' own computations are checked bit for bit by tests/test_golden.py where they were made,
and run for real on a second Python by tests/test_other_python.py; here the comparison and its words
are checked on the committed reference numbers, moved as another environment would move them.
"""

import copy
import math

import pytest

from repro.harness import golden


@pytest.fixture
def as_made() -> dict:
    """What measure_all gives in the environment that made the goldens: their digests and values."""
    goldens, reference = golden.load(golden.GOLDENS_FILE), golden.load(golden.REFERENCE_FILE)
    return {kind: {case: {**goldens[kind][case], "values": reference[kind][case]} for case in goldens[kind]}
            for kind in ("rollouts", "trainings")}


@pytest.fixture
def doctor(repro_main, monkeypatch: pytest.MonkeyPatch):
    """`repro doctor` with `measured` as this environment's numbers (trainings included)."""
    def run(measured: dict):
        monkeypatch.setattr(golden, "measure_all", lambda workdir, trainings=True: measured)
        monkeypatch.setattr(golden, "can_train", lambda: True)
        return repro_main("doctor")
    return run


def _moved(measured: dict, kind: str, case: str, name: str, index: int, by: float) -> dict:
    """`measured` with one value moved by `by` and its digests changed, as another environment gives it."""
    moved = copy.deepcopy(measured)
    got = moved[kind][case]
    values = got["values"][name]
    if isinstance(values[index], list):
        values[index][1] += by
    else:
        values[index] += by
    for digest in ("digest", "curve", "weights"):
        if digest in got:
            got[digest] = "0" * 64
    return moved


def test_the_environment_that_made_the_goldens_is_identical(as_made: dict, doctor) -> None:
    result = doctor(as_made)
    assert result.returncode == 0, result.stderr
    assert "goldens: identical (14 of 14 bit for bit)" in result.stdout, result.stdout
    assert "this environment: python " in result.stdout and "the goldens: made with python 3.11.7" in result.stdout


def test_a_rollout_off_in_the_last_bits_is_within_tolerance_with_its_largest_difference(as_made: dict, doctor) -> None:
    reward = as_made["rollouts"]["biped/INL"]["values"]["reward"][143]
    moved = _moved(as_made, "rollouts", "biped/INL", "reward", 143, 4 * math.ulp(reward))
    moved = _moved(moved, "rollouts", "a1/IML", "obs_norm", 7, 1e-12)
    result = doctor(moved)
    assert result.returncode == 0, result.stdout
    assert "goldens: within tolerance (12 of 14 bit for bit; the largest difference: a1/IML obs_norm[7] by 1e-12)" \
        in result.stdout, result.stdout
    assert "rollout biped/INL: within tolerance, reward[143] by" in result.stdout


def test_a_rollout_off_beyond_its_tolerance_is_different_and_named(as_made: dict, doctor) -> None:
    result = doctor(_moved(as_made, "rollouts", "narrow_biped/INL-RO", "reward", 299, 1e-3))
    assert result.returncode == 1, result.stdout
    assert "rollout narrow_biped/INL-RO: different, reward[299] by 0.001 (tolerance 1" in result.stdout, result.stdout
    assert "goldens: different (13 of 14 bit for bit" in result.stdout


def test_a_termination_that_moved_is_different(as_made: dict, doctor) -> None:
    moved = copy.deepcopy(as_made)
    moved["rollouts"]["a1/INL"]["terminations"] += 1
    moved["rollouts"]["a1/INL"]["digest"] = "0" * 64
    result = doctor(moved)
    assert result.returncode == 1
    assert "rollout a1/INL: different, terminations 2 (reference 1)" in result.stdout, result.stdout


def test_a_training_is_compared_with_its_own_looser_tolerance(as_made: dict, doctor) -> None:
    rewards = as_made["trainings"]["biped_IML-RO"]["values"]["curve"][1][1]  # the last row's ep_rew_mean
    within = doctor(_moved(as_made, "trainings", "biped_IML-RO", "curve", 1, 1e-5 * abs(rewards)))
    assert within.returncode == 0 and "training biped_IML-RO: within tolerance, curve[7]" in within.stdout, within.stdout
    beyond = doctor(_moved(as_made, "trainings", "biped_IML-RO", "curve", 1, 1e-3 * abs(rewards)))
    assert beyond.returncode == 1 and "training biped_IML-RO: different, curve[7]" in beyond.stdout, beyond.stdout


def test_without_torch_the_trainings_are_said_not_compared(as_made: dict, repro_main,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    asked = []

    def measure(workdir, trainings=True):
        asked.append(trainings)
        return {**as_made, "trainings": {}}

    monkeypatch.setattr(golden, "measure_all", measure)
    monkeypatch.setattr(golden, "can_train", lambda: False)
    result = repro_main("doctor")
    assert asked == [False] and result.returncode == 0
    assert "goldens: identical (12 of 12 bit for bit)" in result.stdout
    assert "trainings not compared: they need torch, stable_baselines3, tensorboard, not all installed here" in result.stdout


def test_an_installation_without_the_goldens_says_where_they_live(tmp_path, monkeypatch: pytest.MonkeyPatch,
                                                                    repro_main) -> None:
    """A plain `pip install .` ships no tests/: doctor exits 2 naming the file and why it is not there."""
    monkeypatch.setattr(golden, "GOLDENS_FILE", tmp_path / "tests" / "goldens.json")
    result = repro_main("doctor")
    assert result.returncode == 2
    assert f"{tmp_path / 'tests' / 'goldens.json'}: not found; the goldens live in a checkout of repro" in result.stderr

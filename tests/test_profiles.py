"""Profiles: named deviations from the paper, as data, cached and drawn apart from the literal runs."""

from pathlib import Path

import pytest

from repro.errors import ReproError
from repro import paths
from repro.harness.spec import profiles as profiles_module
from repro.harness.cache import run_dir, run_key
from repro.harness.spec import expand, load_profiles, load_spec

TRIAL = """
[literal]
description = "the paper as written"

[adapted]
description = "named by the specs' [[seeds_for]] tables, so it must exist"

[trial]
description = "IML centred on the reset pose, the walk's balance without yaw"
action_origin = "reset_pose"
[trial.rewards]
walk = "walk_no_yaw"
"""


@pytest.fixture
def trial_profile(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    path = tmp_path / "profiles.toml"
    path.write_text(TRIAL)
    monkeypatch.setattr(profiles_module, "PROFILES_FILE", path)
    return path


def test_the_shipped_profiles_start_with_the_literal_one() -> None:
    profiles = load_profiles()
    assert next(iter(profiles)) == "literal" and profiles["literal"].rewards == {}


def test_a_profile_changes_only_what_it_declares_and_shares_the_rest_by_key(trial_profile: Path) -> None:
    literal, trial = expand(load_spec("fig5")), expand(load_spec("fig5", "trial"))
    assert load_spec("fig5", "trial").figure == "fig5_trial" and "(trial profile)" in load_spec("fig5", "trial").title
    by_name = {c.name: c for c in literal}  # the literal figure may give some curves more seeds ([[seeds_for]])
    assert len(trial) == 12 and {c.name for c in trial} <= set(by_name)
    for changed in trial:
        plain = by_name[changed.name]
        assert changed.figure == "fig5_trial" and changed.profile == "trial" and changed.name == plain.name
        assert run_dir(changed).parent.name == "fig5_trial"
        if plain.method.startswith("IML"):
            assert (plain.action_origin, changed.action_origin) == ("range_middle", "reset_pose")
            assert run_key(changed) != run_key(plain)
        else:  # stepping keeps Table I's mix under this profile; INL has no action origin to move
            assert changed.action_origin == "range_middle" and run_key(changed) == run_key(plain)
    walks = expand(load_spec("fig8", "trial"))
    assert {c.reward for c in walks if c.gait == "biped_walk"} == {"walk_no_yaw"}
    assert {c.reward for c in walks if c.gait == "biped_jump"} == {"jump"}


def test_a_profile_runs_the_gait_it_declares_in_place_of_the_papers_on_that_gaits_robot(trial_profile: Path) -> None:
    trial_profile.write_text(TRIAL + '[trial.gaits]\nbiped_stepping = "narrow_biped_stepping"\n')
    literal, trial = expand(load_spec("fig7")), expand(load_spec("fig7", "trial"))
    assert {(c.robot, c.gait) for c in literal} == {("biped", "biped_stepping")}
    assert {(c.robot, c.gait) for c in trial} == {("narrow_biped", "narrow_biped_stepping")}
    assert [c.name for c in trial] == [c.name.replace("_biped_", "_narrow_biped_") for c in literal]
    assert {c.reward for c in trial} == {"stepping"}, "the mapped gait's own mix, which [trial.rewards] leaves as it is"
    assert {c.robot for c in expand(load_spec("fig8", "trial"))} == {"biped"}, "gaits it does not name stay"


def test_a_spec_may_name_its_profile_and_the_command_line_overrides_it(trial_profile: Path, tmp_path: Path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text('profile = "trial"\n' + (paths.EXPERIMENTS_DIR / "fig5.toml").read_text())
    assert load_spec(str(path)).figure == "mine_trial"
    assert load_spec(str(path), "literal").figure == "mine"


@pytest.mark.parametrize(("table", "message"), [
    ('[trial]\ndescription = "x"\naction_origin = "crouch"\n', "key 'action_origin' = 'crouch'; allowed: range_middle, reset_pose"),
    ('[trial]\ndescription = "x"\n[trial.rewards]\nwalk = "walkk"\n', r"key 'rewards.walk' = 'walkk' \(did you mean 'walk'\?\)"),
    ('[trial]\ndescription = "x"\nk_b = 0.3\n', "unknown key 'k_b'"),
    ('[trial]\ndescription = "x"\n[trial.gaits]\nbiped_stepping = "narow_biped_stepping"\n',
     r"key 'gaits.biped_stepping' = 'narow_biped_stepping' \(did you mean 'narrow_biped_stepping'\?\)"),
])
def test_a_bad_profile_names_the_file_the_profile_and_the_key(table: str, message: str, trial_profile: Path) -> None:
    trial_profile.write_text('[literal]\ndescription = "the paper"\n' + table)
    with pytest.raises(ReproError, match=message) as error:
        load_spec("fig5", "trial")
    assert str(trial_profile) in str(error.value) and "[trial]" in str(error.value)


def test_an_unknown_profile_on_the_command_line_exits_2_with_the_choices(repro) -> None:
    result = repro("list", "fig5", "--profile", "adaptd")
    assert result.returncode == 2 and "unknown profile 'adaptd'" in result.stderr and "literal" in result.stderr
    assert "Traceback" not in result.stderr

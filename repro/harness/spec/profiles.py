"""Profiles (repro/data/profiles.toml): named sets of deviations from the paper. `literal` is the
paper as written; another profile's runs are cached and drawn apart, as figure FIG_PROFILE."""

from typing import Literal

from pydantic import ConfigDict, Field

from repro import paths
from repro.errors import ReproError
from repro.harness.spec.fields import Gait, Mix, RunNamePart
from repro.schema import Table, Text, load_table
from repro.sim.action import ACTION_ORIGINS
from repro.tomlfile import closest, read_toml

PROFILES_FILE = paths.DATA_DIR / "profiles.toml"
LITERAL = "literal"  # the profile that is the paper as written


class Profile(Table):
    """One [NAME] table of profiles.toml: the deviations from the paper it makes."""

    description: Text
    action_origin: Literal[ACTION_ORIGINS] = ACTION_ORIGINS[0]  # for IML and IML-RO
    rewards: dict[Mix, Mix] = Field({}, description="Table I mix = the mix used in its place")
    gaits: dict[Gait, Gait] = Field({}, description="a paper gait = the gait run in its place (its robot with it)")

    def reward(self, mix: str) -> str:
        return self.rewards.get(mix, mix)

    def gait(self, name: str) -> str:
        return self.gaits.get(name, name)


class LiteralProfile(Table):
    """[literal]: the paper as written, so a description and nothing else."""

    description: Text


class ProfilesFile(Table):
    """repro/data/profiles.toml: the literal profile and any others, each named by its table."""

    model_config = ConfigDict(extra="allow")
    __pydantic_extra__: dict[RunNamePart, Profile]
    literal: LiteralProfile = Field(description="the profile that is the paper as written")


def load_profiles() -> dict[str, Profile]:
    """repro/data/profiles.toml, validated: the literal profile first, then the others in file order."""
    table = load_table(ProfilesFile, PROFILES_FILE, read_toml(PROFILES_FILE, "profiles file"))
    return {LITERAL: Profile(description=table.literal.description), **(table.model_extra or {})}


def get_profile(name: str) -> Profile:
    profiles = load_profiles()
    if name not in profiles:
        raise ReproError(f"unknown profile '{name}'{closest(name, profiles)}; profiles ({PROFILES_FILE}): "
                         f"{', '.join(profiles)}")
    return profiles[name]

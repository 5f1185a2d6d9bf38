"""Experiment specs (experiments/<figure>.toml) and their expansion into one RunSettings per run.

A spec is validated completely before anything runs, so a typo in the 18th k_b value fails in a
second, not after 17 minutes of training: every message names the file, the key, the bad value
and what is allowed. Each kind is one pydantic model in a module of its own (curves, online,
derived: adaptation and snapshots) with its own expansion into runs (`runs`); the PPO settings
(repro/data/ppo.toml) and the profiles (repro/data/profiles.toml) have theirs; repro/schema.py
words the errors.
"""

from repro.harness.spec.base import PlotTable, SpecFile, run_name
from repro.harness.spec.curves import CURVE_BY, DEFAULT_SMOKE, PLOT_PANELS, CurvesSpec, SeedsFor
from repro.harness.spec.derived import AdaptationSpec, DerivedSpec, SnapshotsSpec
from repro.harness.spec.fields import FULL_CHECKPOINT_EVERY, IML_K_B, IML_METHODS, METHODS
from repro.harness.spec.load import KINDS, Spec, expand, figure_names, load_spec, spec_path
from repro.harness.spec.online import OnlineSpec
from repro.harness.spec.ppo import PPO_CHOICES, PPO_FILE, PpoSettings, load_ppo_defaults, merge_ppo
from repro.harness.spec.profiles import LITERAL, PROFILES_FILE, Profile, get_profile, load_profiles
from repro.sim.action import K_B_RANGE

__all__ = [
    "CURVE_BY", "DEFAULT_SMOKE", "FULL_CHECKPOINT_EVERY", "IML_K_B", "IML_METHODS", "KINDS", "K_B_RANGE", "LITERAL",
    "METHODS", "PLOT_PANELS", "PPO_CHOICES", "PPO_FILE", "PROFILES_FILE", "AdaptationSpec", "CurvesSpec",
    "DerivedSpec", "OnlineSpec", "PlotTable", "PpoSettings", "Profile", "SeedsFor", "SnapshotsSpec", "Spec",
    "SpecFile", "expand", "figure_names", "get_profile", "load_ppo_defaults", "load_profiles", "load_spec",
    "merge_ppo", "run_name", "spec_path",
]

"""Fuzzing by time budget: spec files (content and file name) and gymnasium.make keywords never end in
anything but a sound result or a ReproError.

Each fuzzer runs hypothesis rounds until REPRO_FUZZ_SECONDS (default 10) have passed, so CI spends
seconds and a long hunt is one variable away: `REPRO_FUZZ_SECONDS=600 python -m pytest -q -p no:xdist
tests/test_fuzz.py` fuzzes each for ten minutes.
"""

import math
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_robustness import BASE, EDITS, FUZZ, TOMLISH, _loads_or_repro_error, _toml

import repro  # noqa: F401  (registers the ids)
from repro.errors import ReproError
from repro.files import safe_name
from repro.harness.cache import run_dir
from repro.harness.spec import expand, load_spec

FUZZ_SECONDS = float(os.environ.get("REPRO_FUZZ_SECONDS", "10"))
ROUND = settings(FUZZ, max_examples=25)


def for_the_budget(round_: Callable[[], None]) -> int:
    """Run hypothesis rounds (each with fresh random examples) until the budget is spent; at least one."""
    deadline = time.monotonic() + FUZZ_SECONDS
    rounds = 0
    while not rounds or time.monotonic() < deadline:
        round_()
        rounds += 1
    return rounds


# --- spec files ----------------------------------------------------------------------------------

NAMES = st.text(st.sampled_from("ab.-_ \\\0~é") | st.characters(codec="utf-8", exclude_characters="/"), max_size=12)
NESTED = st.recursive(st.floats() | st.integers() | st.text(max_size=3) | st.booleans(),
                      lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=3), inner, max_size=2),
                      max_leaves=40)


def test_fuzz_spec_files_content_and_names(tmp_path_factory: pytest.TempPathFactory) -> None:
    folder = tmp_path_factory.mktemp("fuzz_specs")

    @ROUND
    @given(name=NAMES, edits=st.lists(EDITS | st.tuples(st.tuples(st.just(""), st.sampled_from(sorted(BASE))), NESTED),
                                      max_size=3),
           text=st.none() | TOMLISH)
    def round_(name: str, edits: list, text: str | None) -> None:
        spec = {k: v for k, v in BASE.items()}
        for (table, key), value in edits:
            where = spec
            for part in filter(None, table.split(".")):
                where = where.get(part) if isinstance(where.get(part), dict) else {}
            where[key] = value
        body = text if text is not None else "".join(f"{k} = {_toml(v)}\n" for k, v in spec.items())
        try:
            path = folder / f"{name}.toml"
            path.write_text(body)
        except (OSError, ValueError):  # a name the OS refuses (NUL, too long): no file to load
            return
        try:
            _loads_or_repro_error(path)
            loaded = load_spec(str(path))
        except ReproError:
            return
        finally:
            path.unlink(missing_ok=True)
        assert safe_name(loaded.figure, "figure") == loaded.figure
        for run in expand(loaded, smoke=True):
            assert run_dir(run).parent.parent.resolve() == Path(os.environ["REPRO_RESULTS"]).resolve()

    assert for_the_budget(round_) >= 1


# --- gymnasium.make keywords -----------------------------------------------------------------------

KEYWORDS = ("gait", "method", "k_b", "reward", "period_scale", "amplitude_scale", "fixed_base", "max_steps",
            "action_origin", "observation", "k_b_joints", "render_mode")
GOOD = {"gait": st.sampled_from(["biped_stepping", "biped_walk", "a1_trot"]), "method": st.sampled_from(["INL", "IML-RO"]),
        "k_b": st.floats(0, 2) | st.lists(st.floats(0, 2), min_size=12, max_size=12), "reward": st.sampled_from([None, "walk"]),
        "period_scale": st.floats(0.3, 3), "amplitude_scale": st.floats(0, 3), "fixed_base": st.booleans(),
        "max_steps": st.none() | st.integers(1, 2000), "action_origin": st.sampled_from(["range_middle", "reset_pose"]),
        "observation": st.sampled_from(["paper", "onboard"]), "k_b_joints": st.none() | st.just({"hip_roll": 0.15}),
        "render_mode": st.none()}
ANY = (st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8)
       | st.lists(st.floats() | st.integers() | st.text(max_size=2), max_size=13)
       | st.dictionaries(st.text(max_size=8), st.floats() | st.text(max_size=2), max_size=2))


def _play(keywords: dict[str, Any]) -> None:
    """gym.make with `keywords`: a ReproError, or an env whose reset and step give finite observations."""
    try:
        env = gym.make("repro/Biped-v0" if str(keywords.get("gait", "biped")).startswith("biped") else "repro/A1-v0",
                       **keywords)
    except ReproError as exc:
        assert str(exc).strip()
        return
    try:
        obs, _ = env.reset(seed=0)
        obs, reward, *_ = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
        assert obs.shape == env.observation_space.shape and np.isfinite(obs).all() and math.isfinite(reward)
    finally:
        env.close()


def test_fuzz_gymnasium_make_keywords() -> None:
    @ROUND
    @given(good=st.fixed_dictionaries({}, optional=GOOD),
           bad=st.dictionaries(st.sampled_from(KEYWORDS) | st.text(max_size=6), ANY, max_size=2))
    def round_(good: dict[str, Any], bad: dict[str, Any]) -> None:
        _play({**good, **bad})

    assert for_the_budget(round_) >= 1

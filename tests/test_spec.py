"""Spec validation (real bad files through the real CLI) and grid expansion."""

import tomllib
from pathlib import Path

import pytest

from repro.errors import ReproError
from repro.settings import RunSettings
from repro.harness.spec import (
    DEFAULT_SMOKE,
    FULL_CHECKPOINT_EVERY,
    expand,
    figure_names,
    load_ppo_defaults,
    load_spec,
)
from repro.paths import ROOT

GOOD = """\
title = "test spec"
kind = "curves"
robot = "biped"
gaits = ["biped_walk"]
methods = ["IML", "INL"]
k_b = [0.1, 0.5]
steps = 40960
seeds = 2

[ppo]
learning_rate = 1e-4

[plot]
curve_by = "method"

[smoke]
steps = 2048

[smoke.ppo]
buffer_size = 1024
batch_size = 256
"""


def write(tmp_path: Path, text: str, name: str = "myfig.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# (edit of GOOD, substrings the message must contain: the key, the bad value, what is allowed)
BAD = {
    "unknown key": (("methods = ", "metods = "), ["unknown key 'metods'", "did you mean 'methods'", "allowed keys"]),
    "unknown method": (('"IML", "INL"', '"IML", "IMX"'), ["'methods[1]'", "'IMX'", "IML, IML-RO, INL, INL-RO"]),
    "k_b out of range": (("[0.1, 0.5]", "[0.1, 2.5]"), ["'k_b[1]'", "2.5", "[0.0, 2.0]"]),
    "k_b twice": (("[0.1, 0.5]", "[0.5, 0.5]"), ["'k_b'", "twice"]),
    "unknown gait": (('["biped_walk"]', '["biped_wlak"]'), ["'gaits[0]'", "'biped_wlak'", "did you mean 'biped_walk'"]),
    "gait of other robot": (('["biped_walk"]', '["a1_trot"]'), ["'gaits'", "'a1_trot'", "robot 'a1'", "biped_walk"]),
    "unknown robot": (('robot = "biped"', 'robot = "bipod"'), ["'robot'", "'bipod'", "did you mean 'biped'", "a1"]),
    "unknown reward": (('seeds = 2', 'seeds = 2\nreward = "wallk"'), ["'reward'", "'wallk'", "did you mean 'walk'", "hop_pronk"]),
    "unknown kind": (('kind = "curves"', 'kind = "curve"'), ["'kind'", "'curve'", "curves, adaptation, snapshots"]),
    "unknown ppo key": (("learning_rate = 1e-4", "learnin_rate = 1e-4"), ["[ppo]", "'learnin_rate'", "did you mean 'learning_rate'"]),
    "ppo wrong type": (("learning_rate = 1e-4", 'batch_size = "big"'), ["'batch_size'", "'big'", "number"]),
    "ppo out of range": (("learning_rate = 1e-4", "gamma = 1.5"), ["'gamma'", "1.5", "[0.0, 1.0]"]),
    "ppo unknown choice": (("learning_rate = 1e-4", 'activation = "selu"'), ["'activation'", "'selu'", "tanh, relu, silu, elu"]),
    "ppo unsupported setting": (("learning_rate = 1e-4", "normalize_observations = true"), ["'normalize_observations'", "True", "false"]),
    "smoke batch > buffer": (("batch_size = 256", "batch_size = 4096"), ["smoke.ppo", "batch_size = 4096", "buffer_size = 1024"]),
    "steps zero": (("steps = 40960", "steps = 0"), ["'steps'", "0", "in [1, 10000000000]"]),
    "steps below one update": (("steps = 2048", "steps = 100"), ["[smoke]", "'steps'", "100", "buffer_size = 1024"]),
    "seeds not a count": (("seeds = 2", "seeds = 1.5"), ["'seeds'", "1.5", "whole number"]),
    "plot curve_by": (('curve_by = "method"', 'curve_by = "seed"'), ["[plot]", "'curve_by'", "'seed'", "method, k_b, gait"]),
    "plot panel unknown": (('curve_by = "method"', 'curve_by = "method"\npanels = ["reward", "length"]'),
                           ["[plot]", "'panels[1]'", "'length'", "allowed: reward, episode_length"]),
    "plot panel twice": (('curve_by = "method"', 'curve_by = "method"\npanels = ["reward", "reward"]'),
                         ["[plot]", "'panels'", "'reward' twice", "each value is one panel"]),
    "k_b missing with INL": (("k_b = [0.1, 0.5]\n", ""), ["missing required key 'k_b'", "methods INL bound",
                                                           "numbers in [0.0, 2.0]", "one of IML, IML-RO"]),
    "toml syntax": (("seeds = 2", "seeds = = 2"), ["TOML syntax error", "line 8"]),
    "unterminated string": (('title = "test spec"', 'title = "test spec'), ["TOML syntax error", "line 1"]),
    "title not a string": (('title = "test spec"', "title = 3"), ["'title'", "3", "a non-empty string"]),
    "gaits not a list": (('["biped_walk"]', '"biped_walk"'), ["'gaits'", "'biped_walk'", "a non-empty list of"]),
    "empty gaits": (('["biped_walk"]', "[]"), ["'gaits'", "[]", "a non-empty list of", "biped_walk"]),
    "empty methods": (('["IML", "INL"]', "[]"), ["'methods'", "[]", "a non-empty list of IML, IML-RO"]),
    "empty k_b": (("[0.1, 0.5]", "[]"), ["'k_b'", "[]", "a non-empty list of numbers in [0.0, 2.0]"]),
    "k_b negative": (("[0.1, 0.5]", "[-0.1, 0.5]"), ["'k_b[0]'", "-0.1", "[0.0, 2.0]"]),
    "k_b not a number": (("[0.1, 0.5]", '[0.1, "half"]'), ["'k_b[1]'", "'half'", "a finite number in [0.0, 2.0]"]),
    "k_b nan": (("[0.1, 0.5]", "[0.1, nan]"), ["'k_b[1]'", "nan", "a finite number in [0.0, 2.0]"]),
    "steps wrong type": (("steps = 40960", 'steps = "lots"'), ["'steps'", "'lots'", "a whole number in [1, 10000000000]"]),
    "steps negative": (("steps = 40960", "steps = -5"), ["'steps'", "-5", "a whole number in [1, 10000000000]"]),
    "seeds zero": (("seeds = 2", "seeds = 0"), ["'seeds'", "0", "a whole number in [1, 1000]"]),
    "seeds absurd": (("seeds = 2", "seeds = 1_000_000_000"), ["'seeds'", "1000000000", "[1, 1000]"]),
    "smoke seeds negative": (("steps = 2048", "steps = 2048\nseeds = -1"), ["[smoke]", "'seeds'", "-1", "[1, 1000]"]),
    "smoke unknown key": (("steps = 2048", "step = 2048"), ["[smoke]", "unknown key 'step'", "did you mean 'steps'"]),
    "smoke not a table": (("[smoke]\nsteps = 2048\n\n[smoke.ppo]\nbuffer_size = 1024\nbatch_size = 256\n", "[[smoke]]\nsteps = 2048\n"),
                          ["'smoke'", "[{'steps': 2048}]", "a table"]),
    "ppo not a table": (("[ppo]\nlearning_rate = 1e-4\n", "ppo = 1e-4\n"), ["'ppo'", "0.0001", "a table", "PPO settings"]),
    "plot not a table": (('[ppo]\nlearning_rate = 1e-4\n\n[plot]\ncurve_by = "method"\n', 'plot = "method"\n'),
                         ["'plot'", "'method'", "a table"]),
    "ppo bool for number": (("learning_rate = 1e-4", "learning_rate = true"), ["'learning_rate'", "True", "a finite number in [1e-12, 1000.0]"]),
    "ppo infinite": (("learning_rate = 1e-4", "learning_rate = inf"), ["'learning_rate'", "inf", "a finite number"]),
    "ppo number beyond float": (("learning_rate = 1e-4", "ent_coef = 1" + "0" * 400), ["'ent_coef'", "a finite number"]),
    "ppo layer widths": (("learning_rate = 1e-4", "actor_hidden = [512, 0]"), ["'actor_hidden[1]' = 0", "a whole number in [1, 4096]", "layer widths"]),
    "ppo float for int": (("learning_rate = 1e-4", "n_epochs = 2.5"), ["'n_epochs'", "2.5", "a whole number"]),
    "variant unknown key": (("[plot]", "[variants.fast]\nlearnin_rate = 1e-3\n\n[plot]"),
                            ["[variants.fast]", "'learnin_rate'", "did you mean 'learning_rate'"]),
    "variant bad name": (("[plot]", '[variants."a_b"]\nlearning_rate = 1e-3\n\n[plot]'),
                         ["key 'variants' has key 'a_b'", "letters, digits, '.' or '-'", "run folder names"]),
    "variant batch > buffer": (("[plot]", "[variants.big]\nbatch_size = 40960\n\n[plot]"),
                               ["[variants.big]", "batch_size = 40960", "buffer_size = 20480"]),
    "variant wrong type": (("[plot]", '[variants.bf]\nmatmul_precision = "bf16"\n\n[plot]'),
                           ["[variants.bf]", "'matmul_precision'", "'bf16'", "float32, bfloat16"]),
    "variants not tables": (("seeds = 2", "seeds = 2\nvariants = 3"), ["'variants'", "3", "[variants.NAME]"]),
    "empty variants": (("seeds = 2", "seeds = 2\nvariants = {}"), ["'variants'", "{}", "one or more tables"]),
    "curve_by variant without variants": (('curve_by = "method"', 'curve_by = "variant"'),
                                          ["'curve_by'", "'variant'", "no [variants.NAME] tables"]),
    "ppo learning rate overflowing torch": (("learning_rate = 1e-4", "learning_rate = 1e38"),
                                            ["'learning_rate'", "1e+38", "[1e-12, 1000.0]"]),
    # sizes, counts and floats beyond what torch, float32 and the machine take: refused here, not in training
    "layer of 136 TB": (("learning_rate = 1e-4", "actor_hidden = [1_000_000_000_000]"),
                        ["'actor_hidden[0]'", "1000000000000", "[1, 4096]"]),
    "too many layers": (("learning_rate = 1e-4", f"critic_hidden = {[8] * 17}"), ["'critic_hidden'", "16 or fewer"]),
    "clip range overflowing float32": (("learning_rate = 1e-4", "clip_range = 1e308"), ["'clip_range'", "[1e-12, 100.0]"]),
    "a billion epochs": (("learning_rate = 1e-4", "n_epochs = 1_000_000_000"), ["'n_epochs'", "[1, 1000]"]),
    "1024 envs": (("learning_rate = 1e-4", "n_envs = 1024"), ["'n_envs'", "1024", "[1, 128]"]),
    "log_std_init huge": (("learning_rate = 1e-4", "log_std_init = 1000.0"), ["'log_std_init'", "[-10.0, 1.0]"]),
    "log_std_init tiny": (("learning_rate = 1e-4", "log_std_init = -1000.0"), ["'log_std_init'", "[-10.0, 1.0]"]),
    "ent_coef 1e300": (("learning_rate = 1e-4", "ent_coef = 1e300"), ["'ent_coef'", "[0.0, 1.0]"]),
    "buffer beyond memory": (("learning_rate = 1e-4", "buffer_size = 1_000_000_000"), ["'buffer_size'", "[2, 1048576]"]),
    "smoothing 1e21": (('curve_by = "method"', 'curve_by = "method"\nsmoothing = 1_000_000_000_000_000_000_000'),
                       ["[plot]", "'smoothing'", "[1, 10000]"]),
    "steps beyond any run": (("steps = 40960", "steps = 100_000_000_000"), ["'steps'", "[1, 10000000000]"]),
    "seeds_for method not in the spec": (("seeds = 2\n", 'seeds = 2\n\n[[seeds_for]]\nmethods = ["INL-RO"]\nseeds = 5\n'),
                                         ["seeds_for[0]", "'methods'", "'INL-RO'", "not in the spec's methods", "allowed: IML, INL"]),
    "seeds_for unknown method": (("seeds = 2\n", 'seeds = 2\n\n[[seeds_for]]\nmethods = ["IMX"]\nseeds = 5\n'),
                                 ["seeds_for[0]", "'methods[0]'", "'IMX'", "IML, IML-RO, INL, INL-RO"]),
    "seeds_for gait not in the spec": (("seeds = 2\n", 'seeds = 2\n\n[[seeds_for]]\ngaits = ["biped_stepping"]\nseeds = 5\n'),
                                       ["seeds_for[0]", "'gaits'", "'biped_stepping'", "allowed: biped_walk"]),
    "seeds_for k_b not in the spec": (("seeds = 2\n", 'seeds = 2\n\n[[seeds_for]]\nk_b = [0.3]\nseeds = 5\n'),
                                      ["seeds_for[0]", "'k_b'", "0.3", "allowed: 0.1, 0.5"]),
    "seeds_for unknown profile": (("seeds = 2\n", 'seeds = 2\n\n[[seeds_for]]\nprofiles = ["adaptd"]\nseeds = 5\n'),
                                  ["seeds_for[0]", "'profiles'", "'adaptd'", "allowed: literal, adapted"]),
    "seeds_for without seeds": (("seeds = 2\n", 'seeds = 2\n\n[[seeds_for]]\nmethods = ["INL"]\n'),
                                ["seeds_for[0]", "missing required key 'seeds'"]),
    "seeds_for unknown key": (("seeds = 2\n", 'seeds = 2\n\n[[seeds_for]]\nmethod = ["INL"]\nseeds = 4\n'),
                              ["seeds_for[0]", "unknown key 'method'", "did you mean 'methods'"]),
    "k_b nested 20,000 deep": (("[0.1, 0.5]", "[" * 20_000 + "]" * 20_000), ["nested too deep", "at most 32"]),
    "k_b nested 40 deep": (("[0.1, 0.5]", "[" * 40 + "0.5" + "]" * 40), ["key 'k_b'", "more than 32 deep"]),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_spec_exits_2_with_a_message_naming_file_key_value_allowed(case: str, tmp_path: Path, repro_main) -> None:
    (old, new), expected = BAD[case]
    assert old in GOOD
    path = write(tmp_path, GOOD.replace(old, new, 1))
    result = repro_main("run", str(path), "--smoke")
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    message = result.stderr.strip()
    assert "\n" not in message, "one paragraph"
    assert str(path) in message
    for part in expected:
        assert part in message
    assert not (tmp_path / "results").exists(), "nothing runs before the spec is valid"


def test_good_spec_is_accepted(tmp_path: Path) -> None:
    spec = load_spec(str(write(tmp_path, GOOD)))
    assert spec.figure == "myfig" and spec.ppo.learning_rate == 1e-4 and spec.settings()[0]["learning_rate"] == 1e-4


def test_unknown_figure_suggests_the_closest(repro_main) -> None:
    result = repro_main("run", "fig55")
    assert result.returncode == 2
    assert "unknown figure 'fig55'" in result.stderr and "did you mean 'fig5'" in result.stderr


def test_derived_spec_with_unknown_source(tmp_path: Path) -> None:
    path = write(tmp_path, 'title = "x"\nkind = "snapshots"\nsource = "fig88"\n')
    with pytest.raises(ReproError, match=r"myfig.toml: key 'source' = 'fig88': unknown figure 'fig88'"):
        load_spec(str(path))


def test_a_plot_table_in_a_derived_spec_is_refused_not_ignored(tmp_path: Path) -> None:
    """Fig. 10-12 draw no curves: a [plot] there would change nothing, so it must not pass silently."""
    path = write(tmp_path, 'title = "x"\nkind = "adaptation"\nsource = "fig8"\n\n[plot]\nsmoothing = 5\n')
    with pytest.raises(ReproError, match=r"myfig.toml: key 'plot' is not allowed in a spec of kind 'adaptation' .*"
                                         r"'curves' figures\); allowed keys: kind, profile, source, title"):
        load_spec(str(path))


def test_every_paper_figure_spec_is_valid() -> None:
    assert figure_names() == ["fig5", "fig6", "fig7", "fig8", "fig9", "fig10", "fig11", "fig12", "fig16"]
    for figure in figure_names():
        load_spec(figure)


@pytest.mark.parametrize("study", sorted(p.name for p in (ROOT / "experiments" / "studies").glob("*.toml")))
def test_every_study_spec_is_valid_and_expands(study: str) -> None:
    """Studies are data too: a renamed gait or robot must not leave one that no longer loads."""
    spec = load_spec(str(ROOT / "experiments" / "studies" / study))
    assert expand(spec) and expand(spec, smoke=True)


@pytest.mark.parametrize(
    ("figure", "runs"),
    [("fig5", 3 + 5 + 5 + 8), ("fig6", 4 * 3), ("fig7", 6 * 3), ("fig8", 5 * 3), ("fig9", 4 * 3),
     ("fig10", 5 * 3), ("fig11", 4 * 3), ("fig12", 9 * 3)],
)
def test_grid_sizes(figure: str, runs: int) -> None:
    configs = expand(load_spec(figure))
    assert len(configs) == runs
    assert len({c.name for c in configs}) == runs


def test_fig5_methods_and_k_b() -> None:
    configs = expand(load_spec("fig5"))
    by_method = {m: [c for c in configs if c.method == m] for m in ("IML", "IML-RO", "INL", "INL-RO")}
    # 3 seeds, and more where the report's estimate said they would decide a check ([[seeds_for]])
    assert {m: len(v) for m, v in by_method.items()} == {"IML": 3, "IML-RO": 5, "INL": 5, "INL-RO": 8}
    assert {c.k_b for c in by_method["IML"] + by_method["IML-RO"]} == {1.0}
    assert {c.k_b for c in by_method["INL"] + by_method["INL-RO"]} == {0.5}
    assert {c.reward for c in configs} == {"stepping"}
    assert {c.steps for c in configs} == {1_000_000}
    assert "INL_kb0.5_biped_stepping_s0" in {c.name for c in configs}


def test_iml_expands_once_whatever_the_k_b_list(tmp_path: Path) -> None:
    configs = expand(load_spec(str(write(tmp_path, GOOD))))  # IML + INL, k_b [0.1, 0.5], 2 seeds
    assert sorted((c.method, c.k_b) for c in configs if c.seed == 0) == [("IML", 1.0), ("INL", 0.1), ("INL", 0.5)]
    assert len(configs) == 6


def test_fig7_k_b_values_and_seeds_override() -> None:
    spec = load_spec("fig7")
    assert sorted({c.k_b for c in expand(spec)}) == [0.1, 0.3, 0.5, 1.0, 1.2, 1.5]
    assert len(expand(spec, seeds=1)) == 6
    assert len(expand(spec, smoke=True, seeds=2)) == 12


def test_rewards_come_from_the_gait_unless_the_spec_overrides(tmp_path: Path) -> None:
    fig8 = {c.gait: c.reward for c in expand(load_spec("fig8"))}
    assert fig8 == {"biped_walk": "walk", "biped_level_walk": "walk", "biped_march_walk": "walk",
                    "biped_jump": "jump", "biped_hop": "hop_pronk"}
    override = GOOD.replace("seeds = 2", 'seeds = 2\nreward = "stepping"')
    assert {c.reward for c in expand(load_spec(str(write(tmp_path, override))))} == {"stepping"}


def test_ppo_is_fully_merged_and_smoke_shrinks_it(tmp_path: Path) -> None:
    defaults = load_ppo_defaults()
    spec = load_spec(str(write(tmp_path, GOOD)))
    full, smoke = expand(spec)[0], expand(spec, smoke=True)[0]
    assert full.ppo == {**defaults, "learning_rate": 1e-4}
    assert smoke.ppo == {**defaults, "learning_rate": 1e-4, "buffer_size": 1024, "batch_size": 256}
    assert (full.checkpoint_every, smoke.checkpoint_every) == (FULL_CHECKPOINT_EVERY, 1024)
    assert (full.smoke, smoke.smoke, smoke.steps, len(expand(spec, smoke=True))) == (False, True, 2048, 3)
    assert smoke.name.endswith("_smoke") and not full.name.endswith("_smoke")


VARIANTS = GOOD.replace("[plot]", """[variants.slow]
learning_rate = 3e-5

[variants.bf16]
matmul_precision = "bfloat16"
batch_size = 512

[plot]""").replace('curve_by = "method"', 'curve_by = "variant"')


def test_variants_are_a_grid_axis_layered_between_ppo_and_smoke(tmp_path: Path) -> None:
    defaults = load_ppo_defaults()
    spec = load_spec(str(write(tmp_path, VARIANTS)))
    full, smoke = expand(spec), expand(spec, smoke=True)
    assert len(full) == (1 * 2) * 2 * 2 + (1 * 1) * 2 * 2  # INL: 2 k_b x 2 variants x 2 seeds; IML: 2 variants x 2 seeds
    by_name = {c.name: c for c in full}
    slow, bf16 = by_name["INL_kb0.1_biped_walk_slow_s0"], by_name["IML_biped_walk_bf16_s1"]
    assert (slow.variant, bf16.variant) == ("slow", "bf16")
    assert slow.ppo == {**defaults, "learning_rate": 3e-5}  # the variant replaces the spec's 1e-4
    assert bf16.ppo == {**defaults, "learning_rate": 1e-4, "matmul_precision": "bfloat16", "batch_size": 512}
    smoke_bf16 = next(c for c in smoke if c.name == "IML_biped_walk_bf16_s0_smoke")
    assert smoke_bf16.ppo == {**defaults, "learning_rate": 1e-4, "matmul_precision": "bfloat16",
                              "buffer_size": 1024, "batch_size": 256}  # [smoke.ppo] has the last word
    assert len(smoke) == 3 * 2 and {c.variant for c in smoke} == {"slow", "bf16"}
    assert RunSettings.from_dict(bf16.to_dict()) == bf16


SEEDS_FOR = GOOD.replace("seeds = 2\n", """seeds = 2

[[seeds_for]]
methods = ["INL"]
k_b = [0.5]
seeds = 5

[[seeds_for]]
gaits = ["biped_walk"]
k_b = [0.5]
seeds = 4

[[seeds_for]]
methods = ["IML"]
seeds = 3
""", 1)


def test_seeds_for_gives_the_runs_it_selects_more_seeds_and_changes_no_run(tmp_path: Path) -> None:
    """[[seeds_for]]: a run matching every selector of a table gets that table's seeds (the largest
    count of the tables matching it), the others the spec's `seeds`; a k_b selector never selects
    IML (it has none). The runs both specs have are the same runs, so their keys are too."""
    plain, more = (load_spec(str(write(tmp_path, text, name))) for text, name in ((GOOD, "a.toml"), (SEEDS_FOR, "b.toml")))
    seeds = {}
    for config in expand(more):
        seeds.setdefault(config.name.rsplit("_s", 1)[0], []).append(config.seed)
    assert seeds == {"IML_biped_walk": [0, 1, 2], "INL_kb0.1_biped_walk": [0, 1], "INL_kb0.5_biped_walk": [0, 1, 2, 3, 4]}
    by_name = {c.name: c.to_dict() | {"figure": ""} for c in expand(more)}
    assert all(by_name[c.name] == c.to_dict() | {"figure": ""} for c in expand(plain))
    assert len(expand(more, seeds=1)) == 3  # --seeds N overrides every count
    assert [c.seed for c in expand(more, smoke=True)] == [0, 0, 0]  # [smoke] takes its own seeds


def test_seeds_for_a_profile_adds_seeds_under_that_profile_only() -> None:
    """fig5's extra seeds are the literal profile's: under `adapted` the same spec expands to 3 seeds
    per curve."""
    for profile, counts in (("literal", (5, 5, 8)), ("adapted", (3, 3, 3))):
        seeds: dict[str, int] = {}
        for config in expand(load_spec("fig5", profile)):
            seeds[config.method] = seeds.get(config.method, 0) + 1
        assert seeds == {"IML": 3, **dict(zip(("IML-RO", "INL", "INL-RO"), counts))}, profile


def test_run_config_round_trips_and_rejects_stale_dicts() -> None:
    config = expand(load_spec("fig7"))[0]
    data = config.to_dict()
    assert RunSettings.from_dict(data) == config
    with pytest.raises(ValueError):
        RunSettings.from_dict({**data, "extra": 1})
    with pytest.raises(ValueError):
        RunSettings.from_dict({k: v for k, v in data.items() if k != "seed"})
    older = {k: v for k, v in data.items() if k != "variant"}  # a config.json written before [variants]
    assert RunSettings.from_dict(older) == config and config.variant == ""


# --- what a user's spec may leave out -------------------------------------------------------------

SMOKE_BLOCK = "[smoke]\nsteps = 2048\n\n[smoke.ppo]\nbuffer_size = 1024\nbatch_size = 256\n"
DEFAULT_SMOKE_BLOCK = "[smoke]\nsteps = 2048\nseeds = 1\n\n[smoke.ppo]\nbuffer_size = 1024\nbatch_size = 256\nn_envs = 1\n"


def _without_smoke(text: str) -> str:
    """A spec's text with its [smoke] and [smoke.ppo] tables cut out (up to the next other table)."""
    kept, inside = [], False
    for line in text.splitlines(keepends=True):
        if line.startswith("["):
            inside = line.startswith(("[smoke]", "[smoke."))
        if not inside:
            kept.append(line)
    return "".join(kept)


def test_a_spec_without_smoke_gets_the_block_every_paper_spec_writes(tmp_path: Path) -> None:
    mine = GOOD.replace(SMOKE_BLOCK, "")
    assert "[smoke" not in mine
    explicit = GOOD.replace(SMOKE_BLOCK, DEFAULT_SMOKE_BLOCK)
    assert tomllib.loads(DEFAULT_SMOKE_BLOCK)["smoke"] == DEFAULT_SMOKE
    default, written = (expand(load_spec(str(write(tmp_path, text, name))), smoke=True)
                        for text, name in ((mine, "mine.toml"), (explicit, "mine_too.toml")))
    assert [c.to_dict() | {"figure": ""} for c in default] == [c.to_dict() | {"figure": ""} for c in written]
    assert {(c.steps, c.seed, c.ppo["buffer_size"], c.ppo["batch_size"], c.ppo["n_envs"]) for c in default} == {
        (2048, 0, 1024, 256, 1)}


@pytest.mark.parametrize("path", sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "experiments").rglob("*.toml")))
def test_every_experiment_expands_the_same_with_its_smoke_block_left_out(path: str, tmp_path: Path) -> None:
    """The default [smoke] is what the specs under experiments/ write: leaving it out changes no run,
    and the specs that do write one keep their configs (and keys) as they are; a curves spec
    without one expands as if it wrote the default out."""
    text = (ROOT / path).read_text()
    raw = tomllib.loads(text)
    spec = load_spec(str(ROOT / path))
    if spec.kind != "curves":
        pytest.skip("only curves specs take the default [smoke]")
    if "smoke" not in raw:
        without, written = spec, load_spec(str(write(tmp_path, f"{text}\n{DEFAULT_SMOKE_BLOCK}", Path(path).name)))
    elif {**raw["smoke"], "seeds": raw["smoke"].get("seeds", 1)} == DEFAULT_SMOKE:
        without, written = load_spec(str(write(tmp_path, _without_smoke(text), Path(path).name))), spec
    else:
        pytest.skip("a [smoke] block other than the default")
    for smoke in (False, True):
        assert [c.to_dict() for c in expand(without, smoke)] == [c.to_dict() for c in expand(written, smoke)]


IML_ONLY = GOOD.replace('methods = ["IML", "INL"]', 'methods = ["IML", "IML-RO"]')


def test_k_b_may_be_left_out_when_no_method_uses_it_and_iml_still_records_1(tmp_path: Path) -> None:
    without = load_spec(str(write(tmp_path, IML_ONLY.replace("k_b = [0.1, 0.5]\n", ""), "iml.toml")))
    with_k_b = load_spec(str(write(tmp_path, IML_ONLY, "iml_k_b.toml")))
    for smoke in (False, True):
        mine, theirs = expand(without, smoke), expand(with_k_b, smoke)
        assert [c.to_dict() | {"figure": ""} for c in mine] == [c.to_dict() | {"figure": ""} for c in theirs]
        assert {c.k_b for c in mine} == {1.0} and len(mine) == 2 * (without.smoke.seeds if smoke else 2)


QUICK = GOOD.replace("steps = 40960", "steps = 4096").replace('methods = ["IML", "INL"]', 'methods = ["INL"]') \
    .replace("k_b = [0.1, 0.5]", "k_b = [0.5]").replace("[smoke]\nsteps = 2048", "[smoke]\nsteps = 1024")


def test_full_steps_below_one_update_are_refused_only_when_the_full_runs_are_asked_for(
        tmp_path: Path, repro) -> None:
    """A quick spec (4096 steps, less than the paper's 20,480-step update) loads and its --smoke run
    trains; `repro run` without --smoke refuses it as before, with the file, key and what is allowed."""
    path = write(tmp_path, QUICK, "quick.toml")
    spec = load_spec(str(path))
    assert len(expand(spec, smoke=True)) == 1
    with pytest.raises(ReproError, match=r"quick.toml: key 'steps' = 4096 is less than one PPO update "
                                         r"\(buffer_size = 20480\); allowed: >= 20480"):
        expand(spec)
    results = tmp_path / "results"
    full = repro("run", str(path), "--jobs", "1", results=results)
    assert full.returncode == 2 and "Traceback" not in full.stderr, full.stderr
    assert full.stderr.strip() == (f"repro: error: {path}: key 'steps' = 4096 is less than one PPO update "
                                   "(buffer_size = 20480); allowed: >= 20480")
    assert not results.exists(), "nothing ran"
    smoke = repro("run", str(path), "--smoke", "--jobs", "1", results=results)
    assert smoke.returncode == 0, smoke.stderr
    (run,) = (results / "quick").iterdir()
    assert run.name.startswith("INL_kb0.5_biped_walk_s0_smoke-") and (run / "curve.csv").is_file()


def test_a_variant_below_one_update_is_refused_with_its_table_named(tmp_path: Path) -> None:
    text = GOOD.replace("[plot]", "[variants.huge]\nbuffer_size = 81920\n\n[plot]")
    spec = load_spec(str(write(tmp_path, text)))
    assert expand(spec, smoke=True)
    with pytest.raises(ReproError, match=r"myfig.toml: \[variants.huge\]: key 'steps' = 40960 is less than one PPO "
                                         r"update \(buffer_size = 81920\)"):
        expand(spec)


# --- the reduced observation, per-joint ratios and online specs ------------------------------------

ONLINE = (ROOT / "experiments" / "fig16.toml").read_text()
BAD_ONLINE = {
    "observation": (('observation = "onboard"', 'observation = "onbord"'),
                    ["'observation'", "'onbord'", "did you mean 'onboard'", "allowed: paper, onboard"]),
    "joint kind": (("k_b_joints = { hip_roll = 0.15 }", "k_b_joints = { hip_rol = 0.15 }"),
                   ["[tasks.turn]", "'k_b_joints'", "'hip_rol'", "did you mean 'hip_roll'", "hip_pitch, knee, FR_hip_roll"]),
    "joint ratio range": (("k_b_joints = { hip_roll = 0.15 }", "k_b_joints = { hip_roll = 3 }"),
                          ["[tasks.turn]", "'k_b_joints.hip_roll'", "3", "[0.0, 2.0]"]),
    "learn_s not whole steps": (("learn_s = 3.3 ", "learn_s = 3.305 "),
                                ["[episode]", "'learn_s'", "3.305", "whole number of 0.01 s control steps"]),
    "episode key missing": (("start_s = 1.2 ", ""), ["[episode]", "missing required key 'start_s'"]),
    "buffer not one episode": (("buffer_size = 330", "buffer_size = 320"),
                               ["[ppo]", "buffer_size = 320", "n_envs = 1 and buffer_size = 330", "one update per episode"]),
    "method without feedforward": (('method = "INL"', 'method = "IML"'), ["'method'", "'IML'", "allowed: INL, INL-RO"]),
    "task unknown key": (('reward = "online_turn"', 'rewards = "online_turn"'),
                         ["[tasks.turn]", "unknown key 'rewards'", "did you mean 'reward'"]),
    "task reward": (('reward = "online_turn"', 'reward = "online_trun"'), ["[tasks.turn]", "'online_trun'", "online_turn"]),
    "gait of other robot": (('gait = "a1_trot"', 'gait = "biped_walk"'), ["key 'gait'", "'biped_walk'", "robot 'biped'"]),
    "smoke key": (("minutes = 0.2", "steps = 660"), ["[smoke]", "unknown key 'steps'", "allowed keys: minutes, ppo, seeds"]),
    "minutes": (("minutes = 20.0 ", "minutes = 0 "), ["'minutes'", "0", "[0.001, 1440.0]"]),
}


@pytest.mark.parametrize("case", sorted(BAD_ONLINE))
def test_a_bad_online_spec_names_file_key_value_allowed(case: str, tmp_path: Path) -> None:
    (old, new), expected = BAD_ONLINE[case]
    assert old in ONLINE
    path = write(tmp_path, ONLINE.replace(old, new, 1))
    with pytest.raises(ReproError) as error:
        load_spec(str(path))
    message = str(error.value)
    assert str(path) in message and "\n" not in message
    for part in expected:
        assert part in message, message


def test_fig16_expands_to_one_run_per_task_and_seed_of_about_20_simulated_minutes() -> None:
    runs = expand(load_spec("fig16"))
    assert [(c.name, c.variant, c.reward) for c in runs[::3]] == [
        ("INL_a1_trot_turn_s0", "turn", "online_turn"), ("INL_a1_trot_forward_s0", "forward", "online_forward")]
    turn, forward = runs[0], runs[3]
    assert (turn.k_b, turn.k_b_joints, forward.k_b, forward.k_b_joints) == (0.0, {"hip_roll": 0.15}, 0.07, {"hip_roll": 0.0})
    assert turn.online == {"learn_steps": 330, "update_steps": 100, "recover_steps": 120, "start_steps": 120}
    assert turn.steps == 218 * 330 and turn.observation == "onboard"  # 218 episodes of 5.5 s: 19.98 minutes
    assert RunSettings.from_dict(turn.to_dict()) == turn
    assert [c.steps for c in expand(load_spec("fig16"), smoke=True)] == [660, 660]


def test_a_curves_spec_takes_the_observation_and_joint_ratios_for_its_feedback_runs(tmp_path: Path) -> None:
    spec = load_spec(str(write(tmp_path, GOOD.replace("seeds = 2", 'seeds = 2\nobservation = "onboard"\n'
                                                      "k_b_joints = { hip_roll = 0.0, L_knee = 0.2 }"))))
    runs = expand(spec)
    assert {c.observation for c in runs} == {"onboard"}
    assert {(c.method, str(c.k_b_joints)) for c in runs} == {("IML", "{}"), ("INL", "{'hip_roll': 0.0, 'L_knee': 0.2}")}


def test_a_run_config_written_before_the_new_fields_reads_with_their_baselines() -> None:
    from repro.behaviour import BASELINES

    old = {k: v for k, v in expand(load_spec("fig5"))[0].to_dict().items()
           if k not in ("observation", "k_b_joints", "online")}
    config = RunSettings.from_dict(old)
    assert (config.observation, config.k_b_joints, config.online) == (
        BASELINES["observation"], BASELINES["k_b_joints"], BASELINES["online"])

"""Verdicts of the claims report on synthetic curves built to reproduce, or not reproduce, each claim."""

import csv
import json
import math
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from helpers import SPEC, ramp, rows, write_range, write_run

from repro import paths
from repro.analysis import replay, report, reward_checks, verdicts
from repro.analysis.claims import load_claims
from repro.analysis.judge import FAILS, HOLDS, NOT_REPRODUCED, REPRODUCED, UNDECIDED
from repro.analysis.results import SeedCurve
from repro.harness.cache import run_key
from repro.settings import RunSettings
from repro.harness.spec import LITERAL, expand, load_spec

NARROW = {"march_walk", "jump", "hop"}  # the biped motions with narrower ranges, whatever the robot's table
Curve = Callable[[RunSettings], list[float]]


def stepping(fail: bool) -> Curve:
    """Figs. 5/6: INL = INL-RO fast and high, IML-RO slow (slower on the quadruped), IML low.
    With fail: INL-RO ends lower, IML as high as IML-RO, IML-RO as fast as INL."""
    def curve(c: RunSettings) -> list[float]:
        n, s = rows(c), c.seed
        slow = 12 if c.robot == "biped" else 20
        shapes = {
            "INL": (1000, 3), "INL-RO": (500 if fail else 1000, 3),
            "IML-RO": (1000, 3) if fail else (900, slow), "IML": (900, slow) if fail else (300, 5),
        }
        top, tau = shapes[c.method]
        return ramp(n, top, tau, seed=s + 10 * len(c.method))
    return curve


def kb_curves(fail: bool) -> Curve:
    """Fig. 7: 0.5/1 fast and high; 0.1/0.3 fast but lower; 1.2/1.5 slow. With fail: all the same."""
    def curve(c: RunSettings) -> list[float]:
        shapes = {0.1: (700, 1), 0.3: (720, 1), 0.5: (1000, 4), 1.0: (990, 4)}
        top, tau = (1000, 3) if fail else shapes.get(c.k_b, (1000, 15))
        return ramp(rows(c), top, tau, seed=c.seed)
    return curve


def survives(fail_gait: str | None) -> Callable[[RunSettings], list[float]]:
    """Episode lengths: 100 rising to the full 1000 steps within 10 logged iterations (not for fail_gait)."""
    def lengths(c: RunSettings) -> list[float]:
        top = 600.0 if c.gait == fail_gait else 1000.0
        return [min(top, 100.0 + 100.0 * i) for i in range(rows(c))]
    return lengths


def write_curves(figure: str, curve: Curve, lengths: Callable[[RunSettings], list[float] | None] = lambda c: None,
                 smoke: bool = False, skip: Callable[[RunSettings], bool] = lambda c: False,
                 profile: str | None = None) -> None:
    for config in expand(load_spec(figure, profile), smoke=smoke):
        if not skip(config):
            write_run(config, curve(config), lengths(config))


def write_ranges(fail: bool, skip: Callable[[RunSettings], bool] = lambda c: False, profile: str | None = None) -> None:
    """Fig. 12: walk and level walk 0.3-3, march walk/jump/hop 0.7-1.4, quadruped 0.5-2; fail: hop has no range."""
    for config in (c for c in expand(load_spec("fig12", profile)) if not skip(c)):
        motion = config.gait.removeprefix(f"{config.robot}_")
        if config.robot != "a1" and motion in NARROW:
            span = (math.nan, math.nan) if fail and motion == "hop" else (0.7, 1.4)
        else:
            span = (0.3, 3.0) if config.robot != "a1" else (0.5, 2.0)
        write_range(config, span, span)


def behaviour(fail: bool) -> Callable[[RunSettings], dict[str, float]]:
    """Replay measures of each run: the paper's story (IML stands, every other policy steps and stays up,
    walks walk, jumps leave the ground); with fail, the hop falls and the walk stands."""
    def measures(c: RunSettings) -> dict[str, float]:
        motion = c.gait.removeprefix(f"{c.robot}_")
        out = {"length": 1000.0, "min_foot_air_pct": 0.0 if c.method == "IML" else 40.0, "flight_pct": 0.0,
               "distance_m": 0.1, "foot_lift_cm": 4.0, "touchdown_hz": 1.2, "alternation": 1.0,
               "joint_error_deg": 2.0}
        if motion in ("walk", "level_walk", "march_walk", "trot", "pace", "bound"):
            out["distance_m"] = 0.2 if fail and motion == "walk" else 3.0 + 0.1 * c.seed
        if motion in ("jump", "hop", "pronk"):
            out["flight_pct"] = 10.0 + c.seed
        if fail and motion == "hop":
            out["length"] = 100.0 + c.seed
        return out
    return measures


def write_replays(figure: str, measures: Callable[[RunSettings], dict[str, float]], profile: str | None = None,
                  skip: Callable[[RunSettings], bool] = lambda c: False,
                  fell: Callable[[RunSettings], bool] = lambda c: False) -> None:
    """results/replays/<figure>_v2.csv as `repro replay FIG --behaviour` writes it, with made-up measures."""
    spec = load_spec(figure, profile)
    configs = [c for c in expand(spec) if not skip(c)]
    rows = [{"curve": replay.curve_name(c), "run": c.name, "seed": c.seed, "actions": actions, "start": start,
             "fell": fell(c), "return": 1.0, **measures(c)}
            for c in configs for actions in ("deterministic", "noise") for start in range(2)]
    sources = {c.name: {"key": run_key(c), "git_commit": "0123456789"} for c in configs}
    replay.write_behaviour(spec, False, rows, sources, 2, 0.05)


def write_everything(fail: bool) -> None:
    for figure in ("fig5", "fig6"):
        write_curves(figure, stepping(fail))
    write_curves("fig7", kb_curves(fail))
    for figure in ("fig8", "fig9"):
        write_curves(figure, lambda c: ramp(rows(c), 1000, 4, start=50, seed=c.seed),
                     survives("biped_hop" if fail else None))
    for figure in ("fig5", "fig6", "fig7", "fig8", "fig9"):
        write_replays(figure, behaviour(fail))
    write_ranges(fail)


def verdicts_of(profile: str = LITERAL) -> dict[int, verdicts.ClaimResult]:
    load = verdicts.Loader()
    return {c.number: verdicts.judge_claim(c, load, profile) for c in load_claims().claims}


def failing(result: verdicts.ClaimResult) -> list[str]:
    return [c.what for c in result.checks if c.outcome == FAILS]


def test_every_claim_reproduced_on_curves_and_replays_built_to_reproduce(capsys: pytest.CaptureFixture) -> None:
    write_everything(fail=False)
    results = verdicts_of()
    open_checks = {n: [(c.text(), c.outcome) for c in r.checks if c.outcome != HOLDS] for n, r in results.items()}
    assert {n: r.combined for n, r in results.items()} == dict.fromkeys(range(1, 7), REPRODUCED), open_checks
    assert all(r.source == "full runs" for r in results.values())
    assert [results[n].behaviour for n in range(1, 7)] == [REPRODUCED] * 6
    gap = next(c for c in results[2].checks if c.what.startswith("fig5: IML - IML-RO, final reward"))
    last = np.arange(44, 49)  # the rows at >= 90% of 1,003,520 steps
    expected = np.mean(300 * (1 - np.exp(-last / 5))) - np.mean(900 * (1 - np.exp(-last / 12)))
    assert gap.estimate == pytest.approx(expected, abs=8)  # noise: sd 5 per row, 15 rows per mean
    assert gap.interval[0] < gap.estimate < gap.interval[1] < -0.25 * 900 * 0.97  # below the "much" margin
    stands = next(c for c in results[2].checks if c.what == "fig5 IML: min_foot_air_pct")
    assert (stands.estimate, stands.outcome) == (0.0, HOLDS) and "fig5_v2.csv" in stands.note

    report.write_report()
    md = (paths.figures_dir() / "REPORT.md").read_text()
    assert md.count("| reproduced | reproduced | **reproduced** |  |") == 5  # claims 1-5; claim 6 has no reward part
    assert "| - | reproduced | **reproduced** |  |" in md
    assert "![fig5](fig5.png)" in md and "![fig5 performance profile](fig5_profile.png)" in md
    assert (paths.figures_dir() / "fig5_profile.png").read_bytes()[:4] == b"\x89PNG"
    assert "P(INL-RO > INL)" in md and "## Runs shared across profiles" in md
    assert "| curve | seeds | length | distance_m | foot_lift_cm | flight_pct | min_foot_air_pct | touchdown_hz |" in md
    assert "| IML | 3 | 1,000 | 0.1 | 4 | 0 | 0 | 1.2 | 1 | 2 |" in md  # fig5's replays beside its rewards
    table = list(csv.DictReader((paths.figures_dir() / "REPORT.csv").open()))
    assert {row["claim"] for row in table} == {str(n) for n in range(1, 7)}
    assert {row["combined"] for row in table} == {REPRODUCED}
    assert {row["outcome"] for row in table} == {HOLDS}
    assert "claim 4: reproduced (reward reproduced, behaviour reproduced; full runs)" in capsys.readouterr().out


def test_every_claim_not_reproduced_on_curves_and_replays_built_against_it() -> None:
    write_everything(fail=True)
    results = verdicts_of()
    assert {n: r.combined for n, r in results.items()} == dict.fromkeys(range(1, 7), NOT_REPRODUCED)
    assert any(w.startswith("fig5: INL-RO - INL, final reward") for w in failing(results[1]))
    assert any(w.startswith("fig6: IML - IML-RO, final reward") for w in failing(results[2]))
    assert any(w.startswith("fig5: INL - IML-RO, steps") for w in failing(results[3]))
    assert any(w.startswith("fig7: k_b = 1.2 - k_b = 0.5, steps") for w in failing(results[4]))
    assert [w for w in failing(results[5]) if "steps to learned" in w] == [
        "fig8 biped_hop: steps to learned (0 of 3 seeds learned)"]
    assert {w for w in failing(results[5]) if "steps to learned" not in w} == {
        "fig8 walk: distance_m", "fig8 hop: length"}
    assert "biped_hop amplitude: 0 of 3 measured seeds have a feasible range" in failing(results[6])


def test_a_check_whose_interval_straddles_its_bound_is_undecided_with_the_seeds_that_would_decide_it() -> None:
    """IML ends 150 below IML-RO (much = 0.25 x 900 = 225 needed) with seeds spread +-200: the runs
    cannot tell, and the report says how many seeds would."""
    def curve(c: RunSettings) -> list[float]:
        top = {"INL": 1000, "INL-RO": 1000, "IML-RO": 900, "IML": 750 + 200 * (c.seed - 1)}[c.method]
        return ramp(rows(c), top, 3, seed=c.seed + 10 * len(c.method), noise=1.0)

    for figure in ("fig5", "fig6"):
        write_curves(figure, curve)
    result = verdicts.judge_claim(load_claims().claims[1], verdicts.Loader())
    (gap,) = [c for c in result.checks if c.what.startswith("fig5: IML - IML-RO")]
    assert gap.outcome == UNDECIDED and gap.interval[0] < -225 < gap.interval[1]
    assert gap.seeds is not None and 3 < gap.seeds <= 100
    assert result.reward == UNDECIDED and result.behaviour == UNDECIDED  # no replays: nothing to judge them by
    assert "no replay of fig5" in next(c.note for c in result.checks if c.part == "behaviour")


def test_an_episode_that_fell_is_no_step_whatever_its_feet_did_while_falling() -> None:
    """IML-RO's replays fall in 7 steps with each foot in the air 40% of them: the stepping check
    ("with RO it learns the stepping motion") fails on them; the same measures without the falls hold."""
    def falling(c: RunSettings) -> dict[str, float]:
        return {**behaviour(False)(c), **({"length": 7.0} if c.method == "IML-RO" else {})}

    for figure in ("fig5", "fig6"):
        write_curves(figure, stepping(False))
    for fell, expected in ((lambda c: c.method == "IML-RO", FAILS), (lambda c: False, HOLDS)):
        for figure in ("fig5", "fig6"):
            write_replays(figure, falling, fell=fell)
        result = verdicts.judge_claim(load_claims().claims[1], verdicts.Loader())
        (steps,) = [c for c in result.checks if c.what == "fig5 IML-RO: min_foot_air_pct"]
        assert (steps.estimate, steps.outcome) == ((0.0, FAILS) if expected == FAILS else (40.0, HOLDS))


def test_steps_to_a_threshold_are_undecided_when_neither_curve_rises() -> None:
    """INL and INL-RO both end below their first logged reward (they learn to fall): the "almost the
    same" steps check has no threshold to reach, so it cannot hold at 0 steps apart."""
    def sinking(c: RunSettings) -> list[float]:
        return ramp(rows(c), -300 if c.method.startswith("INL") else 900, 3, start=-20, seed=c.seed)

    for figure in ("fig5", "fig6"):
        write_curves(figure, sinking)
    result = verdicts.judge_claim(load_claims().claims[0], verdicts.Loader())
    (steps,) = [c for c in result.checks if c.what.startswith("fig5: INL-RO - INL, steps")]
    assert steps.outcome == UNDECIDED and steps.estimate is None
    assert "neither curve rises above its first logged reward" in steps.note


def test_gait_claims_judge_the_adapted_biped_by_its_motions() -> None:
    """Under `adapted` the biped is torsion_biped (torsion_biped_hop, ...): the same budget and the same
    narrow/wide motions as the paper's biped."""
    for figure in ("fig8", "fig9"):
        write_curves(figure, lambda c: ramp(rows(c), 1000, 4, start=50, seed=c.seed), survives(None), profile="adapted")
        write_replays(figure, behaviour(False), profile="adapted")
    write_ranges(fail=False, profile="adapted")
    results = verdicts_of("adapted")
    assert "fig8_adapted torsion_biped_hop: steps to learned (3 of 3 seeds learned)" in [c.what for c in results[5].checks]
    assert "fig8_adapted hop: flight_pct" in [c.what for c in results[5].checks]
    assert (results[5].combined, results[6].combined) == (REPRODUCED, REPRODUCED), failing(results[6])


def test_the_older_single_episode_replays_serve_where_no_newer_exist_and_stale_ones_do_not() -> None:
    write_curves("fig7", kb_curves(fail=False))
    spec = load_spec("fig7")
    configs = expand(spec)
    header = "curve,run,seed,episode,length,fell,return,min_foot_air_pct"
    lines = [f"{replay.curve_name(c)},{c.name},{c.seed},0,1000,False,1.0,40.0" for c in configs]
    out = paths.results_dir() / "replays" / "fig7.csv"
    out.parent.mkdir(parents=True)
    out.write_text("\n".join([header, *lines]) + "\n")
    keys = {c.name: {"key": "another run" if c.k_b == 1.0 else run_key(c)} for c in configs}
    out.with_suffix(".json").write_text(json.dumps({"runs": keys}))
    result = verdicts.judge_claim(load_claims().claims[3], verdicts.Loader())
    behaviour_checks = {c.what: c for c in result.part("behaviour")}
    assert behaviour_checks["fig7 k_b = 0.5: length"].outcome == HOLDS
    assert "fig7.csv (1 episode per policy from the fixed start" in behaviour_checks["fig7 k_b = 0.5: length"].note
    stale = behaviour_checks["fig7 k_b = 1: length"]
    assert stale.outcome == UNDECIDED and "3 replayed runs are other runs than the cached ones" in stale.note


def test_kb_claim_fails_when_small_k_b_converges_higher_and_is_undecided_when_as_high() -> None:
    """'Converges to a lower reward' fails when the interval lies wholly above; equal ends cannot tell."""
    def curves_ending(small_top: float) -> Curve:
        return lambda c: ramp(rows(c), small_top if c.k_b < 0.5 else 1000, 1 if c.k_b < 0.5 else 4 if c.k_b <= 1
                              else 15, seed=c.seed)

    for small_top, outcome in ((1100, FAILS), (1000, UNDECIDED)):
        write_curves("fig7", curves_ending(small_top))
        result = verdicts.judge_claim(load_claims().claims[3], verdicts.Loader())
        lower = [c for c in result.checks if "final reward" in c.what]
        assert [c.outcome for c in lower] == [outcome] * 4  # 0.1 and 0.3 against 0.5 and 1
        assert result.reward == (NOT_REPRODUCED if outcome == FAILS else UNDECIDED)


def test_smoke_runs_give_smoke_only_never_reproduced() -> None:
    for figure in ("fig5", "fig6"):
        write_curves(figure, stepping(False), smoke=True)
    results = verdicts_of()
    assert [results[n].combined for n in (1, 2, 3)] == [verdicts.SMOKE_ONLY] * 3
    assert results[1].source == "SHORTENED (smoke) runs"
    assert results[1].checks and results[1].missing[0] == "fig5: IML_biped_stepping_s0 (missing)"
    assert [results[n].combined for n in (4, 5, 6)] == [verdicts.NOT_YET_RUN] * 3


@pytest.mark.parametrize("reproduce", [True, False])
def test_missing_seeds_give_a_provisional_verdict_listing_them(reproduce: bool) -> None:
    write_curves("fig7", kb_curves(fail=False), smoke=True)  # complete smoke runs do not outrank full ones
    write_curves("fig7", kb_curves(fail=not reproduce), skip=lambda c: c.k_b == 1.2 and c.seed == 1)
    write_replays("fig7", behaviour(False))
    result = verdicts.judge_claim(load_claims().claims[3], verdicts.Loader())
    assert result.reward == verdicts.PROVISIONALLY + (REPRODUCED if reproduce else NOT_REPRODUCED)
    assert result.missing == ["fig7: INL_kb1.2_biped_stepping_s1 (missing)"]
    assert result.source == "full runs, incomplete: provisional" and result.checks


def test_a_complete_figure_that_fails_settles_the_claim_whatever_the_missing_seeds_of_another() -> None:
    write_curves("fig5", stepping(fail=True))  # complete: INL-RO ends far below INL
    write_curves("fig6", stepping(fail=False), skip=lambda c: c.method == "IML" and c.seed == 2)
    result = verdicts.judge_claim(load_claims().claims[0], verdicts.Loader())
    assert result.combined == NOT_REPRODUCED
    assert result.source == "full runs, incomplete, but fig5 complete and failing: final"
    assert result.missing == ["fig6: IML_a1_stepping_s2 (missing)"]


@pytest.mark.parametrize("fail", [True, False])
def test_a_complete_figure_decides_even_when_another_lacks_a_whole_curve(fail: bool) -> None:
    """fig6 has no IML seed at all (no provisional verdict); a complete, failing fig5 still settles the claim."""
    write_curves("fig5", stepping(fail=fail))
    write_curves("fig6", stepping(fail=False), skip=lambda c: c.method == "IML")
    result = verdicts.judge_claim(load_claims().claims[0], verdicts.Loader())
    assert result.combined == (NOT_REPRODUCED if fail else verdicts.NOT_YET_RUN)
    assert result.source == ("full runs, incomplete, but fig5 complete and failing: final" if fail else "none")
    assert "fig6: IML_a1_stepping_s0 (missing)" in result.missing
    assert {c.figure for c in result.checks} == ({"fig5"} if fail else set())


@pytest.mark.parametrize(
    ("fail", "skip", "combined", "source"),
    [
        (True, lambda c: c.gait == "a1_pronk", NOT_REPRODUCED,  # no pronk at all, hop's measured seeds lack a range
         "full runs, incomplete, but fig12 (biped_hop) complete and failing: final"),
        (False, lambda c: c.gait == "a1_pronk", verdicts.NOT_YET_RUN, "none"),
        (True, lambda c: c.gait == "biped_hop" and c.seed == 2, NOT_REPRODUCED,  # seeds 0 and 1 fail already
         "full runs, incomplete, but fig12 (biped_hop) complete and failing: final"),
        (False, lambda c: c.gait == "biped_hop" and c.seed == 2, verdicts.PROVISIONALLY + UNDECIDED,  # hop waits
         "full runs, incomplete: provisional"),
    ],
)
def test_an_adaptation_gait_whose_measured_seeds_lack_a_range_decides_alone(fail: bool, skip, combined: str,
                                                                            source: str) -> None:
    write_ranges(fail, skip)
    result = verdicts.judge_claim(load_claims().claims[5], verdicts.Loader())
    assert (result.combined, result.source) == (combined, source)


def test_a_failing_check_on_an_incomplete_figure_stays_provisional() -> None:
    write_curves("fig5", stepping(fail=False))
    write_curves("fig6", stepping(fail=True), skip=lambda c: c.method == "IML" and c.seed == 2)
    result = verdicts.judge_claim(load_claims().claims[0], verdicts.Loader())
    assert result.combined.startswith(verdicts.PROVISIONALLY) and result.source == "full runs, incomplete: provisional"
    assert {c.figure for c in result.checks if c.outcome == FAILS} == {"fig6"}  # fig5 holds: nothing is final


def test_learned_step_needs_full_episodes_and_reward_above_baseline() -> None:
    t = np.arange(1.0, 7.0) * 100
    reward, length = np.array([5.0, 5, 20, 20, 20, 20]), np.array([100.0, 1000, 1000, 1000, 1000, 1000])
    seed = SeedCurve(0, t, reward=reward, ep_len=length)
    assert reward_checks.learned_step(seed, 1, 10.0, 950.0) == 300.0  # at 200 steps the reward is not above 10
    assert reward_checks.learned_step(seed, 2, 15.0, 950.0) == 400.0  # smoothed reward at 300 steps: 12.5
    assert reward_checks.learned_step(seed, 1, 30.0, 950.0) is None


def test_the_report_names_the_runs_a_profile_shares_with_the_literal_figures() -> None:
    """fig6 under `adapted` changes only IML's action origin: its INL and INL-RO runs are the literal ones."""
    assert verdicts.shared_runs("fig6", "adapted") == ["INL_kb0.5_a1_stepping", "INL-RO_kb0.5_a1_stepping"]
    assert verdicts.shared_runs("fig5", "adapted") == [] and verdicts.shared_runs("fig6", LITERAL) == []


def test_cli_report_on_an_empty_cache(repro, tmp_path: Path) -> None:
    done = repro("report", results=tmp_path / "results")
    assert done.returncode == 0, done.stderr
    assert done.stdout.count(": not yet run (") == 6
    md = (tmp_path / "figures" / "REPORT.md").read_text()
    assert "fig9: INL_kb0.5_a1_pronk_s2 (missing)" in md
    assert "fig12: INL_kb0.5_biped_hop_s0 (source run missing)" in md
    assert (tmp_path / "figures" / "REPORT.csv").read_text().startswith("claim,profile,combined,reward,behaviour")


def test_cli_report_keeps_the_report_when_no_run_is_current(repro, tmp_path: Path) -> None:
    """After a code change every cached run is stale: a report judged before is not blanked."""
    figures = tmp_path / "figures"
    figures.mkdir()
    (figures / "REPORT.md").write_text("judged before")
    done = repro("report", results=tmp_path / "results")
    assert done.returncode == 0, done.stderr
    assert f"kept {figures / 'REPORT.md'}" in done.stdout
    assert (figures / "REPORT.md").read_text() == "judged before" and not (figures / "REPORT.csv").exists()


def test_cli_report_fig_prints_a_study_curve_by_curve_against_the_first(repro, tmp_path: Path) -> None:
    """`repro report SPEC` for a study no claim judges: flat curves whose numbers are known by hand."""
    spec = tmp_path / "study.toml"
    spec.write_text(SPEC.format(steps="4096\nseeds = 2") + '\n[variants.a]\nlearning_rate = 1e-4\n\n[variants.b]\nlearning_rate = 2e-4\n')
    finals = {("a", 0): 100.0, ("a", 1): 200.0, ("b", 0): 300.0, ("b", 1): 500.0}
    lengths = {("a", 0): 400.0, ("a", 1): 400.0, ("b", 0): 900.0, ("b", 1): 900.0}  # b stays up 500 steps longer
    for config in expand(load_spec(str(spec)), smoke=True):
        write_run(config, [finals[config.variant, config.seed]] * 4, [lengths[config.variant, config.seed]] * 4)
    (tmp_path / "figures").mkdir()
    done = repro("report", str(spec), "--smoke")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == "### study (SHORTENED smoke runs)"
    # seed means of 100 and 200: t(0.975, 1) = 12.71, s = 70.7, so 150 +- 12.71 x 50 = [-486, 786]
    assert "| a | 2 | 150 (95% CI [-485, 785]) |" in done.stdout
    (row,) = [line for line in lines if line.startswith("| b | 250 (95% CI [")]
    low, high = (float(x.replace(",", "")) for x in row.split("[")[1].split("]")[0].split(", "))
    # Welch: s^2 / n = 2500 + 10000, se 111.8, df = 12500^2 / (2500^2 + 10000^2) = 1.47
    assert low < 0 < 250 < high and high - 250 == pytest.approx(250 - low)
    assert row.endswith("| 500 (95% CI [500, 500]) |")  # final episode lengths: 900 - 400, no spread
    assert not list((tmp_path / "figures").iterdir()), "REPORT.md is left alone"


def test_each_profile_with_runs_gets_its_own_verdicts(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The literal runs reproduce claim 1; a profile whose runs were built against it does not,
    and REPORT.md and REPORT.csv say both, side by side; a profile without runs is left out."""
    from repro.harness.spec import profiles as profiles_module

    profiles = tmp_path / "profiles.toml"
    profiles.write_text('[literal]\ndescription = "the paper"\n\n[trial]\ndescription = "IML at the reset pose"\n'
                        'action_origin = "reset_pose"\n\n[unused]\ndescription = "never run"\n\n'
                        '[adapted]\ndescription = "named by the specs\' [[seeds_for]]"\n')
    monkeypatch.setattr(profiles_module, "PROFILES_FILE", profiles)
    for figure in ("fig5", "fig6"):
        write_curves(figure, stepping(fail=False))
        for config in expand(load_spec(figure, "trial")):
            write_run(config, stepping(fail=True)(config))
    assert report.judged_profiles() == ["literal", "trial"]
    report.write_report()
    md = (paths.figures_dir() / "REPORT.md").read_text()
    (claim1,) = [line for line in md.splitlines() if line.startswith("| 1 | INL and INL-RO")]
    # no replays: behaviour undecided, so the literal runs' combined verdict is undecided, the trial's fails
    assert claim1.endswith("| reproduced | undecided | **undecided** | replays | not reproduced | undecided | "
                           "**not reproduced** |  |"), claim1
    assert "#### Claim 1, trial profile" in md and "unused" not in md
    rows = [row for row in csv.DictReader((paths.figures_dir() / "REPORT.csv").open()) if row["claim"] == "1"]
    assert {(row["profile"], row["reward"]) for row in rows} == {("literal", REPRODUCED), ("trial", NOT_REPRODUCED)}


def test_the_report_gives_the_online_figures_numbers_from_their_runs() -> None:
    """Fig. 16's committed runs (copied into the test's own results) appear in REPORT.md, per task."""
    shutil.copytree(paths.ROOT / "results" / "fig16", paths.results_dir() / "fig16")
    report.write_report()
    text = (paths.figures_dir() / "REPORT.md").read_text()
    section = text[text.index("## Online learning without resets (paper Sec. VI.B)"):]
    assert "### fig16\n" in section and "| turn | 3 | " in section and "| forward | 3 | " in section
    assert "## Online" not in (paths.figures_dir() / "REPORT.csv").read_text()

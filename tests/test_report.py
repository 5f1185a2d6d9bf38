"""Verdicts of the claims report on synthetic curves built to reproduce, or not reproduce, each claim."""

import csv
import math
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from helpers import SPEC, ramp, rows, write_range, write_run

from repro import paths
from repro.analysis import report
from repro.analysis.plots import SeedCurve
from repro.harness.spec import RunConfig, expand, load_spec

NARROW = {"march_walk", "jump", "hop"}  # the biped motions with narrower ranges, whatever the robot's table
Curve = Callable[[RunConfig], list[float]]


def stepping(fail: bool) -> Curve:
    """Figs. 5/6: INL = INL-RO fast and high, IML-RO slow (slower on the quadruped), IML low.
    With fail: INL-RO ends lower, IML as high as IML-RO, IML-RO as fast as INL."""
    def curve(c: RunConfig) -> list[float]:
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
    def curve(c: RunConfig) -> list[float]:
        shapes = {0.1: (700, 1), 0.3: (720, 1), 0.5: (1000, 3), 1.0: (990, 3)}
        top, tau = (1000, 3) if fail else shapes.get(c.k_b, (1000, 15))
        return ramp(rows(c), top, tau, seed=c.seed)
    return curve


def survives(fail_gait: str | None) -> Callable[[RunConfig], list[float]]:
    """Episode lengths: 100 rising to the full 1000 steps within 10 logged iterations (not for fail_gait)."""
    def lengths(c: RunConfig) -> list[float]:
        top = 600.0 if c.gait == fail_gait else 1000.0
        return [min(top, 100.0 + 100.0 * i) for i in range(rows(c))]
    return lengths


def write_curves(figure: str, curve: Curve, lengths: Callable[[RunConfig], list[float] | None] = lambda c: None,
                 smoke: bool = False, skip: Callable[[RunConfig], bool] = lambda c: False,
                 profile: str | None = None) -> None:
    for config in expand(load_spec(figure, profile), smoke=smoke):
        if not skip(config):
            write_run(config, curve(config), lengths(config))


def write_ranges(fail: bool, skip: Callable[[RunConfig], bool] = lambda c: False, profile: str | None = None) -> None:
    """Fig. 12: walk and level walk 0.3-3, march walk/jump/hop 0.7-1.4, quadruped 0.5-2; fail: hop has no range."""
    for config in (c for c in expand(load_spec("fig12", profile)) if not skip(c)):
        motion = config.gait.removeprefix(f"{config.robot}_")
        if config.robot != "a1" and motion in NARROW:
            span = (math.nan, math.nan) if fail and motion == "hop" else (0.7, 1.4)
        else:
            span = (0.3, 3.0) if config.robot != "a1" else (0.5, 2.0)
        write_range(config, span, span)


def write_everything(fail: bool) -> None:
    for figure in ("fig5", "fig6"):
        write_curves(figure, stepping(fail))
    write_curves("fig7", kb_curves(fail))
    for figure in ("fig8", "fig9"):
        write_curves(figure, lambda c: ramp(rows(c), 1000, 4, start=50, seed=c.seed),
                     survives("biped_hop" if fail else None))
    write_ranges(fail)


def verdicts() -> dict[int, report.Result]:
    cache: dict = {}
    return {claim.number: report.judge(claim, cache) for claim in report.CLAIMS}


def measure(result: report.Result, name: str) -> report.Measure:
    return next(m for m in result.measures if m.name == name)


def test_every_claim_reproduced_on_curves_built_to_reproduce(capsys: pytest.CaptureFixture) -> None:
    write_everything(fail=False)
    results = verdicts()
    failed = {n: [c.rule for c in r.checks if not c.passed] for n, r in results.items()}
    assert {n: r.verdict for n, r in results.items()} == dict.fromkeys(range(1, 7), report.REPRODUCED), failed
    assert all(r.source == "full runs" for r in results.values())
    gap = measure(results[2], "fig5: final reward IML-RO - IML")
    last = np.arange(44, 49)  # the rows at >= 90% of 1,003,520 steps
    expected = np.mean(900 * (1 - np.exp(-last / 12))) - np.mean(300 * (1 - np.exp(-last / 5)))
    assert gap.value == pytest.approx(expected, abs=8)  # noise: sd 5 per row, 15 rows per mean
    assert gap.ci is not None and gap.ci[0] < gap.value < gap.ci[1]
    ratio5 = measure(results[3], "fig5: steps to threshold IML-RO / INL").value
    ratio6 = measure(results[3], "fig6: steps to threshold IML-RO / INL").value
    assert 1.5 < ratio5 < ratio6
    assert measure(results[6], "biped_walk amplitude: high factor").value == pytest.approx(3.0)

    report.write_report()
    md = (paths.figures_dir() / "REPORT.md").read_text()
    assert md.count("| **reproduced** | full runs |") == 6 and md.count("- Verdict: **reproduced**") == 6
    assert "threshold" in md and "## Verdict rules" in md and "0123456789" in md
    table = list(csv.DictReader((paths.figures_dir() / "REPORT.csv").open()))
    assert {row["claim"] for row in table} == {str(n) for n in range(1, 7)}
    assert {row["verdict"] for row in table} == {report.REPRODUCED}
    assert "claim 4: reproduced (full runs)" in capsys.readouterr().out


def test_every_claim_not_reproduced_on_curves_built_against_it() -> None:
    write_everything(fail=True)
    results = verdicts()
    assert {n: r.verdict for n, r in results.items()} == dict.fromkeys(range(1, 7), report.NOT_REPRODUCED)
    failing = {n: [c.rule for c in r.checks if not c.passed] for n, r in results.items()}
    assert any(rule.startswith("fig5: |final INL - INL-RO|") for rule in failing[1])
    assert any(rule.startswith("fig6: IML-RO - IML") for rule in failing[2])
    assert any(rule.startswith("fig5: steps ratio IML-RO / INL") for rule in failing[3])
    assert any("markedly slower" in rule for rule in failing[4])
    assert failing[5] == ["fig8 biped_hop: 0 of 3 seeds learned within 1,000,000 steps"]
    assert "biped_hop amplitude: 0 of 3 seeds have a range with low <= 1 <= high, low < high" in failing[6]


def test_gait_claims_judge_the_adapted_biped_by_its_motions() -> None:
    """Under `adapted` the biped is torsion_biped (torsion_biped_hop, ...): the same budget and the same
    narrow/wide motions as the paper's biped."""
    for figure in ("fig8", "fig9"):
        write_curves(figure, lambda c: ramp(rows(c), 1000, 4, start=50, seed=c.seed), survives(None), profile="adapted")
    write_ranges(fail=False, profile="adapted")
    five, six = (report.judge(report.CLAIMS[n], {}, "adapted") for n in (4, 5))
    assert "fig8 torsion_biped_hop: 3 of 3 seeds learned within 1,000,000 steps" in [c.rule for c in five.checks]
    assert (five.verdict, six.verdict) == (report.REPRODUCED, report.REPRODUCED), [c.rule for c in six.checks]


def test_kb_claim_fails_when_small_k_b_converges_as_high(tmp_path: Path) -> None:
    write_curves("fig7", lambda c: ramp(rows(c), 1000, 1 if c.k_b < 0.5 else 3 if c.k_b <= 1 else 15, seed=c.seed))
    result = report.judge(report.CLAIMS[3], {})
    assert result.verdict == report.NOT_REPRODUCED
    assert [c.rule.split(":")[0] for c in result.checks if not c.passed] == ["k_b 0.1 converges lower",
                                                                           "k_b 0.3 converges lower"]


def test_smoke_runs_give_smoke_only_never_reproduced() -> None:
    for figure in ("fig5", "fig6"):
        write_curves(figure, stepping(False), smoke=True)
    results = verdicts()
    assert [results[n].verdict for n in (1, 2, 3)] == [report.SMOKE_ONLY] * 3
    assert results[1].source == "SHORTENED (smoke) runs"
    assert results[1].measures and results[1].missing[0] == "fig5: IML_biped_stepping_s0 (missing)"
    assert [results[n].verdict for n in (4, 5, 6)] == [report.NOT_YET_RUN] * 3


@pytest.mark.parametrize("reproduce", [True, False])
def test_missing_seeds_give_a_provisional_verdict_listing_them(reproduce: bool) -> None:
    write_curves("fig7", kb_curves(fail=False), smoke=True)  # complete smoke runs do not outrank full ones
    write_curves("fig7", kb_curves(fail=not reproduce), skip=lambda c: c.k_b == 1.2 and c.seed == 1)
    result = report.judge(report.CLAIMS[3], {})
    assert result.verdict == (report.PROVISIONALLY_REPRODUCED if reproduce else report.PROVISIONALLY_NOT)
    assert result.missing == ["fig7: INL_kb1.2_biped_stepping_s1 (missing)"]
    assert result.source == "full runs, incomplete: provisional" and result.measures


def test_a_complete_figure_that_fails_settles_the_claim_whatever_the_missing_seeds_of_another() -> None:
    write_curves("fig5", stepping(fail=True))  # complete: INL-RO ends far below INL
    write_curves("fig6", stepping(fail=False), skip=lambda c: c.method == "IML" and c.seed == 2)
    result = report.judge(report.CLAIMS[0], {})
    assert result.verdict == report.NOT_REPRODUCED
    assert result.source == "full runs, incomplete, but fig5 complete and failing: final"
    assert result.missing == ["fig6: IML_a1_stepping_s2 (missing)"]


@pytest.mark.parametrize("fail", [True, False])
def test_a_complete_figure_decides_even_when_another_lacks_a_whole_curve(fail: bool) -> None:
    """fig6 has no IML seed at all (no provisional verdict); a complete, failing fig5 still settles the claim."""
    write_curves("fig5", stepping(fail=fail))
    write_curves("fig6", stepping(fail=False), skip=lambda c: c.method == "IML")
    result = report.judge(report.CLAIMS[0], {})
    assert result.verdict == (report.NOT_REPRODUCED if fail else report.NOT_YET_RUN)
    assert result.source == ("full runs, incomplete, but fig5 complete and failing: final" if fail else "none")
    assert "fig6: IML_a1_stepping_s0 (missing)" in result.missing
    assert {c.figure for c in result.checks} == ({"fig5"} if fail else set())


@pytest.mark.parametrize(
    ("fail", "skip", "verdict", "source"),
    [
        (True, lambda c: c.gait == "a1_pronk", report.NOT_REPRODUCED,
         "full runs, incomplete, but fig12 (biped_hop) complete and failing: final"),  # no pronk at all, hop all fail
        (False, lambda c: c.gait == "a1_pronk", report.NOT_YET_RUN, "none"),
        (True, lambda c: c.gait == "biped_hop" and c.seed == 2, report.PROVISIONALLY_NOT,  # hop's seed 2 may hold
         "full runs, incomplete: provisional"),
    ],
)
def test_an_adaptation_gait_whose_seeds_are_all_measured_decides_alone(fail: bool, skip, verdict: str,
                                                                        source: str) -> None:
    write_ranges(fail, skip)
    result = report.judge(report.CLAIMS[5], {})
    assert (result.verdict, result.source) == (verdict, source)


def test_a_failing_check_on_an_incomplete_figure_stays_provisional() -> None:
    write_curves("fig5", stepping(fail=False))
    write_curves("fig6", stepping(fail=True), skip=lambda c: c.method == "IML" and c.seed == 2)
    result = report.judge(report.CLAIMS[0], {})
    assert result.verdict == report.PROVISIONALLY_NOT and result.source == "full runs, incomplete: provisional"
    assert {c.figure for c in result.checks if c.passed is False} == {"fig6"}  # fig5 holds: nothing is final


@pytest.mark.parametrize(
    ("a", "b", "strict", "expected"),
    [
        (report.Bound(2.0), 1.5, False, True),
        (report.Bound(1.0), 1.5, False, False),
        (report.Bound(1.5), 1.5, True, False),
        (report.Bound(2.0, may_be_higher=True), 1.5, False, True),  # 2 or more >= 1.5: settled
        (report.Bound(1.2, may_be_higher=True), 1.5, False, None),  # 1.2 or more: could be >= 1.5
        (report.Bound(1.2, may_be_lower=True), 1.5, False, False),  # 1.2 or less: settled
        (report.Bound(2.0, may_be_lower=True), 1.5, False, None),
        (report.Bound(3.0, may_be_higher=True), report.Bound(2.0, may_be_higher=True), True, None),
        (report.Bound(3.0, may_be_higher=True), report.Bound(2.0), True, True),
        (report.Bound(1.0), report.Bound(2.0, may_be_higher=True), True, False),
    ],
)
def test_bounds_settle_a_comparison_only_when_they_can(a, b, strict: bool, expected: bool | None) -> None:
    assert report.at_least(a, b, strict=strict) is expected


def test_ratio_bounds_and_within() -> None:
    censored, reached = report.Bound(1_000_000.0, may_be_higher=True), report.Bound(400_000.0)
    on_top, below = censored / reached, reached / censored
    assert (on_top.value, on_top.may_be_lower, on_top.may_be_higher) == (2.5, False, True)
    assert (below.value, below.may_be_lower, below.may_be_higher) == (0.4, True, False)
    assert (censored / censored).text() == "1.00 (bound unknown)" and on_top.text() == "2.50 or more"
    assert report.within(report.Bound(1.0), 2 / 3, 1.5) is True
    assert report.within(on_top, 2 / 3, 1.5) is False  # 2.5 or more: above the range whatever it is
    assert report.within(below, 2 / 3, 1.5) is False  # 0.4 or less
    assert report.within(report.Bound(1.0, may_be_higher=True), 2 / 3, 1.5) is None


def test_ratios_that_are_only_lower_bounds_leave_the_quadruped_comparison_undecided() -> None:
    """IML-RO never reaches the threshold in either figure (as in our 1M-step runs): each ratio
    IML-RO / INL is 'N or more', which passes >= 1.5 but cannot say which figure's is larger."""
    def curve(c: RunConfig) -> list[float]:
        top, tau = {"INL": (1000, 3), "INL-RO": (1000, 3), "IML-RO": (300, 12), "IML": (250, 5)}[c.method]
        return ramp(rows(c), top, tau, seed=c.seed + 10 * len(c.method))

    for figure in ("fig5", "fig6"):
        write_curves(figure, curve)
    result = report.judge(report.CLAIMS[2], {})
    assert result.verdict == report.UNDECIDED, [(c.rule, c.passed) for c in result.checks]
    ratios = [c for c in result.checks if ": steps ratio IML-RO / INL = " in c.rule]
    assert [c.passed for c in ratios] == [True, True] and all(" or more >= 1.5" in c.rule for c in ratios)
    (comparison,) = [c for c in result.checks if c.rule.startswith("quadruped gain larger")]
    assert comparison.passed is None and comparison.rule.count(" or more") == 2
    report.write_report()
    md = (paths.figures_dir() / "REPORT.md").read_text()
    assert f"- [?] {comparison.rule}" in md and "| 3 |" in md and "**undecided**" in md
    rows_ = list(csv.DictReader((paths.figures_dir() / "REPORT.csv").open()))
    assert {r["passed"] for r in rows_ if r["name"] == comparison.rule} == {"undecided"}


def test_learned_step_needs_full_episodes_and_reward_above_baseline() -> None:
    t = np.arange(1.0, 7.0) * 100
    reward, length = np.array([5.0, 5, 20, 20, 20, 20]), np.array([100.0, 1000, 1000, 1000, 1000, 1000])
    seed = SeedCurve(0, t, reward=reward, ep_len=length)
    assert report.learned_step(seed, window=1, baseline=10.0) == 300.0  # at 200 steps the reward is not above 10
    assert report.learned_step(seed, window=2, baseline=15.0) == 400.0  # smoothed reward at 300 steps: 12.5
    assert report.learned_step(seed, window=1, baseline=30.0) is None


def test_cli_report_on_an_empty_cache(repro, tmp_path: Path) -> None:
    done = repro("report", results=tmp_path / "results")
    assert done.returncode == 0, done.stderr
    assert done.stdout.count("not yet run") == 6
    md = (tmp_path / "figures" / "REPORT.md").read_text()
    assert "fig9: INL_kb0.5_a1_pronk_s2 (missing)" in md
    assert "fig12: INL_kb0.5_biped_hop_s0 (source run missing)" in md
    assert (tmp_path / "figures" / "REPORT.csv").read_text().startswith("claim,verdict,source,kind,name,value")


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
    assert "| a | 2 | 150 (95% CI [100, 200])" in done.stdout  # seed means of 100 and 200
    (row,) = [line for line in lines if line.startswith("| b | 250 (95% CI [")]
    low, high = (float(x) for x in row.split("[")[1].split("]")[0].split(", "))
    assert 100 <= low < 250 < high <= 400  # a resampled mean lies in [100, 200], b's in [300, 500]
    assert row.endswith("| 500 (95% CI [500, 500]) |")  # final episode lengths: 900 - 400 in every resample
    assert "| 150 (95% CI [100, 200]) | " in done.stdout and "| 400 (95% CI [400, 400]) |" in done.stdout
    assert not list((tmp_path / "figures").iterdir()), "REPORT.md is left alone"


def test_each_profile_with_runs_gets_its_own_verdicts(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The literal runs reproduce claim 1; a profile whose runs were built against it does not,
    and REPORT.md and REPORT.csv say both, side by side; a profile without runs is left out."""
    from repro.harness import spec as spec_module

    profiles = tmp_path / "profiles.toml"
    profiles.write_text('[literal]\ndescription = "the paper"\n\n[trial]\ndescription = "IML at the reset pose"\n'
                        'action_origin = "reset_pose"\n\n[unused]\ndescription = "never run"\n')
    monkeypatch.setattr(spec_module, "PROFILES_FILE", profiles)
    for figure in ("fig5", "fig6"):
        write_curves(figure, stepping(fail=False))
        for config in expand(load_spec(figure, "trial")):
            write_run(config, stepping(fail=True)(config))
    assert report.judged_profiles() == ["literal", "trial"]
    report.write_report()
    md = (paths.figures_dir() / "REPORT.md").read_text()
    (claim1,) = [line for line in md.splitlines() if line.startswith("| 1 |")]
    assert claim1.endswith("| **reproduced** | full runs | **not reproduced** | full runs |"), claim1
    assert "#### Claim 1 under the trial profile" in md and "unused" not in md
    rows = [row for row in csv.DictReader((paths.figures_dir() / "REPORT.csv").open()) if row["claim"] == "1"]
    assert {(row["profile"], row["verdict"]) for row in rows} == {("literal", report.REPRODUCED),
                                                                   ("trial", report.NOT_REPRODUCED)}


def test_the_report_gives_the_online_figures_numbers_from_their_runs() -> None:
    """Fig. 16's committed runs (copied into the test's own results) appear in REPORT.md, per task."""
    shutil.copytree(paths.ROOT / "results" / "fig16", paths.results_dir() / "fig16")
    report.write_report()
    text = (paths.figures_dir() / "REPORT.md").read_text()
    section = text[text.index("## Online learning without resets (paper Sec. VI.B)"):]
    assert "### fig16\n" in section and "| turn | 3 | " in section and "| forward | 3 | " in section
    assert "## Online" not in (paths.figures_dir() / "REPORT.csv").read_text()

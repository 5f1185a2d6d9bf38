"""Figures from synthetic run folders written the way the trainer writes them, in a tmp results dir."""

import os
import struct
import subprocess
import sys
import time
import types
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from helpers import CURVE_HEADER, ramp, rows, write_range, write_run

from repro import paths
from repro.analysis import adaptation, curve_plot, figure_parts, plots, range_plot, results
from repro.files import (
    CURVE_FILE,
    POLICY_FILE,
    atomic_write_text,
)
from repro.harness.cache import run_dir
from repro.settings import RunSettings
from repro.harness.spec import expand, load_spec
from repro.paths import ROOT


def write_figure(figure: str, curve: Callable[[RunSettings], list[float]], smoke: bool = False,
                 skip: Callable[[RunSettings], bool] = lambda c: False,
                 lengths: Callable[[RunSettings], list[float] | None] = lambda c: None) -> list[RunSettings]:
    configs = expand(load_spec(figure), smoke=smoke)
    for config in configs:
        if not skip(config):
            write_run(config, curve(config), lengths(config))
    return configs


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def _texts(fig) -> str:
    legend = [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]
    return "\n".join(legend + [t.get_text() for t in fig.texts] + [ax.get_title() for ax in fig.axes])


# --- curves --------------------------------------------------------------------------------------

def test_fig7_with_a_missing_run_a_nan_row_and_a_corrupt_curve(capsys: pytest.CaptureFixture) -> None:
    spec = load_spec("fig7")
    configs = write_figure("fig7", lambda c: ramp(rows(c), 1000, 3 + 5 * c.k_b, seed=c.seed),
                           skip=lambda c: c.k_b == 1.5 and c.seed == 2)
    nan_run = next(c for c in configs if c.k_b == 0.5 and c.seed == 1)
    folder = run_dir(nan_run)
    lines = (folder / CURVE_FILE).read_text().splitlines()
    lines[4] = lines[4].split(",")[0] + ",nan,nan,nan,0,0,4,1000"  # an iteration in which no episode ended
    atomic_write_text(folder / CURVE_FILE, "\n".join(lines) + "\n")
    corrupt = next(c for c in configs if c.k_b == 1.2 and c.seed == 0)
    atomic_write_text(run_dir(corrupt) / CURVE_FILE, CURVE_HEADER + "20480,1.0,1.0\n")

    written = plots.plot_figure(spec, smoke=False)

    assert written == [paths.figures_dir() / "fig7.png", paths.figures_dir() / "fig7.pdf"]
    assert png_size(written[0]) == (900, 560)
    assert written[1].read_bytes()[:5] == b"%PDF-"
    out = capsys.readouterr().out
    assert "fig7: 2 run(s) not plotted" in out
    assert "INL_kb1.5_biped_stepping_s2 (missing)" in out
    assert "INL_kb1.2_biped_stepping_s0 (corrupt (curve.csv: line 2 has 3 fields" in out

    runs = results.load_curves(spec, smoke=False)
    by_label = {g.label: g for g in runs.groups}
    assert [len(by_label[f"k_b = {k:g}"].seeds) for k in spec.k_b] == [3, 3, 3, 3, 2, 2]
    nan_seed = next(s for s in by_label["k_b = 0.5"].seeds if s.seed == 1)
    assert len(nan_seed.timesteps) == rows(nan_run) - 1 and 4 * 20480 not in nan_seed.timesteps
    grid, mean, band = curve_plot.mean_curve(by_label["k_b = 0.5"], runs.window)
    assert np.isfinite(mean).all() and band is not None and (band[0] <= mean + 1e-9).all()
    assert grid[0] == 20480 and grid[-1] == rows(nan_run) * 20480
    text = _texts(curve_plot.curves_figure(spec, runs))
    assert "k_b = 1.5 (2 seeds)" in text and "k_b = 0.1 (3 seeds)" in text
    assert "not plotted (2 runs)" in text and "full runs" in text and "0123456789" in text
    ylabel = curve_plot.curves_figure(spec, runs).axes[0].get_ylabel()
    assert "trailing mean of 5 logged iterations = 102,400 steps" in ylabel


def test_an_episode_length_panel_under_the_reward_shows_the_seed_mean_length(tmp_path: Path) -> None:
    """`[plot] panels = ["reward", "episode_length"]`: a second panel, same x axis, whose curve is
    the mean over seeds of curve.csv's ep_len_mean (seeds 0 and 1: 100 + 10 i and 300 + 10 i)."""
    text = (ROOT / "experiments" / "fig5.toml").read_text()
    spec_path = tmp_path / "lengths.toml"
    text = text.replace("smoothing = 5", 'smoothing = 1\npanels = ["reward", "episode_length"]')
    spec_path.write_text(text.replace("steps = 2048\nseeds = 1", "steps = 2048\nseeds = 2"))  # two smoke seeds
    spec = load_spec(str(spec_path))
    configs = [c for c in expand(spec, smoke=True) if c.method == "INL"]
    assert [c.seed for c in configs] == [0, 1]
    for config in configs:
        write_run(config, [1.0, 2.0, 3.0], [100.0 + 200 * config.seed + 10 * i for i in range(3)])
    runs = results.load_curves(spec, smoke=True)
    fig = curve_plot.curves_figure(spec, runs)
    reward_ax, length_ax = fig.axes
    assert reward_ax.get_ylabel().startswith("reward per episode")
    assert length_ax.get_ylabel().startswith("episode length (steps), mean over seeds")
    assert length_ax.get_xlabel() == "training steps" and reward_ax.get_xlabel() == ""
    (line,) = length_ax.get_lines()
    assert line.get_ydata()[0] == pytest.approx(200.0) and line.get_ydata()[-1] == pytest.approx(220.0)
    assert reward_ax.get_lines()[0].get_ydata()[-1] == pytest.approx(3.0)
    written = plots.plot_figure(spec, smoke=True)
    assert png_size(written[0]) == (900, 896)  # 560 px plus 60 % for the second panel


def test_seed_mean_of_seeds_logged_on_different_steps() -> None:
    """Seeds' curves are interpolated onto one grid before averaging, so a dropped row shifts nothing."""
    spec = load_spec("fig7")
    configs = [c for c in expand(spec) if c.k_b == 1.0]
    n = rows(configs[0])
    for config in configs:
        write_run(config, [1000.0 * i / (n - 1) for i in range(n)])
    lines = (run_dir(configs[0]) / CURVE_FILE).read_text().splitlines()
    del lines[10]
    atomic_write_text(run_dir(configs[0]) / CURVE_FILE, "\n".join(lines) + "\n")
    group = next(g for g in results.load_curves(spec, smoke=False).groups if g.label == "k_b = 1")
    grid, mean, band = curve_plot.mean_curve(group, window=1)
    expected = 1000.0 * (grid / 20480 - 1) / (n - 1)  # the same straight line for every seed
    assert mean == pytest.approx(expected)
    assert band[0] == pytest.approx(expected) and band[1] == pytest.approx(expected)


def test_a_long_title_is_wrapped_inside_the_figure() -> None:
    spec = load_spec(str(ROOT / "experiments" / "studies" / "confirm_narrow_biped_stepping_no_yaw.toml"))
    assert len(spec.title) > figure_parts.TITLE_WIDTH
    fig = curve_plot.curves_figure(spec, results.load_curves(spec, smoke=False))
    renderer = fig.canvas.get_renderer()
    title = fig.axes[0].title
    box = title.get_window_extent(renderer)
    assert title.get_text().replace("\n", " ") == spec.title
    assert 0 <= box.x0 and box.x1 <= fig.bbox.x1, "the whole title is on the figure"


def test_one_smoke_seed_is_labelled_shortened_and_has_no_ci(capsys: pytest.CaptureFixture) -> None:
    spec = load_spec("fig5")
    write_figure("fig5", lambda c: [10.0, 20.0], smoke=True, skip=lambda c: c.method == "IML")
    written = plots.plot_figure(spec, smoke=True)
    assert [p.name for p in written] == ["fig5_smoke.png", "fig5_smoke.pdf"]
    assert png_size(written[0]) == (900, 560)
    assert not (paths.figures_dir() / "fig5.png").exists()
    runs = results.load_curves(spec, smoke=True)
    fig = curve_plot.curves_figure(spec, runs)
    text = _texts(fig)
    assert "INL (1 seed, no CI)" in text and "IML-RO (1 seed, no CI)" in text
    assert "SHORTENED (smoke) RUN" in fig.axes[0].get_title()
    assert "SHORTENED (smoke) RUN: not the paper's training length" in text
    assert "steps per run: 2,048" in text and "seeds: 1 per curve" in text
    assert len(fig.axes[0].collections) == 0  # no CI band from one seed
    assert "IML_biped_stepping_s0_smoke (missing)" in capsys.readouterr().out


def test_replotting_the_same_cache_writes_the_same_bytes() -> None:
    spec = load_spec("fig5")
    write_figure("fig5", lambda c: [10.0, 20.0], smoke=True)
    first = {p.name: p.read_bytes() for p in plots.plot_figure(spec, smoke=True)}
    time.sleep(1.1)  # a PDF CreationDate has one-second resolution
    assert {p.name: p.read_bytes() for p in plots.plot_figure(spec, smoke=True)} == first


def test_a_figure_whose_runs_all_went_stale_is_kept_not_blanked(monkeypatch: pytest.MonkeyPatch,
                                                               capsys: pytest.CaptureFixture) -> None:
    """A behaviour version bump makes every cached run stale (other keys) until retrained: replotting then
    has nothing to draw and keeps the figure drawn before, byte for byte, and says so."""
    from repro.harness import cache

    spec = load_spec("fig5")
    write_figure("fig5", lambda c: [10.0, 20.0], smoke=True)
    drawn = {p: p.read_bytes() for p in plots.plot_figure(spec, smoke=True)}
    monkeypatch.setattr(cache, "BEHAVIOUR", cache.BEHAVIOUR + 1)  # numbers changed on purpose
    capsys.readouterr()
    assert plots.plot_figure(spec, smoke=True) == []
    assert {p: p.read_bytes() for p in drawn} == drawn
    out = capsys.readouterr().out
    assert "fig5: nothing to plot (4 runs missing or stale" in out and "kept " in out and "repro run fig5 --smoke" in out


def test_no_runs_at_all_still_draws_a_figure_saying_so(capsys: pytest.CaptureFixture) -> None:
    spec = load_spec("fig8")
    written = plots.plot_figure(spec, smoke=False)
    assert png_size(written[0]) == (900, 560)
    fig = curve_plot.curves_figure(spec, results.load_curves(spec, smoke=False))
    assert any(t.get_text() == "no complete runs yet" for t in fig.axes[0].texts)
    out = capsys.readouterr().out
    assert "fig8: 15 run(s) not plotted" in out and "INL_kb0.5_biped_hop_s2 (missing)" in out


@pytest.mark.slow  # starts the CLI in a subprocess
def test_cli_plot_fig7_imports_no_simulator(tmp_path: Path) -> None:
    """The real entry point, with -X importtime listing every module the command imported."""
    write_figure("fig7", lambda c: ramp(rows(c), 1000, 5, seed=c.seed), smoke=True)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-X", "importtime", "-m", "repro.cli", "plot", "fig7", "--smoke"],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "fig7: wrote" in done.stdout and "SHORTENED (smoke) RUN" in done.stdout
    imported = {line.split("|")[-1].strip() for line in done.stderr.splitlines() if line.startswith("import time:")}
    assert not {"pybullet", "torch", "stable_baselines3"} & imported
    assert png_size(tmp_path / "figures" / "fig7_smoke.png") == (900, 560)


def test_cli_plot_unknown_figure_exits_2(repro) -> None:
    done = repro("plot", "fig77")
    assert done.returncode == 2 and "unknown figure 'fig77'" in done.stderr


# --- Fig. 12 -------------------------------------------------------------------------------------

def test_fig12_bars_missing_infeasible_stale_and_corrupt(capsys: pytest.CaptureFixture) -> None:
    spec = load_spec("fig12")
    configs = expand(spec)
    for config in configs:
        write_run(config, [1.0, 2.0])
        if config.gait == "a1_pronk" and config.seed == 2:
            continue
        write_range(config, (0.5, 2.0), (float("nan"), float("nan")) if config.gait == "biped_hop" else (0.3, 3.0))
    stale = next(c for c in configs if c.gait == "a1_trot" and c.seed == 0)
    write_range(stale, (0.5, 2.0), (0.5, 2.0), settings={**adaptation.settings(False), "bisect_tol": 0.5})
    corrupt = next(c for c in configs if c.gait == "a1_pace" and c.seed == 1)
    atomic_write_text(adaptation.output_dir(run_dir(corrupt)) / "range.csv", "knob,low\nperiod,0.5\n")

    written = plots.plot_figure(spec, smoke=False)
    assert png_size(written[0]) == (900, 560)
    out = capsys.readouterr().out
    assert "fig12: 3 run(s) not plotted" in out
    assert "INL_kb0.5_a1_pronk_s2 (not evaluated yet)" in out
    assert "INL_kb0.5_a1_trot_s0 (stale range" in out
    assert "INL_kb0.5_a1_pace_s1 (corrupt range.csv" in out

    data = results.load_ranges(spec, smoke=False)
    assert len(data.ranges) == 2 * (len(configs) - 3)
    walk = [r for r in data.ranges if r.gait == "biped_walk" and r.knob == "amplitude"]
    assert [(r.low, r.high) for r in walk] == [(0.3, 3.0)] * 3
    fig = range_plot.ranges_figure(spec, data)
    assert [ax.get_xscale() for ax in fig.axes] == ["log", "log"]
    assert any(line.get_xdata()[0] == 1.0 for line in fig.axes[0].lines)  # factor 1 marked
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert "3 of 3 seeds: no range (fails at 1)" in texts  # biped_hop amplitude
    bars = {round(p.get_y() + p.get_height() / 2): (p.get_x(), p.get_x() + p.get_width()) for p in fig.axes[1].patches}
    row = list(reversed(data.gaits)).index("biped_walk")
    assert bars[row] == pytest.approx((0.3, 3.0))


def test_fig12_gives_each_robot_its_own_bar_colour() -> None:
    """A robot added as data (narrow_biped) must not be drawn in another robot's colour."""
    gaits = ("biped_walk", "narrow_biped_walk", "a1_trot", "biped_hop")
    robots = {"biped_walk": "biped", "narrow_biped_walk": "narrow_biped", "a1_trot": "a1", "biped_hop": "biped"}
    ranges = tuple(results.Range(g, robots[g], knob, 0, 0.5, 2.0) for g in gaits for knob in adaptation.KNOBS)
    data = results.FigureRanges(figure="fig12", smoke=False, gaits=gaits, ranges=ranges, missing=(), commits=("abc",),
                              steps={"biped": 1, "narrow_biped": 1, "a1": 1})
    fig = range_plot.ranges_figure(load_spec("fig12"), data)
    rows = list(reversed(gaits))
    for ax in fig.axes:
        colour = {rows[round(p.get_y() + p.get_height() / 2)]: p.get_facecolor() for p in ax.patches}
        assert colour["biped_walk"] == colour["biped_hop"]
        assert len({colour[g] for g in ("biped_walk", "narrow_biped_walk", "a1_trot")}) == 3


def test_fig12_smoke_with_nothing_evaluated(capsys: pytest.CaptureFixture) -> None:
    written = plots.plot_figure(load_spec("fig12"), smoke=True)
    assert [p.name for p in written] == ["fig12_smoke.png", "fig12_smoke.pdf"]
    out = capsys.readouterr().out
    assert "fig12: 9 run(s) not plotted" in out and "INL_kb0.5_biped_walk_s0_smoke (source run missing)" in out


# --- Figs. 10/11 ---------------------------------------------------------------------------------

def test_snapshots_render_the_first_complete_seed_of_each_gait(monkeypatch: pytest.MonkeyPatch,
                                                               capsys: pytest.CaptureFixture) -> None:
    calls = []

    def fake_render(gait: str, policy: Path | None, out: Path | None, animation: str | None) -> list[Path]:
        calls.append((gait, policy, out, animation))
        return [out]

    monkeypatch.setitem(sys.modules, "repro.analysis.render", types.SimpleNamespace(render=fake_render))
    configs = expand(load_spec("fig11"))
    trot = [c for c in configs if c.gait == "a1_trot"]
    write_run(trot[1], [1.0])
    write_run(trot[2], [1.0])
    written = plots.plot_figure(load_spec("fig11"), smoke=False)
    out_png = paths.figures_dir() / "fig11_a1_trot.png"
    assert calls == [("a1_trot", run_dir(trot[1]) / POLICY_FILE, out_png, None)]
    assert written == [out_png]
    out = capsys.readouterr().out
    assert "fig11 a1_pace: no complete run to render: INL_kb0.5_a1_pace_s0 (missing)" in out
    assert f"wrote {out_png} from {trot[1].name}" in out


def test_snapshots_pass_over_a_complete_seed_without_its_policy(monkeypatch: pytest.MonkeyPatch,
                                                                capsys: pytest.CaptureFixture) -> None:
    """A run copied by key from a study whose policies git does not keep is complete but has no policy.zip."""
    calls = []
    monkeypatch.setitem(sys.modules, "repro.analysis.render", types.SimpleNamespace(
        render=lambda gait, policy, out, animation: calls.append(policy) or [out]))
    trot = [c for c in expand(load_spec("fig11")) if c.gait == "a1_trot"]
    pace = [c for c in expand(load_spec("fig11")) if c.gait == "a1_pace"]
    for config in (trot[0], trot[1], pace[0]):
        write_run(config, [1.0])
    (run_dir(trot[0]) / POLICY_FILE).unlink()
    (run_dir(pace[0]) / POLICY_FILE).unlink()
    plots.plot_figure(load_spec("fig11"), smoke=False)
    assert calls == [run_dir(trot[1]) / POLICY_FILE]
    out = capsys.readouterr().out
    assert f"from {trot[1].name}" in out
    assert "fig11 a1_pace: no complete run to render: INL_kb0.5_a1_pace_s0 (no policy.zip kept)" in out


@pytest.mark.parametrize(("low", "high", "feasible"), [
    (0.5, 2.0, True), (1.0, 1.5, True), (0.5, 1.0, True),
    (1.2, 2.0, False),  # holds only away from the nominal gait: not a range around it
    (0.5, 0.9, False), (1.0, 1.0, False), (float("nan"), float("nan"), False), (0.0, 2.0, False),
])
def test_one_feasibility_rule_for_the_figure_and_the_report(low: float, high: float, feasible: bool) -> None:
    assert results.Range("biped_walk", "biped", "period", 0, low, high).feasible is feasible

"""Every figure's smoke variant end to end through the real CLI (what CI runs):
`repro run all` trains figs. 5-9 once (figs. 10-12 use the fig8/fig9 runs; fig12 then measures
their ranges), `repro plot all --smoke` draws figs. 5-12 (the fig10/fig11 filmstrips render the
smoke policies), and a second `repro run` is a cache hit that changes no file. The runs are trained once per module.
"""

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from repro.files import read_curve
from repro.harness.cache import run_dir, run_state
from repro.harness.spec import expand, load_spec

RUN = ["run", "all", "--smoke", "--seeds", "1", "--jobs", "2"]
CURVE_FIGURES = ["fig5", "fig6", "fig7", "fig8", "fig9"]


def _files(root: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(root)): (p.stat().st_mtime_ns, p.stat().st_size) for p in root.rglob("*") if p.is_file()}


@pytest.fixture(scope="module")
def smoke_all(tmp_path_factory: pytest.TempPathFactory, repro) -> dict:
    """Train every figure's smoke runs, then plot every figure, once for the module."""
    results = tmp_path_factory.mktemp("e2e") / "results"
    run = repro(*RUN, results=results, timeout=1200)
    plot = repro("plot", "all", "--smoke", results=results, timeout=600)
    return {"results": results, "figures": results.parent / "figures", "run": run, "plot": plot}


def _configs() -> list:
    return [c for figure in CURVE_FIGURES for c in expand(load_spec(figure), smoke=True, seeds=1)]


def test_every_smoke_run_trains_once_with_a_clean_curve(smoke_all: dict) -> None:
    run: subprocess.CompletedProcess = smoke_all["run"]
    assert run.returncode == 0, run.stdout + run.stderr
    configs = _configs()
    assert len(configs) == 23
    # Fig. 7's k_b = 0.5 run is Fig. 5's INL run (one key): trained once, then copied; Fig. 16 adds its 2 online runs
    assert "\n25 runs: 1 cache hit, 24 trained (" in run.stdout
    assert all(f"{figure} uses the runs of fig8" in run.stdout for figure in ("fig10", "fig12"))
    assert "cache hit   fig7/INL_kb0.5_biped_stepping_s0_smoke: copied from " in run.stdout
    for config in configs:
        folder = smoke_all["results"] / config.figure / run_dir(config).name
        assert run_state(folder).state == "done", folder
        assert [int(r["timesteps"]) for r in read_curve(folder / "curve.csv")] == [1024, 2048]
        meta = json.loads((folder / "meta.json").read_text())
        assert meta["status"] == "complete" and meta["command"][1:] == RUN and meta["previous_attempts"] == []
        assert meta.get("copied_from") == (f"fig5/{folder.name}" if config.figure == "fig7" and config.k_b == 0.5 else None)
        stored = json.loads((folder / "config.json").read_text())
        assert folder.name == f"{stored['config']['name']}-{stored['key'][:12]}" and stored["config"]["smoke"]


def test_fig12_measures_the_range_of_every_fig8_and_fig9_policy(smoke_all: dict) -> None:
    lines = [line for line in smoke_all["run"].stdout.splitlines() if line.startswith("adaptation  ")]
    sources = [c for c in _configs() if c.figure in ("fig8", "fig9")]
    assert len(lines) == len(sources) == 9 and all(": ranges in " in line for line in lines)
    for config in sources:
        assert (smoke_all["results"] / "fig12" / run_dir(config).name / "range.csv").is_file()


def test_plot_all_draws_every_figure_and_misses_no_run(smoke_all: dict) -> None:
    plot: subprocess.CompletedProcess = smoke_all["plot"]
    assert plot.returncode == 0, plot.stdout + plot.stderr
    expected = [f"{figure}_smoke.{ext}" for figure in [*CURVE_FIGURES, "fig12", "fig16"] for ext in ("png", "pdf")]
    for figure in ("fig10", "fig11"):
        expected += [f"{figure}_{gait}_smoke.png" for gait in load_spec(figure).sources[0].gaits]
    assert sorted(p.name for p in smoke_all["figures"].iterdir()) == sorted(expected)
    assert all((smoke_all["figures"] / name).stat().st_size > 10_000 for name in expected)
    assert "no complete run to render" not in plot.stdout
    # Every run is complete and plotted: the smoke blocks use one env per run, so episodes end in
    # every logged iteration and no run is left out of its figure.
    left_out = [line.strip() for line in plot.stdout.splitlines() if line.startswith("  ")]
    assert left_out == []


def test_second_run_is_a_cache_hit_that_changes_no_file(smoke_all: dict, repro) -> None:
    results = smoke_all["results"]
    before = _files(results)
    again = repro(*RUN, results=results)
    assert again.returncode == 0, again.stdout + again.stderr
    lines = again.stdout.splitlines()
    assert sum(line.startswith("cache hit ") for line in lines) == 25 and "25 runs: 25 cache hit" in again.stdout
    assert not any(line.startswith(("start ", "done ")) for line in lines)
    assert _files(results) == before


def test_list_and_status_label_smoke_runs(smoke_all: dict, repro) -> None:
    results = smoke_all["results"]
    listing = repro("list", "fig7", results=results).stdout
    assert "18 runs: 18 missing" in listing  # the full-size grid is untouched by smoke runs
    assert listing.count("done  [smoke]") == 6
    status = repro("status", results=results).stdout
    assert status.count("done  [smoke]") == 25 and "fig7/INL_kb0.5_biped_stepping_s0_smoke-" in status
    assert "fig12" not in status, "adaptation outputs are not run folders"


def test_clean_partial_keeps_done_runs_and_clean_smoke_removes_them(smoke_all: dict, tmp_path: Path, repro) -> None:
    results = tmp_path / "results"
    shutil.copytree(smoke_all["results"] / "fig7", results / "fig7")
    assert "removed 0 run folder(s)" in repro("clean", "fig7", "--partial", results=results).stdout
    assert len(list((results / "fig7").iterdir())) == 6
    assert "removed 6 run folder(s)" in repro("clean", "fig7", "--smoke", results=results).stdout
    assert list((results / "fig7").iterdir()) == []

"""Runs made with other library versions: every reader uses them, labelled; only training decides.

A run made elsewhere is faked as it would arrive: a committed run folder copied, its recorded
library versions (config.json, meta.json) changed and its folder renamed, as another environment's
key names it. Everything goes through the real `repro` entry point.
"""

import json
import shutil
from pathlib import Path

import pytest

from repro.analysis import curve_plot, results
from repro.harness.cache import library_versions, run_dir
from repro.harness.elsewhere import environment_label, made_elsewhere, result_dir
from repro.harness.spec import expand, load_spec
from repro.paths import ROOT

OTHER = {"torch": "2.13.0", "numpy": "2.5.5"}  # PyPI's torch and a newer numpy, as on Python 3.13


def move_elsewhere(folder: Path, versions: dict[str, str] = OTHER) -> Path:
    """Make `folder` a run of the same code, settings and data made with `versions`: recorded so and
    renamed as that environment's key would name it."""
    for name in ("config.json", "meta.json"):
        record = json.loads((folder / name).read_text())
        record["versions"] = {**record["versions"], **versions}
        if name == "config.json":
            record["key"] = "e1e1e1e1e1e1" + record["key"][12:]
        (folder / name).write_text(json.dumps(record))
    target = folder.with_name(f"{folder.name[:-12]}e1e1e1e1e1e1")
    folder.rename(target)
    return target


@pytest.fixture
def fig7_elsewhere(tmp_path: Path) -> Path:
    """The committed Fig. 7 (18 runs), as if made with OTHER."""
    results = tmp_path / "results"
    shutil.copytree(ROOT / "results" / "fig7", results / "fig7")
    for folder in sorted((results / "fig7").iterdir()):
        move_elsewhere(folder)
    return results


def test_a_run_of_other_versions_is_read_not_stale(fig7_elsewhere: Path) -> None:
    config = expand(load_spec("fig7"))[0]
    folder = result_dir(config)
    assert folder != run_dir(config) and folder.name.endswith("e1e1e1e1e1e1")
    here = library_versions()
    assert made_elsewhere(folder) == {"torch": ("2.13.0", here["torch"]), "numpy": ("2.5.5", here["numpy"])}
    assert environment_label(folder) == f"torch 2.13.0, numpy 2.5.5 (here: torch {here['torch']}, numpy {here['numpy']})"
    assert made_elsewhere(run_dir(config)) == {}  # no such folder: nothing recorded


def test_status_and_list_read_runs_made_elsewhere(fig7_elsewhere: Path, repro) -> None:
    status = repro("status", results=fig7_elsewhere)
    assert status.returncode == 0, status.stderr
    rows = [line for line in status.stdout.splitlines() if line.startswith("fig7/")]
    assert len(rows) == 18 and all(" done" in row and "[made elsewhere: torch 2.13.0, numpy 2.5.5" in row
                                   and "stale" not in row for row in rows), rows[:2]
    assert "environment: 18 of 18 run folders were made with other library versions" in status.stdout
    listed = repro("list", "fig7", results=fig7_elsewhere)
    assert "18 runs: 18 done" in listed.stdout, listed.stdout
    assert listed.stdout.count("[made elsewhere:") == 18


def test_plot_and_report_read_runs_made_elsewhere_and_say_so(fig7_elsewhere: Path, repro) -> None:
    plotted = repro("plot", "fig7", results=fig7_elsewhere)
    assert plotted.returncode == 0, plotted.stderr
    assert "nothing to plot" not in plotted.stdout and "fig7.png" in plotted.stdout, plotted.stdout
    assert (fig7_elsewhere.parent / "figures" / "fig7.png").stat().st_size > 10_000
    summary = repro("report", "fig7", results=fig7_elsewhere)
    assert summary.returncode == 0 and "k_b = 0.5" in summary.stdout, summary.stdout + summary.stderr
    assert "missing" not in summary.stdout, summary.stdout


def test_the_figure_footnote_names_the_environment_that_made_the_runs(fig7_elsewhere: Path,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("REPRO_RESULTS", str(fig7_elsewhere))
    spec = load_spec("fig7")
    runs = results.load_curves(spec, smoke=False)
    assert runs.complete and len(runs.made_with) == 1
    texts = [text.get_text() for text in curve_plot.curves_figure(spec, runs).texts]
    assert any(f"runs made with other library versions: {runs.made_with[0]}" in text for text in texts), texts


def test_the_report_names_the_environment_that_made_the_runs(fig7_elsewhere: Path, repro) -> None:
    written = repro("report", results=fig7_elsewhere)
    assert written.returncode == 0, written.stderr
    report = (fig7_elsewhere.parent / "figures" / "REPORT.md").read_text()
    assert "Runs made with other library versions than this machine's: torch 2.13.0, numpy 2.5.5 (here:" in report


def test_run_keeps_runs_done_elsewhere_and_retrains_them_only_when_asked(tmp_path: Path, repro) -> None:
    from helpers import SPEC

    spec = tmp_path / "one.toml"
    spec.write_text(SPEC.format(steps=1024))
    results = tmp_path / "results"
    first = repro("run", str(spec), "--smoke", "--jobs", "1", results=results)
    assert first.returncode == 0, first.stdout + first.stderr
    (made_here,) = (results / "one").iterdir()
    elsewhere = move_elsewhere(made_here)

    kept = repro("run", str(spec), "--smoke", "--jobs", "1", results=results)
    assert kept.returncode == 0 and "done elsewhere" in kept.stdout and "1 done elsewhere" in kept.stdout, kept.stdout
    assert "--retrain-elsewhere trains it here" in kept.stdout
    assert sorted(p.name for p in (results / "one").iterdir()) == [elsewhere.name], "nothing trained"
    replayed = repro("replay", str(spec), "--smoke", results=results)
    assert replayed.returncode == 0 and "not replayed" not in replayed.stdout, replayed.stdout + replayed.stderr
    record = json.loads(next((results / "replays").glob("*.json")).read_text())
    assert [run["key"][:12] for run in record["runs"].values()] == ["e1e1e1e1e1e1"], record["runs"]
    exported = repro("export", str(elsewhere), "--out", str(tmp_path / "actor.pt"), results=results)
    assert exported.returncode == 0 and (tmp_path / "actor.pt").stat().st_size > 1000, exported.stderr
    refused = repro("run", str(spec), "--smoke", "--no-train", "--retrain-elsewhere", results=results)
    assert refused.returncode == 2 and "--retrain-elsewhere" in refused.stderr

    retrained = repro("run", str(spec), "--smoke", "--jobs", "1", "--retrain-elsewhere", results=results)
    assert retrained.returncode == 0 and "1 trained" in retrained.stdout, retrained.stdout + retrained.stderr
    assert sorted(p.name for p in (results / "one").iterdir()) == sorted([elsewhere.name, made_here.name])
    status = repro("status", results=results)
    lines = {line.split()[0].split("/")[1]: line for line in status.stdout.splitlines() if line.startswith("one/")}
    assert "[made elsewhere" in lines[elsewhere.name] and "[made elsewhere" not in lines[made_here.name], lines
    listed = repro("list", str(spec), "--smoke", results=results)
    assert "1 done" in listed.stdout and "made elsewhere" in listed.stdout.split("\n", 3)[-1], listed.stdout


def test_a_run_of_other_code_stays_stale_whatever_its_versions(fig7_elsewhere: Path, repro) -> None:
    folder = sorted((fig7_elsewhere / "fig7").iterdir())[0]
    record = json.loads((folder / "config.json").read_text())
    record["behaviour"] = 0
    (folder / "config.json").write_text(json.dumps(record))
    status = repro("status", results=fig7_elsewhere)
    line = next(line for line in status.stdout.splitlines() if folder.name in line)
    assert "[stale: behaviour version 0" in line, line
    listed = repro("list", "fig7", results=fig7_elsewhere)
    assert "17 done, 1 missing" in listed.stdout, listed.stdout
    cleaned = repro("clean", "fig7", "--stale", results=fig7_elsewhere)
    assert "fig7: removed 1 run folder(s)" in cleaned.stdout and not folder.exists(), cleaned.stdout
    assert len(list((fig7_elsewhere / "fig7").iterdir())) == 17, "the runs made elsewhere are kept"

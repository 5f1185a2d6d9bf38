"""`repro list`, `repro plot` and `repro report FIG` say the same thing about a figure's runs."""

import json
from pathlib import Path

from helpers import SPEC, write_run

from repro.files import CURVE_FILE
from repro.harness.cache import run_dir
from repro.harness.spec import expand, load_spec


def test_list_plot_and_report_agree_on_done_partial_missing_and_stale_runs(tmp_path: Path, repro) -> None:
    spec = tmp_path / "states.toml"
    spec.write_text(SPEC.format(steps=4096).replace("k_b = [0.5]", "k_b = [0.3, 0.5, 1.0, 1.5]"))
    done, partial, missing, stale = expand(load_spec(str(spec)), smoke=True)
    write_run(done, [1.0, 2.0, 3.0, 4.0])
    folder = write_run(partial, [1.0, 2.0])
    (folder / CURVE_FILE).write_text((folder / CURVE_FILE).read_text().replace("\n4096,", "\n2048,"))  # cut short
    (folder / "meta.json").write_text(json.dumps({"status": "interrupted"}))
    old = write_run(stale, [5.0, 6.0, 7.0, 8.0])
    elsewhere = old.with_name(f"{stale.name}-0123456789ab")  # as if keyed by another checkout's settings
    old.rename(elsewhere)
    assert not run_dir(missing).exists() and (run_dir(partial) / CURVE_FILE).exists()

    listed = repro("list", str(spec), "--smoke").stdout
    assert "4 runs: 1 done, 2 missing, 1 partial" in listed, listed
    assert f"{elsewhere.name}" in listed and "[stale: " in listed

    plotted = repro("plot", str(spec), "--smoke").stdout
    assert "3 run(s) not plotted" in plotted, plotted
    reported = repro("report", str(spec), "--smoke").stdout
    for config in (partial, missing, stale):
        assert config.name in plotted and config.name in reported, (config.name, plotted, reported)
    assert "| k_b = 0.3 | 1 |" in reported and "partial at 2,048 of 4,096 steps" in reported, reported

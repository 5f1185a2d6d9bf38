"""What `repro run` shows while it trains: rich's bars on a terminal, plain event lines in a log."""

import io
import json
import re

from repro.files import PROGRESS_FILE
from repro.harness.launch import _Display, _unique_runs
from repro.harness.spec import expand, load_spec


class Terminal(io.StringIO):
    """Captured output that says it is a terminal, as sys.stdout does in an interactive shell."""

    def isatty(self) -> bool:
        return True


def _two_running_runs() -> list:
    """Two 2048-step runs of fig5, the first of which reported 1024 steps at 512 steps/s."""
    runs = _unique_runs(expand(load_spec("fig5"), smoke=True)[:2])
    for run in runs:
        run.folder.mkdir(parents=True)
    (runs[0].folder / PROGRESS_FILE).write_text(json.dumps({"timesteps": 1024, "total": 2048, "steps_per_s": 512.0}))
    return runs


def _show(out: io.StringIO, runs: list) -> tuple[str, int]:
    """Both runs start; a refresh; the first finishes, the second fails; what was written and the exit code."""
    with _Display(out, runs) as display:
        for run in runs:
            display.event(run, "start", "2,048 steps")
            run.status = "running"
        display.refresh(runs)
        shown = out.getvalue()
        display.finish(runs[0], "trained", "curve and policy written")
        display.finish(runs[1], "failed", "worker process died")
        code = display.summary("repro run fig5 --smoke")
    return shown, code


def test_a_terminal_shows_each_runs_steps_speed_and_time_left_and_each_figures_tally() -> None:
    runs = _two_running_runs()
    out = Terminal()
    shown, code = _show(out, runs)
    assert code == 1
    assert "1,024/2,048  512 steps/s  ETA 2s" in shown  # (2048 - 1024) / 512
    assert "starting" in shown  # the second run has not reported yet
    assert "0/2 runs done, ETA 6s" in shown  # 1024 + 2048 steps left at the 512 steps/s reported
    assert "\x1b[" in shown, "drawn with terminal control codes"
    text = out.getvalue()
    assert f"start       fig5/{runs[1].config.name}: 2,048 steps\n" in text
    assert f"FAILED      fig5/{runs[1].config.name}: worker process died\n" in text
    assert re.search(r"\n[^\n]*2 runs: 1 failed, 1 trained \(\d+s\)\n\Z", text), "the tally is the last line"


def test_a_log_gets_one_plain_line_per_event_and_no_bars() -> None:
    runs = _two_running_runs()
    out = io.StringIO()
    shown, code = _show(out, runs)
    assert code == 1 and shown == "".join(f"start       fig5/{run.config.name}: 2,048 steps\n" for run in runs)
    lines = out.getvalue().splitlines()
    assert lines[2].startswith(f"done        fig5/{runs[0].config.name}: curve and policy written in ")
    assert lines[3] == f"FAILED      fig5/{runs[1].config.name}: worker process died"
    assert lines[4].startswith("2 runs: 1 failed, 1 trained (") and len(lines) == 5

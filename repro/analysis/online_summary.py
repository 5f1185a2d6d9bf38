"""The numbers of an online spec (Fig. 16, kind 'online'): the paper states no measure to judge them
by, so REPORT.md gives them in a section of their own and no claim reads them."""

from repro.analysis.results import ONLINE_OUTCOMES, load_online, online_outcome
from repro.analysis.stats import FINAL_FRACTION
from repro.harness.cache import run_folders
from repro.harness.spec import Spec, figure_names, load_spec


def online_summary(spec: Spec, smoke: bool = False) -> str:
    """An online spec's numbers (Fig. 16): per task, the seed means over the first and the last
    stats.FINAL_FRACTION of the simulated time of the reward per episode, the mean yaw rate and the
    forward distance per minute (95% CIs over seeds), and the falls of each seed."""
    data = load_online(spec, smoke)
    first_last = f"first -> last {FINAL_FRACTION:.0%} of the time"
    lines = [f"### {spec.figure}{' (SHORTENED smoke runs)' if smoke else ''}"
             f"{'' if data.complete else f' - incomplete ({len(data.missing)} runs not done): provisional'}", "",
             f"{data.minutes:.1f} simulated minutes per run; each cell: {first_last}, seed mean [95% CI].", "",
             "| task | seeds | falls per seed | reward per episode | " + " | ".join(
                 f"{label} ({unit})" for _, label, unit, _ in ONLINE_OUTCOMES) + " |",
             "|---|---|---|---|" + "---|" * len(ONLINE_OUTCOMES)]
    for task in data.tasks:
        if not task.seeds:
            lines.append(f"| {task.name} | 0 | - | - |" + " - |" * len(ONLINE_OUTCOMES))
            continue
        cells = [online_outcome(task, field).text() for field in ("reward", *(f for f, *_ in ONLINE_OUTCOMES))]
        falls = ", ".join(str(s.falls) for s in task.seeds)
        lines.append(f"| {task.name} | {len(task.seeds)} | {falls} | " + " | ".join(cells) + " |")
    lines += ["", *(f"not done, left out: {name}" for name in data.missing)]
    return "\n".join(lines).rstrip()


def online_section() -> list[str]:
    """REPORT.md's section of every online spec with runs (none: no section)."""
    summaries = [online_summary(spec) for spec in map(load_spec, figure_names())
                 if spec.kind == "online" and run_folders(spec.figure)]
    if not summaries:
        return []
    return ["## Online learning without resets (paper Sec. VI.B)", "",
            "Numbers only: the paper states no measure to judge them by; docs/findings.md holds the "
            "criteria and the verdict.", "", *(line for summary in summaries for line in (summary, ""))]

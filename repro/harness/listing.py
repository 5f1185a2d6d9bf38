"""What `repro list` and `repro status` say of runs: each run's state with its labels (smoke, stale,
unverified, made elsewhere), how far a run in progress has got, and the last failure."""

from collections.abc import Callable, Iterable
from pathlib import Path

from repro.harness.cache import RunState, lock_holder, run_folders, run_state, stale_reason
from repro.harness.elsewhere import environment_label, result_dir
from repro.harness.launch import count_text, live_progress
from repro.harness.spec import Spec, expand
from repro.settings import RunSettings


def counts(states: Iterable[RunState]) -> str:
    """'12 done, 3 missing': how many runs are in each state."""
    tally: dict[str, int] = {}
    for state in states:
        tally[state.state] = tally.get(state.state, 0) + 1
    return ", ".join(f"{n} {name}" for name, n in sorted(tally.items()))


def describe(folder: Path, state: RunState) -> str:
    """A run's state; for one training now, also how far it has got since its last checkpoint and
    when it should end (what the launcher shows live on a terminal, for launches in the background)."""
    text = state.describe()
    holder = lock_holder(folder)
    if holder is None:
        return text
    progress = live_progress(folder, state.config.steps) if state.config is not None else None
    if progress is None:
        return f"{text}, running (pid {holder})"
    steps, speed, eta = progress
    now = f"now at {steps:,}, " if steps > state.steps else ""  # past what the cache holds yet
    return f"{text}, running (pid {holder}): {now}{speed:,.0f} steps/s, about {eta} left"


def failure(state: RunState, indent: str) -> str:
    """The error the last attempt recorded (a diverged run, a bug), on a line of its own."""
    return f"\n{indent}last attempt failed: {state.error}" if state.meta_status == "failed" and state.error else ""


def stale(folder: Path, state: RunState) -> str | None:
    """Why the run is not this checkout's (other behaviour version, libraries, data, settings), or None."""
    return stale_reason(folder, state.config) if state.config is not None else None


def labels(folder: Path, state: RunState) -> str:
    """[smoke] for CI-sized runs, [stale] for runs of other code, data or settings, [made elsewhere]
    for runs of other library versions (read as they are; `repro run` keeps them)."""
    found = ["smoke"] if state.smoke else []
    if state.state == "done" and not state.verified:
        found.append("unverified")  # finished before runs recorded digests: `repro status --record-digests`
    reason = stale(folder, state)
    if reason:
        found.append(f"stale: {reason}")
    return "".join(f"  [{label}]" for label in found) + elsewhere(folder)


def elsewhere(folder: Path) -> str:
    label = environment_label(folder)
    return f"  [made elsewhere: {label}]" if label else ""


def figure_lines(spec: Spec, smoke: bool, derived: Callable[[list[RunSettings]], list[str]]) -> list[str]:
    """`repro list` of one spec: its runs and their states, then the folders of its figure that no
    run of the spec names (stale, or of an older grid). A spec that uses other specs' runs gets a
    count, and `derived` says what is measured from them."""
    runs = {result_dir(run): run for run in expand(spec, smoke=smoke)}
    states = {folder: run_state(folder) for folder in runs}
    lines = [f"{spec.figure:<6} {spec.kind:<10} {spec.title}"]
    if spec.sources:
        lines.append(f"       uses the runs of {', '.join(s.figure for s in spec.sources)}: {len(runs)} runs, "
                     f"{counts(states.values())}")
        return lines + [f"       {line}" for line in derived(list(runs.values()))]
    lines.append(f"       {count_text(len(runs), 'run')}: {counts(states.values())}")
    for folder, run in runs.items():
        lines.append(f"       {run.name:<44} {describe(folder, states[folder])}{elsewhere(folder)}"
                     f"{failure(states[folder], '         ')}")
    for folder in run_folders(spec.figure):
        if folder not in runs:
            state = run_state(folder)
            lines.append(f"       {folder.name:<44} {describe(folder, state)}{labels(folder, state)}"
                         f"{failure(state, '         ')}")
    return lines


def status_lines(folders: list[Path]) -> list[str]:
    """`repro status`: every run folder with its state and labels, then which environments made them."""
    names = [f"{folder.parent.name}/{folder.name}" for folder in folders]
    width = max(map(len, names), default=0)  # one column whatever the figure or study name's length
    lines, made_elsewhere = [], 0
    for name, folder in zip(names, folders):
        state = run_state(folder)
        made_elsewhere += environment_label(folder) is not None
        lines.append(f"{name:<{width}}  {describe(folder, state)}{labels(folder, state)}{failure(state, '    ')}")
    if made_elsewhere:
        lines.append(f"environment: {made_elsewhere} of {len(folders)} run folders were made with other library "
                     "versions than this machine's; every command reads them as they are and `repro run` keeps them "
                     "(--retrain-elsewhere trains them here). `repro doctor` compares the two environments by the "
                     "goldens.")
    elif folders:
        lines.append("environment: every run here was made with this machine's library versions")
    return lines

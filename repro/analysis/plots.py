"""The paper's figures drawn from cached runs only: it never trains, and curve figures import no
simulator, so `repro plot all` takes seconds however busy the machine is.

Curves (Figs. 5-9): per curve, each complete seed's reward per episode (iterations in which no
episode ended are dropped), smoothed by a trailing moving average, interpolated onto a common grid
of training steps, averaged over seeds with a stratified-bootstrap 95% CI as a shaded band.
Adaptation (Fig. 12): the feasible period and amplitude factors of every learned gait, read from
repro.analysis.adaptation's range.csv files. Snapshots (Figs. 10/11): repro.analysis.render filmstrips of the first
complete seed of each gait. Online (Fig. 16): per task, the reward per episode against simulated
minutes and what the robot did (mean yaw rate, forward distance per minute) with the falls, seed
means with bootstrap CIs (online_stats). Runs that are missing, partial or corrupt are listed, never plotted.
"""

import contextlib
import csv
import importlib.util
import math
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from repro import paths
from repro.analysis import adaptation, stats
from repro.files import CONFIG_FILE, CURVE_FILE, POLICY_FILE, atomic_output, read_curve, read_json
from repro.harness.cache import policy_unavailable, run_commit, run_state
from repro.harness.elsewhere import environment_label, result_dir
from repro.settings import RunSettings
from repro.harness.spec import CURVE_BY, PLOT_PANELS, Spec, expand
from repro.sim.robots import CONTROL_DT_S

FIG_SIZE_IN = (9.0, 5.6)
DPI = 100  # with FIG_SIZE_IN: 900 x 560 px PNGs
SMOKE_LABEL = "SHORTENED (smoke) RUN"
POLICY_NEEDS = ("torch", "stable_baselines3")  # what a snapshot's policy loads with
FOOTER_MISSING_SHOWN = 4  # the footer names a few missing runs; stdout names them all
RANGE_FILE = "range.csv"


# --- reading the caches --------------------------------------------------------------------------

@dataclass(frozen=True)
class SeedCurve:
    """One complete run's curve with the rows in which no episode ended dropped."""

    seed: int
    timesteps: np.ndarray
    reward: np.ndarray
    ep_len: np.ndarray


@dataclass(frozen=True)
class Group:
    """One curve of a figure: the runs that differ only by seed."""

    label: str
    configs: tuple[RunSettings, ...]
    seeds: tuple[SeedCurve, ...]


@dataclass(frozen=True)
class FigureRuns:
    """What the cache holds for one curves figure (full or smoke)."""

    figure: str
    smoke: bool
    curve_by: str
    window: int
    steps_per_row: int
    steps: int
    groups: tuple[Group, ...]
    missing: tuple[str, ...]
    commits: tuple[str, ...]
    made_with: tuple[str, ...] = ()  # environment_label of runs made with other library versions than here

    @property
    def complete(self) -> bool:
        return not self.missing

    @property
    def usable(self) -> bool:
        """Every curve has at least one complete seed, so the figure's numbers can be computed."""
        return all(group.seeds for group in self.groups)


def curve_by(spec: Spec) -> str:
    """The spec's plot.curve_by, else the one grid axis with more than one value."""
    if "curve_by" in spec.plot:
        return str(spec.plot["curve_by"])
    varying = {"gait": len(spec.gaits), "method": len(spec.methods), "k_b": len(spec.k_b), "variant": len(spec.variants)}
    return next((axis for axis in CURVE_BY if varying[axis] > 1), "method")


def _label(config: RunSettings, axis: str) -> str:
    return f"k_b = {config.k_b:g}" if axis == "k_b" else str(getattr(config, axis))


def _seed_curve(config: RunSettings, folder: Path) -> SeedCurve | str:
    """The run's curve, or why it cannot be plotted."""
    try:
        rows = read_curve(folder / CURVE_FILE)
    except (OSError, ValueError) as exc:
        return f"corrupt ({CURVE_FILE}: {exc})"
    kept = [r for r in rows if math.isfinite(r["ep_rew_mean"]) and math.isfinite(r["ep_len_mean"])]
    if not kept:
        return f"no episode ended in {len(rows)} logged iterations"
    return SeedCurve(
        seed=config.seed,
        timesteps=np.array([r["timesteps"] for r in kept]),
        reward=np.array([r["ep_rew_mean"] for r in kept]),
        ep_len=np.array([r["ep_len_mean"] for r in kept]),
    )


def load_curves(spec: Spec, smoke: bool) -> FigureRuns:
    """Every run of a curves spec: complete seeds grouped by curve, the others listed as missing."""
    axis = curve_by(spec)
    configs = expand(spec, smoke=smoke)
    grouped: dict[tuple[str, str, float, str], list[RunSettings]] = {}
    for config in configs:
        grouped.setdefault((config.gait, config.method, config.k_b, config.variant), []).append(config)
    labels = [_label(members[0], axis) for members in grouped.values()]
    if len(set(labels)) < len(labels):  # other axes vary too: name every one
        labels = [f"{m[0].gait}, {m[0].method}, k_b = {m[0].k_b:g}{f', {m[0].variant}' if m[0].variant else ''}"
                  for m in grouped.values()]
    groups, missing, commits, made_with = [], [], set(), set()
    for label, members in zip(labels, grouped.values()):
        seeds = []
        for config in members:
            folder = result_dir(config)
            state = run_state(folder)
            if state.state != "done":
                missing.append(f"{config.name} ({state.describe()})")
                continue
            curve = _seed_curve(config, folder)
            if isinstance(curve, str):
                missing.append(f"{config.name} ({curve})")
                continue
            seeds.append(curve)
            commits.add(run_commit(folder) or "no meta.json")
            made_with.add(environment_label(folder))
        groups.append(Group(label, tuple(members), tuple(seeds)))
    return FigureRuns(
        figure=spec.figure, smoke=smoke, curve_by=axis, window=int(spec.plot.get("smoothing", 1)),
        steps_per_row=int(configs[0].ppo["buffer_size"]), steps=configs[0].steps, groups=tuple(groups),
        missing=tuple(missing), commits=tuple(sorted(commits)), made_with=_made_with(made_with),
    )


def mean_curve(group: Group, window: int, panel: str = "reward"
               ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
    """(grid, seed mean, 95% CI band or None for one seed) of a group's smoothed rewards, or of
    another panel's curve.csv column (episode length)."""
    field = PLOT_PANELS[panel][0]
    smoothed = [(s.timesteps, stats.moving_average(getattr(s, field), window)) for s in group.seeds]
    grid, matrix = stats.align(smoothed)
    return grid, matrix.mean(axis=0), stats.curve_ci(matrix)


@dataclass(frozen=True)
class Range:
    """One source run's feasible factor range for one knob (nan, nan when the gait fails at 1)."""

    gait: str
    robot: str
    knob: str
    seed: int
    low: float
    high: float

    @property
    def feasible(self) -> bool:
        """A range the learned gait holds: finite, positive, around the nominal factor 1 (low <= 1 <= high)
        and of some width (low < high). The figure and the report's claim 6 use this one rule."""
        return bool(math.isfinite(self.low) and math.isfinite(self.high) and 0 < self.low <= 1 <= self.high
                    and self.low < self.high)


@dataclass(frozen=True)
class FigureRanges:
    figure: str
    smoke: bool
    gaits: tuple[str, ...]
    ranges: tuple[Range, ...]
    missing: tuple[str, ...]
    commits: tuple[str, ...]
    steps: dict[str, int]
    unmeasured: frozenset[str] = frozenset()  # gaits with a source run not measured: their checks can wait
    made_with: tuple[str, ...] = ()

    @property
    def complete(self) -> bool:
        return not self.missing

    @property
    def usable(self) -> bool:
        """Every gait has a range for every knob from at least one seed."""
        have = {(r.gait, r.knob) for r in self.ranges}
        return all((gait, knob) in have for gait in self.gaits for knob in adaptation.KNOBS)


def _read_ranges(path: Path, config: RunSettings) -> list[Range]:
    """range.csv's rows; ValueError if its columns, knobs or numbers are not what adaptation writes."""
    with open(path, newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        lacking = set(adaptation.RANGE_COLUMNS) - set(reader.fieldnames or ())
        if lacking:
            raise ValueError(f"lacks columns {', '.join(sorted(lacking))}")
        rows = list(reader)
    ranges = []
    for line, row in enumerate(rows, start=2):
        if row["knob"] not in adaptation.KNOBS:
            raise ValueError(f"line {line}: knob {row['knob']!r} is not one of {', '.join(adaptation.KNOBS)}")
        if row["smoke"] != str(config.smoke):
            raise ValueError(f"line {line}: smoke = {row['smoke']} but the source run has smoke = {config.smoke}")
        try:
            low, high = float(row["low"]), float(row["high"])
        except ValueError:
            raise ValueError(f"line {line}: low/high are not numbers: {row['low']!r}, {row['high']!r}") from None
        ranges.append(Range(config.gait, config.robot, row["knob"], config.seed, low, high))
    if sorted(r.knob for r in ranges) != sorted(adaptation.KNOBS):
        raise ValueError(f"needs one row per knob ({', '.join(adaptation.KNOBS)})")
    return ranges


def load_ranges(spec: Spec, smoke: bool) -> FigureRanges:
    """The adaptation ranges of every source run of an adaptation spec; absent ones are listed."""
    configs = expand(spec, smoke=smoke)
    ranges, missing, commits, made_with = [], [], set(), set()
    for config in configs:
        source = result_dir(config)
        out = adaptation.output_dir(source)
        if not (out / RANGE_FILE).is_file():
            state = run_state(source)
            unavailable = policy_unavailable(source, state)
            if state.state != "done":
                why = f"source run {unavailable}"
            elif unavailable is not None:
                why = f"{unavailable} to measure"
            else:
                why = "not evaluated yet"
            missing.append(f"{config.name} ({why})")
            continue
        try:
            cached = read_json(out / CONFIG_FILE)
            if cached.get("settings") != adaptation.settings(config.smoke):
                missing.append(f"{config.name} (stale range: other adaptation settings; re-run {spec.figure})")
                continue
            ranges += _read_ranges(out / RANGE_FILE, config)
        except (OSError, ValueError, AttributeError) as exc:
            missing.append(f"{config.name} (corrupt {RANGE_FILE} or {CONFIG_FILE}: {exc})")
            continue
        commits.add(run_commit(source) or "no meta.json")
        made_with.add(environment_label(source))
    measured = {(r.gait, r.seed) for r in ranges}
    return FigureRanges(
        figure=spec.figure, smoke=smoke, gaits=tuple(dict.fromkeys(c.gait for c in configs)), ranges=tuple(ranges),
        missing=tuple(missing), commits=tuple(sorted(commits)), steps={c.robot: c.steps for c in configs},
        unmeasured=frozenset(c.gait for c in configs if (c.gait, c.seed) not in measured), made_with=_made_with(made_with),
    )


@dataclass(frozen=True)
class OnlineSeed:
    """One complete online run, one value per episode (repro.rl.online's curve.csv)."""

    seed: int
    minutes: np.ndarray  # simulated minutes at the episode's end
    reward: np.ndarray
    yaw_rate: np.ndarray  # mean while learning, rad/s, left positive
    forward_m_per_min: np.ndarray  # displacement while learning along the initial heading, per minute learned
    falls: int  # over the whole run


@dataclass(frozen=True)
class OnlineTask:
    """One task of an online figure: its runs' seeds."""

    name: str
    reward: str
    seeds: tuple[OnlineSeed, ...]


@dataclass(frozen=True)
class FigureOnline:
    figure: str
    smoke: bool
    window: int
    minutes: float  # simulated minutes per run
    tasks: tuple[OnlineTask, ...]
    missing: tuple[str, ...]
    commits: tuple[str, ...]
    made_with: tuple[str, ...] = ()

    @property
    def complete(self) -> bool:
        return not self.missing


# what an online figure measures per episode besides its reward: OnlineSeed field, label, unit, axis label
ONLINE_OUTCOMES = (("yaw_rate", "mean yaw rate while learning", "rad/s", "yaw rate, left +"),
                   ("forward_m_per_min", "forward distance along the initial heading", "m/min", "forward distance"))


def _online_seed(config: RunSettings, folder: Path) -> OnlineSeed | str:
    try:
        rows = read_curve(folder / CURVE_FILE)
        learn_min = config.online["learn_steps"] * CONTROL_DT_S / 60.0
        return OnlineSeed(
            seed=config.seed, minutes=np.array([r["sim_minutes"] for r in rows]),
            reward=np.array([r["ep_rew_mean"] for r in rows]), yaw_rate=np.array([r["yaw_rate_mean"] for r in rows]),
            forward_m_per_min=np.array([r["forward_m"] / learn_min for r in rows]),
            falls=int(rows[-1]["falls"]) if rows else 0,
        ) if rows else "no episode logged"
    except (OSError, ValueError, KeyError) as exc:
        return f"corrupt ({CURVE_FILE}: {exc})"


def load_online(spec: Spec, smoke: bool) -> FigureOnline:
    """Every run of an online spec, complete seeds grouped by task, the others listed as missing."""
    configs = expand(spec, smoke=smoke)
    tasks, missing, commits, made_with = [], [], set(), set()
    for name, task in spec.tasks.items():
        seeds = []
        for config in (c for c in configs if c.variant == name):
            folder = result_dir(config)
            state = run_state(folder)
            seed = _online_seed(config, folder) if state.state == "done" else state.describe()
            if isinstance(seed, str):
                missing.append(f"{config.name} ({seed})")
                continue
            seeds.append(seed)
            commits.add(run_commit(folder) or "no meta.json")
            made_with.add(environment_label(folder))
        tasks.append(OnlineTask(name, task.reward, tuple(seeds)))
    learn = configs[0].online
    episode_s = (learn["learn_steps"] + learn["update_steps"] + learn["recover_steps"]) * CONTROL_DT_S
    return FigureOnline(spec.figure, smoke, int(spec.plot.get("smoothing", 1)),
                        configs[0].steps // learn["learn_steps"] * episode_s / 60.0, tuple(tasks), tuple(missing),
                        tuple(sorted(commits)), _made_with(made_with))


@dataclass(frozen=True)
class Outcome:
    """A per-episode measure over a task's seeds at the start and at the end of learning."""

    start: float
    start_ci: tuple[float, float] | None
    end: float
    end_ci: tuple[float, float] | None

    def text(self, digits: int = 3) -> str:
        def one(value: float, ci: tuple[float, float] | None) -> str:
            return f"{value:.{digits}g}" + (f" [{ci[0]:.{digits}g}, {ci[1]:.{digits}g}]" if ci else "")
        return f"{one(self.start, self.start_ci)} -> {one(self.end, self.end_ci)}"


def online_outcome(task: OnlineTask, field: str) -> Outcome:
    """Seed means of `field` over the first and over the last stats.FINAL_FRACTION of each run's
    simulated time (the first and last 2 of 20 minutes), with 95% CIs over seeds (none for one seed)."""
    starts, ends = [], []
    for seed in task.seeds:
        values, minutes = getattr(seed, field), seed.minutes
        starts.append(float(values[minutes <= max(minutes[-1] * stats.FINAL_FRACTION, minutes[0])].mean()))
        ends.append(stats.final_mean(minutes, values))
    return Outcome(float(np.mean(starts)), stats.mean_ci(np.array(starts)), float(np.mean(ends)),
                   stats.mean_ci(np.array(ends)))


# --- drawing -------------------------------------------------------------------------------------

def plot_figure(spec: Spec, smoke: bool = False) -> list[Path]:
    """Draw one figure from the caches into paths.figures_dir(); returns the files written."""
    if spec.kind == "curves":
        return _plot_curves(spec, smoke)
    if spec.kind == "adaptation":
        return _plot_adaptation(spec, smoke)
    if spec.kind == "online":
        return _plot_online(spec, smoke)
    return _plot_snapshots(spec, smoke)


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _made_with(labels: set[str | None]) -> tuple[str, ...]:
    """The distinct environments other than this one that made a figure's runs."""
    return tuple(sorted(label for label in labels if label is not None))


def _footer(smoke: bool, seeds: str, steps: str, commits: tuple[str, ...], missing: tuple[str, ...],
            made_with: tuple[str, ...] = ()) -> str:
    kind = f"{SMOKE_LABEL}: not the paper's training length" if smoke else "full runs"
    lines = [f"{kind} | seeds: {seeds} | steps per run: {steps} | commit(s): {', '.join(commits) or 'none'}"]
    lines += [f"runs made with other library versions: {label}" for label in made_with]
    if missing:
        shown = "; ".join(missing[:FOOTER_MISSING_SHOWN])
        extra = len(missing) - FOOTER_MISSING_SHOWN
        more = f"; +{extra} more (see `repro plot` output)" if extra > 0 else ""
        lines.append(f"not plotted ({len(missing)} runs): {shown}{more}")
    return "\n".join(lines)


TITLE_WIDTH = 95  # characters of a suptitle line that fit the figure's width at its font size


def _title(spec: Spec, smoke: bool) -> str:
    title = textwrap.fill(spec.title, TITLE_WIDTH)  # a study's long title would run off the figure
    return f"{title}\n{SMOKE_LABEL}" if smoke else title


def _save(fig: Any, figure: str, smoke: bool, missing: tuple[str, ...]) -> list[Path]:
    """Write PNG and PDF, then say on stdout what was written and which runs are not in it."""
    plt = _pyplot()
    written = _figure_files(figure, smoke)
    written[0].parent.mkdir(parents=True, exist_ok=True)
    try:  # both whole or neither: a full disk leaves the old PNG and PDF as they were, never one of each
        with contextlib.ExitStack() as outputs:
            for path in written:
                temp = outputs.enter_context(atomic_output(path))
                # no CreationDate in the PDF: replotting the same cache gives the same bytes (no git noise)
                fig.savefig(temp, dpi=DPI, format=path.suffix[1:],
                            metadata={"CreationDate": None} if path.suffix == ".pdf" else None)
    finally:
        plt.close(fig)
    if missing:
        print(f"{figure}: {len(missing)} run(s) not plotted:")
        for item in missing:
            print(f"  {item}")
    print(f"{figure}: wrote {', '.join(str(p) for p in written)}{' (' + SMOKE_LABEL + ')' if smoke else ''}")
    return written


def _figure_files(figure: str, smoke: bool) -> list[Path]:
    """The PNG and PDF a curves or adaptation figure is drawn into."""
    stem = f"{figure}_smoke" if smoke else figure
    return [paths.figures_dir() / f"{stem}.{suffix}" for suffix in ("png", "pdf")]


def _kept(figure: str, smoke: bool, missing: tuple[str, ...]) -> bool:
    """With nothing to plot, a figure already drawn stays (its footer names its runs' commits):
    after a code change every cached run is stale until retrained, and an empty placeholder would
    replace the committed figures. True (and says so) if the figure's files exist."""
    files = _figure_files(figure, smoke)
    if not all(path.is_file() for path in files):
        return False
    print(f"{figure}: nothing to plot ({len(missing)} runs missing or stale, e.g. {missing[0] if missing else '-'}); "
          f"kept {files[0]} as drawn before (`repro run {figure}{' --smoke' if smoke else ''}` retrains)")
    return True


def _seed_counts(counts: list[int], unit: str, order: str) -> str:
    """'3 per curve', or '3, 3, 1 (per curve, in legend order)' when they differ."""
    if not counts:
        return "none"
    if len(set(counts)) == 1:
        return f"{counts[0]} per {unit}"
    return ", ".join(map(str, counts)) + f" (per {unit}, {order})"


def _plot_curves(spec: Spec, smoke: bool) -> list[Path]:
    runs = load_curves(spec, smoke)
    if not any(group.seeds for group in runs.groups) and _kept(spec.figure, smoke, runs.missing):
        return []
    return _save(curves_figure(spec, runs), spec.figure, smoke, runs.missing)


def curves_figure(spec: Spec, runs: FigureRuns) -> Any:
    """The matplotlib Figure of a curves spec: one panel per `[plot] panels` entry (the reward
    alone by default), seed-mean curves, CI bands, footer."""
    smoke = runs.smoke
    plt = _pyplot()
    panels = spec.plot.get("panels", ["reward"])
    height = FIG_SIZE_IN[1] * (1.0 + 0.6 * (len(panels) - 1))  # each extra panel adds 60 % of the height
    fig, axes = plt.subplots(len(panels), 1, figsize=(FIG_SIZE_IN[0], height), sharex=True, squeeze=False)
    window_steps = runs.window * runs.steps_per_row
    for ax, panel in zip(axes[:, 0], panels):
        for i, group in enumerate(runs.groups):
            if not group.seeds:
                continue
            grid, mean, band = mean_curve(group, runs.window, panel)
            n = len(group.seeds)
            note = "1 seed, no CI" if band is None else f"{n} seeds"
            marker = "o" if len(grid) == 1 else None  # a curve with one logged point is still shown
            ax.plot(grid, mean, color=f"C{i}", marker=marker, label=f"{group.label} ({note})")
            if band is not None:
                ax.fill_between(grid, band[0], band[1], color=f"C{i}", alpha=0.2, linewidth=0)
        ax.set_ylabel(f"{PLOT_PANELS[panel][1]}, mean over seeds\n(trailing mean of {runs.window} logged "
                      f"iterations = {window_steps:,} steps)", fontsize=9)
        ax.grid(alpha=0.3)
    ax = axes[0, 0]
    if not any(group.seeds for group in runs.groups):
        ax.text(0.5, 0.5, "no complete runs yet", transform=ax.transAxes, ha="center", va="center", fontsize=14)
    else:
        ax.legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("training steps")
    ax.set_title(_title(spec, smoke), fontsize=11, color="red" if smoke else "black")
    seeds = _seed_counts([len(g.seeds) for g in runs.groups if g.seeds], "curve", "in legend order")
    footer = _footer(smoke, seeds, f"{runs.steps:,}", runs.commits, runs.missing, runs.made_with)
    footer += "\nshaded: 95% CI of the seed mean (stratified bootstrap over seeds, "
    footer += f"{stats.BOOTSTRAP_RESAMPLES} resamples); seeds aligned on a common step grid by linear interpolation"
    fig.text(0.01, 0.01, footer, fontsize=6.5, va="bottom", ha="left", color="red" if smoke else "0.3")
    inches = FIG_SIZE_IN[1] / height  # the title and the footer keep their size in inches
    fig.subplots_adjust(left=0.1, right=0.98, top=1.0 - 0.12 * inches, bottom=0.2 * inches, hspace=0.08)
    return fig


def _plot_online(spec: Spec, smoke: bool) -> list[Path]:
    data = load_online(spec, smoke)
    if not any(task.seeds for task in data.tasks) and _kept(spec.figure, smoke, data.missing):
        return []
    return _save(online_figure(spec, data), spec.figure, smoke, data.missing)


def online_figure(spec: Spec, data: FigureOnline) -> Any:
    """The matplotlib Figure of Fig. 16: one column per task; rows: reward per episode, then each
    ONLINE_OUTCOMES measure, against simulated minutes (seed means, 95% CI bands; start -> end boxed)."""
    smoke = data.smoke
    plt = _pyplot()
    rows = 1 + len(ONLINE_OUTCOMES)
    fig, axes = plt.subplots(rows, len(data.tasks), figsize=(FIG_SIZE_IN[0], FIG_SIZE_IN[1] * 1.5), sharex=True,
                             squeeze=False)
    for column, task in enumerate(data.tasks):
        measures = [("reward", "", "", f"reward per episode\n({task.reward})")] + list(ONLINE_OUTCOMES)
        for row, (field, _, unit, axis_label) in enumerate(measures):
            ax = axes[row, column]
            ax.grid(alpha=0.3)
            ax.set_ylabel(f"{axis_label}{f' ({unit})' if unit else ''}", fontsize=8)
            if not task.seeds:
                ax.text(0.5, 0.5, "no complete run yet", transform=ax.transAxes, ha="center", va="center")
                continue
            curves = [(s.minutes, stats.moving_average(getattr(s, field), data.window)) for s in task.seeds]
            grid, matrix = stats.align(curves)
            band = stats.curve_ci(matrix)
            ax.plot(grid, matrix.mean(axis=0), color=f"C{column}", marker="o" if len(grid) == 1 else None)
            if band is not None:
                ax.fill_between(grid, band[0], band[1], color=f"C{column}", alpha=0.2, linewidth=0)
            if field != "reward":
                ax.axhline(0.0, color="k", linewidth=0.8)
            outcome = online_outcome(task, field)
            ax.text(0.02, 0.95, f"first -> last {stats.FINAL_FRACTION:.0%} of the time:\n{outcome.text()}",
                    transform=ax.transAxes, va="top", fontsize=7, bbox={"facecolor": "white", "alpha": 0.8, "linewidth": 0})
        falls = ", ".join(str(s.falls) for s in task.seeds) or "-"
        n = len(task.seeds)
        axes[0, column].set_title(f"task '{task.name}': {n} seed{'s' if n != 1 else ''}"
                                  f"{', no CI' if n == 1 else ''}; falls per seed: {falls}", fontsize=9)
        axes[-1, column].set_xlabel("simulated minutes")
    fig.suptitle(_title(spec, smoke), fontsize=11, color="red" if smoke else "black")
    seeds = _seed_counts([len(t.seeds) for t in data.tasks if t.seeds], "task", "left to right")
    footer = _footer(smoke, seeds, f"{data.minutes:.1f} simulated minutes", data.commits, data.missing, data.made_with)
    footer += (f"\ncurves: trailing mean of {data.window} episodes, mean over seeds; shaded: 95% CI of the seed mean "
               f"(stratified bootstrap, {stats.BOOTSTRAP_RESAMPLES} resamples)\nboxed: seed means over the first and "
               f"the last {stats.FINAL_FRACTION:.0%} of the simulated time [95% CI]; yaw rate and distance while the "
               "policy acts, distance along the initial heading")
    fig.text(0.01, 0.01, footer, fontsize=6.5, va="bottom", ha="left", color="red" if smoke else "0.3")
    fig.subplots_adjust(left=0.09, right=0.98, top=0.9, bottom=0.13, hspace=0.1, wspace=0.25)
    return fig


def _geometric_mean(values: list[float]) -> float:
    return float(np.exp(np.mean(np.log(values))))


def _plot_adaptation(spec: Spec, smoke: bool) -> list[Path]:
    data = load_ranges(spec, smoke)
    if not data.ranges and _kept(spec.figure, smoke, data.missing):
        return []
    return _save(ranges_figure(spec, data), spec.figure, smoke, data.missing)


def ranges_figure(spec: Spec, data: FigureRanges) -> Any:
    """The matplotlib Figure of Fig. 12: low-high bars per gait and knob on a log axis, 1 marked."""
    smoke = data.smoke
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(adaptation.KNOBS), figsize=FIG_SIZE_IN, sharey=True)
    rows = {gait: i for i, gait in enumerate(reversed(data.gaits))}
    robots = {r.gait: r.robot for r in data.ranges}
    colours = {robot: f"C{i}" for i, robot in enumerate(dict.fromkeys(robots[g] for g in data.gaits if g in robots))}
    for ax, knob in zip(axes, adaptation.KNOBS):
        for gait, y in rows.items():
            mine = [r for r in data.ranges if r.gait == gait and r.knob == knob]
            feasible = [r for r in mine if r.feasible]
            if feasible:
                low = _geometric_mean([r.low for r in feasible])
                high = _geometric_mean([r.high for r in feasible])
                ax.barh(y, high - low, left=low, height=0.5, color=colours[robots[gait]])
                ax.plot([r.low for r in feasible] + [r.high for r in feasible], [y] * 2 * len(feasible),
                        "k|", markersize=9)
            infeasible = len(mine) - len(feasible)
            if infeasible or not mine:
                text = "not evaluated" if not mine else f"{infeasible} of {len(mine)} seeds: no range (fails at 1)"
                ax.text(adaptation.MIN_FACTOR, y, text, va="center", fontsize=7, color="0.3")
        ax.axvline(1.0, color="k", linewidth=1)
        ax.set_xscale("log")
        ax.set_xlim(adaptation.MIN_FACTOR * 0.8, adaptation.MAX_FACTOR * 1.25)
        ax.set_xticks([0.1, 0.2, 0.5, 1, 2, 5], labels=["0.1", "0.2", "0.5", "1", "2", "5"])
        ax.set_xlabel(f"{knob} factor (log scale)", fontsize=9)
        ax.set_title(f"feedforward {knob}", fontsize=10)
        ax.grid(alpha=0.3, axis="x")
    axes[0].set_yticks(list(rows.values()), labels=list(rows))
    fig.suptitle(_title(spec, smoke), fontsize=11, color="red" if smoke else "black")
    per_gait = [len({r.seed for r in data.ranges if r.gait == gait}) for gait in data.gaits]
    steps = "; ".join(f"{robot} {n:,}" for robot, n in data.steps.items())
    footer = _footer(smoke, _seed_counts(per_gait, "gait", "top to bottom"), steps, data.commits, data.missing,
                     data.made_with)
    footer += ("\nbar: geometric means over seeds of the low and high factors, |: each seed's"
               f"\nsearch: factors {adaptation.MIN_FACTOR:g}-{adaptation.MAX_FACTOR:g}; a gait holds when the robot "
               f"does not fall and keeps >= {adaptation.SPEED_FRACTION:g} x its forward speed at 1 "
               f"(and >= {adaptation.MIN_SPEED_M_S:g} m/s)")
    fig.text(0.01, 0.01, footer, fontsize=6.5, va="bottom", ha="left", color="red" if smoke else "0.3")
    fig.subplots_adjust(left=0.16, right=0.98, top=0.86, bottom=0.2, wspace=0.08)
    return fig


def _plot_snapshots(spec: Spec, smoke: bool) -> list[Path]:
    """One repro.analysis.render filmstrip per gait, of the lowest-numbered complete seed that kept its
    policy (a run copied from a study may not have one)."""
    configs = expand(spec, smoke=smoke)
    written: list[Path] = []
    for gait in dict.fromkeys(c.gait for c in configs):
        mine = sorted((c for c in configs if c.gait == gait), key=lambda c: c.seed)
        unavailable = {c.name: policy_unavailable(result_dir(c)) for c in mine}
        done = [c for c in mine if unavailable[c.name] is None]
        if not done:
            states_text = "; ".join(f"{name} ({why})" for name, why in unavailable.items())
            print(f"{spec.figure} {gait}: no complete run to render: {states_text}")
            continue
        out = paths.figures_dir() / f"{spec.figure}_{gait}{'_smoke' if smoke else ''}.png"
        lacking = [name for name in POLICY_NEEDS if importlib.util.find_spec(name) is None]
        if lacking:  # a reading-only install (no training stack) still draws every other figure
            print(f"{spec.figure} {gait}: not rendered: loading a policy needs {', '.join(lacking)}, not installed "
                  f"here; {out} {'kept as drawn before' if out.is_file() else 'not drawn'}")
            continue
        from repro.analysis.render import (
            render,  # the simulator, only when there is a policy to show
        )

        out.parent.mkdir(parents=True, exist_ok=True)
        written += render(gait, result_dir(done[0]) / POLICY_FILE, out, None)
        print(f"{spec.figure} {gait}: wrote {out} from {done[0].name}{' (' + SMOKE_LABEL + ')' if smoke else ''}")
    return written

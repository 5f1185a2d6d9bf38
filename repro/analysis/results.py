"""Reading the caches: every result a figure or a claim rests on, as plain values, and nothing drawn.

Curves (curves and online specs): each complete run's curve.csv, grouped by curve (the runs that differ
only by seed) or by online task; iterations in which no episode ended are dropped. Adaptation ranges:
each source run's range.csv from repro.analysis.adaptation. Replays: each run's replayed episodes from
results/replays/, where the replay's .json names the run with the key it has today. Every figure's data
also carries its runs' commits and the environments other than this one that made them, and lists its
missing, partial, stale or corrupt runs instead of reading them. `load_figure` reads a spec of any kind
with results.
"""

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from repro import paths
from repro.analysis import adaptation, stats
from repro.errors import ReproError
from repro.files import CONFIG_FILE, CURVE_FILE, POLICY_FILE, read_curve, read_json
from repro.harness.cache import policy_unavailable, run_commit, run_state
from repro.harness.elsewhere import environment_label, result_dir, result_key
from repro.harness.spec import CURVE_BY, Spec, expand
from repro.settings import RunSettings
from repro.sim.robots import CONTROL_DT_S

RANGE_FILE = "range.csv"
V2, V1 = "_v2", ""  # replay files: several episodes per policy from varied starts; one from the fixed start
DETERMINISTIC = "deterministic"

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


def _made_with(labels: set[str | None]) -> tuple[str, ...]:
    """The distinct environments other than this one that made a figure's runs."""
    return tuple(sorted(label for label in labels if label is not None))


@dataclass(frozen=True)
class Replays:
    """One figure's replayed episodes by run name (deterministic ones only) and the file each run's came from."""

    figure: str
    episodes: dict[str, list[dict[str, str]]]
    source_of: dict[str, str]  # run name -> the file and what its episodes are
    feedforward: dict[str, list[dict[str, str]]]  # by gait curve name ("<gait> feedforward alone")
    stale: tuple[str, ...] = ()


def replay_file(figure: str, version: str) -> Path:
    return paths.results_dir() / "replays" / f"{figure}{version}.csv"


def _describe(path: Path, version: str, kept: bool) -> str:
    if version == V2:
        return f"{path.name} (several episodes per policy from varied starts)"
    return f"{path.name} (1 episode per policy from the fixed start, distance along x, foot lift the median over feet" + \
        ("" if kept else "; the policies are not committed, so this older replay is all there is") + ")"


def load_replays(figure: str, runs: FigureRuns) -> Replays | None:
    """Each run's episodes from the first replay file that holds it with the key it has: the figure's
    own multi-episode file, then its literal figure's (a profile shares runs with it by key), then the
    single-episode files in the same order."""
    configs = {c.name: c for g in runs.groups for c in g.configs}
    kept = all((result_dir(c) / POLICY_FILE).is_file() for c in configs.values())
    literal = figure.split("_")[0]
    episodes: dict[str, list[dict[str, str]]] = {}
    source_of: dict[str, str] = {}
    feedforward: dict[str, list[dict[str, str]]] = {}
    stale: list[str] = []
    found = False
    for version in (V2, V1):
        for name in dict.fromkeys((figure, literal)):
            path = replay_file(name, version)
            if not path.is_file() or not path.with_suffix(".json").is_file():
                continue
            found = True
            recorded = read_json(path.with_suffix(".json")).get("runs", {})
            rows = [r for r in csv.DictReader(path.open(newline="", encoding="utf-8"))
                    if r.get("actions", DETERMINISTIC) == DETERMINISTIC]
            mine: dict[str, list[dict[str, str]]] = {}
            alone: dict[str, list[dict[str, str]]] = {}
            for row in rows:
                if row["run"] == "feedforward alone":
                    alone.setdefault(row["curve"], []).append(row)
                elif row["run"] in configs and row["run"] not in episodes:
                    if recorded.get(row["run"], {}).get("key") == result_key(configs[row["run"]]):
                        mine.setdefault(row["run"], []).append(row)
                    else:
                        stale.append(row["run"])
            for run, run_rows in mine.items():
                episodes[run], source_of[run] = run_rows, _describe(path, version, kept)
            feedforward = feedforward or alone  # from the first file that has them
    if not found:
        return None
    stale = [run for run in stale if run not in episodes]
    return Replays(figure, episodes, source_of, feedforward, tuple(dict.fromkeys(stale)))


FigureData = FigureRuns | FigureRanges | FigureOnline

# spec kind -> the reader of its results (snapshots are drawn from policies and have no results to read)
LOADERS: dict[str, Callable[[Spec, bool], FigureData]] = {
    "curves": load_curves, "adaptation": load_ranges, "online": load_online,
}


def load_figure(spec: Spec, smoke: bool) -> FigureData:
    """The results of a spec of any kind that has results, read by that kind's reader."""
    if spec.kind not in LOADERS:
        raise ReproError(f"{spec.path}: kind '{spec.kind}' has no results to read; kinds with results: "
                         f"{', '.join(LOADERS)}")
    return LOADERS[spec.kind](spec, smoke)

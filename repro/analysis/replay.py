"""`repro replay FIG`: every finished policy of a figure, replayed, beside each gait's feedforward.

A training curve is the return of the exploring policy; what a run learned is its policy's mean
action, played without noise (or, with `noise`, with the policy's own exploration). This replays
each complete run of a curves spec with `repro.analysis.evaluate` (the run's method, k_b and reward mix from
its config.json) and each gait's feedforward alone for reference, prints one line per episode
and a line per curve (seed means), and writes results/replays/<figure>[_smoke][_noise].csv with a
.json beside it (command, commit, library versions, and the key and commit of every run replayed).
Study policies are not committed (.gitignore), so this CSV is what keeps their replays.
"""

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from repro import paths
from repro.analysis.evaluate import Episode, evaluate
from repro.analysis.measures import MEASURES
from repro.errors import ReproError
from repro.files import POLICY_FILE, atomic_write_json, atomic_write_text, csv_text, read_json
from repro.harness.cache import policy_unavailable, run_commit
from repro.harness.elsewhere import result_dir, result_key
from repro.settings import RunSettings
from repro.harness.spec import Spec, expand

FEEDFORWARD = "feedforward alone"
BEHAVIOUR_SUFFIX = "_v2"
BEHAVIOUR_COLUMNS = ("curve", "run", "seed", "actions", "start", "fell", "return", *MEASURES, "joint_error_deg")
COLUMNS = ("curve", "run", "seed", "episode", "length", "fell", "return", "return_per_step", "distance_m",
           "speed_m_s", "roll_deg", "pitch_deg", "yaw_deg", "foot_lift_cm", "flight_pct", "min_foot_air_pct",
           "joint_error_deg")


@dataclass(frozen=True)
class Replay:
    curve: str  # the run's name without its seed, or "<gait> feedforward alone"
    run: str
    config: RunSettings | None  # None for the feedforward alone
    episodes: tuple[Episode, ...]


def curve_name(config: RunSettings) -> str:
    """A run's name without its seed: the runs that one curve of the figure averages."""
    return config.name.removesuffix("_smoke").removesuffix(f"_s{config.seed}")


def check_replayable(spec: Spec) -> None:
    """Only specs whose policies play episodes with resets can be replayed (the kind says why not)."""
    why = spec.not_replayable()
    if why is not None:
        raise ReproError(f"{spec.path}: {why}")


def output_path(spec: Spec, smoke: bool, noise: bool) -> Path:
    """results/replays/<figure>[_smoke][_noise].csv"""
    return paths.results_dir() / "replays" / f"{spec.figure}{'_smoke' if smoke else ''}{'_noise' if noise else ''}.csv"


def behaviour_path(spec: Spec, smoke: bool) -> Path:
    """results/replays/<figure>[_smoke]_v2.csv: the multi-episode replays the behaviour checks read."""
    return paths.results_dir() / "replays" / f"{spec.figure}{'_smoke' if smoke else ''}{BEHAVIOUR_SUFFIX}.csv"


def check_nothing_lost(spec: Spec, configs: list[RunSettings], smoke: bool, noise: bool, behaviour: bool = False) -> None:
    """Refuse to rewrite a replay CSV that holds a run which can no longer be replayed here (its policy.zip
    is not kept) but is still the same run by key: the new file would drop its only record."""
    record = (behaviour_path(spec, smoke) if behaviour else output_path(spec, smoke, noise)).with_suffix(".json")
    if not record.is_file():
        return
    try:
        before = read_json(record).get("runs", {})
    except (ValueError, AttributeError) as error:
        raise ReproError(f"{record}: unreadable ({error}); it names the runs its CSV replayed. Restore it "
                         "(git checkout), or delete it and its CSV to write them anew.") from None
    lost = [config for config in configs if config.name in before
            and before[config.name].get("key") == result_key(config)
            and policy_unavailable(result_dir(config)) is not None]
    if lost:
        names = ", ".join(config.name for config in lost)
        raise ReproError(f"{record.with_suffix('.csv')} holds the replays of {names}, whose policy.zip is not here "
                         f"(e.g. {result_dir(lost[0]) / POLICY_FILE}): replaying would drop them. Copy the policy.zip "
                         "back into the run folder, or delete the CSV and its .json to write them without.")


def _replayable(configs: list[RunSettings], missing: list[str]) -> Iterator[tuple[RunSettings, Path]]:
    """Each run with the folder a reader takes for it, where its policy can be loaded; the others are
    added to `missing` with the reason."""
    for config in configs:
        folder = result_dir(config)
        unavailable = policy_unavailable(folder)
        if unavailable is None:
            yield config, folder
        else:
            missing.append(f"{config.name} ({unavailable})")


def replay_figure(spec: Spec, smoke: bool = False, episodes: int = 1, noise: bool = False,
                  say: Callable[[str], None] = lambda line: None) -> tuple[list[Replay], list[str]]:
    """Replays of each gait's feedforward, then of every complete run (spec order); and the runs
    left out, with their state. `say` hears of each replay as it ends (they take seconds each)."""
    check_replayable(spec)
    configs = expand(spec, smoke=smoke)
    check_nothing_lost(spec, configs, smoke, noise)
    replays, missing = [], []
    for gait in dict.fromkeys(c.gait for c in configs):
        replays.append(Replay(f"{gait} {FEEDFORWARD}", FEEDFORWARD, None, tuple(evaluate(gait))))
        say(line(replays[-1].curve, replays[-1].episodes[0]))
    for config, folder in _replayable(configs, missing):
        played = tuple(evaluate(config.gait, folder / POLICY_FILE, episodes, noise))
        replays.append(Replay(curve_name(config), config.name, config, played))
        for i, episode in enumerate(played):
            say(line(f"{config.name} episode {i}", episode))
    return replays, missing


def line(what: str, e: Episode) -> str:
    fell = "fell" if e.fell else "up"
    return (f"{what:<48} {e.length:>5} steps ({fell:<4}) return {e.episode_return:>9.1f} "
            f"({e.episode_return / e.length:+.3f}/step)  {e.distance_m:>6.2f} m  "
            f"|roll| |pitch| |yaw| {' '.join(f'{a:.1f}' for a in e.mean_abs_rpy_deg)} deg  "
            f"foot lift {e.foot_lift_cm:.1f} cm  flight {e.flight_pct:.0f}%  "
            f"least-lifted foot up {e.min_foot_air_pct:.0f}%  joint error {e.mean_joint_error_deg:.1f} deg")


def summary(replays: list[Replay]) -> list[str]:
    """One line per curve: its seeds' mean episode length and return, and each seed's length."""
    lines = []
    for curve in dict.fromkeys(r.curve for r in replays if r.config is not None):
        mine = [r for r in replays if r.curve == curve]
        lengths = [np.mean([e.length for e in r.episodes]) for r in mine]
        returns = [np.mean([e.episode_return for e in r.episodes]) for r in mine]
        falls = sum(e.fell for r in mine for e in r.episodes)
        count = sum(len(r.episodes) for r in mine)
        lines.append(f"{curve}: {len(mine)} seed(s), mean length {np.mean(lengths):.0f} "
                     f"({', '.join(f'{x:.0f}' for x in lengths)}), mean return {np.mean(returns):.1f}, "
                     f"{falls} of {count} episodes fell")
    return lines


def write(spec: Spec, replays: list[Replay], smoke: bool, noise: bool) -> Path:
    """results/replays/<figure>[_smoke][_noise].csv, one row per episode, and its .json."""
    from repro.harness.worker import meta_base

    out = output_path(spec, smoke, noise)
    out.parent.mkdir(parents=True, exist_ok=True)
    rows = [{"curve": r.curve, "run": r.run, "seed": "" if r.config is None else r.config.seed, "episode": i,
             "length": e.length, "fell": e.fell, "return": e.episode_return,
             "return_per_step": e.episode_return / e.length, "distance_m": e.distance_m,
             "speed_m_s": e.mean_forward_speed_m_s, "roll_deg": e.mean_abs_rpy_deg[0],
             "pitch_deg": e.mean_abs_rpy_deg[1], "yaw_deg": e.mean_abs_rpy_deg[2], "foot_lift_cm": e.foot_lift_cm,
             "flight_pct": e.flight_pct, "min_foot_air_pct": e.min_foot_air_pct, "joint_error_deg": e.mean_joint_error_deg}
            for r in replays for i, e in enumerate(r.episodes)]
    sources = {r.run: {"key": result_key(r.config), "git_commit": run_commit(result_dir(r.config))}
               for r in replays if r.config is not None}
    atomic_write_json(out.with_suffix(".json"), {
        **meta_base(), "spec": str(spec.path), "smoke": smoke,
        "actions": "exploration noise (the policy's own std)" if noise else "deterministic (the policy's mean)",
        "runs": sources,
    })
    atomic_write_text(out, csv_text(rows, COLUMNS))
    return out


def replay_behaviour(spec: Spec, smoke: bool, episodes: int, spread_rad: float,
                     say: Callable[[str], None] = lambda line: None) -> tuple[list[dict], dict[str, dict], list[str]]:
    """The behaviour replays: each gait's feedforward alone, then every complete run's policy, deterministic
    and with its own noise, `episodes` episodes each from starts varied by up to `spread_rad` per joint
    (episode i from seed i: the same starts for every policy). Returns the rows, the runs' keys and
    commits, and the runs left out with their state."""
    check_replayable(spec)
    configs = expand(spec, smoke=smoke)
    check_nothing_lost(spec, configs, smoke, False, behaviour=True)
    rows, sources, missing = [], {}, []

    def add(curve: str, run: str, seed: int | str, actions: str, played: list[Episode]) -> None:
        for start, e in enumerate(played):
            rows.append({"curve": curve, "run": run, "seed": seed, "actions": actions, "start": start,
                         "fell": e.fell, "return": e.episode_return, **e.measures,
                         "joint_error_deg": e.mean_joint_error_deg})
        say(f"{run if run != FEEDFORWARD else curve} ({actions}): lengths {', '.join(str(e.length) for e in played)}")

    for gait in dict.fromkeys(c.gait for c in configs):
        add(f"{gait} {FEEDFORWARD}", FEEDFORWARD, "", "deterministic",
            evaluate(gait, episodes=episodes, start_spread_rad=spread_rad))
    for config, folder in _replayable(configs, missing):
        for noise in (False, True):
            add(curve_name(config), config.name, config.seed, "noise" if noise else "deterministic",
                evaluate(config.gait, folder / POLICY_FILE, episodes, noise, start_spread_rad=spread_rad))
        sources[config.name] = {"key": result_key(config), "git_commit": run_commit(folder)}
    return rows, sources, missing


def write_behaviour(spec: Spec, smoke: bool, rows: list[dict], sources: dict[str, dict], episodes: int,
                    spread_rad: float) -> Path:
    """results/replays/<figure>[_smoke]_v2.csv, one row per episode, and its .json (what was replayed, how)."""
    from repro.harness.worker import meta_base

    out = behaviour_path(spec, smoke)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out.with_suffix(".json"), {
        **meta_base(), "spec": str(spec.path), "smoke": smoke, "version": 2, "episodes": episodes,
        "start_spread_rad": spread_rad,
        "actions": "per policy: deterministic (the policy's mean) and noise (its own std); feedforward alone: "
                   "deterministic; episode i starts from the reset pose moved by U(-spread, spread) per joint, seed i",
        "runs": sources,
    })
    atomic_write_text(out, csv_text(rows, BEHAVIOUR_COLUMNS))
    return out


def behaviour_command(specs: list[Spec], smoke: bool, episodes: int | None) -> None:
    """`repro replay FIG... --behaviour`: each figure's behaviour replays, told as they end, then written
    (episodes and start spread: repro/data/claims.toml [replays], unless `episodes` is given)."""
    from repro.analysis.claims import load_claims

    settings = load_claims().replays
    episodes = episodes or settings.episodes
    for spec in specs:
        print(f"{spec.figure}{' (SHORTENED smoke runs)' if smoke else ''}: {episodes} episodes per policy, "
              f"deterministic and with its own noise, from starts varied by up to {settings.start_spread_rad:g} rad "
              "per joint, and each gait's feedforward alone", flush=True)
        rows, sources, missing = replay_behaviour(spec, smoke, episodes, settings.start_spread_rad,
                                                  say=lambda line: print(f"  {line}", flush=True))
        for name in missing:
            print(f"not replayed: {name}")
        print(f"wrote {write_behaviour(spec, smoke, rows, sources, episodes, settings.start_spread_rad)}")

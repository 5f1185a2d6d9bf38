"""Fig. 12: how far a trained gait's feedforward can be rescaled without retraining.

For a finished fig8/fig9 run, the unchanged policy is evaluated with the feedforward period (or,
separately, its amplitude) scaled by a factor, stepping away from 1 in both directions
(x1.25 up to 5, x0.8 down to 0.1). The gait "holds" at a factor when, in one deterministic episode,
the robot does not fall (the episode is not terminated before its end) and its mean forward
speed is at least max(MIN_SPEED_M_S, SPEED_FRACTION x its speed at factor 1). The first failing
factor bounds the range; bisection refines each bound to BISECT_TOL. Every evaluated episode is
cached beside the range: results/fig12/<source run folder>/{episodes.csv, range.csv, config.json},
with measurement.json saying which code, command and libraries measured it.
"""

import signal
from collections.abc import Iterator
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from repro import MAX_EPISODE_STEPS
from repro.files import POLICY_FILE, check_digest, csv_text
from repro.harness.cache import policy_unavailable, run_dir
from repro.harness.derived import DERIVED
from repro.settings import RunSettings

KNOBS = ("period", "amplitude")
UP, DOWN, MAX_FACTOR, MIN_FACTOR = 1.25, 0.8, 5.0, 0.1
BISECT_TOL = 0.05
MIN_SPEED_M_S = 0.05
SPEED_FRACTION = 0.25
SMOKE_EPISODE_STEPS = 200  # smoke policies are barely trained: a short look, labelled smoke
EPISODE_COLUMNS = ("knob", "factor", "episode_return", "episode_len", "fell", "mean_forward_speed_m_s", "holds")
MEASUREMENT_FILE = "measurement.json"  # not meta.json, which marks a training run's folder
RANGE_COLUMNS = ("knob", "low", "high", "gait", "robot", "source_run", "smoke")
RANGES = DERIVED["adaptation"]  # the cache of ranges, one entry per source run


@dataclass(frozen=True)
class Episode:
    knob: str
    factor: float
    episode_return: float
    episode_len: int
    fell: bool
    mean_forward_speed_m_s: float
    holds: bool = False


def evaluate(policy, config: RunSettings, knob: str, factor: float, steps: int) -> Episode:
    """One deterministic episode of `policy` with the feedforward knob scaled by `factor`."""
    from repro.analysis.evaluate import run_episode
    from repro.sim.build import make_env

    scale = {"period_scale": factor} if knob == "period" else {"amplitude_scale": factor}
    env = make_env(config, max_steps=steps, **scale)
    try:
        played = run_episode(env, lambda obs: policy.predict(obs, deterministic=True)[0], seed=0)
    finally:
        env.close()
    return Episode(knob, round(factor, 4), played.episode_return, played.length, played.fell,
                   played.mean_forward_speed_m_s)


def adaptation_range(policy, config: RunSettings, knob: str, steps: int) -> tuple[float, float, list[Episode]]:
    """(low, high) factors at which the gait still holds, and every episode evaluated on the way.

    A gait that does not hold at factor 1 (not learned) has no range: (nan, nan).
    """
    nominal = evaluate(policy, config, knob, 1.0, steps)
    speed_needed = max(MIN_SPEED_M_S, SPEED_FRACTION * nominal.mean_forward_speed_m_s)
    episodes: list[Episode] = []

    def holds(episode: Episode) -> bool:
        ok = not episode.fell and episode.mean_forward_speed_m_s >= speed_needed
        episodes.append(replace(episode, holds=ok))
        return ok

    if not holds(nominal):
        return float("nan"), float("nan"), episodes

    def holds_at(factor: float) -> bool:
        return holds(evaluate(policy, config, knob, factor, steps))

    bounds = []
    for step, limit in ((DOWN, MIN_FACTOR), (UP, MAX_FACTOR)):
        good, factor = 1.0, 1.0
        while True:
            factor = max(factor * step, limit) if step < 1 else min(factor * step, limit)
            if not holds_at(factor):
                bad = factor
                break
            good = factor
            if factor == limit:
                bad = None
                break
        while bad is not None and abs(bad - good) > BISECT_TOL:
            middle = (good + bad) / 2
            if holds_at(middle):
                good = middle
            else:
                bad = middle
        bounds.append(good)
    return bounds[0], bounds[1], episodes


def settings(smoke: bool) -> dict:
    """What decides a range besides the policy; a change recomputes cached ranges."""
    return {
        "up": UP, "down": DOWN, "max_factor": MAX_FACTOR, "min_factor": MIN_FACTOR, "bisect_tol": BISECT_TOL,
        "min_speed_m_s": MIN_SPEED_M_S, "speed_fraction": SPEED_FRACTION,
        "episode_steps": SMOKE_EPISODE_STEPS if smoke else MAX_EPISODE_STEPS,
    }


def output_dir(source: Path) -> Path:
    """The range entry of the source run in `source`."""
    return RANGES.folder() / source.name


def range_config(config: RunSettings) -> dict:
    """What a range entry's config.json records: a different one means the range is stale."""
    return RANGES.record(config, settings(config.smoke))


def ranges_cached(config: RunSettings) -> bool:
    """Its ranges are on disk, measured for this source run (made here or elsewhere) and the current settings."""
    return RANGES.cached(config, settings(config.smoke))


def _measurable(source: Path) -> bool:
    return policy_unavailable(source) is None


def _needs_evaluation(config: RunSettings) -> bool:
    """The source run can be measured and its ranges are not cached for the current settings."""
    return _measurable(run_dir(config)) and not ranges_cached(config)


def evaluate_run(config: RunSettings) -> Path | None:
    """Measure (or reuse) both ranges of one finished source run; None if it is not finished or has
    no policy."""
    source = run_dir(config)
    if not _measurable(source):
        return None
    out = output_dir(source)
    if ranges_cached(config):
        return out
    wanted = range_config(config)
    from stable_baselines3 import PPO

    check_digest(source / POLICY_FILE)  # run_state checked it too; the file may have changed since
    policy = PPO.load(source / POLICY_FILE, device="cpu")
    steps = wanted["settings"]["episode_steps"]
    ranges, episodes = [], []
    for knob in KNOBS:
        low, high, evaluated = adaptation_range(policy, config, knob, steps)
        episodes += evaluated
        ranges.append({"knob": knob, "low": low, "high": high, "gait": config.gait, "robot": config.robot,
                       "source_run": source.name, "smoke": config.smoke})
    from repro.harness.worker import meta_base

    return RANGES.write(config, wanted["settings"], texts={
        "episodes.csv": csv_text([asdict(e) for e in episodes], EPISODE_COLUMNS),
        "range.csv": csv_text(ranges, RANGE_COLUMNS)}, objects={MEASUREMENT_FILE: meta_base()})


def _init_evaluator() -> None:
    from repro.harness.worker import single_torch_thread

    single_torch_thread()
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def evaluate_runs(configs: list[RunSettings], jobs: int) -> Iterator[tuple[RunSettings, Path | None]]:
    """evaluate_run for each config, `jobs` source runs at a time, yielded in the configs' order.

    Each evaluation is a few dozen serial episodes of one policy, so source runs are the
    parallelism: one process per job, one torch thread each, started like training runs'. The
    workers ignore SIGINT: Ctrl-C is the parent's, which kills them (a range is written
    atomically at the end of its evaluation, so a killed one leaves nothing behind).
    Cached ranges and unfinished sources are answered here, without starting a process."""
    work = [i for i, config in enumerate(configs) if _needs_evaluation(config)]
    if jobs == 1 or len(work) <= 1:
        for config in configs:
            yield config, evaluate_run(config)
        return
    from repro.harness.worker import worker_pool

    with worker_pool(min(jobs, len(work)), initializer=_init_evaluator) as pool:
        futures = {i: pool.submit(evaluate_run, configs[i]) for i in work}
        for i, config in enumerate(configs):
            yield config, futures[i].result() if i in futures else evaluate_run(config)

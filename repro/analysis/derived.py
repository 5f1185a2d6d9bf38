"""The evaluators of derived results (repro.harness.derived), by name: what `repro run` measures once
a spec's source runs are trained and `repro list` counts, for any spec whose kind names them."""

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from repro.analysis import adaptation
from repro.harness.derived import DerivedResults
from repro.harness.selection import named
from repro.harness.spec import Spec, expand
from repro.settings import RunSettings


@dataclass(frozen=True)
class Evaluator:
    """How one kind of derived result is measured from finished source runs."""

    results: DerivedResults
    what: str  # what an entry holds, in words ("ranges")
    cached: Callable[[RunSettings], bool]
    evaluate_runs: Callable[[list[RunSettings], int], Iterator[tuple[RunSettings, Path | None]]]


EVALUATORS = {
    "adaptation": Evaluator(adaptation.RANGES, "ranges", adaptation.ranges_cached, adaptation.evaluate_runs),
}


def evaluators(spec: Spec) -> list[Evaluator]:
    return [EVALUATORS[name] for name in spec.derived]


def measured_lines(spec: Spec, configs: list[RunSettings], command: str) -> list[str]:
    """For `repro list`: how many of the source runs each derived result is measured for."""
    return [f"{evaluator.what} measured for {sum(map(evaluator.cached, configs))} of {len(configs)} "
            f"(`{command}` measures those of done runs)" for evaluator in evaluators(spec)]


def evaluate_derived(spec: Spec, smoke: bool, seeds: int | None, patterns: list[str], jobs: int) -> Iterator[str]:
    """Measure every derived result of `spec` for each finished source run it names (`--only`
    patterns as `repro run` takes them; cached entries reused, stale ones redone), `jobs` source runs
    at a time; one line per source run."""
    found = evaluators(spec)
    configs = [c for c in expand(spec, smoke=smoke, seeds=seeds) if named(c, patterns)] if found else []
    for evaluator in found:
        for config, out in evaluator.evaluate_runs(configs, jobs):
            what = f"{evaluator.what} in {out}" if out is not None else \
                "skipped: its training run is not done or has no policy.zip"
            yield f"{evaluator.results.name}  {config.figure}/{config.name}: {what}"

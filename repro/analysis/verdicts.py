"""Each claim of repro/data/claims.toml judged under one profile: its reward checks on the training
curves, its behaviour checks on the replays, and the combined verdict, from the best evidence there is
(complete full runs; full runs with a seed per curve, provisional; complete smoke runs, 'smoke only')."""

from dataclasses import dataclass, field

from repro.analysis import behaviour_checks, judge, reward_checks
from repro.analysis.claims import Claim, ClaimsFile, load_claims
from repro.analysis.judge import FAILS, NOT_REPRODUCED, CheckResult
from repro.analysis.replay import curve_name
from repro.analysis.results import FigureData, FigureRanges, FigureRuns, load_figure, load_replays
from repro.harness.cache import run_key
from repro.harness.spec import LITERAL, expand, load_spec

NOT_YET_RUN, SMOKE_ONLY = "not yet run", "smoke only"
PROVISIONALLY = "provisionally "


@dataclass
class ClaimResult:
    """A claim under one profile: its parts' checks and verdicts, and where the numbers come from."""

    claim: Claim
    profile: str
    source: str
    checks: list[CheckResult] = field(default_factory=list)
    reward: str | None = None
    behaviour: str | None = None
    combined: str = NOT_YET_RUN
    sensitivity: dict[float, str] = field(default_factory=dict)  # the combined verdict at scaled margins
    missing: list[str] = field(default_factory=list)
    commits: set[str] = field(default_factory=set)

    def part(self, name: str) -> list[CheckResult]:
        return [c for c in self.checks if c.part == name]


class Loader:
    """Figures loaded once per report, keyed (figure, smoke, profile)."""

    def __init__(self) -> None:
        self.cache: dict[tuple[str, bool, str], FigureData] = {}

    def __call__(self, figure: str, smoke: bool, profile: str) -> FigureData:
        key = (figure, smoke, profile)
        if key not in self.cache:
            self.cache[key] = load_figure(load_spec(figure, profile), smoke)
        return self.cache[key]


def checks_of(claim: Claim, data: dict[str, FigureData], claims: ClaimsFile,
              behaviour: bool = True) -> list[CheckResult]:
    """Every check of a claim on the figures' data (keyed by the claim file's figure names)."""
    s = claims.settings
    numbers = {f: reward_checks.curves(d, s.early_fraction) for f, d in data.items() if isinstance(d, FigureRuns)}
    out: list[CheckResult] = []
    for check in claim.reward:
        if check.kind == "gain":
            if set(check.figures) <= set(data):  # across figures: it waits for all of them
                out += reward_checks.gain_is_larger(check, {f: numbers[f] for f in check.figures}, claims)
            continue
        for f in (f for f in check.figures if f in data):
            if check.kind == "learned":
                out += reward_checks.gaits_learned_within_budget(check, data[f].figure, data[f], numbers[f], claims)
            else:
                out += reward_checks.compare_pairs(check, data[f].figure, numbers[f], claims)
    for check in claim.behaviour:
        for f in (f for f in check.figures if f in data):
            d = data[f]
            if check.kind == "ranges":
                out += behaviour_checks.ranges_feasible_and_narrower(check, d, claims)
            elif behaviour:
                out += behaviour_checks.curves_beyond_bound(check, d.figure, d, load_replays(d.figure, d),
                                                            claims)
    return out


def _finish(result: ClaimResult, checks: list[CheckResult], factors: list[float], prefix: str = "") -> ClaimResult:
    result.checks = checks
    parts = {name: judge.verdict(c.outcome for c in checks if c.part == name) for name in ("reward", "behaviour")}
    result.reward, result.behaviour = parts["reward"], parts["behaviour"]
    result.combined = judge.combined(*parts.values())
    for factor in factors:
        scaled = [judge.verdict(c.sensitivity[factor] for c in checks if c.part == name) for name in parts]
        result.sensitivity[factor] = judge.combined(*scaled)
    if prefix:
        result.reward, result.behaviour, result.combined = (None if v is None else prefix + v for v in
                                                           (result.reward, result.behaviour, result.combined))
        result.sensitivity = {f: prefix + v for f, v in result.sensitivity.items()}
    return result


def _final_failures(checks: list[CheckResult], full: dict[str, FigureData]) -> list[CheckResult]:
    """Failing checks no missing run can change: on a figure whose runs are all complete, or a count over
    measured seeds (Fig. 12: a measured seed without a range stays without one)."""
    complete = {d.figure for d in full.values() if d.complete}
    return [c for c in checks if c.outcome == FAILS and (c.figure in complete or c.bound is None)]


def _where(checks: list[CheckResult], full: dict[str, FigureData]) -> str:
    """The complete figures, or the measured gaits of an incomplete one, that failing checks come from."""
    complete = {d.figure for d in full.values() if d.complete}
    parts: dict[str, set[str]] = {}
    for c in checks:
        parts.setdefault(c.figure or "", set())
        if c.figure not in complete:
            parts[c.figure or ""].add(c.what.split(" ")[0])
    return ", ".join(f"{f} ({', '.join(sorted(g))})" if g else f for f, g in sorted(parts.items()))


def judge_claim(claim: Claim, load: Loader, profile: str = LITERAL, claims: ClaimsFile | None = None) -> ClaimResult:
    """The claim's verdicts under `profile` from the best evidence there is."""
    claims = claims or load_claims()
    factors = claims.settings.sensitivity
    full = {f: load(f, False, profile) for f in claim.figures}
    missing = [f"{d.figure}: {item}" for d in full.values() for item in d.missing]
    commits = {c for d in full.values() for c in d.commits}
    if all(d.complete for d in full.values()):
        return _finish(ClaimResult(claim, profile, "full runs", missing=missing, commits=commits),
                       checks_of(claim, full, claims), factors)
    if all(d.usable for d in full.values()):
        result = _finish(ClaimResult(claim, profile, "full runs, incomplete: provisional", missing=missing,
                                     commits=commits), checks_of(claim, full, claims), factors, PROVISIONALLY)
        final = _final_failures(result.checks, full)
        if final:  # every check must hold: one that no missing run can change is final
            result.combined = NOT_REPRODUCED
            result.source = f"full runs, incomplete, but {_where(final, full)} complete and failing: final"
        return result
    judgeable = {f: d for f, d in full.items() if d.complete or isinstance(d, FigureRanges)}
    failing = _final_failures(checks_of(claim, judgeable, claims), full) if judgeable else []
    if failing:  # whatever another figure lacks
        result = _finish(ClaimResult(claim, profile, f"full runs, incomplete, but {_where(failing, full)} complete "
                                     "and failing: final", missing=missing, commits=commits), failing, factors)
        result.combined = NOT_REPRODUCED
        return result
    smoke = {f: load(f, True, profile) for f in claim.figures}
    if all(d.complete for d in smoke.values()):
        result = _finish(ClaimResult(claim, profile, "SHORTENED (smoke) runs", missing=missing,
                                     commits={c for d in smoke.values() for c in d.commits}),
                         checks_of(claim, smoke, claims, behaviour=False), factors)
        result.reward = result.behaviour = result.combined = SMOKE_ONLY
        result.sensitivity = dict.fromkeys(factors, SMOKE_ONLY)
        return result
    return ClaimResult(claim, profile, "none", missing=missing, sensitivity=dict.fromkeys(factors, NOT_YET_RUN))


def shared_runs(figure: str, profile: str) -> list[str]:
    """The curves of FIGURE_PROFILE whose every run is a literal run of FIGURE by key: the same runs,
    so not independent evidence."""
    if profile == LITERAL:
        return []
    literal = {run_key(c) for c in expand(load_spec(figure, LITERAL))}
    curves: dict[str, list[bool]] = {}
    for config in expand(load_spec(figure, profile)):
        curves.setdefault(curve_name(config), []).append(run_key(config) in literal)
    return [name for name, same in curves.items() if all(same)]


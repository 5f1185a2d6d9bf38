"""`repro report`: claim by claim, do our cached runs reproduce the paper? (REPORT.md + REPORT.csv)

What is judged and by which margins is repro/data/claims.toml; the three-way rule is
repro.analysis.judge; the checks are repro.analysis.reward_checks (training curves) and
behaviour_checks (replays); repro.analysis.verdicts picks the evidence. This module writes what they
decide, each claim beside its figures; every number comes from the caches through
repro.analysis.results, the readers the figures use. `repro report FIG` prints one training spec's
numbers instead, by its kind's summary (SUMMARIES).
"""

import csv
import io
from collections.abc import Callable

from repro import paths
from repro.analysis import behaviour_checks, intervals, profile_plot, reward_checks
from repro.analysis.claims import ClaimsFile, load_claims
from repro.analysis.curve_summary import curves_summary, figure_table, with_ci
from repro.analysis.judge import MARKS, UNDECIDED, CheckResult
from repro.analysis.online_summary import online_section, online_summary
from repro.analysis.results import FigureRuns
from repro.analysis.verdicts import ClaimResult, Loader, judge_claim, shared_runs
from repro.errors import ReproError
from repro.files import atomic_write_text
from repro.harness.cache import run_folders
from repro.harness.spec import LITERAL, Spec, load_profiles

ByProfile = dict[str, list[ClaimResult]]

# spec kind -> its numbers for `repro report FIG`, which prints them and leaves REPORT.md alone
SUMMARIES: dict[str, Callable[[Spec, bool], str]] = {"curves": curves_summary, "online": online_summary}


def _cell(text: str) -> str:
    """A markdown table cell: a '|' in it (as in |a - b|) would end the cell."""
    return text.replace("|", "\\|")


def _improvements(result: ClaimResult, load: Loader) -> list[str]:
    """rliable's probability of improvement of final rewards for each pair a claim compares."""
    rows = []
    for check in result.claim.reward:
        if check.kind != "compare" or check.quantity != "final":
            continue
        for f in check.figures:
            runs = load(f, False, result.profile)
            curves = reward_checks.curves(runs, load_claims().settings.early_fraction)
            for a, b in check.pairs:
                if a in curves and b in curves and len(curves[a].final) and len(curves[b].final):
                    x, y = curves[a].final, curves[b].final
                    p = intervals.probability_of_improvement(x, y)
                    rows.append(f"| {runs.figure} | P({a} > {b}) | "
                                f"{with_ci(p, intervals.probability_of_improvement_ci(x, y), 'bootstrap')} |")
    if not rows:
        return []
    return ["| figure | probability of improvement (final reward) | value |", "|---|---|---|", *rows, ""]


# --- writing -------------------------------------------------------------------------------------

def _check_line(c: CheckResult, most: int) -> str:
    sens = ", ".join(f"x{f:g}: {o}" for f, o in c.sensitivity.items())
    seeds = c.seeds_text(most) if c.outcome == UNDECIDED else ""
    extra = "; ".join(x for x in (seeds, c.note if c.note and c.note != seeds else "") if x)
    return f"- [{MARKS[c.outcome]}] **{c.outcome}** {c.part}: {_cell(c.text())} (margins {sens}){f'. {extra}' if extra else ''}"


def _what_decides(result: ClaimResult, most: int) -> str:
    """For an undecided claim: what its undecided checks need, together (the most seeds any needs,
    longer runs, replays)."""
    if UNDECIDED not in result.combined:
        return ""
    seeds, needs = [], []
    for c in (c for c in result.checks if c.outcome == UNDECIDED):
        if "censored" in c.note:
            needs.append("longer runs")
        elif "neither curve rises" in c.note:
            needs.append("curves that rise (steps to a threshold)")
        elif c.estimate is None:
            needs.append("replays" if "replay" in c.note else "runs")
        elif c.interval is None:
            needs.append("2+ seeds")
        else:
            seeds.append(c.seeds or most + 1)
    if seeds:  # every check must be decided: the one that needs the most seeds sets the number
        needs.insert(0, f"{max(seeds)} seeds per curve" if max(seeds) <= most else f"more than {most} seeds per curve")
    return ", ".join(dict.fromkeys(needs))


def _figures_inline(result: ClaimResult, load: Loader) -> list[str]:
    """The claim's figures under its profile, and the performance profile of each compared figure."""
    out = []
    for f in result.claim.figures:
        data = load(f, False, result.profile)
        out.append(f"![{data.figure}]({data.figure}.png)")
        if profile_plot.profile_path(data.figure).is_file() and any(
                c.kind == "compare" and f in c.figures for c in result.claim.reward):
            out.append(f"![{data.figure} performance profile]({data.figure}{profile_plot.SUFFIX}.png)")
    return out + [""]


def _claim_section(result: ClaimResult, load: Loader, claims: ClaimsFile, heading: str) -> list[str]:
    most = claims.settings.most_seeds
    sens = ", ".join(f"x{f:g} margins: {v}" for f, v in result.sensitivity.items())
    out = [heading, "",
           f"- Verdicts: reward **{result.reward or 'no checks'}**, behaviour **{result.behaviour or 'no checks'}**, "
           f"combined **{result.combined}** (numbers from: {result.source}; {sens})", ""]
    out += _figures_inline(result, load)
    if result.checks:
        out += ["Checks:", ""] + [_check_line(c, most) for c in result.checks] + [""]
    if result.source != "none":
        out += _improvements(result, load)
    if result.missing:
        out += [f"Full runs not complete ({len(result.missing)}):", ""] + [f"- {m}" for m in result.missing] + [""]
    return out


def _shared_section(by_profile: ByProfile) -> list[str]:
    lines = []
    figures = dict.fromkeys(f for results in by_profile.values() for r in results for f in r.claim.figures)
    for profile in by_profile:
        for f in figures:
            same = shared_runs(f, profile)
            if same:
                lines.append(f"- {f}_{profile}: {', '.join(same)} are the literal {f} runs (same run keys): "
                             "the same evidence, not an independent confirmation.")
    return ["## Runs shared across profiles", "", *(lines or ["- none"]), ""]


def _undecided_section(by_profile: ByProfile, most: int) -> list[str]:
    lines = ["## Undecided checks: what would decide them", "",
             "| claim | profile | check | seeds per curve (observed spread) |", "|---|---|---|---|"]
    for profile, results in by_profile.items():
        for r in results:
            for c in r.checks:
                if c.outcome == UNDECIDED:
                    lines.append(f"| {r.claim.number} | {profile} | {_cell(c.text())} | {_cell(c.seeds_text(most))} |")
    return lines + [""]


def _markdown(by_profile: ByProfile, figures: list[FigureRuns], load: Loader, sections: list[str] = (),
              made_with: list[str] = ()) -> str:
    """REPORT.md: summary, rules, claims, each compared figure's numbers, then `sections` (lines)."""
    claims = load_claims()
    others = [p for p in by_profile if p != LITERAL]
    commits = sorted({c for rs in by_profile.values() for r in rs for c in r.commits})
    d = claims.degrees
    out = [
        "# Claims report: do our runs reproduce the paper?",
        "",
        "Written by `repro report` from the run cache (results/) and the replays (results/replays/) by the checks "
        "and margins of repro/data/claims.toml; no number is typed by hand. Commit(s) of the runs used: "
        + (", ".join(commits) or "none") + ".",
        *(f"Runs made with other library versions than this machine's: {label}." for label in made_with),
        "",
        "## Summary",
        "",
        "| # | claim | " + " | ".join(f"{p}: reward | {p}: behaviour | {p}: combined | {p}: undecided until"
                                     for p in by_profile) + " |",
        "|---|---|" + "---|---|---|---|" * len(by_profile),
    ]
    most = claims.settings.most_seeds
    for i, result in enumerate(by_profile[LITERAL]):
        cells = "".join(f" {r.reward or '-'} | {r.behaviour or '-'} | **{r.combined}** | {_what_decides(r, most)} |"
                        for r in (by_profile[p][i] for p in by_profile))
        out.append(f"| {result.claim.number} | {_cell(result.claim.text)} |{cells}")
    if others:
        profiles = load_profiles()
        out += ["", "Profiles: the paper as written (literal) and "
                + "; ".join(f"the {p} profile ({profiles[p].description}; repro/data/profiles.toml)" for p in others)
                + "."]
    out += [
        "",
        "## Rules (repro/data/claims.toml)",
        "",
        f"- Margins from the paper's words, one rule for every check: \"the same\" |a - b| <= {d.same:g} x |ref|; a plain "
        f"comparative (\"lower\", \"higher\") a - b beyond {d.plain:g}; \"much\", \"far\", \"notably\" beyond {d.much:g} x "
        "|ref|; ref is the compared curve's own seed mean of the quantity. Behaviour checks compare a replay measure "
        "with a fixed number (claims.toml says which and why).",
        f"- Intervals: {claims.settings.level:.0%} t interval of a mean, Welch's t interval of a difference "
        "(Welch-Satterthwaite for a contrast of more curves), over seeds; tests/test_intervals.py measures their "
        "coverage at 3, 5 and 10 seeds. IQM and probability of improvement: rliable's definitions with "
        "stratified-bootstrap CIs, shown as description (at 3 seeds they are as narrow as the seeds' range).",
        "- Three outcomes: holds (interval on the claimed side of the bound, or inside the margin), fails (wholly on "
        "the other side), undecided (otherwise; the seeds per curve its spread suggests would decide it, or 'longer "
        "runs' when a seed never reached a threshold). Steps to threshold use the compared curve's own threshold "
        f"(its first logged reward + {claims.settings.threshold_fraction:g} x its own rise).",
        "- A part (reward, behaviour) is reproduced when every check holds, not reproduced when any fails, undecided "
        "otherwise; combined: the same rule over the parts. Each verdict is also given with every margin halved and "
        "doubled. Full runs with a seed per curve but not all: 'provisionally'; a check failing on a complete figure "
        "is final. Shortened runs: 'smoke only'.",
        "",
    ]
    out += _shared_section(by_profile)
    out += _undecided_section(by_profile, claims.settings.most_seeds)
    out += ["## Claims", ""]
    for i, result in enumerate(by_profile[LITERAL]):
        claim = result.claim
        out += [f"### Claim {claim.number}: {claim.text}", "", f"- Paper: {claim.paper}", ""]
        for p in by_profile:
            out += _claim_section(by_profile[p][i], load, claims, f"#### Claim {claim.number}, {p} profile")
    if figures:
        out += ["## Numbers per figure", ""]
        for runs in figures:
            out += figure_table(runs, claims.settings.early_fraction) + behaviour_checks.behaviour_table(runs)
    out += sections
    return "\n".join(out).rstrip() + "\n"


def _csv(by_profile: ByProfile) -> str:
    handle = io.StringIO()
    writer = csv.writer(handle, lineterminator="\n")
    writer.writerow(["claim", "profile", "combined", "reward", "behaviour", "source", "part", "check", "estimate",
                     "ci_low", "ci_high", "bound", "outcome", "at_half_margin", "at_double_margin", "seeds_needed",
                     "note"])
    for profile, results in by_profile.items():
        for r in results:
            head = [r.claim.number, profile, r.combined, r.reward or "", r.behaviour or "", r.source]
            for c in r.checks or [None]:
                if c is None:
                    writer.writerow(head + [""] * 11)
                    continue
                ci = c.interval or ("", "")
                writer.writerow(head + [c.part, c.what, "" if c.estimate is None else c.estimate, *ci,
                                        "" if c.bound is None else c.bound.text(), c.outcome,
                                        c.sensitivity.get(0.5, ""), c.sensitivity.get(2.0, ""),
                                        c.seeds if c.seeds is not None else "", c.note])
    return handle.getvalue()


def figure_summary(spec: Spec, smoke: bool = False) -> str:
    """A training spec's numbers by its kind's summary: for studies, which no claim judges."""
    if spec.kind not in SUMMARIES:
        kinds = " and ".join(f"'{kind}'" for kind in SUMMARIES)
        raise ReproError(f"{spec.path}: kind '{spec.kind}'; `repro report FIG` summarises specs of kind {kinds} "
                         "(the ones that train); `repro report` alone judges the derived figures' claims")
    return SUMMARIES[spec.kind](spec, smoke)


def judged_profiles() -> list[str]:
    """The literal profile, and every other profile with a run folder of a claim's figure."""
    figures = {f for claim in load_claims().claims for f in claim.figures}
    return [p for p in load_profiles() if p == LITERAL or any(run_folders(f"{f}_{p}") for f in figures)]


def _compared(load: Loader) -> list[FigureRuns]:
    """The full-run curves figures loaded for the claims, in order, each once."""
    return [d for (f, smoke, p), d in load.cache.items() if not smoke and isinstance(d, FigureRuns) and d.usable]


def write_report() -> None:
    """Judge every claim from the caches; write each compared figure's performance profile, REPORT.md and
    REPORT.csv into paths.figures_dir()."""
    claims, load = load_claims(), Loader()
    by_profile = {p: [judge_claim(c, load, p, claims) for c in claims.claims] for p in judged_profiles()}
    out_dir = paths.figures_dir()
    out_dir.mkdir(parents=True, exist_ok=True)
    if not any(r.commits for rs in by_profile.values() for r in rs) and (out_dir / "REPORT.md").is_file():
        # after a code change every cached run is stale until retrained: keep the report judged before
        print(f"no current run for any claim (all missing or stale: `repro status`); kept {out_dir / 'REPORT.md'}")
        return
    compared = {f for c in claims.claims for check in c.reward if check.kind == "compare" for f in check.figures}
    figures = _compared(load)
    for runs in figures:
        if runs.figure.split("_")[0] in compared and len(runs.groups) > 1:
            profile_plot.write_profile(runs, reward_checks.curves(runs, claims.settings.early_fraction))
    made_with = sorted({label for data in load.cache.values() for label in getattr(data, "made_with", ())})
    atomic_write_text(out_dir / "REPORT.md", _markdown(by_profile, figures, load, online_section(), made_with))
    atomic_write_text(out_dir / "REPORT.csv", _csv(by_profile))
    for profile, rs in by_profile.items():
        for r in rs:
            print(f"claim {r.claim.number}{'' if profile == LITERAL else f' ({profile} profile)'}: {r.combined} "
                  f"(reward {r.reward or '-'}, behaviour {r.behaviour or '-'}; {r.source})")
    print(f"wrote {out_dir / 'REPORT.md'} and {out_dir / 'REPORT.csv'}")


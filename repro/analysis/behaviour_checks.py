"""Behaviour checks of the claims file on replays (results/replays/), and Fig. 12's adaptation ranges.

A figure's replays (read by repro.analysis.results.load_replays) come from results/replays/<figure>_v2.csv
where `repro replay FIG --behaviour` wrote it (several episodes per policy from varied starts,
deterministic and with the policy's own noise; the checks use the deterministic ones), else from the
single-episode <figure>.csv (one deterministic episode from the fixed start, distance along x).
Figures whose policies are not committed have only the single-episode file. A row counts only if the
replay's .json names the run with the key it has.
"""

import numpy as np

from repro.analysis import adaptation
from repro.analysis.claims import REPLAY_ONLY, BehaviourCheck, ClaimsFile
from repro.analysis.judge import Bound, CheckResult, Contrast, judged, number_text, undecided
from repro.analysis.measures import MEASURES
from repro.analysis.results import FigureRanges, FigureRuns, Group, Replays, load_replays
from repro.sim.robots import load_robot

PART = "behaviour"


def motion(group: Group) -> str:
    """A curve's motion: its gait's name after its robot's (torsion_biped_walk -> walk)."""
    config = group.configs[0]
    return config.gait.removeprefix(f"{config.robot}_")


def _groups_named(runs: FigureRuns, name: str) -> list[Group]:
    return [g for g in runs.groups if g.label == name or (runs.curve_by == "gait" and motion(g) == name)]


def episode_value(row: dict[str, str], check: BehaviourCheck) -> float:
    """One replayed episode's measure, or the check's `fallen_counts_as` if the episode ended in a fall."""
    if check.fallen_counts_as is not None and row.get("fell") == "True":
        return check.fallen_counts_as
    return float(row[check.measure])


def curves_beyond_bound(check: BehaviourCheck, figure: str, runs: FigureRuns, replays: Replays | None,
                        claims: ClaimsFile) -> list[CheckResult]:
    """Each named curve's seed mean of the measure (a seed: the mean of its replayed episodes) against
    the check's fixed bound, by the three-way rule over seeds."""
    s, out = claims.settings, []
    for name in check.curves:
        groups = _groups_named(runs, name)
        what = f"{figure} {name}: {check.measure}"
        if not groups:
            continue  # a figure without this curve (fig9 has no walk): the check is about the other figure
        if replays is None:
            out.append(undecided(PART, what, check.words, f"no replay of {figure} (results/replays/)", s.sensitivity,
                                 figure))
            continue
        group = groups[0]
        values, lacking = [], False
        for config in group.configs:
            rows = replays.episodes.get(config.name, [])
            if rows and check.measure not in rows[0]:
                lacking = True
            elif rows and all(r[check.measure] != "" for r in rows):
                values.append(float(np.mean([episode_value(r, check) for r in rows])))
        sources = "; ".join(dict.fromkeys(replays.source_of[c.name] for c in group.configs
                                          if c.name in replays.source_of)) or "no replay of these runs"
        if lacking:
            out.append(undecided(PART, what, check.words, f"{sources}: no {check.measure} column, replay the figure "
                                 "with --behaviour", s.sensitivity, figure))
            continue
        ff = next((rows for curve, rows in replays.feedforward.items() if curve.startswith(group.configs[0].gait + " ")),
                  None)
        beside = f"; feedforward alone {number_text(float(np.mean([float(r[check.measure]) for r in ff])))}" if ff and \
            check.measure in ff[0] else ""
        stale = sum(c.name in replays.stale for c in group.configs)
        stale_note = f"; {stale} replayed runs are other runs than the cached ones (keys differ): not used" \
            if stale else ""
        note = f"{len(values)} of {len(group.configs)} seeds replayed{stale_note}; {sources}{beside}"
        if not values:
            out.append(undecided(PART, what, check.words, note, s.sensitivity, figure))
            continue
        contrast = Contrast((np.array(values),), (1.0,))
        out.append(judged(PART, what, check.words, contrast, Bound(check.side, check.bound, check.bound), s.level,
                          s.most_seeds, s.sensitivity, note, figure))
    return out


def _width(low: float, high: float, feasible: bool) -> float:
    return float(np.log(high / low)) if feasible else 0.0


def ranges_feasible_and_narrower(check: BehaviourCheck, data: FigureRanges, claims: ClaimsFile) -> list[CheckResult]:
    """Every measured gait, knob and seed has a range (low <= 1 <= high, low < high): a count, it holds or
    fails seed by seed (undecided while a gait's sources are not all measured); and the biped's wide motions'
    mean ln(high / low) exceeds the narrow ones' (a contrast of the gaits' seed means, Welch-Satterthwaite)."""
    s, out, figure = claims.settings, [], data.figure
    for gait in data.gaits:
        for knob in adaptation.KNOBS:
            mine = [r for r in data.ranges if r.gait == gait and r.knob == knob]
            ok = sum(r.feasible for r in mine)
            what = f"{gait} {knob}: {ok} of {len(mine)} measured seeds have a feasible range"
            result = "fails" if ok < len(mine) else "holds" if mine and gait not in data.unmeasured else "undecided"
            note = "" if result != "undecided" else "sources not all measured"
            out.append(CheckResult(PART, what, check.words, float(ok), None, None, result,
                                   dict.fromkeys(s.sensitivity, result), None, note, figure))
    widths: dict[str, np.ndarray] = {}
    for gait in data.gaits:
        seeds = sorted({r.seed for r in data.ranges if r.gait == gait})
        if seeds:
            widths[gait] = np.array([np.mean([_width(r.low, r.high, r.feasible) for r in data.ranges
                                              if r.gait == gait and r.seed == seed]) for seed in seeds])
    robot_of = {r.gait: r.robot for r in data.ranges}
    bipeds = {g: g.removeprefix(f"{robot_of[g]}_") for g in widths if len(load_robot(robot_of[g]).feet) == 2}
    wide = [widths[g] for g, m in bipeds.items() if m in check.wide]
    narrow = [widths[g] for g, m in bipeds.items() if m in check.narrow]
    what = f"ln-width {' & '.join(check.wide)} minus {' & '.join(check.narrow)}"
    if len(wide) < len(check.wide) or len(narrow) < len(check.narrow):
        return out + [undecided(PART, what, check.words, "not every motion has a measured range", s.sensitivity,
                                figure)]
    weights = [1 / len(wide)] * len(wide) + [-1 / len(narrow)] * len(narrow)
    contrast = Contrast(tuple(wide + narrow), tuple(weights))
    bound = Bound("above", claims.degrees.model_dump()[check.degree])
    return out + [judged(PART, what, check.words, contrast, bound, s.level, s.most_seeds, s.sensitivity,
                         figure=figure)]


def behaviour_table(runs: FigureRuns) -> list[str]:
    """A figure's replays as REPORT.md tabulates them beside its rewards: per curve (and each gait's
    feedforward alone) the seed mean of every measure its replay file has."""
    replays = load_replays(runs.figure, runs)
    if replays is None or not replays.episodes:
        return []
    every = [r for rows in (*replays.episodes.values(), *replays.feedforward.values()) for r in rows]
    names = [m for m in (*MEASURES, *REPLAY_ONLY) if all(m in r and r[m] != "" for r in every)]

    def cells(rows_by_seed: list[list[dict[str, str]]]) -> str:
        return " | ".join(number_text(float(np.mean([np.mean([float(r[m]) for r in rows]) for rows in rows_by_seed])))
                          for m in names)

    lines = [f"Replays of {runs.figure} ({'; '.join(dict.fromkeys(replays.source_of.values()))}), seed means of "
             "the deterministic episodes:", "", "| curve | seeds | " + " | ".join(names) + " |",
             "|---|---|" + "---|" * len(names)]
    for curve, rows in replays.feedforward.items():
        lines.append(f"| {curve} | - | {cells([rows])} |")
    for group in runs.groups:
        seeds = [replays.episodes[c.name] for c in group.configs if c.name in replays.episodes]
        if seeds:
            lines.append(f"| {group.label} | {len(seeds)} | {cells(seeds)} |")
    return lines + [""]

"""The `repro` command: parses, calls, prints. Nothing here imports the simulator unless a command
needs it, so `repro list` and `repro status` answer in a blink even on a busy machine.

A ReproError (bad spec, bad flag, unknown figure) prints its message and exits 2; Ctrl-C exits 130.
"""

import argparse
import fnmatch
import importlib
import os
import signal
import sys
from collections.abc import Iterable
from pathlib import Path
from types import ModuleType

from repro.errors import TRAINING_STACK, ReproError, user_os_error
from repro.harness.cache import (
    RunState,
    lock_holder,
    record_digests,
    remove_run,
    run_folders,
    run_state,
    stale_reason,
)
from repro.harness.elsewhere import environment_label, result_dir
from repro.harness.launch import BACKENDS, count_text, launch, live_progress
from repro.settings import RunSettings
from repro.harness.spec import Spec, expand, figure_names, load_spec


class _Parser(argparse.ArgumentParser):
    """argparse that raises ReproError (message + exit 2 via main) instead of exiting itself."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise ReproError(f"{self.prog}: {message} (see `{self.prog} --help`)")


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}")
    return value


def _lazy(module: str) -> ModuleType:
    """Import a command's module only when the command runs (plots, report, bench, render, ...)."""
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name != module:
            raise
        raise ReproError(f"this command needs {module}, which is not in this checkout yet") from None


# --- commands ------------------------------------------------------------------------------------

def _cmd_list(args: argparse.Namespace) -> int:
    """Each figure, its runs and their states; an invalid spec is reported and the rest still listed."""
    failed = False
    for figure in args.figures or figure_names():
        try:
            spec = load_spec(figure, args.profile)
        except ReproError as exc:
            print(f"repro: error: {exc}", file=sys.stderr)
            failed = True
            continue
        runs = {result_dir(run): run for run in expand(spec, smoke=args.smoke)}
        states = {folder: run_state(folder) for folder in runs}
        counts = _counts(states.values())
        print(f"{spec.figure:<6} {spec.kind:<10} {spec.title}")
        if spec.sources:
            print(f"       uses the runs of {', '.join(s.figure for s in spec.sources)}: {len(runs)} runs, {counts}")
            if spec.kind == "adaptation":  # what `repro plot` draws: ranges, measured from done runs
                measured = sum(map(_lazy("repro.analysis.adaptation").ranges_cached, runs.values()))
                command = f"repro run {figure}" + (f" --profile {args.profile}" if args.profile else "")
                print(f"       ranges measured for {measured} of {len(runs)} (`{command}` measures those of done runs)")
            continue
        print(f"       {count_text(len(runs), 'run')}: {counts}")
        for folder, run in runs.items():
            print(f"       {run.name:<44} {_describe(folder, states[folder])}{_elsewhere(folder)}"
                  f"{_failure(states[folder], '         ')}")
        for folder in run_folders(spec.figure):
            if folder not in runs:
                state = run_state(folder)
                print(f"       {folder.name:<44} {_describe(folder, state)}{_labels(folder, state)}"
                      f"{_failure(state, '         ')}")
    return 2 if failed else 0


def _counts(states: Iterable[RunState]) -> str:
    tally: dict[str, int] = {}
    for state in states:
        tally[state.state] = tally.get(state.state, 0) + 1
    return ", ".join(f"{n} {name}" for name, n in sorted(tally.items()))


def _describe(folder: Path, state: RunState) -> str:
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


def _failure(state: RunState, indent: str) -> str:
    """The error the last attempt recorded (a diverged run, a bug), on a line of its own."""
    return f"\n{indent}last attempt failed: {state.error}" if state.meta_status == "failed" and state.error else ""


def _stale(folder: Path, state: RunState) -> str | None:
    """Why the run is not this checkout's (other behaviour version, libraries, data, settings), or None."""
    return stale_reason(folder, state.config) if state.config is not None else None


def _labels(folder: Path, state: RunState) -> str:
    """[smoke] for CI-sized runs, [stale] for runs of other code, data or settings, [made elsewhere]
    for runs of other library versions (read as they are; `repro run` keeps them)."""
    labels = ["smoke"] if state.smoke else []
    if state.state == "done" and not state.verified:
        labels.append("unverified")  # finished before runs recorded digests: `repro status --record-digests`
    reason = _stale(folder, state)
    if reason:
        labels.append(f"stale: {reason}")
    return "".join(f"  [{label}]" for label in labels) + _elsewhere(folder)


def _elsewhere(folder: Path) -> str:
    label = environment_label(folder)
    return f"  [made elsewhere: {label}]" if label else ""


def _cmd_rekey(args: argparse.Namespace) -> int:
    moved = _lazy("repro.harness.rekey").rekey(dry_run=args.dry_run)
    for source, target in moved:
        print(f"{'would move' if args.dry_run else 'moved'}  {source.parent.name}/{source.name} -> {target.name}")
    print(f"{len(moved)} run(s) {'to re-key' if args.dry_run else 're-keyed'}; nothing retrained")
    return 0


def _cmd_status(args: argparse.Namespace) -> int:
    """Every run folder under results/, whether or not a spec still asks for it."""
    folders = run_folders()
    if args.record_digests:
        recorded = 0
        for folder in folders:
            try:
                recorded += record_digests(folder)
            except ReproError as exc:
                print(f"kept {folder.parent.name}/{folder.name} as it is: {exc}")
        print(f"recorded the digests of {count_text(recorded, 'done run')} that had none")
    if not folders:
        print("no runs under results/ yet")
    names = [f"{folder.parent.name}/{folder.name}" for folder in folders]
    width = max(map(len, names), default=0)  # one column whatever the figure or study name's length
    elsewhere = 0
    for name, folder in zip(names, folders):
        state = run_state(folder)
        elsewhere += environment_label(folder) is not None
        print(f"{name:<{width}}  {_describe(folder, state)}{_labels(folder, state)}{_failure(state, '    ')}")
    if elsewhere:
        print(f"environment: {elsewhere} of {len(folders)} run folders were made with other library versions than "
              "this machine's; every command reads them as they are and `repro run` keeps them "
              "(--retrain-elsewhere trains them here). `repro doctor` compares the two environments by the goldens.")
    elif folders:
        print("environment: every run here was made with this machine's library versions")
    return 0


def _cmd_doctor(args: argparse.Namespace) -> int:
    """This environment against the cache's: library versions, then the goldens run here and compared."""
    import tempfile

    golden = _lazy("repro.harness.golden")
    print(f"this environment: {golden.environment_text(golden.environment())}")
    for made, count in golden.cache_environments().items():
        print(f"the cache: {count} finished runs made with {made}")
    goldens, reference = golden.load(golden.GOLDENS_FILE), golden.load(golden.REFERENCE_FILE)
    print(f"the goldens: made with {golden.environment_text(reference['environment'])}")
    trainings = golden.can_train()
    with tempfile.TemporaryDirectory() as workdir:
        comparisons = golden.compare(golden.measure_all(Path(workdir), trainings), goldens, reference)
    for comparison in comparisons:
        if comparison.verdict != "identical":
            print(f"  {comparison.kind[:-1]} {comparison.text()}")
    verdict = golden.verdict(comparisons)
    identical = sum(c.verdict == "identical" for c in comparisons)
    worst = golden.largest(comparisons)
    largest = f"; the largest difference: {worst.case} {worst.what} by {worst.difference:.3g}" if worst else ""
    print(f"goldens: {verdict} ({identical} of {len(comparisons)} bit for bit{largest})")
    if not trainings:
        print(f"  trainings not compared: they need {', '.join(golden.TRAINING_NEEDS)}, not all installed here")
    return 1 if verdict == "different" else 0


def _add_profile(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--profile", metavar="NAME", help="a profile of deviations from the paper "
                        "(repro/data/profiles.toml; default: the spec's own, else literal)")


def _specs(figures: list[str], profile: str | None = None) -> list[Spec]:
    """The specs of FIG arguments (names, spec paths, or `all` alone), every one loaded and validated,
    under `profile` (default: each spec's own, else literal)."""
    if "all" in figures and len(figures) > 1:
        raise ReproError(f"'all' already names every figure; give it alone, not with {', '.join(f for f in figures if f != 'all')}")
    return [load_spec(figure, profile) for figure in (figure_names() if figures == ["all"] else figures)]


def _cmd_run(args: argparse.Namespace) -> int:
    if args.address is not None and args.backend != "ray":
        raise ReproError(f"--address {args.address} is a Ray cluster's address; it needs --backend ray")
    specs = _specs(args.figures, args.profile)  # all validated before anything runs
    configs: list[RunSettings] = []
    for spec in specs:
        if spec.sources:
            print(f"{spec.figure} uses the runs of {', '.join(s.figure for s in spec.sources)}")
        configs += expand(spec, smoke=args.smoke, seeds=args.seeds)
    configs = _only(configs, args.only, [*args.figures, *([f"--profile {args.profile}"] if args.profile else [])])
    hint = " ".join(["repro run", *args.figures, *(["--smoke"] if args.smoke else []),
                     *([f"--seeds {args.seeds}"] if args.seeds else []),
                     *(f"--only '{pattern}'" for pattern in args.only), f"--jobs {args.jobs}",
                     *([f"--backend {args.backend}"] if args.backend != "local" else []),
                     *([f"--address {args.address}"] if args.address else [])])
    options = {"address": args.address} if args.backend == "ray" else {}
    if args.no_train and (args.force or args.retrain_elsewhere):
        flag = "--force" if args.force else "--retrain-elsewhere"
        raise ReproError(f"--no-train trains nothing, so there is nothing for {flag} to retrain")
    code = launch(configs, jobs=args.jobs, force=args.force, backend=args.backend, resume_hint=hint,
                  backend_options=options, train=not args.no_train, retrain_elsewhere=args.retrain_elsewhere)
    for spec in specs:
        if spec.kind == "adaptation" and code in (0, 1):
            _evaluate_adaptation(spec, args.smoke, args.seeds, args.jobs, args.only)
    return code


def _only(configs: list[RunSettings], patterns: list[str], figures: list[str]) -> list[RunSettings]:
    """The runs named (as `repro list` names them) by one of the shell-style patterns; all without any.
    A pattern that names no run is an error, not a launch that silently trains nothing."""
    if not patterns:
        return configs
    for pattern in patterns:
        if not any(_named(config, [pattern]) for config in configs):
            raise ReproError(f"--only {pattern}: no run is named so (`repro list {' '.join(figures)}` "
                             "names the runs; * and ? match any text)")
    return [config for config in configs if _named(config, patterns)]


def _named(config: RunSettings, patterns: list[str]) -> bool:
    return not patterns or any(fnmatch.fnmatchcase(config.name, pattern) for pattern in patterns)


def _evaluate_adaptation(spec: Spec, smoke: bool, seeds: int | None, jobs: int, only: list[str]) -> None:
    """Fig. 12's ranges for every finished source run (cached by repro.analysis.adaptation; stale ones
    redone), `jobs` source runs at a time."""
    adaptation = _lazy("repro.analysis.adaptation")
    sources = [config for config in expand(spec, smoke=smoke, seeds=seeds) if _named(config, only)]
    for config, out in adaptation.evaluate_runs(sources, jobs):
        what = f"ranges in {out}" if out is not None else "skipped: its training run is not done or has no policy.zip"
        print(f"adaptation  {config.figure}/{config.name}: {what}", flush=True)


def _cmd_clean(args: argparse.Namespace) -> int:
    figure = load_spec(args.figure, args.profile).figure
    removed = 0
    for folder in run_folders(figure):
        state = run_state(folder)
        if ((args.smoke and not state.smoke) or (args.partial and state.state == "done")
                or (args.stale and not _stale(folder, state))):
            continue
        try:
            remove_run(folder)
        except ReproError as exc:
            print(f"kept {folder.name}: {exc}")
            continue
        removed += 1
        print(f"removed {folder}")
    adaptation = load_spec(args.figure, args.profile).kind == "adaptation"
    if adaptation:  # its outputs are range folders, not runs
        for folder in _lazy("repro.analysis.adaptation").range_folders(orphans_only=args.stale):
            if (args.smoke and "_smoke-" not in folder.name) or args.partial:
                continue
            remove_run(folder)  # renamed away first, as a run folder: a crash midway leaves no half folder
            removed += 1
            print(f"removed {folder}")
    print(f"{figure}: removed {removed} {'range' if adaptation else 'run'} folder(s)")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    plots = _lazy("repro.analysis.plots")
    for spec in _specs(args.figures, args.profile):
        plots.plot_figure(spec, smoke=args.smoke)  # it reports what it wrote and what it left out
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    report = _lazy("repro.analysis.report")
    if not args.figures:
        if args.smoke:
            raise ReproError("--smoke goes with FIG (one spec's smoke runs); `repro report` alone judges full and smoke runs")
        report.write_report()
        return 0
    for spec in _specs(args.figures, args.profile):
        print(report.figure_summary(spec, smoke=args.smoke) + "\n")
    return 0


def _cmd_init(args: argparse.Namespace) -> int:
    from repro import paths

    folder = (args.dir or Path.cwd()).resolve()
    written = paths.init_workspace(folder)
    specs = [p for p in written if p.suffix == ".toml" and p.parent != folder]
    for path in [*([folder / "experiments"] if specs else []), *(p for p in written if p not in specs)]:
        print(f"wrote {path}{f'/ ({len(specs)} specs)' if path.name == 'experiments' else ''}")
    if not written:
        print(f"{folder} is a repro workspace already; nothing written")
        return 0
    print(f"{folder} is a repro workspace: cd there, then `repro list`, `repro run fig7 --smoke`")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    return _lazy("repro.bench").main(args.quick) or 0


def _cmd_gait_list(args: argparse.Namespace) -> int:
    feedforward = _lazy("repro.sim.feedforward")
    print(f"{'gait':<20} {'robot':<7} {'period':>8}  default reward")
    for name in feedforward.gait_names():
        gait = feedforward.load_gait(name)
        print(f"{name:<20} {gait.robot:<7} {gait.period_s:>7.2f}s  {gait.reward}")
    return 0


def _cmd_gait_show(args: argparse.Namespace) -> int:
    print(f"wrote {_lazy('repro.analysis.gait_plot').show_gait(args.name, args.out)}")
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    evaluate = _lazy("repro.analysis.evaluate")
    episodes = evaluate.evaluate(args.gait, args.policy, args.episodes, args.noise, args.max_steps, args.std, args.kb)
    k_b = args.kb if args.kb is not None else evaluate.UNTRAINED["k_b"]
    what = (f"policy {args.policy}" if args.policy is not None else
            f"the untrained policy (INL, k_b {k_b:g})" if args.noise else "feedforward only (k_b = 0)")
    actions = ("deterministic actions" if not args.noise else
               f"exploration noise of std {args.std:g}" if args.std is not None else "exploration noise as in training")
    print(f"{args.gait}: {what}, {actions}; reward terms: sum (mean per step)")
    print(evaluate.table(episodes))
    return 0


def _cmd_replay(args: argparse.Namespace) -> int:
    replay = _lazy("repro.analysis.replay")
    specs = _specs(args.figures, args.profile)
    if args.figures == ["all"]:
        specs = [spec for spec in specs if spec.kind == "curves"]
    for spec in specs:  # all checked before the first replay
        if spec.kind == "online":
            raise ReproError(f"{spec.path}: kind 'online': its policies learned on one robot that is never reset; "
                             "film one with `repro render GAIT --policy RUN/policy.zip --seconds 3.3 [--mp4]`")
        replay.check_replayable(spec)
        replay.check_nothing_lost(spec, expand(spec, smoke=args.smoke), args.smoke, args.noise, args.behaviour)
    if args.behaviour:
        replay.behaviour_command(specs, args.smoke, args.episodes)
        return 0
    for spec in specs:
        actions = "exploration noise, the policy's own std" if args.noise else "deterministic: the policy's mean"
        print(f"{spec.figure}{' (SHORTENED smoke runs)' if args.smoke else ''}: each policy replayed ({actions}), "
              "and each gait's feedforward alone", flush=True)
        replays, missing = replay.replay_figure(spec, args.smoke, args.episodes or 1, args.noise,
                                                say=lambda line: print(f"  {line}", flush=True))
        for line in replay.summary(replays):
            print(line)
        for name in missing:
            print(f"not replayed: {name}")
        print(f"wrote {replay.write(spec, replays, args.smoke, args.noise)}")
    return 0


def _cmd_probe(args: argparse.Namespace) -> int:
    probe = _lazy("repro.analysis.probe")
    result = probe.probe(probe.find_run(args.figure, args.run, args.smoke))
    print(f"{result.config.figure}/{result.config.name}: the first PPO update, after each Adam step "
          f"(change, KL and clip measured on the whole first rollout)")
    print(probe.table(result))
    print(f"wrote {probe.write(result)}")
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    animation = "gif" if args.gif else "mp4" if args.mp4 else None
    for path in _lazy("repro.analysis.render").render(args.gait, args.policy, args.out, animation, args.seconds):
        print(f"wrote {path}")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    print(f"wrote {_lazy('repro.rl.export').export(args.source, args.out)} (load it with torch.jit.load)")
    return 0


# --- parser --------------------------------------------------------------------------------------

UNTRUSTED = " A policy.zip is a pickle: loading one runs any code it carries, so load only your own runs' or trusted ones."

def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="repro", description="Reproduce 'instruction learning' (Ye et al.): train, cache, plot.")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = commands.add_parser("init", help="make a folder a workspace: experiments/ (the paper's specs), "
                            "a README and the repro.toml marker")
    p.add_argument("dir", nargs="?", type=Path, metavar="DIR", help="the folder (default: the current one)")
    p.set_defaults(handler=_cmd_init)

    p = commands.add_parser("list", help="figures, their runs and each run's state")
    p.add_argument("figures", nargs="*", metavar="FIG", help="figure names or spec files (default: all figures)")
    p.add_argument("--smoke", action="store_true", help="the specs' shortened [smoke] runs")
    _add_profile(p)
    p.set_defaults(handler=_cmd_list)

    p = commands.add_parser("run", help="train a figure's runs (cached runs are skipped, partial ones resumed)")
    p.add_argument("figures", nargs="+", metavar="FIG", help="figure name (fig5), path of a spec file, or all")
    p.add_argument("--smoke", action="store_true", help="the spec's shortened [smoke] version (CI size)")
    p.add_argument("--seeds", type=_positive, metavar="N", help="seeds 0..N-1 instead of the spec's count")
    p.add_argument("--only", action="append", default=[], metavar="PATTERN",
                   help="only the runs whose names (as `repro list` shows them) match, e.g. 'IML*_s1' "
                        "(shell-style; repeat for several)")
    p.add_argument("--jobs", type=_positive, default=os.cpu_count() or 1, metavar="N",
                   help="runs trained at once, one process each (default: %(default)s = CPU count)")
    p.add_argument("--force", action="store_true", help="retrain runs even if cached")
    p.add_argument("--retrain-elsewhere", action="store_true", help="train here the runs done with other library "
                   "versions (kept and read as they are otherwise); they stay beside this environment's")
    p.add_argument("--no-train", action="store_true", help="train nothing: take the cached runs and copies of "
                   "identical finished runs of other figures; an adaptation figure (fig12) measures the source "
                   "runs already done")
    p.add_argument("--backend", choices=sorted(BACKENDS), default="local", help="where workers run (default: local)")
    p.add_argument("--address", metavar="ADDR", help="with --backend ray: the cluster's head (auto, HOST:PORT, "
                   "ray://HOST:PORT; default: a local Ray instance), see docs/ray.md")
    _add_profile(p)
    p.set_defaults(handler=_cmd_run)

    p = commands.add_parser("status", help="every run folder under results/: state, smoke, stale, corrupt files, "
                            "made with other library versions, short curves, files whose sha256 differs from the one their run recorded")
    p.add_argument("--record-digests", action="store_true",
                   help="first record in each done run's meta.json that has none the sha256 of its curve.csv and "
                        "policy.zip as they are now (once, for runs finished before runs recorded them)")
    p.set_defaults(handler=_cmd_status)

    p = commands.add_parser("doctor", help="this environment against the cache's: the golden rollouts and trainings "
                            "run here, identical, within tolerance (the largest difference) or different (exit 1)")
    p.set_defaults(handler=_cmd_doctor)

    p = commands.add_parser("rekey", help="move runs keyed before behaviour versions (at the code they match) "
                            "to their behaviour-version keys, without retraining")
    p.add_argument("--dry-run", action="store_true", help="only say what would move")
    p.set_defaults(handler=_cmd_rekey)
    p = commands.add_parser("clean", help="delete a figure's run folders (runs in progress are kept)")
    p.add_argument("figure", metavar="FIG", help="figure name or path of a spec file")
    p.add_argument("--partial", action="store_true", help="only runs that are not done")
    p.add_argument("--smoke", action="store_true", help="only smoke runs")
    p.add_argument("--stale", action="store_true",
                   help="only runs of other code, data or settings (git history keeps committed ones); runs made "
                        "with other library versions are kept: every command reads them")
    _add_profile(p)
    p.set_defaults(handler=_cmd_clean)

    p = commands.add_parser("plot", help="draw a figure from cached runs")
    p.add_argument("figures", nargs="+", metavar="FIG", help="figure name (fig5), path of a spec file, or all")
    p.add_argument("--smoke", action="store_true", help="plot the smoke runs (labelled as such)")
    _add_profile(p)
    p.set_defaults(handler=_cmd_plot)

    p = commands.add_parser(
        "report", help="write the report comparing results with the paper; with FIG, print one spec's numbers",
        description="Without FIG: judge the paper's claims from the cache into REPORT.md and REPORT.csv. With FIG "
                    "(figure names or spec paths, studies too): print each one's final rewards and steps to "
                    "threshold per curve, and every curve against the first, with 95% CIs over seeds; "
                    "REPORT.md is left alone.")
    p.add_argument("figures", nargs="*", metavar="FIG", help="figure name (fig5), path of a spec file, or all")
    p.add_argument("--smoke", action="store_true", help="with FIG: the shortened [smoke] runs")
    _add_profile(p)
    p.set_defaults(handler=_cmd_report)

    p = commands.add_parser("bench", help="measure training speed on this machine")
    p.add_argument("--quick", action="store_true", help="a short measurement")
    p.set_defaults(handler=_cmd_bench)

    gait = commands.add_parser("gait", help="feedforward gaits: list them or plot one")
    gait_commands = gait.add_subparsers(dest="gait_command", metavar="ACTION", parser_class=_Parser, required=True)
    p = gait_commands.add_parser("list", help="each gait's robot, period and default reward")
    p.set_defaults(handler=_cmd_gait_list)
    p = gait_commands.add_parser("show", help="plot a gait's reference joint angles")
    p.add_argument("name", metavar="NAME")
    p.add_argument("--out", type=Path, metavar="PATH", help="output file (default: under paper_figures/)")
    p.set_defaults(handler=_cmd_gait_show)

    p = commands.add_parser("evaluate", help="replay a gait (feedforward only, or a policy): episode length, "
                            "return and each reward term")
    p.add_argument("gait", metavar="GAIT")
    p.add_argument("--policy", type=Path, metavar="PATH", help="a policy.zip (default: feedforward only)." + UNTRUSTED)
    p.add_argument("--episodes", type=_positive, default=1, metavar="N", help="episodes, reset seeds 0..N-1 "
                   "(default: %(default)s)")
    p.add_argument("--noise", action="store_true", help="actions drawn as training explores, not the mean")
    p.add_argument("--std", type=float, metavar="S", help="with --noise and no --policy: the exploration std "
                   "(default: the initial std of repro/data/ppo.toml)")
    p.add_argument("--kb", type=float, metavar="K", help="with --noise and no --policy: the feedback bound k_b "
                   "(default: 0.5, as the figures' INL runs start)")
    p.add_argument("--max-steps", type=_positive, metavar="N", help="episode length limit (default: the env's 1000)")
    p.set_defaults(handler=_cmd_evaluate)

    p = commands.add_parser("replay", help="replay every finished policy of a figure and each gait's feedforward "
                            "alone: episode length, return, distance (results/replays/)",
                            description="Replay every finished policy of a figure and each gait's feedforward alone." +
                            UNTRUSTED + " A run's policy.zip whose sha256 differs from the one its run recorded is "
                            "never loaded.")
    p.add_argument("figures", nargs="+", metavar="FIG", help="curves figures or spec files ('all': every curves figure)")
    p.add_argument("--smoke", action="store_true", help="the spec's shortened runs (labelled as such)")
    p.add_argument("--episodes", type=_positive, metavar="N",
                   help="episodes per policy, reset seeds 0..N-1 (default: 1; with --behaviour, claims.toml's; "
                        "the start is deterministic without --behaviour, so more only differ with --noise)")
    p.add_argument("--noise", action="store_true", help="actions drawn as training explores, not the mean")
    p.add_argument("--behaviour", action="store_true",
                   help="the behaviour replays the report judges: per policy N episodes (default: repro/data/"
                        "claims.toml [replays]) deterministic and with its own noise, from varied starts, beside "
                        "the feedforward alone (results/replays/FIG_v2.csv)")
    _add_profile(p)
    p.set_defaults(handler=_cmd_replay)

    p = commands.add_parser("probe", help="a run's first PPO update, step by step: how far each Adam step moves "
                            "the policy (mean action, KL, samples outside the clip range) and the gradient norms")
    p.add_argument("figure", metavar="FIG", help="figure name or path of a spec file")
    p.add_argument("run", metavar="RUN", help="a run of that figure, as `repro list` names it (INL_kb0.5_biped_jump_s0)")
    p.add_argument("--smoke", action="store_true", help="a run of the spec's [smoke] version")
    p.set_defaults(handler=_cmd_probe)

    p = commands.add_parser("render", help="render a gait, driven by its feedforward or a trained policy")
    p.add_argument("gait", metavar="GAIT")
    p.add_argument("--policy", type=Path, metavar="PATH", help="a policy.zip (default: feedforward only)." + UNTRUSTED)
    p.add_argument("--out", type=Path, metavar="FILE", help="the filmstrip PNG (default: "
                   "paper_figures/render_GAIT.png); the animation goes beside it")
    p.add_argument("--seconds", type=float, metavar="S", help="the filmstrip's span after the settle (default: one "
                   "gait cycle); e.g. 3.3 for an online policy's episode (fig16)")
    kind = p.add_mutually_exclusive_group()
    kind.add_argument("--gif", action="store_true", help="an animated GIF")
    kind.add_argument("--mp4", action="store_true", help="an MP4 video")
    p.set_defaults(handler=_cmd_render)

    p = commands.add_parser("export", help="a trained policy as a TorchScript actor (observation -> action) "
                            "that loads with torch alone",
                            description="Write a trained policy as a TorchScript actor that loads with torch alone." +
                            UNTRUSTED)
    p.add_argument("source", type=Path, metavar="RUN_FOLDER_OR_POLICY_ZIP", help="a run folder or a policy.zip." + UNTRUSTED)
    p.add_argument("--out", type=Path, metavar="FILE", help="output file, a .pt (default: policy.pt beside the "
                   "policy.zip); an existing file is replaced only if it is an export")
    p.set_defaults(handler=_cmd_export)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    try:
        args = parser.parse_args(argv)
        if not hasattr(args, "handler"):
            parser.print_help(sys.stderr)
            return 2
        code = args.handler(args)
        sys.stdout.flush()  # a reader that left (`repro list | head`) is seen here, not at interpreter exit
        return code
    except BrokenPipeError:
        # stdout points at the closed pipe: aim it at /dev/null so that the exit's own flush is silent
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    except ReproError as exc:
        print(f"repro: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except ModuleNotFoundError as exc:
        if exc.name not in TRAINING_STACK:
            raise
        print(f"repro: error: this command loads or trains a policy, which needs {exc.name}; an install that only "
              f"reads the cache has none: pip install -c constraints.txt {' '.join(TRAINING_STACK.values())}",
              file=sys.stderr)
        return 2
    except OSError as exc:  # the machine's failure (a full disk, a permission), not the code's: exit 2 with a hint
        message = user_os_error(exc)
        if message is None:
            raise
        print(f"repro: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("repro: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

"""The `repro` command: parses, calls, prints. Nothing here imports the simulator unless a command
needs it, so `repro list` and `repro status` answer in a blink even on a busy machine.

A ReproError (bad spec, bad flag, unknown figure) prints its message and exits 2; Ctrl-C exits 130.
"""

import argparse
import os
import signal
import sys
from pathlib import Path

from repro.errors import TRAINING_STACK, ReproError, user_os_error
from repro.harness.launch import BACKENDS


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


# --- commands ------------------------------------------------------------------------------------

def _cmd_list(args: argparse.Namespace) -> int:
    """Each figure, its runs and their states; an invalid spec is reported and the rest still listed."""
    from repro.analysis.derived import measured_lines
    from repro.harness.listing import figure_lines
    from repro.harness.spec import figure_names, load_spec

    failed = False
    for figure in args.figures or figure_names():
        try:
            spec = load_spec(figure, args.profile)
        except ReproError as exc:
            print(f"repro: error: {exc}", file=sys.stderr)
            failed = True
            continue
        command = f"repro run {figure}" + (f" --profile {args.profile}" if args.profile else "")
        for line in figure_lines(spec, args.smoke, lambda runs: measured_lines(spec, runs, command)):
            print(line)
    return 2 if failed else 0


def _cmd_status(args: argparse.Namespace) -> int:
    """Every run folder under results/, whether or not a spec still asks for it."""
    from repro.harness.cache import record_digests, run_folders
    from repro.harness.launch import count_text
    from repro.harness.listing import status_lines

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
    for line in status_lines(folders):
        print(line)
    return 0


def _cmd_doctor(args: argparse.Namespace) -> int:
    """This environment against the cache's: library versions, then the goldens run here and compared."""
    import tempfile

    from repro.harness import golden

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


def _cmd_run(args: argparse.Namespace) -> int:
    from repro.analysis.derived import evaluate_derived
    from repro.harness.launch import launch
    from repro.harness.selection import load_specs, select_runs
    from repro.harness.spec import expand

    if args.address is not None and args.backend != "ray":
        raise ReproError(f"--address {args.address} is a Ray cluster's address; it needs --backend ray")
    if args.no_train and (args.force or args.retrain_elsewhere):
        flag = "--force" if args.force else "--retrain-elsewhere"
        raise ReproError(f"--no-train trains nothing, so there is nothing for {flag} to retrain")
    specs = load_specs(args.figures, args.profile)  # all validated before anything runs
    configs = []
    for spec in specs:
        if spec.sources:
            print(f"{spec.figure} uses the runs of {', '.join(s.figure for s in spec.sources)}")
        configs += expand(spec, smoke=args.smoke, seeds=args.seeds)
    configs = select_runs(configs, args.only, [*args.figures, *([f"--profile {args.profile}"] if args.profile else [])])
    hint = " ".join(["repro run", *args.figures, *(["--smoke"] if args.smoke else []),
                     *([f"--seeds {args.seeds}"] if args.seeds else []),
                     *(f"--only '{pattern}'" for pattern in args.only), f"--jobs {args.jobs}",
                     *([f"--backend {args.backend}"] if args.backend != "local" else []),
                     *([f"--address {args.address}"] if args.address else [])])
    options = {"address": args.address} if args.backend == "ray" else {}
    code = launch(configs, jobs=args.jobs, force=args.force, backend=args.backend, resume_hint=hint,
                  backend_options=options, train=not args.no_train, retrain_elsewhere=args.retrain_elsewhere)
    if code in (0, 1):  # what is measured from the trained runs: of every finished one, cached or redone
        for spec in specs:
            for line in evaluate_derived(spec, args.smoke, args.seeds, args.only, args.jobs):
                print(line, flush=True)
    return code


def _cmd_clean(args: argparse.Namespace) -> int:
    from repro.harness.clean import clean, removed_text
    from repro.harness.spec import load_spec

    spec = load_spec(args.figure, args.profile)
    removed = []
    for folder, kept in clean(spec, partial=args.partial, smoke=args.smoke, stale_only=args.stale):
        if kept is None:
            removed.append(folder)
        print(f"removed {folder}" if kept is None else f"kept {folder.name}: {kept}")
    print(removed_text(spec, removed))
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from repro.analysis import plots
    from repro.harness.selection import load_specs

    for spec in load_specs(args.figures, args.profile):
        plots.plot_figure(spec, smoke=args.smoke)  # it reports what it wrote and what it left out
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from repro.analysis import report
    from repro.harness.selection import load_specs

    if not args.figures:
        if args.smoke:
            raise ReproError("--smoke goes with FIG (one spec's smoke runs); `repro report` alone judges full and smoke runs")
        report.write_report()
        return 0
    for spec in load_specs(args.figures, args.profile):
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
    from repro import bench

    return bench.main(args.quick) or 0


def _cmd_gait_list(args: argparse.Namespace) -> int:
    from repro.sim import feedforward

    print(f"{'gait':<20} {'robot':<7} {'period':>8}  default reward")
    for name in feedforward.gait_names():
        gait = feedforward.load_gait(name)
        print(f"{name:<20} {gait.robot:<7} {gait.period_s:>7.2f}s  {gait.reward}")
    return 0


def _cmd_gait_show(args: argparse.Namespace) -> int:
    from repro.analysis.gait_plot import show_gait

    print(f"wrote {show_gait(args.name, args.out)}")
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from repro.analysis import evaluate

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
    from repro.analysis import replay
    from repro.harness.selection import load_specs
    from repro.harness.spec import expand

    specs = load_specs(args.figures, args.profile)
    if args.figures == ["all"]:
        specs = [spec for spec in specs if spec.not_replayable() is None]
    for spec in specs:  # all checked before the first replay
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
    from repro.analysis import probe

    result = probe.probe(probe.find_run(args.figure, args.run, args.smoke))
    print(f"{result.config.figure}/{result.config.name}: the first PPO update, after each Adam step "
          f"(change, KL and clip measured on the whole first rollout)")
    print(probe.table(result))
    print(f"wrote {probe.write(result)}")
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    animation = "gif" if args.gif else "mp4" if args.mp4 else None
    from repro.analysis.render import render

    for path in render(args.gait, args.policy, args.out, animation, args.seconds):
        print(f"wrote {path}")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from repro.rl.export import export

    print(f"wrote {export(args.source, args.out)} (load it with torch.jit.load)")
    return 0


# --- parser --------------------------------------------------------------------------------------

UNTRUSTED = " A policy.zip is a pickle: loading one runs any code it carries, so load only your own runs' or trusted ones."


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="repro", description="Reproduce 'instruction learning' (Ye et al.): train, cache, plot.")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    _add_cache_commands(commands)
    _add_figure_commands(commands)
    _add_tool_commands(commands)
    return parser


def _add_cache_commands(commands: argparse._SubParsersAction) -> None:
    """The workspace and the run cache: init, list, run, status, doctor, clean."""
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

    p = commands.add_parser("clean", help="delete a figure's run folders (runs in progress are kept)")
    p.add_argument("figure", metavar="FIG", help="figure name or path of a spec file")
    p.add_argument("--partial", action="store_true", help="only runs that are not done")
    p.add_argument("--smoke", action="store_true", help="only smoke runs")
    p.add_argument("--stale", action="store_true",
                   help="only runs of other code, data or settings (git history keeps committed ones); runs made "
                        "with other library versions are kept: every command reads them")
    _add_profile(p)
    p.set_defaults(handler=_cmd_clean)


def _add_figure_commands(commands: argparse._SubParsersAction) -> None:
    """What is read from the cache: plot, report."""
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


def _add_tool_commands(commands: argparse._SubParsersAction) -> None:
    """Gaits, single policies and the machine: bench, gait, evaluate, replay, probe, render, export."""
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

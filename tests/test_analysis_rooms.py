"""The analysis layer in three rooms: reading results (repro.analysis.results), drawing figures and
judging claims. Judging reads through the reading module and never reaches drawing code, except the
report drawing the performance profiles it embeds; a spec's kind picks its reader, drawer and summary
from one table each, and no module but the kind's own compares `spec.kind` with a kind's name."""

import ast

import pytest

from repro.analysis import plots, report, results
from repro.errors import ReproError
from repro.harness.spec import KINDS, load_spec
from repro.paths import PACKAGE_DIR

ANALYSIS = PACKAGE_DIR / "analysis"
READING = {"results"}
DRAWING = {"plots", "figure_parts", "curve_plot", "online_plot", "range_plot", "snapshot_plot", "profile_plot"}
JUDGING = {"judge", "verdicts", "reward_checks", "behaviour_checks", "claims", "measures", "report", "curve_summary",
           "online_summary"}
EMBEDS_A_FIGURE = {("report", "profile_plot")}  # REPORT.md shows the performance profiles it draws
OWN_MODULES = {"curves": {"curve_plot", "curve_summary"}, "online": {"online_plot", "online_summary"},
               "adaptation": {"range_plot"}, "snapshots": {"snapshot_plot"}}


def analysis_imports(module: str) -> set[str]:
    """The repro.analysis modules `module` imports, at any depth of its code (lazy imports too)."""
    found = set()
    for node in ast.walk(ast.parse((ANALYSIS / f"{module}.py").read_text())):
        if isinstance(node, ast.ImportFrom) and node.module == "repro.analysis":
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("repro.analysis."):
            found.add(node.module.split(".")[2])
        elif isinstance(node, ast.Import):
            found |= {a.name.split(".")[2] for a in node.names if a.name.startswith("repro.analysis.")}
    return found


def reached(module: str, skip: set[tuple[str, str]] = frozenset()) -> set[str]:
    """Every analysis module `module` reaches by imports, leaving out the edges in `skip`."""
    seen, todo = set(), [module]
    while todo:
        for target in analysis_imports(todo.pop()) - seen:
            if (module, target) not in skip and (ANALYSIS / f"{target}.py").is_file():
                seen.add(target)
                todo.append(target)
    return seen


def test_the_rooms_name_existing_modules() -> None:
    for name in READING | DRAWING | JUDGING:
        assert (ANALYSIS / f"{name}.py").is_file(), name


@pytest.mark.parametrize("module", sorted(READING))
def test_reading_reaches_no_drawing_and_no_judging(module: str) -> None:
    # measures: what an episode measures, which the evaluators the ranges come from compute too
    assert not reached(module) & (DRAWING | JUDGING - {"measures"})


@pytest.mark.parametrize("module", sorted(JUDGING))
def test_judging_reaches_no_drawing_but_the_figures_the_report_embeds(module: str) -> None:
    assert not reached(module, EMBEDS_A_FIGURE) & DRAWING
    assert "plots" not in analysis_imports(module)


def test_report_reaches_drawing_only_through_the_performance_profile() -> None:
    assert reached("report") & DRAWING == {"profile_plot", "figure_parts"}


def kind_comparisons(source: str) -> set[str]:
    """The kinds' names that the code compares `spec.kind` with (==, !=, in, not in)."""
    names = set()
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Compare):
            continue
        sides = [node.left, *node.comparators]
        if not any(isinstance(s, ast.Attribute) and s.attr == "kind" and isinstance(s.value, ast.Name)
                   and s.value.id == "spec" for s in sides):
            continue
        for side in sides:
            constants = side.elts if isinstance(side, ast.Tuple | ast.List | ast.Set) else [side]
            names |= {c.value for c in constants if isinstance(c, ast.Constant) and c.value in KINDS}
    return names


@pytest.mark.parametrize("module", sorted(READING | DRAWING | JUDGING))
def test_only_a_kinds_own_module_compares_spec_kind_with_its_name(module: str) -> None:
    for kind in kind_comparisons((ANALYSIS / f"{module}.py").read_text()):
        assert module in OWN_MODULES[kind], f"{module} switches on spec.kind == {kind!r}"


def test_the_kind_tables_cover_the_kinds() -> None:
    assert set(plots.DRAWERS) == set(KINDS)
    assert set(results.LOADERS) == set(KINDS) - {"snapshots"}  # a filmstrip is drawn from a policy, not read
    assert set(report.SUMMARIES) == {"curves", "online"}  # the kinds that train


def test_the_comparison_finder_sees_a_kind_switch() -> None:
    """The test above cannot pass by finding nothing."""
    switch = ('def f(spec):\n    if spec.kind == "curves":\n        return 1\n'
              '    return spec.kind in ("online", "adaptation") or spec.kind != "gait"\n')
    assert kind_comparisons(switch) == {"curves", "online", "adaptation"}


def test_repro_report_fig_on_a_kind_without_numbers_says_which_kinds_have_them(repro_main) -> None:
    done = repro_main("report", "fig12")
    assert done.returncode == 2
    assert "kind 'adaptation'; `repro report FIG` summarises specs of kind 'curves' and 'online'" in done.stderr


def test_reading_a_kind_without_results_names_the_kinds_with_them() -> None:
    with pytest.raises(ReproError, match=r"fig10.toml: kind 'snapshots' has no results to read; kinds with results: "
                                         r"curves, adaptation, online"):
        results.load_figure(load_spec("fig10"), smoke=False)

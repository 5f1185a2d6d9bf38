"""Specs of kind 'curves': the grid gaits x methods x k_b x variants x seeds of training runs, whose
learning curves a figure draws."""

from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from repro.errors import ReproError
from repro.harness.spec.base import PlotTable, SpecFile, run_name
from repro.harness.spec.fields import (
    DEFAULT_SEEDS,
    DEFAULT_SMOKE_SEEDS,
    EACH_GIVES_RUNS,
    FULL_CHECKPOINT_EVERY,
    IML_K_B,
    IML_METHODS,
    METHODS,
    Gait,
    JointRatios,
    KbValue,
    Mix,
    Robot,
    RunNamePart,
    Seeds,
    Steps,
    each_once,
    gait_names_allowed,
    gaits_of,
    some,
)
from repro.harness.spec.profiles import LITERAL, load_profiles
from repro.harness.spec.ppo import PPO_FILE, PpoOverrides, load_ppo_defaults, merge_ppo, one_update, short_of_one_update
from repro.schema import Table
from repro.settings import RunSettings
from repro.sim.action import ACTION_ORIGINS, K_B_RANGE, OBSERVATIONS

CURVE_BY = ("method", "k_b", "gait", "variant")
# the panels `[plot] panels` may list (drawn top to bottom in its order), each with the SeedCurve
# field it draws and its y-axis label; repro/analysis/plots.py draws from this table alone
PLOT_PANELS: dict[str, tuple[str, str]] = {
    "reward": ("reward", "reward per episode"),
    "episode_length": ("ep_len", "episode length (steps)"),
}
# A spec without [smoke] gets this one, the block every paper spec writes out: two PPO updates of
# 1024 steps from one env (a 1000-step episode ends in every smoke run, so no NaN curve rows).
DEFAULT_SMOKE: dict[str, Any] = {"steps": 2048, "seeds": 1, "ppo": {"buffer_size": 1024, "batch_size": 256, "n_envs": 1}}
PPO_OVER_DEFAULTS = f"PPO settings over those of {PPO_FILE.name}"
K_B_LIST = f"a non-empty list of numbers in [{K_B_RANGE[0]}, {K_B_RANGE[1]}]"


class CurvesPlotTable(PlotTable):
    """[plot] of a curves spec: what one curve is, and the panels drawn."""

    curve_by: Literal[CURVE_BY] | None = None
    panels: Annotated[list[Literal[tuple(PLOT_PANELS)]], some(f"a non-empty list of {', '.join(PLOT_PANELS)}"),
                      each_once("each value is one panel")] | None = None


class SmokeTable(Table):
    """[smoke]: the CI-sized version of a curves spec: same grid, fewer steps and seeds, smaller PPO batches."""

    steps: Steps
    seeds: Seeds = DEFAULT_SMOKE_SEEDS
    ppo: PpoOverrides = PpoOverrides()


class VariantTable(PpoOverrides):
    """[variants.NAME]: PPO settings over the spec's [ppo], and the mix or action origin of its runs;
    one more grid axis, so that a study compares settings side by side (one curve per variant)."""

    reward: Mix | None = None  # a reward mix in place of the spec's (or the gait's)
    action_origin: Literal[ACTION_ORIGINS] | None = None  # for the spec's IML and IML-RO runs


class SeedsFor(Table):
    """One [[seeds_for]] table: the runs matching every selector it gives train seeds 0..seeds-1."""

    methods: Annotated[list[Literal[METHODS]], some(f"a non-empty list of {', '.join(METHODS)}")] | None = None
    k_b: Annotated[list[KbValue], some(K_B_LIST)] | None = None
    gaits: Annotated[list[Gait], some(gait_names_allowed)] | None = None
    variants: Annotated[list[str], some("a non-empty list of the spec's [variants.NAME] names")] | None = None
    profiles: Annotated[list[str], some("a non-empty list of profile names (repro/data/profiles.toml)")] | None = None
    seeds: Seeds

    def matches(self, method: str, k_b: float, gait: str, variant: str, profile: str) -> bool:
        """Whether a run is selected by every selector given (an IML run has no k_b: a k_b selector
        never selects it)."""
        return ((self.methods is None or method in self.methods)
                and (self.k_b is None or (method not in IML_METHODS and k_b in self.k_b))
                and (self.gaits is None or gait in self.gaits)
                and (self.variants is None or variant in self.variants)
                and (self.profiles is None or profile in self.profiles))


class CurvesSpec(SpecFile):
    """A spec of kind 'curves': the grid gaits x methods x k_b x variants x seeds of training runs."""

    kind: Literal["curves"]
    robot: Robot
    gaits: Annotated[list[Gait], some(gait_names_allowed), each_once(EACH_GIVES_RUNS)]
    methods: Annotated[list[Literal[METHODS]], some(f"a non-empty list of {', '.join(METHODS)}"),
                       each_once(EACH_GIVES_RUNS)]
    k_b: Annotated[list[KbValue], some(K_B_LIST), each_once(EACH_GIVES_RUNS)]  # filled in for IML_METHODS alone
    reward: Mix | None = None  # in place of each gait's
    steps: Steps  # at least one PPO update: checked when the full runs expand
    seeds: Seeds = DEFAULT_SEEDS
    seeds_for: list[SeedsFor] = Field([], description="tables [[seeds_for]] giving some curves more seeds")
    ppo: PpoOverrides = Field(PpoOverrides(), description=PPO_OVER_DEFAULTS)
    smoke: SmokeTable = SmokeTable.model_validate(DEFAULT_SMOKE)
    variants: Annotated[dict[RunNamePart, VariantTable], some(
        "one or more tables [variants.NAME] of PPO settings, e.g. [variants.bf16] with matmul_precision = 'bfloat16'")
    ] = Field({}, description="tables [variants.NAME] of PPO settings")
    plot: CurvesPlotTable = CurvesPlotTable()
    observation: Literal[OBSERVATIONS] = "paper"
    k_b_joints: JointRatios | None = None  # over every INL run's k_b

    @model_validator(mode="before")
    @classmethod
    def _k_b_for_iml_alone(cls, raw: Any) -> Any:
        """k_b may be left out when every method ignores it (a = a_fb); the runs record IML_K_B."""
        if not isinstance(raw, dict) or "k_b" in raw:
            return raw
        methods = raw.get("methods")
        if not isinstance(methods, list) or not methods or not all(m in METHODS for m in methods):
            return raw  # the methods are wrong, and said so
        bounded = [m for m in methods if m not in IML_METHODS]
        if bounded:
            raise ValueError(f"missing required key 'k_b': methods {', '.join(bounded)} bound their feedback by it; "
                             f"allowed: {K_B_LIST} (it may be left out only when every method is one of "
                             f"{', '.join(IML_METHODS)})")
        return {**raw, "k_b": [IML_K_B]}

    def settings(self) -> tuple[dict[str, Any], dict[str, Any], dict[str, tuple[dict[str, Any], dict[str, Any]]]]:
        """The merged PPO settings: the spec's, its smoke runs', each variant's and its smoke runs'."""
        ppo = merge_ppo(load_ppo_defaults(), self.ppo)
        variants = {name: merge_ppo(ppo, table) for name, table in self.variants.items()}
        return ppo, merge_ppo(ppo, self.smoke.ppo), {
            name: (settings, merge_ppo(settings, self.smoke.ppo)) for name, settings in variants.items()}

    @model_validator(mode="after")
    def _across_keys(self) -> "CurvesSpec":
        gaits_of(self.robot, "gaits", self.gaits)
        if self.plot.curve_by == "variant" and not self.variants:
            raise ValueError("[plot] key 'curve_by' = 'variant' but the spec has no [variants.NAME] tables; "
                             f"allowed: {', '.join(a for a in CURVE_BY if a != 'variant')}, or add [variants]")
        self._check_seeds_for()
        ppo, smoke_ppo, variants = self.settings()
        one_update("ppo", ppo)
        one_update("smoke.ppo", smoke_ppo)
        if short := short_of_one_update("steps", self.smoke.steps, smoke_ppo):
            raise ValueError(f"[smoke]: {short}")
        for name, (settings, smoke_settings) in variants.items():  # full steps against them: in runs()
            one_update(f"variants.{name}", settings)
            one_update("smoke.ppo", smoke_settings)
            if short := short_of_one_update("steps", self.smoke.steps, smoke_settings):
                raise ValueError(f"[smoke] with [variants.{name}]: {short}")
        return self

    def _check_seeds_for(self) -> None:
        """Each selector of [[seeds_for]] names values of the spec's own grid: a typo selects nothing."""
        for i, table in enumerate(self.seeds_for):
            for key, given, own in (("methods", table.methods, self.methods), ("k_b", table.k_b, self.k_b),
                                    ("gaits", table.gaits, self.gaits), ("variants", table.variants, list(self.variants)),
                                    ("profiles", table.profiles, list(load_profiles()))):
                stray = [value for value in given or () if value not in own]
                if stray:
                    raise ValueError(f"seeds_for[{i}]: key '{key}' has value {stray[0]!r}, which is not in the "
                                     f"spec's {key}; allowed: {', '.join(map(str, own)) or '(none: the spec has none)'}")

    def seed_count(self, method: str, k_b: float, gait: str, variant: str) -> int:
        """How many seeds a full run of this curve trains under the spec's profile: the largest count of
        the [[seeds_for]] tables selecting it, else `seeds`."""
        profile = self.profile or LITERAL
        return max((t.seeds for t in self.seeds_for if t.matches(method, k_b, gait, variant, profile)),
                   default=self.seeds)

    def _check_full_steps(self, ppo: dict[str, Any], variants: dict[str, tuple[dict[str, Any], dict[str, Any]]]) -> None:
        """Full-length runs of fewer steps than one PPO update are refused when they are asked for, not
        when the spec loads: a quick spec's `--smoke` runs train whatever its `steps`."""
        for where, settings in ((str(self.path), ppo),
                                *((f"{self.path}: [variants.{name}]", full) for name, (full, _) in variants.items())):
            if short := short_of_one_update("steps", self.steps, settings):
                raise ReproError(f"{where}: {short}")

    def runs(self, smoke: bool = False, seeds: int | None = None) -> list[RunSettings]:
        """The grid gaits x methods x k_b x variants x seeds. `seeds` overrides every seed count (seeds
        0..n-1); [smoke] runs take its `seeds` and ignore [[seeds_for]]. IML/IML-RO expand once per gait
        and seed with k_b recorded as IML_K_B, since their action is a = a_fb."""
        from repro.sim.feedforward import load_gait

        ppo, smoke_ppo, variants = self.settings()
        if not smoke:
            self._check_full_steps(ppo, variants)
        grid = {name: (full, small, self.variants[name]) for name, (full, small) in variants.items()} or \
            {"": (ppo, smoke_ppo, VariantTable())}
        profile = self.profile_settings()
        runs = []
        for paper_gait in self.gaits:
            gait = profile.gait(paper_gait)
            declared = load_gait(gait)
            reward = profile.reward(self.reward or declared.reward)
            for method in self.methods:
                for k_b in (IML_K_B,) if method in IML_METHODS else self.k_b:
                    for variant, (full, small, table) in grid.items():
                        settings = small if smoke else full
                        origin = (table.action_origin or profile.action_origin) if method in IML_METHODS \
                            else ACTION_ORIGINS[0]
                        count = seeds if seeds is not None else self.smoke.seeds if smoke \
                            else self.seed_count(method, k_b, paper_gait, variant)
                        runs += [RunSettings(
                            figure=self.figure, name=run_name(method, k_b, gait, seed, smoke, variant),
                            robot=declared.robot, gait=gait, method=method, k_b=k_b, reward=table.reward or reward,
                            steps=self.smoke.steps if smoke else self.steps, seed=seed, ppo=dict(settings),
                            smoke=smoke, checkpoint_every=settings["buffer_size"] if smoke else FULL_CHECKPOINT_EVERY,
                            variant=variant, action_origin=origin, profile=self.profile or LITERAL,
                            observation=self.observation,
                            k_b_joints={} if method in IML_METHODS else dict(self.k_b_joints or {}),
                        ) for seed in range(count)]
        return runs

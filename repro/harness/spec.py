"""Experiment specs (experiments/<figure>.toml) and their expansion into one RunSettings per run.

A spec is validated completely before anything runs, so a typo in the 18th k_b value fails in a
second, not after 17 minutes of training: every message names the file, the key, the bad value
and what is allowed. Specs, the PPO settings (repro/data/ppo.toml) and the profiles
(repro/data/profiles.toml) are declared as pydantic models here; repro/schema.py words their errors.
"""

import re
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any, Literal, get_args, get_origin

from pydantic import (
    AfterValidator,
    BeforeValidator,
    ConfigDict,
    Field,
    PlainValidator,
    ValidationInfo,
    create_model,
    model_validator,
)
from pydantic.fields import FieldInfo

from repro import paths
from repro.errors import ReproError
from repro.files import MAX_TIMESTEPS, safe_name
from repro.schema import Table, Text, Within, load_table, one_of
from repro.settings import RunSettings
from repro.sim.action import ACTION_ORIGINS, K_B_RANGE, OBSERVATIONS, feedback_ratio
from repro.sim.action import METHODS as ACTION_METHODS
from repro.tomlfile import closest, read_toml

PPO_FILE = paths.DATA_DIR / "ppo.toml"
PROFILES_FILE = paths.DATA_DIR / "profiles.toml"
LITERAL = "literal"  # the profile that is the paper as written
KINDS = ("curves", "adaptation", "snapshots", "online")
METHODS = tuple(ACTION_METHODS)
FEEDBACK_ONLY = tuple(m for m, method in ACTION_METHODS.items() if not method.uses_feedforward)  # a = a_fb: k_b
FEEDBACK_ONLY_K_B = 1.0  # plays no part, so these expand once per seed, recorded with k_b 1
CURVE_BY = ("method", "k_b", "gait", "variant")
# curves figures: the panels `[plot] panels` may list (drawn top to bottom in its order), each with
# the SeedCurve field it draws and its y-axis label; repro/analysis/plots.py draws from this table alone
PLOT_PANELS: dict[str, tuple[str, str]] = {
    "reward": ("reward", "reward per episode"),
    "episode_length": ("ep_len", "episode length (steps)"),
}
FULL_CHECKPOINT_EVERY = 100_000  # timesteps: at most ~100 s of work lost to a crash at ~1000 steps/s
DEFAULT_SEEDS = 3
DEFAULT_SMOKE_SEEDS = 1
VARIANT_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9.-]{0,31}")  # part of run folder names: no '_', '/' or spaces
MAX_SEEDS = 1000  # far beyond any study; a typo of 10**9 seeds must fail here, not hang expanding the grid
ONLINE_CHECKPOINT_EPISODES = 10  # at most ~1 simulated minute of learning lost to a crash
# A spec without [smoke] gets this one, the block every paper spec writes out: two PPO updates of
# 1024 steps from one env (a 1000-step episode ends in every smoke run, so no NaN curve rows).
DEFAULT_SMOKE: dict[str, Any] = {"steps": 2048, "seeds": 1, "ppo": {"buffer_size": 1024, "batch_size": 256, "n_envs": 1}}


# --- the PPO settings ------------------------------------------------------------------------------

def _not_normalised(normalise: bool) -> bool:
    if normalise:
        raise ValueError("false (observations are SI units; normalising them is not implemented)")
    return normalise


# Bounds that keep every setting within what torch, float32 and this kind of machine take (each far
# beyond any study): a value past them fails here, with its key, not as an allocation of terabytes,
# a float32 overflow or a run that diverges at once and is cached as a result.
MAX_WIDTH, MAX_LAYERS = 4096, 16  # a 4096 x 4096 layer is 64 MB of float32 weights, x4 with Adam and gradients
MAX_BUFFER = 2**20  # samples per update: ~51x the paper's; observations, actions and values fit in < 1 GB
MAX_ENVS = 128  # PyBullet worlds in one process (each ~20 MB); docs/performance.md measured 8-32
MAX_EPOCHS = 1000
MAX_SMOOTHING = 10_000  # curve rows in one smoothing window
LOG_STD_INIT_RANGE = (-10.0, 1.0)  # std e^-10 .. e: above it, exploration is noise on actions in [-1, 1]
# (and the divergence rule of repro/rl/train.py, log_std > 2, would stop the run at its first update)
LayerWidths = Annotated[list[Annotated[int, Within(1, MAX_WIDTH)]],
                        Field(min_length=1, max_length=MAX_LAYERS, description="hidden layer widths")]


class PpoSettings(Table):
    """repro/data/ppo.toml, every setting with its type and range (the file says why each value);
    each Literal lists the values repro/rl/train.py builds."""

    batch_size: Annotated[int, Within(2, MAX_BUFFER)]
    buffer_size: Annotated[int, Within(2, MAX_BUFFER)]
    learning_rate: Annotated[float, Within(1e-12, 1e3)]  # 1e3 diverges in one update; ~3e37 overflows torch's float
    ent_coef: Annotated[float, Within(0.0, 1.0)]  # the paper's 0.005; 1e300 overflows the loss
    clip_range: Annotated[float, Within(1e-12, 100.0)]  # the paper's 0.2; 1e308 overflows float32
    gae_lambda: Annotated[float, Within(0.0, 1.0)]
    n_epochs: Annotated[int, Within(1, MAX_EPOCHS)]
    actor_hidden: LayerWidths
    critic_hidden: LayerWidths
    gamma: Annotated[float, Within(0.0, 1.0)]
    lr_schedule: Literal["constant", "linear"]
    normalize_observations: Annotated[bool, AfterValidator(_not_normalised)]
    activation: Literal["tanh", "relu", "silu", "elu"]
    log_std_init: Annotated[float, Within(*LOG_STD_INIT_RANGE)]
    max_grad_norm: Annotated[float, Within(1e-12, 1e12)]  # ML-Agents' "no clip" is 1e9
    vf_coef: Annotated[float, Within(0.0, 1e3)]
    n_envs: Annotated[int, Within(1, MAX_ENVS)]
    adam_eps: Annotated[float, Within(1e-12, 1.0)]
    action_mean_scale: Annotated[float, Within(1e-3, 1e3)]
    ratio: Literal["joint", "per_dim"]
    value_loss: Literal["mse", "clipped_max"]
    entropy: Literal["sum", "mean"]
    advantage_norm: Literal["minibatch", "buffer"]
    matmul_precision: Literal["float32", "bfloat16"]


PPO_CHOICES: dict[str, tuple[Any, ...]] = {
    name: get_args(setting.annotation) for name, setting in PpoSettings.model_fields.items()
    if get_origin(setting.annotation) is Literal
}
# a spec's [ppo], [variants.NAME] and [smoke.ppo]: any of the settings, each over the one below it
PpoOverrides = create_model("PpoOverrides", __base__=Table, **{
    name: (setting.annotation, FieldInfo.merge_field_infos(setting, default=None))
    for name, setting in PpoSettings.model_fields.items()})


def load_ppo_defaults() -> dict[str, Any]:
    """repro/data/ppo.toml: the paper's PPO settings plus the ones it leaves out."""
    return load_table(PpoSettings, PPO_FILE).model_dump()


def merge_ppo(base: dict[str, Any], overrides: Table) -> dict[str, Any]:
    """`base` updated by the PPO settings a table gives."""
    return {**base, **overrides.model_dump(exclude_unset=True, include=set(PpoSettings.model_fields))}


def _one_update(table: str, ppo: dict[str, Any]) -> None:
    """Settings one PPO update can use; `table` is the one whose merge made them."""
    if ppo["batch_size"] > ppo["buffer_size"]:
        raise ValueError(f"[{table}] batch_size = {ppo['batch_size']} exceeds buffer_size = {ppo['buffer_size']}; "
                         "allowed: batch_size <= buffer_size (a minibatch is part of one update's samples)")
    if ppo["buffer_size"] % ppo["n_envs"]:
        raise ValueError(f"[{table}] buffer_size = {ppo['buffer_size']} is not a multiple of n_envs = "
                         f"{ppo['n_envs']}; allowed: buffer_size = n_steps * n_envs")


def _short_of_one_update(key: str, steps: int, ppo: dict[str, Any]) -> str:
    """What is wrong with `steps` training runs under `ppo`: fewer than one update ('' if nothing)."""
    buffer = ppo["buffer_size"]
    return f"key '{key}' = {steps} is less than one PPO update (buffer_size = {buffer}); allowed: >= {buffer}" \
        if steps < buffer else ""


# --- the keys of spec files ------------------------------------------------------------------------

def _not_blank(text: str) -> str:
    if not text.strip():
        raise ValueError("a non-empty string")
    return text


def _run_name_part(name: str) -> str:
    if not VARIANT_NAME.fullmatch(name):
        raise ValueError("a name of 1-32 letters, digits, '.' or '-', starting with a letter or digit (it becomes "
                         "part of run folder names)")
    return name


def _robot(name: str, info: ValidationInfo) -> str:
    """One of the robots; the context keeps it for the joint names below it."""
    from repro.sim.robots import robot_names

    info.context["robot"] = one_of(name, robot_names(), "robots")
    return name


def _gait(name: str) -> str:
    from repro.sim.feedforward import gait_names

    return one_of(name, gait_names(), "gaits")


def _mix(name: str) -> str:
    from repro.sim.rewards import mix_names

    return one_of(name, mix_names(), "reward mixes")


def _profile(name: str) -> str:
    return one_of(name, load_profiles(), f"profiles of {PROFILES_FILE.name}")


def _joint_or_kind(name: str, info: ValidationInfo) -> str:
    """A joint kind (hip_roll: every leg's) or a joint name of the spec's robot (repro.sim.robots.joint_ratios)."""
    from repro.sim.robots import load_robot

    robot = info.context.get("robot")
    if robot is None:  # the robot is wrong, and said so
        return name
    return one_of(name, load_robot(robot).joint_keys, f"joint kinds and joints of robot '{robot}'")


def _some(what: str | Callable[[], str]) -> BeforeValidator:
    """A list or table with something in it, else 'allowed: `what`'."""
    def check(value: Any) -> Any:
        if not value or not isinstance(value, (list, dict)):
            raise ValueError(what if isinstance(what, str) else what())
        return value
    return BeforeValidator(check)


def _each_once(why: str) -> AfterValidator:
    """A list with no value twice (`why` says why)."""
    def check(values: list[Any]) -> list[Any]:
        twice = next((v for i, v in enumerate(values) if v in values[:i]), None)
        if twice is not None:
            raise ValueError(f"each value once, not {twice!r} twice ({why})")
        return values
    return AfterValidator(check)


def _gait_names() -> str:
    from repro.sim.feedforward import gait_names

    return f"a non-empty list of {', '.join(gait_names())}"


Title = Annotated[str, AfterValidator(_not_blank)]
RunNamePart = Annotated[str, AfterValidator(_run_name_part)]
Robot = Annotated[str, AfterValidator(_robot)]
Gait = Annotated[str, AfterValidator(_gait)]
Mix = Annotated[str, AfterValidator(_mix)]
KbValue = Annotated[float, PlainValidator(feedback_ratio)]
Seeds = Annotated[int, Within(1, MAX_SEEDS)]
Steps = Annotated[int, Within(1, MAX_TIMESTEPS)]
JointRatios = Annotated[dict[Annotated[str, AfterValidator(_joint_or_kind)], KbValue], _some(
    "a table of joint kind or joint name = ratio, e.g. { hip_roll = 0.15 }")]
EACH_GIVES_RUNS = "each value gives runs of its own"
PPO_OVER_DEFAULTS = f"PPO settings over those of {PPO_FILE.name}"


class SpecFile(Table):
    """What every spec has: a title, and the profile it is run under (literal unless it says)."""

    title: Title
    profile: Annotated[str, AfterValidator(_profile)] | None = None


class SpecKind(Table):
    """A spec's `kind`, which decides the model of the rest."""

    model_config = ConfigDict(extra="ignore")
    kind: Literal[KINDS] = Field(description=f"one of {', '.join(KINDS)}")


class PlotTable(Table):
    """[plot] of an online spec: its curves' smoothing."""

    smoothing: Annotated[int, Within(1, MAX_SMOOTHING)] | None = None


class CurvesPlotTable(PlotTable):
    """[plot] of a curves spec: what one curve is, and the panels drawn."""

    curve_by: Literal[CURVE_BY] | None = None
    panels: Annotated[list[Literal[tuple(PLOT_PANELS)]], _some(f"a non-empty list of {', '.join(PLOT_PANELS)}"),
                      _each_once("each value is one panel")] | None = None


class SmokeTable(Table):
    """[smoke]: the CI-sized version of a curves spec: same grid, fewer steps and seeds, smaller PPO batches."""

    steps: Steps
    seeds: Seeds = DEFAULT_SMOKE_SEEDS
    ppo: PpoOverrides = PpoOverrides()


class VariantTable(PpoOverrides):
    """[variants.NAME]: PPO settings over the spec's [ppo], and the mix or action origin of its runs."""

    reward: Mix | None = None  # a reward mix in place of the spec's (or the gait's)
    action_origin: Literal[ACTION_ORIGINS] | None = None  # for the spec's IML and IML-RO runs


def _gaits_of(robot: str, key: str, gaits: list[str]) -> None:
    """Each gait's file valid and of `robot`."""
    from repro.sim.feedforward import gait_names, load_gait

    for gait in gaits:
        try:
            gait_robot = load_gait(gait).robot
        except ReproError as exc:
            raise ValueError(f"key '{key}' has value {gait!r}, whose gait file is invalid: {exc}") from None
        if gait_robot != robot:
            mine = [g for g in gait_names() if g.startswith(f"{robot}_")]
            raise ValueError(f"key '{key}' has value {gait!r}, a gait of robot '{gait_robot}', but robot = '{robot}'; "
                             f"allowed for '{robot}': {', '.join(mine) or 'see repro gait list'}")


class CurvesSpec(SpecFile):
    """A spec of kind 'curves': the grid gaits x methods x k_b x variants x seeds of training runs."""

    kind: Literal["curves"]
    robot: Robot
    gaits: Annotated[list[Gait], _some(_gait_names), _each_once(EACH_GIVES_RUNS)]
    methods: Annotated[list[Literal[METHODS]], _some(f"a non-empty list of {', '.join(METHODS)}"),
                       _each_once(EACH_GIVES_RUNS)]
    k_b: Annotated[list[KbValue], _some(f"a non-empty list of numbers in [{K_B_RANGE[0]}, {K_B_RANGE[1]}]"),
                   _each_once(EACH_GIVES_RUNS)] | None = None
    reward: Mix | None = None  # in place of each gait's
    steps: Steps  # at least one PPO update: checked when the full runs expand
    seeds: Seeds = DEFAULT_SEEDS
    ppo: PpoOverrides = Field(PpoOverrides(), description=PPO_OVER_DEFAULTS)
    smoke: SmokeTable = SmokeTable.model_validate(DEFAULT_SMOKE)
    variants: Annotated[dict[RunNamePart, VariantTable], _some(
        "one or more tables [variants.NAME] of PPO settings, e.g. [variants.bf16] with matmul_precision = 'bfloat16'")
    ] = Field({}, description="tables [variants.NAME] of PPO settings")
    plot: CurvesPlotTable = CurvesPlotTable()
    observation: Literal[OBSERVATIONS] = "paper"
    k_b_joints: JointRatios | None = None  # over every INL run's k_b

    def settings(self) -> tuple[dict[str, Any], dict[str, Any], dict[str, tuple[dict[str, Any], dict[str, Any]]]]:
        """The merged PPO settings: the spec's, its smoke runs', each variant's and its smoke runs'."""
        ppo = merge_ppo(load_ppo_defaults(), self.ppo)
        variants = {name: merge_ppo(ppo, table) for name, table in self.variants.items()}
        return ppo, merge_ppo(ppo, self.smoke.ppo), {
            name: (settings, merge_ppo(settings, self.smoke.ppo)) for name, settings in variants.items()}

    @model_validator(mode="after")
    def _across_keys(self) -> "CurvesSpec":
        _gaits_of(self.robot, "gaits", self.gaits)
        bounded = [m for m in self.methods if m not in FEEDBACK_ONLY]
        if self.k_b is None and bounded:  # fine if all its methods ignore it (a = a_fb), as IML and IML-RO do
            low, high = K_B_RANGE
            raise ValueError(f"missing required key 'k_b': methods {', '.join(bounded)} bound their feedback by it; "
                             f"allowed: a non-empty list of numbers in [{low}, {high}] (it may be left out only when "
                             f"every method is one of {', '.join(FEEDBACK_ONLY)})")
        if self.plot.curve_by == "variant" and not self.variants:
            raise ValueError("[plot] key 'curve_by' = 'variant' but the spec has no [variants.NAME] tables; "
                             f"allowed: {', '.join(a for a in CURVE_BY if a != 'variant')}, or add [variants]")
        ppo, smoke_ppo, variants = self.settings()
        _one_update("ppo", ppo)
        _one_update("smoke.ppo", smoke_ppo)
        if short := _short_of_one_update("steps", self.smoke.steps, smoke_ppo):
            raise ValueError(f"[smoke]: {short}")
        for name, (settings, smoke_settings) in variants.items():  # full steps against them: in expand
            _one_update(f"variants.{name}", settings)
            _one_update("smoke.ppo", smoke_settings)
            if short := _short_of_one_update("steps", self.smoke.steps, smoke_settings):
                raise ValueError(f"[smoke] with [variants.{name}]: {short}")
        return self


def _listed(value: Any) -> Any:
    """One figure name, or a non-empty list of them."""
    names = [value] if isinstance(value, str) else value
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise ValueError("a figure name or a list of figure names")
    return names


class DerivedSpec(SpecFile):
    """A spec of kind 'adaptation' or 'snapshots': it evaluates the policies its sources train."""

    kind: Literal["adaptation", "snapshots"]
    source: Annotated[list[str], BeforeValidator(_listed)]

    @model_validator(mode="before")
    @classmethod
    def _no_plot(cls, raw: Any) -> Any:
        """[plot]'s keys shape curves: accepted here, they would be silently ignored."""
        if isinstance(raw, dict) and "plot" in raw:
            raise ValueError(f"key 'plot' is not allowed in a spec of kind '{raw.get('kind')}' ([plot] with "
                             f"{', '.join(sorted(CurvesPlotTable.model_fields))} draws 'curves' figures); "
                             f"allowed keys: {', '.join(sorted(cls.model_fields))}")
        return raw


def _whole_control_steps(least: int) -> AfterValidator:
    """Seconds that are a whole number (at least `least`) of control steps."""
    def check(seconds: float) -> float:
        from repro.sim.robots import CONTROL_DT_S

        count = round(seconds / CONTROL_DT_S)
        if abs(count * CONTROL_DT_S - seconds) > 1e-9 or count < least:
            raise ValueError(f"a whole number of {CONTROL_DT_S:g} s control steps{f' (at least {least})' if least else ''}"
                             ", in seconds")
        return seconds
    return AfterValidator(check)


Seconds = Annotated[float, Within(0.0, 3600.0), _whole_control_steps(0)]
Minutes = Annotated[float, Within(1e-3, 24 * 60.0)]


class EpisodeTable(Table):
    """An online run's episode (paper Sec. VI.B: about 5.5 s), in seconds of simulated time: the robot
    learns for `learn_s`, then walks on the feedforward alone while PPO updates (`update_s`, simulated
    time, not wall-clock) and for `recover_s` more; `start_s` of feedforward alone come before the first
    episode (stepping in place)."""

    learn_s: Annotated[float, Within(0.0, 3600.0), _whole_control_steps(2)]
    update_s: Seconds
    recover_s: Seconds
    start_s: Seconds


EPISODE_KEYS = tuple(EpisodeTable.model_fields)


class TaskTable(Table):
    """[tasks.NAME] of an online spec: what the robot is rewarded for and which joints learn."""

    reward: Mix
    k_b: KbValue
    k_b_joints: JointRatios = {}


class OnlineSmokeTable(Table):
    """[smoke] of an online spec: fewer simulated minutes and seeds."""

    minutes: Minutes
    seeds: Seeds = DEFAULT_SMOKE_SEEDS
    ppo: PpoOverrides = PpoOverrides()


def _one_episode_per_update(table: str, ppo: dict[str, Any], learn_steps: int) -> None:
    """One robot, and each PPO update right after the episode it learns from: one rollout = one episode."""
    if ppo["n_envs"] != 1 or ppo["buffer_size"] != learn_steps:
        raise ValueError(f"[{table}] n_envs = {ppo['n_envs']}, buffer_size = {ppo['buffer_size']}; allowed for "
                         f"kind 'online': n_envs = 1 and buffer_size = {learn_steps} (one robot; one update per "
                         f"episode of learn_s = {learn_steps} control steps)")


class OnlineSpec(SpecFile):
    """A spec of kind 'online' (paper Sec. VI.B): one robot learning on intermittent episodes, never reset."""

    kind: Literal["online"]
    robot: Robot
    gait: Gait = Field(description="one gait of the robot: one robot learns")
    method: Literal[tuple(m for m in METHODS if m not in FEEDBACK_ONLY)]  # between episodes it walks on the feedforward
    minutes: Minutes
    episode: EpisodeTable
    tasks: Annotated[dict[RunNamePart, TaskTable], _some(
        f"one or more tables [tasks.NAME] with {', '.join(sorted(TaskTable.model_fields))}")]
    observation: Literal[OBSERVATIONS] = "paper"
    seeds: Seeds = DEFAULT_SEEDS
    ppo: PpoOverrides = Field(PpoOverrides(), description=PPO_OVER_DEFAULTS)
    smoke: OnlineSmokeTable | None = None  # None: the full minutes and one seed
    plot: PlotTable = PlotTable()

    def episode_steps(self) -> dict[str, int]:
        """[episode] in control steps (RunSettings.online)."""
        from repro.sim.robots import CONTROL_DT_S

        return {name: round(getattr(self.episode, key) / CONTROL_DT_S) for key, name in zip(EPISODE_KEYS, EPISODE_STEPS)}

    def settings(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """The merged PPO settings of the full and the smoke runs."""
        ppo = merge_ppo(load_ppo_defaults(), self.ppo)
        return ppo, merge_ppo(ppo, self.smoke.ppo if self.smoke else PpoOverrides())

    @model_validator(mode="after")
    def _across_keys(self) -> "OnlineSpec":
        _gaits_of(self.robot, "gait", [self.gait])
        learn = self.episode_steps()["learn_steps"]
        for table, settings in zip(("ppo", "smoke.ppo"), self.settings()):
            _one_update(table, settings)
            _one_episode_per_update(table, settings, learn)
        return self


SPEC_MODELS: dict[str, type[SpecFile]] = {"curves": CurvesSpec, "adaptation": DerivedSpec, "snapshots": DerivedSpec,
                                          "online": OnlineSpec}


# --- profiles ----------------------------------------------------------------------------------------

class ProfileTable(Table):
    """One [NAME] table of profiles.toml: the deviations from the paper it makes."""

    description: Text
    action_origin: Literal[ACTION_ORIGINS] = ACTION_ORIGINS[0]  # for IML and IML-RO
    rewards: dict[Mix, Mix] = Field({}, description="Table I mix = the mix used in its place")
    gaits: dict[Gait, Gait] = Field({}, description="a paper gait = the gait run in its place (its robot with it)")


class LiteralProfile(Table):
    """[literal]: the paper as written, so a description and nothing else."""

    description: Text


class ProfilesFile(Table):
    """repro/data/profiles.toml: the literal profile and any others, each named by its table."""

    model_config = ConfigDict(extra="allow")
    __pydantic_extra__: dict[RunNamePart, ProfileTable]
    literal: LiteralProfile = Field(description="the profile that is the paper as written")


EPISODE_STEPS = tuple(key.replace("_s", "_steps") for key in EPISODE_KEYS)  # RunSettings.online's keys


@dataclass(frozen=True)
class Smoke:
    """The CI-sized version of a curves spec: same grid, fewer steps and seeds, smaller PPO batches."""

    steps: int
    seeds: int
    ppo: dict[str, Any]


@dataclass(frozen=True)
class Variant:
    """One [variants.NAME] table of a spec: PPO settings layered on its [ppo], one more grid axis,
    so that a study compares settings side by side in one spec (one curve per variant)."""

    name: str
    ppo: dict[str, Any]
    smoke_ppo: dict[str, Any]
    reward: str | None = None  # a reward mix in place of the spec's (or the gait's)
    action_origin: str | None = None  # for the spec's IML and IML-RO runs


@dataclass(frozen=True)
class Task:
    """One [tasks.NAME] table of an online spec: what the robot is rewarded for and which joints learn."""

    name: str
    reward: str
    k_b: float
    k_b_joints: dict[str, float]


@dataclass(frozen=True)
class Profile:
    """A named set of deviations from the paper (repro/data/profiles.toml): `literal` is the paper
    as written; another profile's runs are cached and drawn apart, as figure FIG_PROFILE."""

    name: str
    description: str
    action_origin: str  # for IML and IML-RO
    rewards: dict[str, str]  # Table I mix -> the mix used in its place
    gaits: dict[str, str] = field(default_factory=dict)  # a paper gait -> the gait (and so the robot) run instead

    def reward(self, mix: str) -> str:
        return self.rewards.get(mix, mix)

    def gait(self, name: str) -> str:
        return self.gaits.get(name, name)


@dataclass(frozen=True)
class Spec:
    """One figure's experiment. Derived kinds (adaptation, snapshots) train nothing of their own:
    they evaluate the policies of their `sources`, so running them runs the sources' grids."""

    figure: str
    path: Path
    title: str
    kind: str
    plot: dict[str, Any]
    robot: str = ""
    gaits: tuple[str, ...] = ()
    methods: tuple[str, ...] = ()
    k_b: tuple[float, ...] = ()
    reward: str | None = None
    steps: int = 0
    seeds: int = DEFAULT_SEEDS
    ppo: dict[str, Any] | None = None
    smoke: Smoke | None = None
    variants: tuple[Variant, ...] = ()
    sources: tuple["Spec", ...] = ()
    profile: Profile | None = None  # None: literal
    observation: str = "paper"
    k_b_joints: dict[str, float] | None = None  # curves: over every INL run's k_b
    tasks: tuple[Task, ...] = ()  # online: one run per task and seed
    episode: dict[str, int] | None = None  # online: RunSettings.online


def figure_names() -> list[str]:
    """The paper's figures with a spec in the workspace's experiments/, in figure order (fig5 before fig10)."""
    return sorted((p.stem for p in paths.experiments_dir().glob("*.toml")), key=_natural_key)


def _natural_key(name: str) -> list[Any]:
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name)]


def spec_path(figure: str, relative_to: Path | None = None) -> Path:
    """A figure name (fig5) or a spec file's path; an unknown name suggests the closest figure."""
    if figure.endswith(".toml") or "/" in figure:
        path = Path(figure)
        if relative_to is not None and not path.is_absolute():
            path = relative_to / path
        if not _is_file(path):
            raise ReproError(f"{path}: spec file not found")
        return path
    path = paths.experiments_dir() / f"{figure}.toml"
    if not _is_file(path):
        names = figure_names()
        raise ReproError(
            f"unknown figure '{figure}'{closest(figure, names)}; figures: {', '.join(names) or '(none)'}; "
            "or give the path of a spec file (ending in .toml)"
        )
    return path


def _is_file(path: Path) -> bool:
    """Path.is_file, False also for a name the OS rejects (too long): it names no spec either."""
    try:
        return path.is_file()
    except OSError:
        return False


def load_profiles() -> dict[str, Profile]:
    """repro/data/profiles.toml, validated: the literal profile first, then the others in file order."""
    table = load_table(ProfilesFile, PROFILES_FILE, read_toml(PROFILES_FILE, "profiles file"))
    profiles: dict[str, ProfileTable] = table.model_extra or {}
    return {LITERAL: Profile(LITERAL, table.literal.description, ACTION_ORIGINS[0], {}),
            **{name: Profile(name, p.description, p.action_origin, dict(p.rewards), dict(p.gaits))
               for name, p in profiles.items()}}


def get_profile(name: str) -> Profile:
    profiles = load_profiles()
    if name not in profiles:
        raise ReproError(f"unknown profile '{name}'{closest(name, profiles)}; profiles ({PROFILES_FILE}): "
                         f"{', '.join(profiles)}")
    return profiles[name]


def load_spec(figure: str, profile: str | None = None) -> Spec:
    """Load and fully validate a spec by figure name or path (its sources too), under `profile`
    (default: the spec's `profile` key, else literal)."""
    return _load(spec_path(figure), chain=(), profile=profile)


def _load(path: Path, chain: tuple[Path, ...], profile: str | None = None) -> Spec:
    """The spec at `path` under `profile` (default its own): the literal one as it is; another as figure FIG_PROFILE."""
    safe_name(path.stem, f"{path}: the figure name (the file's name without .toml)")
    raw = read_toml(path, "spec")
    table = load_table(SPEC_MODELS[load_table(SpecKind, path, raw).kind], path, raw)
    name = profile or table.profile or LITERAL
    if isinstance(table, CurvesSpec):
        spec = _curves(path, table)
    elif isinstance(table, OnlineSpec):
        spec = _online(path, table)
    else:
        assert isinstance(table, DerivedSpec)
        spec = Spec(figure=path.stem, path=path, title=table.title, kind=table.kind, plot={},
                    sources=_sources(path, table.source, chain + (path.resolve(),), profile or table.profile))
    if name == LITERAL:
        return spec
    return replace(spec, figure=f"{spec.figure}_{name}", title=f"{spec.title} ({name} profile)", profile=get_profile(name))


def _curves(path: Path, table: CurvesSpec) -> Spec:
    ppo, smoke_ppo, variants = table.settings()
    return Spec(
        figure=path.stem, path=path, title=table.title, kind="curves", plot=table.plot.model_dump(exclude_unset=True),
        robot=table.robot, gaits=tuple(table.gaits), methods=tuple(table.methods),
        k_b=tuple(table.k_b) if table.k_b else (FEEDBACK_ONLY_K_B,), reward=table.reward, steps=table.steps,
        seeds=table.seeds, ppo=ppo, smoke=Smoke(table.smoke.steps, table.smoke.seeds, smoke_ppo),
        variants=tuple(Variant(name, *variants[name], v.reward, v.action_origin) for name, v in table.variants.items()),
        observation=table.observation, k_b_joints=None if table.k_b_joints is None else dict(table.k_b_joints),
    )


def _online(path: Path, table: OnlineSpec) -> Spec:
    episode = table.episode_steps()
    ppo, smoke_ppo = table.settings()
    smoke = table.smoke or OnlineSmokeTable(minutes=table.minutes)
    return Spec(figure=path.stem, path=path, title=table.title, kind="online", plot=table.plot.model_dump(exclude_unset=True),
                robot=table.robot, gaits=(table.gait,), methods=(table.method,), steps=_online_steps(table.minutes, episode),
                seeds=table.seeds, ppo=ppo, smoke=Smoke(_online_steps(smoke.minutes, episode), smoke.seeds, smoke_ppo),
                observation=table.observation, episode=episode,
                tasks=tuple(Task(name, t.reward, t.k_b, dict(t.k_b_joints)) for name, t in table.tasks.items()))


def _online_steps(minutes: float, episode: dict[str, int]) -> int:
    """Simulated minutes -> learning steps of the whole number of episodes closest to them (at least 1)."""
    from repro.sim.robots import CONTROL_DT_S

    episode_s = sum(episode[name] for name in EPISODE_STEPS if name != "start_steps") * CONTROL_DT_S
    return max(1, round(minutes * 60.0 / episode_s)) * episode["learn_steps"]


def _sources(path: Path, names: list[str], chain: tuple[Path, ...], profile: str | None) -> tuple[Spec, ...]:
    sources = []
    for name in names:
        try:
            source_path = spec_path(name, relative_to=path.parent)
        except ReproError as exc:
            raise ReproError(f"{path}: key 'source' = {name!r}: {exc}") from None
        if source_path.resolve() in chain:
            raise ReproError(f"{path}: key 'source' = {name!r} refers back to this spec (a cycle)")
        source = _load(source_path, chain, profile)
        if source.kind != "curves":
            raise ReproError(
                f"{path}: key 'source' = {name!r} is a '{source.kind}' spec; allowed: specs of kind 'curves' "
                "(the ones that train policies)"
            )
        sources.append(source)
    return tuple(sources)


def run_name(method: str, k_b: float, gait: str, seed: int, smoke: bool, variant: str = "") -> str:
    """Readable run name, e.g. INL_kb0.5_biped_stepping_s0 (INL_kb0.5_biped_stepping_bf16_s0 for
    variant bf16); IML runs carry no k_b (it is unused)."""
    kb = "" if method in FEEDBACK_ONLY else f"_kb{k_b:g}"
    return f"{method}{kb}_{gait}{f'_{variant}' if variant else ''}_s{seed}{'_smoke' if smoke else ''}"


def _check_full_steps(spec: Spec) -> None:
    """Full-length runs of fewer steps than one PPO update are refused when they are asked for, not
    when the spec loads: a quick spec's `--smoke` runs train whatever its `steps`."""
    assert spec.ppo is not None
    for where, ppo in ((str(spec.path), spec.ppo), *((f"{spec.path}: [variants.{v.name}]", v.ppo) for v in spec.variants)):
        if short := _short_of_one_update("steps", spec.steps, ppo):
            raise ReproError(f"{where}: {short}")


def expand(spec: Spec, smoke: bool = False, seeds: int | None = None) -> list[RunSettings]:
    """The grid gaits x methods x k_b x variants x seeds as RunSettingss; derived specs give their sources' runs.

    `seeds` overrides the spec's seed count (seeds 0..n-1). IML/IML-RO expand once per gait and
    seed with k_b recorded as 1.0, since their action is a = a_fb.
    """
    if spec.sources:
        return [run for source in spec.sources for run in expand(source, smoke, seeds)]
    assert spec.ppo is not None and spec.smoke is not None
    if spec.kind == "online":
        return _expand_online(spec, smoke, seeds)
    if smoke:
        steps, n_seeds = spec.smoke.steps, spec.smoke.seeds
    else:
        steps, n_seeds = spec.steps, spec.seeds
        _check_full_steps(spec)
    if seeds is not None:
        n_seeds = seeds
    variants = spec.variants or (Variant("", spec.ppo, spec.smoke.ppo),)
    from repro.sim.feedforward import load_gait

    runs = []
    profile = spec.profile or Profile(LITERAL, "", ACTION_ORIGINS[0], {})
    for gait in map(profile.gait, spec.gaits):
        declared = load_gait(gait)
        robot, reward = declared.robot, profile.reward(spec.reward or declared.reward)
        for method in spec.methods:
            for k_b in (FEEDBACK_ONLY_K_B,) if method in FEEDBACK_ONLY else spec.k_b:
                for variant in variants:
                    ppo = variant.smoke_ppo if smoke else variant.ppo
                    origin = (variant.action_origin or profile.action_origin) if method in FEEDBACK_ONLY else ACTION_ORIGINS[0]
                    checkpoint_every = ppo["buffer_size"] if smoke else FULL_CHECKPOINT_EVERY
                    for seed in range(n_seeds):
                        runs.append(
                            RunSettings(
                                figure=spec.figure, name=run_name(method, k_b, gait, seed, smoke, variant.name),
                                robot=robot, gait=gait, method=method, k_b=k_b, reward=variant.reward or reward,
                                steps=steps, seed=seed, ppo=dict(ppo), smoke=smoke, checkpoint_every=checkpoint_every,
                                variant=variant.name, action_origin=origin, profile=profile.name,
                                observation=spec.observation,
                                k_b_joints={} if method in FEEDBACK_ONLY else dict(spec.k_b_joints or {}),
                            )
                        )
    return runs


def _expand_online(spec: Spec, smoke: bool, seeds: int | None) -> list[RunSettings]:
    """One run per task and seed (run name METHOD_GAIT_TASK_sN); the task is a label, its settings are keyed."""
    assert spec.ppo is not None and spec.smoke is not None and spec.episode is not None
    steps, n_seeds, ppo = (spec.smoke.steps, spec.smoke.seeds, spec.smoke.ppo) if smoke else (spec.steps, spec.seeds, spec.ppo)
    learn = spec.episode["learn_steps"]
    method, gait = spec.methods[0], spec.gaits[0]
    return [
        RunSettings(figure=spec.figure, name=f"{method}_{gait}_{task.name}_s{seed}{'_smoke' if smoke else ''}",
                  robot=spec.robot, gait=gait, method=method, k_b=task.k_b, reward=task.reward, steps=steps, seed=seed,
                  ppo=dict(ppo), smoke=smoke, checkpoint_every=learn if smoke else ONLINE_CHECKPOINT_EPISODES * learn,
                  variant=task.name, profile=(spec.profile or Profile(LITERAL, "", ACTION_ORIGINS[0], {})).name,
                  observation=spec.observation, k_b_joints=dict(task.k_b_joints), online=dict(spec.episode))
        for task in spec.tasks for seed in range(seeds if seeds is not None else n_seeds)
    ]

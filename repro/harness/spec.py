"""Experiment specs (experiments/<figure>.toml) and their expansion into one RunConfig per run.

A spec is validated completely before anything runs, so a typo in the 18th k_b value fails in a
second, not after 17 minutes of training: every message names the file, the key, the bad value
and what is allowed.
"""

import math
import re
from collections.abc import Sequence
from dataclasses import MISSING, asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from repro import paths
from repro.errors import ReproError
from repro.sim.action import ACTION_ORIGINS, K_B_RANGE, OBSERVATIONS
from repro.sim.action import METHODS as ACTION_METHODS
from repro.tomlfile import check_keys, closest, expect_number, read_toml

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

_CURVES_REQUIRED = {"title", "kind", "robot", "gaits", "methods", "steps"}
_CURVES_OPTIONAL = {"k_b", "smoke", "reward", "seeds", "ppo", "variants", "plot", "profile", "observation", "k_b_joints"}
_DERIVED_REQUIRED = {"title", "kind", "source"}
_ONLINE_REQUIRED = {"title", "kind", "robot", "gait", "method", "minutes", "episode", "tasks"}
_ONLINE_OPTIONAL = {"observation", "seeds", "ppo", "smoke", "plot"}
_ONLINE_SMOKE_KEYS = {"minutes"}, {"seeds", "ppo"}
_TASK_REQUIRED = {"reward", "k_b"}
_TASK_OPTIONAL = {"k_b_joints"}
# An online run's episode (paper Sec. VI.B: about 5.5 s): the robot learns for `learn_s`, then walks on
# the feedforward alone while PPO updates (`update_s`, simulated time, not wall-clock) and for
# `recover_s` more; `start_s` of feedforward alone come before the first episode (stepping in place).
EPISODE_KEYS = ("learn_s", "update_s", "recover_s", "start_s")
ONLINE_CHECKPOINT_EPISODES = 10  # at most ~1 simulated minute of learning lost to a crash
_SMOKE_REQUIRED = {"steps"}
_SMOKE_OPTIONAL = {"seeds", "ppo"}
# A spec without [smoke] gets this one, the block every paper spec writes out: two PPO updates of
# 1024 steps from one env (a 1000-step episode ends in every smoke run, so no NaN curve rows).
DEFAULT_SMOKE: dict[str, Any] = {"steps": 2048, "seeds": 1, "ppo": {"buffer_size": 1024, "batch_size": 256, "n_envs": 1}}
_PLOT_KEYS = {"curve_by", "smoothing", "panels"}

# Ranges of the numeric PPO settings; the type of each setting is that of its default in ppo.toml.
_PPO_RANGES: dict[str, tuple[float | None, float | None]] = {
    "batch_size": (2, None),
    "buffer_size": (2, None),
    "n_epochs": (1, None),
    "n_envs": (1, None),
    "learning_rate": (1e-12, 1e3),  # far past any use (1e3 diverges in one update); ~3e37 overflows torch's float
    "clip_range": (1e-12, None),
    "max_grad_norm": (1e-12, None),
    "gamma": (0.0, 1.0),
    "gae_lambda": (0.0, 1.0),
    "ent_coef": (0.0, None),
    "vf_coef": (0.0, None),
    "adam_eps": (1e-12, 1.0),
    "action_mean_scale": (1e-3, 1e3),
}
# Values repro/rl/train.py can build (it may import this table so that the two never disagree).
PPO_CHOICES: dict[str, tuple[Any, ...]] = {
    "lr_schedule": ("constant", "linear"),
    "activation": ("tanh", "relu", "silu", "elu"),
    "normalize_observations": (False,),  # observations are SI units; normalising is not implemented
    "ratio": ("joint", "per_dim"),
    "value_loss": ("mse", "clipped_max"),
    "entropy": ("sum", "mean"),
    "advantage_norm": ("minibatch", "buffer"),
    "matmul_precision": ("float32", "bfloat16"),
}


@dataclass(frozen=True)
class RunConfig:
    """Everything that decides one training run; its dict (minus figure and name) is the cache key.

    `ppo` holds the fully merged settings (ppo.toml, then the spec's [ppo], its [variants.NAME],
    then [smoke.ppo]), so a run folder's config.json alone says how the run was trained. `variant`
    is a label like figure and name: what it changes is in `ppo`, so it is not part of the key.
    """

    figure: str
    name: str
    robot: str
    gait: str
    method: str
    k_b: float
    reward: str
    steps: int
    seed: int
    ppo: dict[str, Any]
    smoke: bool
    checkpoint_every: int
    variant: str = ""
    action_origin: str = "range_middle"  # IML's a_fb = 0: Eq. (8)'s range middle, or the reset pose
    profile: str = "literal"  # a label: the profile's settings are in the fields above
    observation: str = "paper"  # Eq. (4), or Sec. VI's "onboard" (no linear velocity; roll and pitch)
    k_b_joints: dict[str, float] = field(default_factory=dict)  # ratio per joint kind or name, over k_b
    # an online run (kind "online", repro.rl.online): its episode in control steps, EPISODE_STEPS keys;
    # empty for an episodic run with resets
    online: dict[str, int] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "RunConfig":
        """Inverse of to_dict; a dict with missing or extra fields raises ValueError (a stale file).
        Fields added after the first runs take their defaults (`variant` "": folders written before
        specs had [variants] lack it)."""
        names = {f.name for f in fields(cls)}
        defaults = {f.name: f.default_factory() if f.default_factory is not MISSING else f.default
                    for f in fields(cls) if f.name in _LATER_FIELDS}
        data = {**defaults, **data}
        if set(data) != names:
            raise ValueError(f"run config fields {sorted(data)} differ from {sorted(names)}")
        return cls(**{**data, "k_b": float(data["k_b"]), "ppo": dict(data["ppo"]),
                      "k_b_joints": dict(data["k_b_joints"]), "online": dict(data["online"])})


_LATER_FIELDS = ("variant", "action_origin", "profile", "observation", "k_b_joints", "online")
EPISODE_STEPS = tuple(key.replace("_s", "_steps") for key in EPISODE_KEYS)  # RunConfig.online's keys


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

    def reward(self, mix: str) -> str:
        return self.rewards.get(mix, mix)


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
    episode: dict[str, int] | None = None  # online: RunConfig.online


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
    """repro/data/profiles.toml, validated: each profile's keys, its origin, its mixes."""
    raw = read_toml(PROFILES_FILE, "profiles file")
    if LITERAL not in raw:
        raise ReproError(f"{PROFILES_FILE}: missing the [{LITERAL}] profile (the paper as written)")
    profiles = {}
    for name, table in raw.items():
        where = f"{PROFILES_FILE}: [{name}]"
        check_keys(where, table, {"description"}, {"action_origin", "rewards"})
        if not VARIANT_NAME.fullmatch(name):
            raise ReproError(f"{where}: profile name {name!r}; allowed: 1-32 letters, digits, '.' or '-'")
        origin = _one_of(where, "action_origin", table.get("action_origin", ACTION_ORIGINS[0]), ACTION_ORIGINS)
        rewards = table.get("rewards", {})
        if not isinstance(rewards, dict):
            raise ReproError(f"{where}: key 'rewards' = {rewards!r}; allowed: a table of Table I mix = mix")
        for mix, instead in rewards.items():
            _reward(f"{where}: rewards", mix)
            _reward(f"{where}: rewards.{mix}", instead)
        if name == LITERAL and (origin != ACTION_ORIGINS[0] or rewards):
            raise ReproError(f"{where}: the literal profile is the paper as written; it takes only 'description'")
        profiles[name] = Profile(name, str(table["description"]), origin, dict(rewards))
    return profiles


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


def _with_profile(spec: Spec, where: str, raw: dict[str, Any], override: str | None) -> Spec:
    """The spec under its profile: the literal one unchanged; another as figure FIG_PROFILE."""
    name = override or raw.get("profile", LITERAL)
    if not isinstance(name, str):
        raise ReproError(f"{where}: key 'profile' = {name!r}; allowed: {', '.join(load_profiles())}")
    if name == LITERAL:
        return spec
    profile = get_profile(name)
    return replace(spec, figure=f"{spec.figure}_{name}", title=f"{spec.title} ({name} profile)", profile=profile)


def _load(path: Path, chain: tuple[Path, ...], profile: str | None = None) -> Spec:
    spec, raw = _load_raw(path, chain, profile)
    return _with_profile(spec, str(path), raw, profile)


def _load_raw(path: Path, chain: tuple[Path, ...], profile: str | None) -> tuple[Spec, dict[str, Any]]:
    raw = read_toml(path, "spec")
    where = str(path)
    if "kind" not in raw:
        raise ReproError(f"{where}: missing required key 'kind'; allowed: {', '.join(KINDS)}")
    kind = _one_of(where, "kind", raw["kind"], KINDS)
    title = raw.get("title")
    if not isinstance(title, str) or not title.strip():
        raise ReproError(f"{where}: key 'title' = {title!r}; allowed: a non-empty string")
    if kind == "online":
        return _online(path, raw, title), raw
    if kind != "curves":
        if "plot" in raw:  # its keys shape curves; accepted here, they would be silently ignored
            raise ReproError(f"{where}: key 'plot' is not allowed in a spec of kind '{kind}' ([plot] with "
                             f"{', '.join(sorted(_PLOT_KEYS))} draws 'curves' figures); allowed keys: "
                             f"{', '.join(sorted(_DERIVED_REQUIRED))}")
        check_keys(where, raw, _DERIVED_REQUIRED, {"profile"})
        sources = _sources(where, path, raw["source"], chain + (path.resolve(),), profile or raw.get("profile"))
        return Spec(figure=path.stem, path=path, title=title, kind=kind, plot={}, sources=sources), raw

    check_keys(where, raw, _CURVES_REQUIRED, _CURVES_OPTIONAL)
    plot = _plot(where, raw.get("plot", {}))
    robot = _robot(where, raw["robot"])
    gaits = _gaits(where, raw["gaits"], robot)
    reward = _reward(where, raw["reward"]) if "reward" in raw else None
    methods = _string_list(where, "methods", raw["methods"], METHODS)
    k_b = _k_b(where, raw["k_b"]) if "k_b" in raw else _no_k_b(where, methods)
    ppo = merge_ppo(where, "ppo", load_ppo_defaults(), raw.get("ppo", {}))
    steps = _count(where, "steps", raw["steps"])  # at least one PPO update: checked when the full runs expand
    seeds = _count(where, "seeds", raw.get("seeds", DEFAULT_SEEDS), MAX_SEEDS)
    smoke_table = raw.get("smoke", DEFAULT_SMOKE)
    smoke = _smoke(where, smoke_table, ppo)
    variants = _variants(where, raw["variants"], ppo, smoke.steps, smoke_table.get("ppo", {})) if "variants" in raw else ()
    if plot.get("curve_by") == "variant" and not variants:
        raise ReproError(f"{where}: [plot] key 'curve_by' = 'variant' but the spec has no [variants.NAME] tables; "
                         f"allowed: {', '.join(a for a in CURVE_BY if a != 'variant')}, or add [variants]")
    observation = _observation(where, raw.get("observation", "paper"))
    k_b_joints = _k_b_joints(where, "k_b_joints", raw["k_b_joints"], robot) if "k_b_joints" in raw else None
    return Spec(
        figure=path.stem, path=path, title=title, kind=kind, plot=plot, robot=robot, gaits=gaits,
        methods=methods, k_b=k_b, reward=reward, steps=steps, seeds=seeds, ppo=ppo, smoke=smoke, variants=variants,
        observation=observation, k_b_joints=k_b_joints,
    ), raw


def _observation(where: str, value: Any) -> str:
    return _one_of(where, "observation", value, OBSERVATIONS)


def _k_b_joints(where: str, key: str, value: Any, robot: str) -> dict[str, float]:
    """{joint kind or joint name: ratio in the k_b range} for the spec's robot (repro.sim.env.joint_ratios)."""
    from repro.sim.env import joint_kind
    from repro.sim.robots import load_robot

    names = load_robot(robot).joint_names
    allowed = [*dict.fromkeys(joint_kind(name) for name in names), *names]
    if not isinstance(value, dict) or not value:
        raise ReproError(f"{where}: key '{key}' = {value!r}; allowed: a table of joint kind or joint name = ratio, "
                         f"e.g. {{ hip_roll = 0.15 }}; names for robot '{robot}': {', '.join(allowed)}")
    low, high = K_B_RANGE
    for joint, ratio in value.items():
        if joint not in allowed:
            raise ReproError(f"{where}: key '{key}' names '{joint}'{closest(joint, allowed)}, not a joint kind or "
                             f"joint of robot '{robot}'; allowed: {', '.join(allowed)}")
        _number(where, f"{key}.{joint}", ratio, low, high)
    return {joint: float(ratio) for joint, ratio in value.items()}


def _online(path: Path, raw: dict[str, Any], title: str) -> Spec:
    """An online spec (paper Sec. VI.B): one robot learning on intermittent episodes, never reset."""
    where = str(path)
    check_keys(where, raw, _ONLINE_REQUIRED, _ONLINE_OPTIONAL)
    robot = _robot(where, raw["robot"])
    if not isinstance(raw["gait"], str):
        raise ReproError(f"{where}: key 'gait' = {raw['gait']!r}; allowed: one gait name of robot '{robot}' (one robot learns)")
    gait = _gaits(where, [raw["gait"]], robot, key="gait")[0]
    feedforward = tuple(m for m in METHODS if m not in FEEDBACK_ONLY)
    method = _one_of(where, "method", raw["method"], feedforward)  # between episodes it walks on the feedforward
    observation = _observation(where, raw.get("observation", "paper"))
    episode = _episode(where, raw["episode"])
    ppo = merge_ppo(where, "ppo", load_ppo_defaults(), raw.get("ppo", {}))
    _one_episode_per_update(where, "ppo", ppo, episode)
    tasks_raw = raw["tasks"]
    if not isinstance(tasks_raw, dict) or not tasks_raw or not all(isinstance(t, dict) for t in tasks_raw.values()):
        raise ReproError(f"{where}: key 'tasks' = {tasks_raw!r}; allowed: one or more tables [tasks.NAME] with "
                         f"{', '.join(sorted(_TASK_REQUIRED | _TASK_OPTIONAL))}")
    tasks = []
    low, high = K_B_RANGE
    for name, table in tasks_raw.items():
        twhere = f"{where}: [tasks.{name}]"
        if not VARIANT_NAME.fullmatch(name):
            raise ReproError(f"{twhere} name {name!r}; allowed: 1-32 letters, digits, '.' or '-' "
                             "(it becomes part of run folder names), starting with a letter or digit")
        check_keys(twhere, table, _TASK_REQUIRED, _TASK_OPTIONAL)
        joints = _k_b_joints(twhere, "k_b_joints", table["k_b_joints"], robot) if "k_b_joints" in table else {}
        tasks.append(Task(name, _reward(twhere, table["reward"]), _number(twhere, "k_b", table["k_b"], low, high), joints))
    seeds = _count(where, "seeds", raw.get("seeds", DEFAULT_SEEDS), MAX_SEEDS)
    steps = _online_steps(where, "minutes", raw["minutes"], episode)
    smoke_raw = raw.get("smoke", {"minutes": raw["minutes"]})
    if not isinstance(smoke_raw, dict):
        raise ReproError(f"{where}: key 'smoke' = {smoke_raw!r}; allowed: a table ([smoke] with minutes, seeds, [smoke.ppo])")
    swhere = f"{where}: [smoke]"
    check_keys(swhere, smoke_raw, *_ONLINE_SMOKE_KEYS)
    smoke_ppo = merge_ppo(where, "smoke.ppo", ppo, smoke_raw.get("ppo", {}))
    _one_episode_per_update(where, "smoke.ppo", smoke_ppo, episode)
    smoke = Smoke(steps=_online_steps(swhere, "minutes", smoke_raw["minutes"], episode),
                  seeds=_count(swhere, "seeds", smoke_raw.get("seeds", DEFAULT_SMOKE_SEEDS), MAX_SEEDS), ppo=smoke_ppo)
    plot = raw.get("plot", {})
    if not isinstance(plot, dict):
        raise ReproError(f"{where}: key 'plot' = {plot!r}; allowed: a table ([plot] with smoothing)")
    check_keys(f"{where}: [plot]", plot, set(), {"smoothing"})
    if "smoothing" in plot:
        _count(f"{where}: [plot]", "smoothing", plot["smoothing"])
    return Spec(figure=path.stem, path=path, title=title, kind="online", plot=dict(plot), robot=robot, gaits=(gait,),
                methods=(method,), steps=steps, seeds=seeds, ppo=ppo, smoke=smoke, observation=observation,
                tasks=tuple(tasks), episode=episode)


def _episode(where: str, value: Any) -> dict[str, int]:
    """[episode] in seconds of simulated time -> control steps (RunConfig.online); each a whole number of 10 ms steps."""
    from repro.sim.robots import CONTROL_DT_S

    ewhere = f"{where}: [episode]"
    if not isinstance(value, dict):
        raise ReproError(f"{where}: key 'episode' = {value!r}; allowed: a table ([episode] with {', '.join(EPISODE_KEYS)})")
    check_keys(ewhere, value, set(EPISODE_KEYS))
    steps = {}
    for key, name in zip(EPISODE_KEYS, EPISODE_STEPS):
        seconds = _number(ewhere, key, value[key], 0.0, 3600.0)
        count = round(seconds / CONTROL_DT_S)
        if abs(count * CONTROL_DT_S - seconds) > 1e-9 or (key == "learn_s" and count < 2):
            raise ReproError(f"{ewhere}: key '{key}' = {value[key]!r}; allowed: a whole number of {CONTROL_DT_S:g} s "
                             f"control steps{' (at least 2)' if key == 'learn_s' else ''}, in seconds")
        steps[name] = count
    return steps


def _one_episode_per_update(where: str, table: str, ppo: dict[str, Any], episode: dict[str, int]) -> None:
    """One robot, and each PPO update right after the episode it learns from: one rollout = one episode."""
    learn = episode["learn_steps"]
    if ppo["n_envs"] != 1 or ppo["buffer_size"] != learn:
        raise ReproError(f"{where}: [{table}] n_envs = {ppo['n_envs']}, buffer_size = {ppo['buffer_size']}; allowed for "
                         f"kind 'online': n_envs = 1 and buffer_size = {learn} (one robot; one update per episode "
                         f"of learn_s = {learn} control steps)")


def _online_steps(where: str, key: str, value: Any, episode: dict[str, int]) -> int:
    """Simulated minutes -> learning steps of the whole number of episodes closest to them (at least 1)."""
    minutes = _number(where, key, value, 1e-3, 24 * 60.0)
    from repro.sim.robots import CONTROL_DT_S

    episode_s = sum(episode[name] for name in EPISODE_STEPS if name != "start_steps") * CONTROL_DT_S
    return max(1, round(minutes * 60.0 / episode_s)) * episode["learn_steps"]


def _variants(where: str, value: Any, ppo: dict[str, Any], smoke_steps: int,
              smoke_overrides: dict[str, Any]) -> tuple[Variant, ...]:
    """[variants.NAME] tables: each one's PPO settings over [ppo], and its smoke settings under [smoke.ppo]."""
    if not isinstance(value, dict) or not value or not all(isinstance(v, dict) for v in value.values()):
        raise ReproError(f"{where}: key 'variants' = {value!r}; allowed: one or more tables [variants.NAME] "
                         "of PPO settings, e.g. [variants.bf16] with matmul_precision = 'bfloat16'")
    variants = []
    for name, overrides in value.items():
        table = f"variants.{name}"
        if not VARIANT_NAME.fullmatch(name):
            raise ReproError(f"{where}: [{table}] name {name!r}; allowed: 1-32 letters, digits, '.' or '-' "
                             "(it becomes part of run folder names), starting with a letter or digit")
        overrides = dict(overrides)
        reward = _reward(f"{where}: [{table}]", overrides.pop("reward")) if "reward" in overrides else None
        origin = (_one_of(f"{where}: [{table}]", "action_origin", overrides.pop("action_origin"), ACTION_ORIGINS)
                  if "action_origin" in overrides else None)
        variant_ppo = merge_ppo(where, table, ppo, overrides)  # full steps against it: in expand
        smoke_ppo = merge_ppo(where, "smoke.ppo", variant_ppo, smoke_overrides)
        _check_steps(f"{where}: [smoke] with [{table}]", "steps", smoke_steps, smoke_ppo)
        variants.append(Variant(name, variant_ppo, smoke_ppo, reward, origin))
    return tuple(variants)


def _sources(where: str, path: Path, value: Any, chain: tuple[Path, ...], profile: str | None) -> tuple[Spec, ...]:
    names = [value] if isinstance(value, str) else value
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise ReproError(f"{where}: key 'source' = {value!r}; allowed: a figure name or a list of figure names")
    sources = []
    for name in names:
        try:
            source_path = spec_path(name, relative_to=path.parent)
        except ReproError as exc:
            raise ReproError(f"{where}: key 'source' = {name!r}: {exc}") from None
        if source_path.resolve() in chain:
            raise ReproError(f"{where}: key 'source' = {name!r} refers back to this spec (a cycle)")
        source = _load(source_path, chain, profile)
        if source.kind != "curves":
            raise ReproError(
                f"{where}: key 'source' = {name!r} is a '{source.kind}' spec; allowed: specs of kind 'curves' "
                "(the ones that train policies)"
            )
        sources.append(source)
    return tuple(sources)


def _string_list(where: str, key: str, value: Any, allowed: tuple[str, ...] | list[str],
                 once_because: str = "each value gives runs of its own") -> tuple[str, ...]:
    if not isinstance(value, list) or not value:
        raise ReproError(f"{where}: key '{key}' = {value!r}; allowed: a non-empty list of {', '.join(allowed)}")
    for item in value:
        if item not in allowed:
            hint = closest(item, allowed) if isinstance(item, str) else ""
            raise ReproError(f"{where}: key '{key}' has value {item!r}{hint}; allowed: {', '.join(allowed)}")
        if value.count(item) > 1:
            raise ReproError(f"{where}: key '{key}' lists {item!r} twice; {once_because}")
    return tuple(value)


def _one_of(where: str, key: str, value: Any, names: Sequence[str]) -> str:
    """One of the allowed names (a robot, a reward mix, a curve axis), with the closest one suggested."""
    if value not in names:
        hint = closest(value, names) if isinstance(value, str) else ""
        raise ReproError(f"{where}: key '{key}' = {value!r}{hint}; allowed: {', '.join(names)}")
    return value


def _robot(where: str, value: Any) -> str:
    from repro.sim.robots import robot_names

    return _one_of(where, "robot", value, robot_names())


def _gaits(where: str, value: Any, robot: str, key: str = "gaits") -> tuple[str, ...]:
    from repro.sim.feedforward import gait_names, load_gait

    gaits = _string_list(where, key, value, gait_names())
    for gait in gaits:
        try:
            gait_robot = load_gait(gait).robot
        except ReproError as exc:
            raise ReproError(f"{where}: key '{key}' has value {gait!r}, whose gait file is invalid: {exc}") from None
        if gait_robot != robot:
            mine = [g for g in gait_names() if g.startswith(f"{robot}_")]
            raise ReproError(
                f"{where}: key '{key}' has value {gait!r}, a gait of robot '{gait_robot}', but robot = '{robot}'; "
                f"allowed for '{robot}': {', '.join(mine) or 'see repro gait list'}"
            )
    return gaits


def _reward(where: str, value: Any) -> str:
    from repro.sim.rewards import mix_names

    return _one_of(where, "reward", value, mix_names())


def _k_b(where: str, value: Any) -> tuple[float, ...]:
    low, high = K_B_RANGE
    if not isinstance(value, list) or not value:
        raise ReproError(f"{where}: key 'k_b' = {value!r}; allowed: a non-empty list of numbers in [{low}, {high}]")
    k_b = tuple(_number(where, "k_b", v, low, high) for v in value)
    if len(set(k_b)) != len(k_b):
        raise ReproError(f"{where}: key 'k_b' = {value!r} lists a value twice; each value gives runs of its own")
    return k_b


def _no_k_b(where: str, methods: tuple[str, ...]) -> tuple[float, ...]:
    """A spec without `k_b`: fine if all its methods ignore it (a = a_fb), as IML and IML-RO do."""
    bounded = [m for m in methods if m not in FEEDBACK_ONLY]
    if bounded:
        low, high = K_B_RANGE
        raise ReproError(f"{where}: missing required key 'k_b': methods {', '.join(bounded)} bound their feedback by it; "
                         f"allowed: a non-empty list of numbers in [{low}, {high}] (it may be left out only when "
                         f"every method is one of {', '.join(FEEDBACK_ONLY)})")
    return (FEEDBACK_ONLY_K_B,)


def _number(where: str, key: str, value: Any, low: float | None, high: float | None) -> float:
    """expect_number, finite: TOML spells nan and inf, which slip through range checks, and whole
    numbers of any size, which float() cannot hold."""
    try:
        number = expect_number(where, key, value, low, high)
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        span = f"[{'-inf' if low is None else low}, {'inf' if high is None else high}]"
        raise ReproError(f"{where}: key '{key}' = {value!r}; allowed: a finite number in {span}")
    return number


def _count(where: str, key: str, value: Any, most: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1 or (most is not None and value > most):
        allowed = f"a whole number in [1, {most}]" if most is not None else "a whole number >= 1"
        raise ReproError(f"{where}: key '{key}' = {value!r}; allowed: {allowed}")
    return value


def _check_steps(where: str, key: str, steps: int, ppo: dict[str, Any]) -> None:
    if steps < ppo["buffer_size"]:
        raise ReproError(
            f"{where}: key '{key}' = {steps} is less than one PPO update (buffer_size = {ppo['buffer_size']}); "
            f"allowed: >= {ppo['buffer_size']}"
        )


def _smoke(where: str, value: Any, ppo: dict[str, Any]) -> Smoke:
    swhere = f"{where}: [smoke]"
    if not isinstance(value, dict):
        raise ReproError(f"{where}: key 'smoke' = {value!r}; allowed: a table ([smoke] with steps, seeds, [smoke.ppo])")
    check_keys(swhere, value, _SMOKE_REQUIRED, _SMOKE_OPTIONAL)
    smoke_ppo = merge_ppo(where, "smoke.ppo", ppo, value.get("ppo", {}))
    steps = _count(swhere, "steps", value["steps"])
    _check_steps(swhere, "steps", steps, smoke_ppo)
    return Smoke(steps=steps, seeds=_count(swhere, "seeds", value.get("seeds", DEFAULT_SMOKE_SEEDS), MAX_SEEDS),
                 ppo=smoke_ppo)


def _plot(where: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ReproError(
            f"{where}: key 'plot' = {value!r}; allowed: a table ([plot] with {', '.join(sorted(_PLOT_KEYS))})"
        )
    pwhere = f"{where}: [plot]"
    check_keys(pwhere, value, set(), _PLOT_KEYS)
    if "curve_by" in value:
        _one_of(pwhere, "curve_by", value["curve_by"], CURVE_BY)
    if "smoothing" in value:
        _count(pwhere, "smoothing", value["smoothing"])
    if "panels" in value:
        _string_list(pwhere, "panels", value["panels"], list(PLOT_PANELS), "each value is one panel")
    return dict(value)


def load_ppo_defaults() -> dict[str, Any]:
    """repro/data/ppo.toml: the paper's PPO settings plus the ones it leaves out."""
    return read_toml(PPO_FILE)


def merge_ppo(where: str, table: str, base: dict[str, Any], overrides: Any) -> dict[str, Any]:
    """`base` updated by a spec's [ppo] table; each value must have its default's type and range."""
    if not isinstance(overrides, dict):
        raise ReproError(f"{where}: key '{table}' = {overrides!r}; allowed: a table of PPO settings ([{table}])")
    merged = dict(base)
    for key, value in overrides.items():
        if key not in base:
            raise ReproError(
                f"{where}: [{table}] unknown key '{key}'{closest(key, base)}; allowed keys (from {PPO_FILE}): "
                f"{', '.join(sorted(base))}"
            )
        merged[key] = _ppo_value(f"{where}: [{table}]", key, value, base[key])
    if merged["batch_size"] > merged["buffer_size"]:
        raise ReproError(
            f"{where}: [{table}] batch_size = {merged['batch_size']} exceeds buffer_size = {merged['buffer_size']}; "
            "allowed: batch_size <= buffer_size (a minibatch is part of one update's samples)"
        )
    if merged["buffer_size"] % merged["n_envs"]:
        raise ReproError(
            f"{where}: [{table}] buffer_size = {merged['buffer_size']} is not a multiple of n_envs = {merged['n_envs']}; "
            "allowed: buffer_size = n_steps * n_envs"
        )
    return merged


def _ppo_value(where: str, key: str, value: Any, default: Any) -> Any:
    """`value` checked against its default's type, PPO_CHOICES and _PPO_RANGES."""
    choices = PPO_CHOICES.get(key)
    if choices is not None and (type(value) is not type(default) or value not in choices):
        shown = [str(c).lower() if isinstance(c, bool) else str(c) for c in choices]
        hint = closest(value, shown) if isinstance(value, str) else ""
        raise ReproError(f"{where}: key '{key}' = {value!r}{hint}; allowed: {', '.join(shown)}")
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ReproError(f"{where}: key '{key}' = {value!r}; allowed: true or false")
        return value
    if isinstance(default, (int, float)):
        low, high = _PPO_RANGES.get(key, (None, None))
        number = _number(where, key, value, low, high)
        if isinstance(default, int):
            if not isinstance(value, int):
                raise ReproError(f"{where}: key '{key}' = {value!r}; allowed: a whole number")
            return value
        return number
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ReproError(f"{where}: key '{key}' = {value!r}; allowed: a string")
        return value
    if not isinstance(value, list) or not value or not all(
        isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in value
    ):
        raise ReproError(f"{where}: key '{key}' = {value!r}; allowed: a non-empty list of layer widths (whole numbers > 0)")
    return list(value)


def run_name(method: str, k_b: float, gait: str, seed: int, smoke: bool, variant: str = "") -> str:
    """Readable run name, e.g. INL_kb0.5_biped_stepping_s0 (INL_kb0.5_biped_stepping_bf16_s0 for
    variant bf16); IML runs carry no k_b (it is unused)."""
    kb = "" if method in FEEDBACK_ONLY else f"_kb{k_b:g}"
    return f"{method}{kb}_{gait}{f'_{variant}' if variant else ''}_s{seed}{'_smoke' if smoke else ''}"


def _check_full_steps(spec: Spec) -> None:
    """Full-length runs of fewer steps than one PPO update are refused when they are asked for, not
    when the spec loads: a quick spec's `--smoke` runs train whatever its `steps`."""
    assert spec.ppo is not None
    _check_steps(str(spec.path), "steps", spec.steps, spec.ppo)
    for variant in spec.variants:
        _check_steps(f"{spec.path}: [variants.{variant.name}]", "steps", spec.steps, variant.ppo)


def expand(spec: Spec, smoke: bool = False, seeds: int | None = None) -> list[RunConfig]:
    """The grid gaits x methods x k_b x variants x seeds as RunConfigs; derived specs give their sources' runs.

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
    for gait in spec.gaits:
        reward = profile.reward(spec.reward or load_gait(gait).reward)
        for method in spec.methods:
            for k_b in (FEEDBACK_ONLY_K_B,) if method in FEEDBACK_ONLY else spec.k_b:
                for variant in variants:
                    ppo = variant.smoke_ppo if smoke else variant.ppo
                    origin = (variant.action_origin or profile.action_origin) if method in FEEDBACK_ONLY else ACTION_ORIGINS[0]
                    checkpoint_every = ppo["buffer_size"] if smoke else FULL_CHECKPOINT_EVERY
                    for seed in range(n_seeds):
                        runs.append(
                            RunConfig(
                                figure=spec.figure, name=run_name(method, k_b, gait, seed, smoke, variant.name),
                                robot=spec.robot, gait=gait, method=method, k_b=k_b, reward=variant.reward or reward,
                                steps=steps, seed=seed, ppo=dict(ppo), smoke=smoke, checkpoint_every=checkpoint_every,
                                variant=variant.name, action_origin=origin, profile=profile.name,
                                observation=spec.observation,
                                k_b_joints={} if method in FEEDBACK_ONLY else dict(spec.k_b_joints or {}),
                            )
                        )
    return runs


def _expand_online(spec: Spec, smoke: bool, seeds: int | None) -> list[RunConfig]:
    """One run per task and seed (run name METHOD_GAIT_TASK_sN); the task is a label, its settings are keyed."""
    assert spec.ppo is not None and spec.smoke is not None and spec.episode is not None
    steps, n_seeds, ppo = (spec.smoke.steps, spec.smoke.seeds, spec.smoke.ppo) if smoke else (spec.steps, spec.seeds, spec.ppo)
    learn = spec.episode["learn_steps"]
    method, gait = spec.methods[0], spec.gaits[0]
    return [
        RunConfig(figure=spec.figure, name=f"{method}_{gait}_{task.name}_s{seed}{'_smoke' if smoke else ''}",
                  robot=spec.robot, gait=gait, method=method, k_b=task.k_b, reward=task.reward, steps=steps, seed=seed,
                  ppo=dict(ppo), smoke=smoke, checkpoint_every=learn if smoke else ONLINE_CHECKPOINT_EPISODES * learn,
                  variant=task.name, profile=(spec.profile or Profile(LITERAL, "", ACTION_ORIGINS[0], {})).name,
                  observation=spec.observation, k_b_joints=dict(task.k_b_joints), online=dict(spec.episode))
        for task in spec.tasks for seed in range(seeds if seeds is not None else n_seeds)
    ]

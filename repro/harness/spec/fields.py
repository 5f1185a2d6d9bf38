"""The value types of spec files: each validator says what is allowed, naming the data's robots,
gaits, reward mixes and joints, and the constants the kinds share."""

import re
from collections.abc import Callable
from typing import Annotated, Any

from pydantic import AfterValidator, BeforeValidator, PlainValidator, ValidationInfo

from repro.errors import ReproError
from repro.files import MAX_TIMESTEPS
from repro.schema import Within, one_of
from repro.sim.action import feedback_ratio
from repro.sim.action import METHODS as ACTION_METHODS

METHODS = tuple(ACTION_METHODS)
IML_METHODS = tuple(m for m, method in ACTION_METHODS.items() if not method.uses_feedforward)  # a = a_fb: no k_b
IML_K_B = 1.0  # plays no part in IML_METHODS' runs, so these expand once per seed, recorded with k_b 1
DEFAULT_SEEDS = 3
DEFAULT_SMOKE_SEEDS = 1
VARIANT_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9.-]{0,31}")  # part of run folder names: no '_', '/' or spaces
MAX_SEEDS = 1000  # far beyond any study; a typo of 10**9 seeds must fail here, not hang expanding the grid
MAX_SMOOTHING = 10_000  # curve rows in one smoothing window
FULL_CHECKPOINT_EVERY = 100_000  # timesteps: at most ~100 s of work lost to a crash at ~1000 steps/s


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


def _joint_or_kind(name: str, info: ValidationInfo) -> str:
    """A joint kind (hip_roll: every leg's) or a joint name of the spec's robot (repro.sim.robots.joint_ratios)."""
    from repro.sim.robots import load_robot

    robot = info.context.get("robot")
    if robot is None:  # the robot is wrong, and said so
        return name
    return one_of(name, load_robot(robot).joint_keys, f"joint kinds and joints of robot '{robot}'")


def some(what: str | Callable[[], str]) -> BeforeValidator:
    """A list or table with something in it, else 'allowed: `what`'."""
    def check(value: Any) -> Any:
        if not value or not isinstance(value, (list, dict)):
            raise ValueError(what if isinstance(what, str) else what())
        return value
    return BeforeValidator(check)


def each_once(why: str) -> AfterValidator:
    """A list with no value twice (`why` says why)."""
    def check(values: list[Any]) -> list[Any]:
        twice = next((v for i, v in enumerate(values) if v in values[:i]), None)
        if twice is not None:
            raise ValueError(f"each value once, not {twice!r} twice ({why})")
        return values
    return AfterValidator(check)


def gait_names_allowed() -> str:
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
JointRatios = Annotated[dict[Annotated[str, AfterValidator(_joint_or_kind)], KbValue], some(
    "a table of joint kind or joint name = ratio, e.g. { hip_roll = 0.15 }")]
EACH_GIVES_RUNS = "each value gives runs of its own"


def gaits_of(robot: str, key: str, gaits: list[str]) -> None:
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

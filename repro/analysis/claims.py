"""repro/data/claims.toml as pydantic models: the paper's claims, their checks, margins and words.

The report judges what this file says, so a researcher changes a margin or adds a check here, not in
code; a bad file is one clear message (file, key, what is allowed) from repro.schema.load_table.
"""

from functools import cache
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from repro import paths
from repro.analysis.measures import MEASURES
from repro.schema import Names, Table, Text, Within, load_table, one_of

CLAIMS_FILE = paths.DATA_DIR / "claims.toml"
REPLAY_ONLY = {  # measures a replay row has besides the trajectory's (repro.analysis.evaluate's)
    "joint_error_deg": "|theta - theta_ref| averaged over joints and steps (deg)",
}
Degree = Literal["same", "plain", "much"]
Side = Literal["above", "below"]
Positive = Annotated[float, Within(0.0, None)]


class Degrees(Table):
    """The one rule from the paper's words to a margin: a fraction of the compared curve's own quantity."""

    same: Annotated[float, Within(0.0, 1.0)]
    plain: Annotated[float, Within(0.0, 1.0)]
    much: Annotated[float, Within(0.0, 1.0)]


class Settings(Table):
    threshold_fraction: Annotated[float, Within(0.0, 1.0)]
    early_fraction: Annotated[float, Within(0.0, 1.0)]
    learned_length: Positive
    sensitivity: Annotated[list[Positive], Field(min_length=1)]
    most_seeds: Annotated[int, Within(2, 10_000)]
    level: Annotated[float, Within(0.5, 0.999)]


class RewardCheck(Table):
    """A check on training curves: compare (a - b of a quantity, for each pair), gain (b's lead over a in
    steps, relative to b, larger in the first figure than in the second) or learned (every seed within
    the budget of its robot's number of feet)."""

    words: Text = Field(description="the paper's words it rests on")
    kind: Literal["compare", "gain", "learned"] = "compare"
    figures: Names
    quantity: Literal["final", "early", "steps"] | None = None
    pairs: list[Annotated[list[Text], Field(min_length=2, max_length=2)]] | None = None
    degree: Degree | None = None
    side: Side | None = None
    budget_by_feet: dict[str, Positive] | None = None

    @model_validator(mode="after")
    def _complete(self) -> "RewardCheck":
        needs = {"compare": ("quantity", "pairs", "degree"), "gain": ("quantity", "pairs", "degree"),
                 "learned": ("budget_by_feet",)}[self.kind]
        absent = [key for key in needs if getattr(self, key) is None]
        if absent:
            raise ValueError(f"a check of kind '{self.kind}' needs the keys {', '.join(needs)} (missing: "
                             f"{', '.join(absent)})")
        if self.kind == "compare" and self.degree != "same" and self.side is None:
            raise ValueError(f"a '{self.degree}' comparison needs side = \"above\" or \"below\" (a is claimed "
                             "above or below b)")
        if self.kind == "gain" and len(self.figures) != 2:
            raise ValueError("a 'gain' check compares two figures: figures = [larger gain, smaller gain]")
        return self


class BehaviourCheck(Table):
    """A check on replays: each named curve's seed mean of a measure beyond a fixed bound (bound), or
    Fig. 12's adaptation ranges (ranges: every gait has one; the narrow motions' are narrower)."""

    words: Text = Field(description="the paper's words it rests on")
    kind: Literal["bound", "ranges"] = "bound"
    figures: Names
    curves: Names | None = None
    measure: str | None = None
    side: Side | None = None
    bound: float | None = None
    fallen_counts_as: float | None = Field(
        None, description="the measure of an episode that ended in a fall counts as this value (a robot on the "
        "ground does not step, however its feet moved while falling); unset: as measured")
    narrow: Names | None = None
    wide: Names | None = None
    degree: Degree | None = None

    @field_validator("measure")
    @classmethod
    def _known(cls, name: str | None) -> str | None:
        return None if name is None else one_of(name, [*MEASURES, *REPLAY_ONLY], "behaviour measures")

    @model_validator(mode="after")
    def _complete(self) -> "BehaviourCheck":
        needs = {"bound": ("curves", "measure", "side", "bound"), "ranges": ("narrow", "wide", "degree")}[self.kind]
        absent = [key for key in needs if getattr(self, key) is None]
        if absent:
            raise ValueError(f"a behaviour check of kind '{self.kind}' needs the keys {', '.join(needs)} "
                             f"(missing: {', '.join(absent)})")
        return self


class Claim(Table):
    number: Annotated[int, Within(1, 99)]
    text: Text
    paper: Text = Field(description="where in the paper")
    reward: list[RewardCheck] = []
    behaviour: list[BehaviourCheck] = []

    @property
    def figures(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(f for c in (*self.reward, *self.behaviour) for f in c.figures))


class Replays(Table):
    """How `repro replay FIG --behaviour` replays each policy for the behaviour checks."""

    episodes: Annotated[int, Within(1, 100)]
    start_spread_rad: Annotated[float, Within(0.0, 0.5)]


class ClaimsFile(Table):
    degrees: Degrees
    settings: Settings
    replays: Replays
    claims: Annotated[list[Claim], Field(min_length=1)]

    @field_validator("claims")
    @classmethod
    def _numbered_once(cls, claims: list[Claim]) -> list[Claim]:
        numbers = [c.number for c in claims]
        if len(set(numbers)) != len(numbers):
            raise ValueError("every claim's number once")
        return claims


@cache
def load_claims() -> ClaimsFile:
    """repro/data/claims.toml, validated (read once per process)."""
    return load_table(ClaimsFile, CLAIMS_FILE)

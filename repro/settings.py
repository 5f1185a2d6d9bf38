"""The resolved settings of one run: the typed object every layer shares, from the spec's expansion
down to the env builder, the trainers and the evaluators. Its dict (minus figure and name) is the
run's cache key, so a field added here needs a default that every earlier run had."""

from dataclasses import MISSING, asdict, dataclass, field, fields
from typing import Any

# the fields some run folders' config.json lack; each default is what those runs were trained with
_LATER_FIELDS = ("variant", "action_origin", "profile", "observation", "k_b_joints", "online")


@dataclass(frozen=True)
class RunSettings:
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
    # an online run (kind "online", repro.rl.online): its episode in control steps, the spec's episode keys in steps;
    # empty for an episodic run with resets
    online: dict[str, int] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "RunSettings":
        """Inverse of to_dict; a dict with missing or extra fields raises ValueError (a stale file).
        A field of _LATER_FIELDS that the dict lacks takes its default, the value every run whose
        config.json lacks it was trained with."""
        names = {f.name for f in fields(cls)}
        defaults = {f.name: f.default_factory() if f.default_factory is not MISSING else f.default
                    for f in fields(cls) if f.name in _LATER_FIELDS}
        data = {**defaults, **data}
        if set(data) != names:
            raise ValueError(f"run config fields {sorted(data)} differ from {sorted(names)}")
        return cls(**{**data, "k_b": float(data["k_b"]), "ppo": dict(data["ppo"]),
                      "k_b_joints": dict(data["k_b_joints"]), "online": dict(data["online"])})

"""What every kind of spec shares: its title and profile, the figure it is loaded as, and its
expansion into runs (each kind's model says how)."""

from pathlib import Path
from typing import Annotated, Any, ClassVar, Self

from pydantic import AfterValidator, PrivateAttr

from repro.harness.spec.fields import IML_METHODS, MAX_SMOOTHING, Title
from repro.harness.spec.profiles import LITERAL, PROFILES_FILE, Profile, get_profile, load_profiles
from repro.schema import Table, Within, one_of
from repro.settings import RunSettings


def _profile(name: str) -> str:
    return one_of(name, load_profiles(), f"profiles of {PROFILES_FILE.name}")


class SpecFile(Table):
    """What every spec has: a title, and the profile it is run under (literal unless it says).

    Loaded as a figure (load_spec), it also knows its file, its figure name (FIG, or FIG_PROFILE
    under another profile than literal) and, once bound, `profile` is the profile it runs under."""

    title: Title
    profile: Annotated[str, AfterValidator(_profile)] | None = None
    derived: ClassVar[tuple[str, ...]] = ()  # the derived results (repro.harness.derived) its figure reads
    _path: Path = PrivateAttr(Path())
    _figure: str = PrivateAttr("")

    @property
    def path(self) -> Path:
        return self._path

    @property
    def figure(self) -> str:
        return self._figure

    @property
    def sources(self) -> tuple["SpecFile", ...]:
        """The specs whose runs this one evaluates; none for a kind that trains its own."""
        return ()

    def not_replayable(self) -> str | None:
        """Why `repro replay` cannot replay this spec's policies (None: it can)."""
        return None

    def bound(self, path: Path, profile: str | None = None) -> Self:
        """This spec loaded from `path` under `profile` (default: its own, else literal); a profile
        other than literal must be one of profiles.toml's, which is validated here."""
        name = profile or self.profile or LITERAL
        if name != LITERAL:
            get_profile(name)
        spec = self.model_copy(update={"profile": name} if name == LITERAL else
                               {"profile": name, "title": f"{self.title} ({name} profile)"})
        spec._path, spec._figure = path, path.stem if name == LITERAL else f"{path.stem}_{name}"
        return spec

    def profile_settings(self) -> Profile:
        return get_profile(self.profile or LITERAL)

    def runs(self, smoke: bool = False, seeds: int | None = None) -> list[RunSettings]:
        """The runs this spec needs (seeds 0..`seeds`-1 if given, else the spec's counts)."""
        raise NotImplementedError


class PlotTable(Table):
    """[plot]: how a figure draws its curves. Read like the table the file wrote: `key in plot` is
    whether the file sets it, `plot.get(key, default)` its value or the default."""

    smoothing: Annotated[int, Within(1, MAX_SMOOTHING)] | None = None

    def __contains__(self, key: str) -> bool:
        return key in self.model_fields_set

    def __getitem__(self, key: str) -> Any:
        if key not in self:
            raise KeyError(key)
        return getattr(self, key)

    def get(self, key: str, default: Any = None) -> Any:
        return self[key] if key in self else default


def run_name(method: str, k_b: float, gait: str, seed: int, smoke: bool, variant: str = "") -> str:
    """Readable run name, e.g. INL_kb0.5_biped_stepping_s0 (INL_kb0.5_biped_stepping_bf16_s0 for
    variant bf16); IML runs carry no k_b (it is unused)."""
    kb = "" if method in IML_METHODS else f"_kb{k_b:g}"
    return f"{method}{kb}_{gait}{f'_{variant}' if variant else ''}_s{seed}{'_smoke' if smoke else ''}"

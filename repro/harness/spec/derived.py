"""Specs of kinds 'adaptation' and 'snapshots': they train nothing of their own but evaluate the
policies of their `source` specs, so running one runs the sources' grids."""

from typing import Annotated, Any, ClassVar, Literal, Self

from pydantic import BeforeValidator, PrivateAttr, model_validator

from repro.harness.spec.base import SpecFile
from repro.harness.spec.curves import CurvesPlotTable, CurvesSpec
from repro.settings import RunSettings


def _listed(value: Any) -> Any:
    """One figure name, or a non-empty list of them."""
    names = [value] if isinstance(value, str) else value
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise ValueError("a figure name or a list of figure names")
    return names


class DerivedSpec(SpecFile):
    """A spec that evaluates the policies its sources (curves specs) train; its kind's `derived` names
    the derived results its figure reads, measured from each finished source run."""

    source: Annotated[list[str], BeforeValidator(_listed)]
    _sources: tuple[CurvesSpec, ...] = PrivateAttr(())

    @model_validator(mode="before")
    @classmethod
    def _no_plot(cls, raw: Any) -> Any:
        """[plot]'s keys shape curves: accepted here, they would be silently ignored."""
        if isinstance(raw, dict) and "plot" in raw:
            raise ValueError(f"key 'plot' is not allowed in a spec of kind '{raw.get('kind')}' ([plot] with "
                             f"{', '.join(sorted(CurvesPlotTable.model_fields))} draws 'curves' figures); "
                             f"allowed keys: {', '.join(sorted(cls.model_fields))}")
        return raw

    @property
    def sources(self) -> tuple[CurvesSpec, ...]:
        return self._sources

    def not_replayable(self) -> str | None:
        return (f"kind '{self.kind}' trains no policies of its own; replay its source figure(s) instead: "
                f"repro replay {' '.join(s.figure for s in self.sources)}")

    def with_sources(self, sources: tuple[CurvesSpec, ...]) -> Self:
        spec = self.model_copy()
        spec._sources = sources
        return spec

    def runs(self, smoke: bool = False, seeds: int | None = None) -> list[RunSettings]:
        """The runs of its sources, in order."""
        return [run for source in self.sources for run in source.runs(smoke, seeds)]


class AdaptationSpec(DerivedSpec):
    """Fig. 12: how far each source policy's feedforward can be rescaled (the adaptation ranges)."""

    kind: Literal["adaptation"]
    derived: ClassVar[tuple[str, ...]] = ("adaptation",)


class SnapshotsSpec(DerivedSpec):
    """Figs. 10-11: snapshots of each source policy's motion, drawn from the policies themselves."""

    kind: Literal["snapshots"]

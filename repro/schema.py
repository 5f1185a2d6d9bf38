"""Data files declared as pydantic models; load_table() turns a ValidationError into a ReproError
of the project's form: the file, the table and key, the bad value, what is allowed, the closest name."""

import math
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, TypeVar, get_args, get_origin

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    GetCoreSchemaHandler,
    ValidationError,
    ValidationInfo,
    field_validator,
)
from pydantic_core import PydanticCustomError, core_schema

from repro.errors import ReproError
from repro.tomlfile import closest, read_toml


def _distinct(names: list[str]) -> list[str]:
    if len(set(names)) != len(names):
        raise ValueError("distinct names")
    return names


Number = Annotated[float, Field(allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Text = Annotated[str, Field(min_length=1)]
Names = Annotated[list[Text], Field(min_length=1), AfterValidator(_distinct)]


class Table(BaseModel):
    """A TOML table: strictly typed (no "1" for 1, no true for a number), no unknown keys, read-only."""

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)


class DataFile(Table):
    """A file of repro/data/<kind>/<name>.toml: its `name` is its file name."""

    name: Text

    @field_validator("name")
    @classmethod
    def _is_the_file_name(cls, name: str, info: ValidationInfo) -> str:
        if name != info.context["file_name"]:
            raise ValueError(f"the file name '{info.context['file_name']}'")
        return name


def one_of(value: str, names: Iterable[str], what: str = "") -> str:
    """`value` if it is one of `names` (a name that only the data knows: a robot, a joint, a mix)."""
    names = tuple(names)
    if value not in names:
        raise PydanticCustomError("one_of", "allowed: {allowed}", {"allowed": names, "what": what})
    return value


@dataclass(frozen=True)
class Within:
    """A finite number in [low, high], a whole one if annotated int (`Annotated[int, Within(1, 1000)]`):
    a wrong type, nan, inf and a value out of range are all told the one range that is allowed."""

    low: float | None = None
    high: float | None = None

    def __get_pydantic_core_schema__(self, source: type, handler: GetCoreSchemaHandler) -> core_schema.CoreSchema:
        return core_schema.no_info_plain_validator_function(self._check if source is int else self._check_float)

    def _allowed(self, what: str) -> str:
        if self.high is None:
            return what if self.low is None else f"{what} >= {self.low}"
        return f"{what} in [{'-inf' if self.low is None else self.low}, {self.high}]"

    def _in_range(self, value: float) -> bool:
        return (self.low is None or value >= self.low) and (self.high is None or value <= self.high)

    def _check(self, value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or not self._in_range(value):
            raise PydanticCustomError("within", "{allowed}", {"allowed": self._allowed("a whole number")})
        return value

    def _check_float(self, value: Any) -> float:
        try:  # a whole number beyond float's range is no finite number
            number = float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else math.nan
        except OverflowError:
            number = math.inf
        if not math.isfinite(number) or not self._in_range(number):
            raise PydanticCustomError("within", "{allowed}", {"allowed": self._allowed("a finite number")})
        return number


_ALLOWED = {  # what the message says is allowed, by pydantic error type; other types say pydantic's words
    "float_type": "a finite number", "finite_number": "a finite number", "bool_type": "true or false",
    "string_type": "a non-empty string", "string_too_short": "a non-empty string", "list_type": "a list",
    "dict_type": "a table", "model_type": "a table (key = value lines)", "too_short": "a list of {min_length} or more items",
    "too_long": "a list of {max_length} or fewer items", "greater_than": "a number > {gt}",
    "greater_than_equal": "a number >= {ge}", "less_than_equal": "a number <= {le}", "value_error": "{error}",
    "within": "{allowed}",
}
Model = TypeVar("Model", bound=BaseModel)


def load_table(model: type[Model], path: Path, data: dict[str, Any] | None = None) -> Model:
    """Read `path` (or take its `data`, already read) as one `model`; the first problem (unknown keys
    first) becomes the ReproError. The validators' context holds the file name (and, once its key is
    read, a gait's robot)."""
    try:
        return model.model_validate(read_toml(path) if data is None else data, context={"file_name": path.stem})
    except ValidationError as exc:
        errors = sorted(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")
        more = {1: "", 2: " (and 1 more problem)"}.get(len(errors), f" (and {len(errors) - 1} more problems)")
        raise ReproError(f"{path}: {_problem(model, errors[0])}{more}") from None


def _problem(model: type[BaseModel], error: dict[str, Any]) -> str:
    """One pydantic error in the project's words: where, which key, the bad value, what is allowed."""
    kind, value, ctx, loc = error["type"], error["input"], error.get("ctx", {}), error["loc"]
    is_key = loc[-1:] == ("[key]",)  # a table's key failed (a joint name), not its value
    table, key, owner = _locate(model, loc[:-2] if is_key else loc)
    shown = table if "[" in table else f"[{table}]"  # a table of tables as TOML heads it, [variants.bf16]
    if not key:  # about a whole table: a check across its keys, or a value that is no table
        if kind == "value_error":
            return f"{shown}: {ctx['error']}" if table else str(ctx["error"])
        table, key, owner = "", table, _locate(model, loc[:-1])[2]  # the key's own table says what it holds
    where = f"{shown}: " if table else ""
    field = owner.model_fields.get(re.split(r"[.\[]", key)[0])
    about = f" ({field.description})" if field and field.description and kind != "value_error" else ""
    if kind == "extra_forbidden":
        allowed = owner.model_fields
        return f"{where}unknown key '{key}'{closest(key, allowed)}; allowed keys: {', '.join(sorted(allowed))}"
    if kind == "missing":
        return f"{where}missing required key '{key}'{about}"
    if kind in ("one_of", "literal_error"):
        names = ctx["allowed"] if kind == "one_of" else re.findall(r"'([^']*)'", ctx["expected"])
        hint = closest(value, names) if isinstance(value, str) else ""
        what = f" ({ctx['what']})" if ctx.get("what") else ""
        return f"{where}key '{key}' {'has key' if is_key else '='} {value!r}{hint}; allowed{what}: {', '.join(names)}"
    allowed = _ALLOWED[kind].format(**ctx) if kind in _ALLOWED else error["msg"]
    return f"{where}key '{key}' {'has key' if is_key else '='} {value!r}; allowed: {allowed}{about}"


def _locate(model: type[BaseModel], loc: tuple[str | int, ...]) -> tuple[str, str, type[BaseModel]]:
    """Split an error's location into the innermost table ('segments[2]'), the key in it
    ('joints.FR_knee') and that table's model, by walking the models' annotations."""
    node: Any = model
    owner, start = model, 0
    for i, part in enumerate(loc):
        if isinstance(node, type) and issubclass(node, BaseModel):
            owner, start = node, i
            extra = node.__annotations__.get("__pydantic_extra__")  # dict[str, X]: a table of any keys, each an X
            if part not in node.model_fields and extra is None:  # an unknown key
                return _dotted(loc[:i]), _dotted(loc[i:]), node
            node = node.model_fields[part].annotation if part in node.model_fields else get_args(extra)[-1]
        else:  # an item of a list (list[X]) or a value of a table (dict[str, X])
            node = get_args(node)[-1] if get_args(node) else Any
        while get_origin(node) is Annotated or type(None) in get_args(node):  # Annotated[X, ...], X | None: X
            node = get_args(node)[0]
    if isinstance(node, type) and issubclass(node, BaseModel):  # the error is about a whole table
        owner, start = node, len(loc)
    return _dotted(loc[:start]), _dotted(loc[start:]), owner


def _dotted(loc: tuple[str | int, ...]) -> str:
    return "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in loc).lstrip(".")

"""Data files declared as pydantic models; load_table() turns a ValidationError into a ReproError
of the project's form: the file, the table and key, the bad value, what is allowed, the closest name."""

import re
from collections.abc import Iterable
from pathlib import Path
from typing import Annotated, Any, TypeVar, get_args, get_origin

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
)
from pydantic_core import PydanticCustomError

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


_ALLOWED = {  # what the message says is allowed, by pydantic error type; other types say pydantic's words
    "float_type": "a finite number", "finite_number": "a finite number", "bool_type": "true or false",
    "string_type": "a non-empty string", "string_too_short": "a non-empty string", "list_type": "a list",
    "dict_type": "a table", "model_type": "a table (key = value lines)", "too_short": "a list of {min_length} or more items",
    "too_long": "a list of {max_length} or fewer items", "greater_than": "a number > {gt}",
    "greater_than_equal": "a number >= {ge}", "less_than_equal": "a number <= {le}", "value_error": "{error}",
}
Model = TypeVar("Model", bound=BaseModel)


def load_table(model: type[Model], path: Path) -> Model:
    """Read `path` as one `model`; the first problem (unknown keys first) becomes the ReproError.
    The validators' context holds the file name (and, once its key is read, a gait's robot)."""
    try:
        return model.model_validate(read_toml(path), context={"file_name": path.stem})
    except ValidationError as exc:
        errors = sorted(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")
        more = {1: "", 2: " (and 1 more problem)"}.get(len(errors), f" (and {len(errors) - 1} more problems)")
        raise ReproError(f"{path}: {_problem(model, errors[0])}{more}") from None


def _problem(model: type[BaseModel], error: dict[str, Any]) -> str:
    """One pydantic error in the project's words: where, which key, the bad value, what is allowed."""
    kind, value, ctx, loc = error["type"], error["input"], error.get("ctx", {}), error["loc"]
    is_key = loc[-1:] == ("[key]",)  # a table's key failed (a joint name), not its value
    table, key, owner = _locate(model, loc[:-2] if is_key else loc)
    if not key:  # about a whole table: a check across its keys, or a value that is no table
        if kind == "value_error":
            return f"{table}: {ctx['error']}" if table else str(ctx["error"])
        table, key = "", table
    where = f"{table}: " if table else ""
    if kind == "extra_forbidden":
        allowed = owner.model_fields
        return f"{where}unknown key '{key}'{closest(key, allowed)}; allowed keys: {', '.join(sorted(allowed))}"
    if kind == "missing":
        return f"{where}missing required key '{key}'"
    if kind in ("one_of", "literal_error"):
        names = ctx["allowed"] if kind == "one_of" else re.findall(r"'([^']*)'", ctx["expected"])
        hint = closest(value, names) if isinstance(value, str) else ""
        what = f" ({ctx['what']})" if ctx.get("what") else ""
        return f"{where}key '{key}' {'has key' if is_key else '='} {value!r}{hint}; allowed{what}: {', '.join(names)}"
    allowed = _ALLOWED[kind].format(**ctx) if kind in _ALLOWED else error["msg"]
    field = owner.model_fields.get(re.split(r"[.\[]", key)[0])
    about = f" ({field.description})" if field and field.description and kind != "value_error" else ""
    return f"{where}key '{key}' = {value!r}; allowed: {allowed}{about}"


def _locate(model: type[BaseModel], loc: tuple[str | int, ...]) -> tuple[str, str, type[BaseModel]]:
    """Split an error's location into the innermost table ('segments[2]'), the key in it
    ('joints.FR_knee') and that table's model, by walking the models' annotations."""
    node: Any = model
    owner, start = model, 0
    for i, part in enumerate(loc):
        if isinstance(node, type) and issubclass(node, BaseModel):
            owner, start = node, i
            if part not in node.model_fields:  # an unknown key
                return _dotted(loc[:i]), _dotted(loc[i:]), node
            node = node.model_fields[part].annotation
        else:  # an item of a list (list[X]) or a value of a table (dict[str, X])
            node = get_args(node)[-1] if get_args(node) else Any
        while get_origin(node) is Annotated:
            node = get_args(node)[0]
    if isinstance(node, type) and issubclass(node, BaseModel):  # the error is about a whole table
        owner, start = node, len(loc)
    return _dotted(loc[:start]), _dotted(loc[start:]), owner


def _dotted(loc: tuple[str | int, ...]) -> str:
    return "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in loc).lstrip(".")

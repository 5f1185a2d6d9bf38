"""Read the project's TOML data files with errors a user can act on (file, line, key, allowed)."""

import difflib
import tomllib
from pathlib import Path
from typing import Any, Iterable

from repro.errors import ReproError


def read_toml(path: Path) -> dict[str, Any]:
    """Parse `path`; a syntax error names the file and line instead of raising a traceback."""
    try:
        with open(path, "rb") as handle:
            return tomllib.load(handle)
    except FileNotFoundError:
        raise ReproError(f"{path}: file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ReproError(f"{path}: TOML syntax error: {exc}") from None


def closest(word: str, choices: Iterable[str]) -> str:
    """A ' (did you mean X?)' hint, or '' when nothing is close."""
    match = difflib.get_close_matches(word, list(choices), n=1)
    return f" (did you mean '{match[0]}'?)" if match else ""


def check_keys(where: str, table: dict[str, Any], required: set[str], optional: set[str] = frozenset()) -> None:
    """Reject unknown keys (with a suggestion) and missing required ones."""
    allowed = required | optional
    for key in table:
        if key not in allowed:
            raise ReproError(
                f"{where}: unknown key '{key}'{closest(key, allowed)}; allowed keys: {', '.join(sorted(allowed))}"
            )
    missing = sorted(required - table.keys())
    if missing:
        raise ReproError(f"{where}: missing required key(s): {', '.join(missing)}")


def expect_number(where: str, key: str, value: Any, low: float | None = None, high: float | None = None) -> float:
    """A real number within [low, high]; bools are not numbers here."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ReproError(f"{where}: key '{key}' must be a number, got {value!r}")
    if (low is not None and value < low) or (high is not None and value > high):
        lo = "-inf" if low is None else low
        hi = "inf" if high is None else high
        raise ReproError(f"{where}: key '{key}' = {value!r} is outside the allowed range [{lo}, {hi}]")
    return float(value)

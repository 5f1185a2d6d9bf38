"""Read the project's TOML data files with errors a user can act on (file, line, key, allowed)."""

import difflib
import math
import tomllib
from pathlib import Path
from typing import Any, Iterable

from repro.errors import ReproError


def read_toml(path: Path, what: str = "file") -> dict[str, Any]:
    """Parse `path`; a missing, unreadable or non-UTF-8 file or a syntax error (with its line)
    becomes a ReproError naming the file, instead of a traceback. `what` names the file's role."""
    try:
        with open(path, "rb") as handle:
            return tomllib.load(handle)
    except FileNotFoundError:
        raise ReproError(f"{path}: file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ReproError(f"{path}: TOML syntax error: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ReproError(f"{path}: cannot be read as a TOML {what} ({exc}); allowed: a UTF-8 text file") from None


def closest(word: str, choices: Iterable[str]) -> str:
    """A ' (did you mean X?)' hint, or '' when nothing is close."""
    match = difflib.get_close_matches(word, list(choices), n=1)
    return f" (did you mean '{match[0]}'?)" if match else ""


def check_keys(where: str, table: dict[str, Any], required: set[str], optional: set[str] = frozenset()) -> None:
    """Reject unknown keys (with a suggestion) and missing required ones."""
    if not isinstance(table, dict):
        raise ReproError(f"{where}: must be a table (key = value lines), got {table!r}")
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
    """A finite real number within [low, high]; bools are not numbers here, nor are nan and inf."""
    lo = "-inf" if low is None else low
    hi = "inf" if high is None else high
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        within = f" in [{lo}, {hi}]" if low is not None or high is not None else ""
        raise ReproError(f"{where}: key '{key}' must be a finite number{within}, got {value!r}")
    if (low is not None and value < low) or (high is not None and value > high):
        raise ReproError(f"{where}: key '{key}' = {value!r} is outside the allowed range [{lo}, {hi}]")
    return float(value)


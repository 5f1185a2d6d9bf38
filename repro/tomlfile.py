"""Read the project's TOML data files with errors a user can act on (file, line, key, allowed)."""

import difflib
import tomllib
from pathlib import Path
from typing import Any, Iterable

from repro.errors import ReproError

MAX_DEPTH = 32  # tables and lists within each other: no data file nests more than 4 deep



def read_toml(path: Path, what: str = "file") -> dict[str, Any]:
    """Parse `path`; a missing, unreadable or non-UTF-8 file or a syntax error (with its line)
    becomes a ReproError naming the file, instead of a traceback. `what` names the file's role."""
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
    except RecursionError:
        raise ReproError(f"{path}: lists or tables nested too deep to parse; allowed: at most {MAX_DEPTH} levels") from None
    except FileNotFoundError:
        raise ReproError(f"{path}: file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ReproError(f"{path}: TOML syntax error: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ReproError(f"{path}: cannot be read as a TOML {what} ({exc}); allowed: a UTF-8 text file") from None
    _check_depth(path, data)
    return data


def _check_depth(path: Path, data: dict[str, Any]) -> None:
    """No list or table nested deeper than MAX_DEPTH (validating one 20,000 deep would exhaust
    Python's recursion); walked without recursion, the first too-deep key named."""
    stack: list[tuple[str, Any, int]] = [(key, value, 1) for key, value in data.items()]
    while stack:
        where, value, depth = stack.pop()
        if depth > MAX_DEPTH:
            top = where.split(".")[0].split("[")[0]
            raise ReproError(f"{path}: key '{top}' nests lists or tables more than {MAX_DEPTH} deep; allowed: at most {MAX_DEPTH}")
        if isinstance(value, dict):
            stack += [(f"{where}.{key}", item, depth + 1) for key, item in value.items()]
        elif isinstance(value, list):
            stack += [(f"{where}[{i}]", item, depth + 1) for i, item in enumerate(value)]


def closest(word: str, choices: Iterable[str]) -> str:
    """A ' (did you mean X?)' hint, or '' when nothing is close."""
    match = difflib.get_close_matches(word, list(choices), n=1)
    return f" (did you mean '{match[0]}'?)" if match else ""

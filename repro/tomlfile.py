"""Read the project's TOML data files with errors a user can act on (file, line, key, allowed)."""

import difflib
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

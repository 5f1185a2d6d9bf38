"""A run's files as every layer writes and reads them: names, the curve's columns, whole-file writes.

Training writes these files and the cache reads them, so they are defined here, below both. Every
file is written whole (temp file + fsync + os.replace), so a crash, Ctrl-C or kill -9 leaves either
the old file or the new one, never half of one.
"""

import csv
import hashlib
import io
import json
import os
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from repro.errors import ReproError

INTEGER_CURVE_COLUMNS = ("timesteps", "episodes", "failures")
CURVE_COLUMNS = ("timesteps", "ep_rew_mean", "ep_rew_std", "ep_len_mean", "episodes", "failures", "wall_s", "steps_per_s")
CONFIG_FILE, META_FILE, CURVE_FILE, PROGRESS_FILE = "config.json", "meta.json", "curve.csv", "progress.json"
POLICY_FILE, CKPT_DIR, CKPT_STATE, LOCK_FILE = "policy.zip", "ckpt", "state.json", ".lock"
DIGESTS = "digests"  # meta.json's key: {file name: sha256} of a finished run's DIGESTED files
DIGESTED = (CURVE_FILE, POLICY_FILE)
MAX_JSON_BYTES = 16 * 2**20  # a run's JSON files hold kilobytes; more is not one of them (or /dev/zero)
MAX_CURVE_BYTES = 256 * 2**20  # a curve row is ~60 bytes: millions of rows
MAX_NAME_BYTES = 255  # a file name's limit on Linux and macOS file systems
MAX_TIMESTEPS = 10**10  # far beyond any run (10^7 steps is a full figure's); bounds a curve's and a spec's steps
_UMASK = os.umask(0o022)  # read once (os.umask can only be read by setting it), then restored
os.umask(_UMASK)


# --- atomic writes -------------------------------------------------------------------------------

def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write `path` whole or not at all: a temp file in the same folder, fsync, then os.replace."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes files private; results are for everyone to read
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextmanager
def atomic_output(path: Path) -> Iterator[Path]:
    """For a library that writes to a file name (matplotlib, PIL, torch.jit.save, ffmpeg): a temp path
    in `path`'s folder, with its extension, moved onto `path` when the block ends; removed if the block
    fails, so a full disk or a crash leaves the old file as it was."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=f".tmp{path.suffix}")
    os.fchmod(fd, 0o666 & ~_UMASK)
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def safe_name(name: str, what: str) -> str:
    """`name` if it can be one file or folder name inside a results or figures folder; else a
    ReproError saying why. A name that becomes a path must never climb out of its folder ('..'),
    go deeper ('a/b'), hide (a leading '.' is how clean and the cache mark their own folders) or
    exceed what a file system takes."""
    problem = ("is empty" if not name else
               "is '.' or '..', which name a folder's own or its parent" if name in (".", "..") else
               "contains '/', '\\' or a NUL character" if any(c in name for c in "/\\\0") else
               "starts with '.', which hides it (and marks the cache's own folders)" if name.startswith(".") else
               f"is longer than {MAX_NAME_BYTES} bytes" if len(name.encode("utf-8", "surrogateescape")) > MAX_NAME_BYTES
               else "")
    if problem:
        raise ReproError(f"{what} {name!r} {problem}; allowed: one file name, not starting with '.' "
                         "(it becomes the name of a folder or file)")
    return name


def read_bounded(path: Path, limit: int) -> bytes:
    """A regular file's bytes, at most `limit` of them: ValueError for a larger file or for anything
    that is not a regular file (a link to /dev/zero, a FIFO), which no run writes."""
    with open(path, "rb") as handle:
        if not stat.S_ISREG(os.fstat(handle.fileno()).st_mode):
            raise ValueError("not a regular file")
        data = handle.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"larger than {limit // 2**20} MB, which no run file is")
    return data


def sha256_of(path: Path) -> str:
    """The file's sha256, read in blocks (policies are megabytes)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(2**20), b""):
            digest.update(block)
    return digest.hexdigest()


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write_text(path, json.dumps(obj, indent=2) + "\n")


def csv_text(rows: list[dict[str, Any]], columns: tuple[str, ...]) -> str:
    """Rows as CSV text with a header, for writing whole with atomic_write_text."""
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue()


def read_curve(path: Path) -> list[dict[str, float | int]]:
    """A curve.csv's rows as numbers; ValueError if it is truncated or malformed (a corrupt file)."""
    return parse_curve(read_bounded(path, MAX_CURVE_BYTES).decode("utf-8"))


def parse_curve(text: str) -> list[dict[str, float | int]]:
    """read_curve on text already read, so that roll_back can try the text without its torn line."""
    if text and not text.endswith("\n"):
        raise ValueError("last line is cut off")
    reader = csv.reader(text.splitlines())
    header = next(reader, None)
    if header is None or any(column not in header for column in CURVE_COLUMNS):
        raise ValueError(f"header {header} lacks columns {', '.join(CURVE_COLUMNS)}")
    rows, last = [], 0.0
    for line, fields in enumerate(reader, start=2):
        if len(fields) != len(header):
            raise ValueError(f"line {line} has {len(fields)} fields, header has {len(header)}")
        try:
            row = {column: int(value) if column in INTEGER_CURVE_COLUMNS else float(value)
                   for column, value in zip(header, fields)}
        except ValueError:
            raise ValueError(f"line {line} has a non-number: {fields}") from None
        if not 0 < row["timesteps"] <= MAX_TIMESTEPS:
            raise ValueError(f"line {line}: timesteps {row['timesteps']} outside [1, {MAX_TIMESTEPS:.0e}]")
        if not row["timesteps"] > last:
            raise ValueError(f"line {line}: timesteps {row['timesteps']:g} do not increase")
        last = row["timesteps"]
        rows.append(row)
    return rows


def read_json(path: Path) -> Any:
    """Parsed JSON; ValueError (json.JSONDecodeError) if the file is not JSON."""
    return json.loads(read_bounded(path, MAX_JSON_BYTES).decode("utf-8"))


# --- digests: a finished run's files are its own ---------------------------------------------------

def file_digests(folder: Path) -> dict[str, str]:
    """The sha256 of each DIGESTED file the folder holds, as a finished run's meta.json records them."""
    return {name: sha256_of(folder / name) for name in DIGESTED if (folder / name).is_file()}


def digest_mismatch(path: Path, meta: Any = None) -> str | None:
    """Why `path` is not the file its run recorded in meta.json `digests` (its sha256 differs: swapped,
    edited or damaged), or None: it matches, or its run recorded none (a run finished before runs
    recorded digests: accepted, unverified). `meta` is the parsed meta.json, for a caller that read it."""
    if meta is None:
        try:
            meta = read_json(path.parent / META_FILE)
        except (OSError, ValueError):
            return None
    digests = meta.get(DIGESTS) if isinstance(meta, dict) else None
    recorded = digests.get(path.name) if isinstance(digests, dict) else None
    if recorded is None:
        return None
    actual = sha256_of(path)
    if actual == recorded:
        return None
    return f"{path.name}: sha256 {actual[:12]}... differs from {str(recorded)[:12]}... recorded in {META_FILE} (tampered or corrupt)"


def check_digest(path: Path) -> None:
    """Refuse a run's file (a policy about to be loaded) that is not the one its run recorded."""
    problem = digest_mismatch(path)
    if problem:
        raise ReproError(f"{path.parent}: {problem}; it is never used: restore the run's own file "
                         "(git checkout) or retrain the run with `repro run --force`")

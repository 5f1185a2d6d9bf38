"""A run's files as every layer writes and reads them: names, the curve's columns, whole-file writes.

Training writes these files and the cache reads them, so they are defined here, below both. Every
file is written whole (temp file + fsync + os.replace), so a crash, Ctrl-C or kill -9 leaves either
the old file or the new one, never half of one.
"""

import csv
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any

INTEGER_CURVE_COLUMNS = ("timesteps", "episodes", "failures")
CURVE_COLUMNS = ("timesteps", "ep_rew_mean", "ep_rew_std", "ep_len_mean", "episodes", "failures", "wall_s", "steps_per_s")
CONFIG_FILE, META_FILE, CURVE_FILE, PROGRESS_FILE = "config.json", "meta.json", "curve.csv", "progress.json"
POLICY_FILE, CKPT_DIR, CKPT_STATE, LOCK_FILE = "policy.zip", "ckpt", "state.json", ".lock"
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


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write_text(path, json.dumps(obj, indent=2) + "\n")


def prune_checkpoints(ckpt: Path, keep: str) -> None:
    """Remove the checkpoint models other than `keep`, once the pointer naming `keep` is written."""
    for old in ckpt.glob("model_*.zip"):
        if old.name != keep:
            old.unlink()


def csv_text(rows: list[dict[str, Any]], columns: tuple[str, ...]) -> str:
    """Rows as CSV text with a header, for writing whole with atomic_write_text."""
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue()


def read_curve(path: Path) -> list[dict[str, float | int]]:
    """A curve.csv's rows as numbers; ValueError if it is truncated or malformed (a corrupt file)."""
    return parse_curve(path.read_text(encoding="utf-8"))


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
        if not row["timesteps"] > last:
            raise ValueError(f"line {line}: timesteps {row['timesteps']:g} do not increase")
        last = row["timesteps"]
        rows.append(row)
    return rows


def read_json(path: Path) -> Any:
    """Parsed JSON; ValueError (json.JSONDecodeError) if the file is not JSON."""
    return json.loads(path.read_text(encoding="utf-8"))

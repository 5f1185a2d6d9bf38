"""A run's checkpoint, for both trainers: the model with its optimizer state, the curve rows it
belongs to, and any state kept beside it (an online run's robot), in the run folder's ckpt/.

Crash safety (docs/robustness.md, "Kill -9 at any moment"): every file is written whole (temp file
in the same folder, fsync, os.replace: repro.files.atomic_write_*), in this order: the model and the
files beside it, then curve.csv, then the pointer ckpt/state.json that names them and counts the
curve rows they belong to, and only then are the previous checkpoint's files removed. A crash at
any moment leaves the previous pointer with every file it names, or the new one with every file it
names, and a curve.csv with at least the rows the pointer counts; `resume` rolls the curve back to
those rows, so a resumed run continues the same curve without a duplicated or a missing row.
"""

import io
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, Protocol, TypeVar

from repro.errors import ReproError
from repro.files import (
    CKPT_DIR,
    CKPT_STATE,
    CURVE_FILE,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
    csv_text,
    read_curve,
    read_json,
)

MODEL = "model"  # the pointer's key for the model file; each file beside it has a key of its own
COUNTS = ("timesteps", "rows")  # the pointer's other keys: the checkpoint's steps and its curve rows


class Saveable(Protocol):
    """What a checkpoint needs of a model: its step count and a save to a file object (SB3's save)."""

    num_timesteps: int

    def save(self, path: io.BytesIO) -> None: ...


Model = TypeVar("Model", bound=Saveable)


def save(run_dir: Path, model: Saveable, rows: list[dict[str, Any]], columns: tuple[str, ...],
         beside: Mapping[str, Any] | None = None) -> None:
    """Checkpoint `model` and the curve `rows` (CSV with `columns`), with the JSON values of `beside`
    by name (each in NAME_STEPS.json), in the order that keeps the previous checkpoint valid until
    the pointer names the new one."""
    beside = dict(beside or {})
    ckpt = run_dir / CKPT_DIR
    ckpt.mkdir(exist_ok=True)
    steps = int(model.num_timesteps)
    names = {MODEL: f"{MODEL}_{steps}.zip", **{name: f"{name}_{steps}.json" for name in beside}}
    buffer = io.BytesIO()
    model.save(buffer)
    atomic_write_bytes(ckpt / names[MODEL], buffer.getvalue())
    for name, value in beside.items():
        atomic_write_json(ckpt / names[name], value)
    atomic_write_text(run_dir / CURVE_FILE, csv_text(rows, columns))
    atomic_write_json(ckpt / CKPT_STATE, {"timesteps": steps, "rows": len(rows), **names})
    prune(ckpt)


@dataclass(frozen=True)
class Resumed(Generic[Model]):
    """Where a run starts: the last checkpoint's model and curve rows, or nothing (a fresh start)."""

    model: Model | None  # None: no checkpoint, train from 0 steps
    rows: list[dict[str, Any]]  # the curve rows the model belongs to (none on a fresh start)
    steps: int  # the checkpoint's steps (0 on a fresh start)
    dropped_rows: int  # curve rows discarded: written after the checkpoint, or with no checkpoint at all
    beside: dict[str, Any] = field(default_factory=dict)  # the values saved beside the model, by name

    def note(self, detail: str = "") -> str:
        """How the run starts, in one line; `detail` follows the checkpoint's steps."""
        if self.model is None:
            return f"no checkpoint: discarded {self.dropped_rows} curve rows" if self.dropped_rows else "fresh start"
        note = f"resumed from checkpoint at {self.steps} steps{detail}"
        if self.dropped_rows:
            note += f" (rolled back {self.dropped_rows} curve rows written after it)"
        return note


def resume(run_dir: Path, load: Callable[[Path], Model], beside: tuple[str, ...] = ()) -> Resumed[Model]:
    """The last checkpoint (its model by `load(path)`, the values saved beside it by name) and the
    curve rows it belongs to; rows after it are dropped. A pointer whose rows are not in curve.csv,
    or that names none of a value asked for, is a ReproError (roll_back removes such checkpoints
    before a run trains, so this is a folder edited by hand)."""
    state_path = run_dir / CKPT_DIR / CKPT_STATE
    rows: list[dict[str, Any]] = read_curve(run_dir / CURVE_FILE) if (run_dir / CURVE_FILE).exists() else []
    if not state_path.exists():
        return Resumed(None, [], 0, len(rows))
    state = read_json(state_path)
    steps = int(state["timesteps"])
    kept = [row for row in rows if int(row["timesteps"]) <= steps]
    delete = "delete the run with `repro clean` and rerun it"
    if len(kept) != state["rows"]:
        raise ReproError(f"{run_dir}: curve.csv has {len(kept)} rows up to the checkpoint at {steps} steps, "
                         f"expected {state['rows']}; {delete}")
    missing = [name for name in beside if name not in state]
    if missing:
        raise ReproError(f"{run_dir}: the checkpoint at {steps} steps names no {' or '.join(missing)} file; {delete}")
    ckpt = run_dir / CKPT_DIR
    model = load(ckpt / state[MODEL])
    values = {name: read_json(ckpt / state[name]) for name in beside}
    return Resumed(model, kept, steps, len(rows) - len(kept), values)


def named_files(state: Mapping[str, Any]) -> list[str]:
    """The files of ckpt/ that a pointer (state.json, parsed) names: the model and each file beside it."""
    return [name for key, name in state.items() if key not in COUNTS]


def prune(ckpt: Path) -> None:
    """Remove every file of ckpt/ that its pointer does not name: the previous checkpoint's, once
    the pointer names the new one (and a temp file a killed write left)."""
    keep = {CKPT_STATE, *named_files(read_json(ckpt / CKPT_STATE))}
    for path in ckpt.iterdir():
        if path.name not in keep and path.is_file():
            path.unlink()

"""Rolling back what a crash left in an unfinished run folder, so that it resumes (or restarts)
instead of staying corrupt; a finished run is never touched."""

import shutil
from pathlib import Path

from repro.files import CKPT_DIR, CKPT_STATE, CONFIG_FILE, CURVE_FILE, META_FILE, POLICY_FILE, PROGRESS_FILE, \
    atomic_write_text, parse_curve, read_json
from repro.harness.cache import PARSE_ERRORS, RUN_FILE_PARSERS, checkpoint_steps, read_object


def holds_result(folder: Path) -> bool:
    """Whether the folder holds a finished run: train writes policy.zip last, then the launcher marks
    meta.json complete. Such a folder (meta.json complete, with or without the policy git does not
    keep; or a policy whose meta.json no longer says) is a result that only --force may replace, so
    roll_back never touches it."""
    try:
        return read_object(folder / META_FILE).get("status") in ("complete", "diverged")
    except (OSError, ValueError):
        return (folder / POLICY_FILE).exists()


def roll_back(folder: Path) -> list[str]:
    """Bring an unfinished run whose files a crash or a damaged disk left unusable back to its last
    good state, so that it resumes (or restarts) instead of staying corrupt; one note per change.

    Call it holding the run's lock. It touches only what training writes anew anyway: temp files of
    cut-off writes, a torn last line of curve.csv (every complete row is kept), a checkpoint that
    does not load or does not match the curve (the run then restarts from 0 steps and train
    discards the curve), unreadable config, meta, progress or policy files. A finished run is left
    as it is (holds_result): it stays corrupt, reported and never plotted, until --force.
    """
    temps = [path for path in folder.rglob(".*.tmp") if path.is_file()]
    for temp in temps:
        temp.unlink()
    notes = [f"removed {len(temps)} temp file(s) of writes cut off by a crash"] if temps else []
    if holds_result(folder):
        return notes
    rows = _roll_back_curve(folder, notes)
    _roll_back_checkpoint(folder, rows, notes)
    for name in (CONFIG_FILE, META_FILE, PROGRESS_FILE, POLICY_FILE):
        path = folder / name
        try:
            if path.exists():
                RUN_FILE_PARSERS[name](path)
        except PARSE_ERRORS as exc:
            path.unlink()
            notes.append(f"{name}: {exc}; removed it (the run writes it anew)")
    return notes


def _roll_back_curve(folder: Path, notes: list[str]) -> list[dict[str, float | int]] | None:
    """The curve's rows once a torn last line is dropped; None if curve.csv is damaged otherwise
    (a malformed complete line is not a crash's doing: the run stays corrupt)."""
    path = folder / CURVE_FILE
    if not path.exists():
        return []
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, ValueError):
        return None
    try:
        return parse_curve(text)
    except ValueError:
        if text.endswith("\n"):
            return None
    complete, torn = text[: text.rfind("\n") + 1], text[text.rfind("\n") + 1:]
    try:
        rows = parse_curve(complete) if complete else []
    except ValueError:
        return None
    if complete:
        atomic_write_text(path, complete)
    else:
        path.unlink()
    notes.append(f"{CURVE_FILE}: dropped its torn last line {torn[:40]!r}, kept its {len(rows)} complete row(s)")
    return rows


def _roll_back_checkpoint(folder: Path, rows: list[dict[str, float | int]] | None, notes: list[str]) -> None:
    """Remove a checkpoint that cannot be resumed: unreadable, or not matching the curve's rows."""
    state_path = folder / CKPT_DIR / CKPT_STATE
    if not state_path.exists():
        return
    try:
        steps = checkpoint_steps(state_path)
        expected = read_json(state_path)["rows"]
    except PARSE_ERRORS as exc:
        problem = f"unreadable ({exc})"
    else:
        have = sum(int(row["timesteps"]) <= steps for row in rows) if rows is not None else expected
        if have == expected:
            return
        problem = f"the checkpoint at {steps:,} steps belongs to {expected} curve rows, {CURVE_FILE} has {have}"
    state_path.unlink()  # the pointer first: without it nothing resumes from what is left
    shutil.rmtree(folder / CKPT_DIR)
    notes.append(f"{CKPT_DIR}/{CKPT_STATE}: {problem}; removed the checkpoint, so the run restarts from 0 steps")

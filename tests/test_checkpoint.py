"""repro.rl.checkpoint, the one checkpoint of both trainers: what a save leaves, what a resume gives,
and that a crash at any write of a save leaves a checkpoint that resumes with its own curve rows.
The trainers themselves are tested resuming for real in test_online.py, test_robustness.py and test_ray.py."""

import json
from pathlib import Path
from typing import BinaryIO

import pytest

from repro.errors import ReproError
from repro.files import CURVE_COLUMNS as COLUMNS
from repro.files import csv_text, read_curve
from repro.rl import checkpoint


class Model:
    """What a checkpoint needs of a model: num_timesteps and save(file), here saving its steps as text."""

    def __init__(self, steps: int) -> None:
        self.num_timesteps = steps

    def save(self, path: BinaryIO) -> None:
        path.write(f"weights at {self.num_timesteps}".encode())


def load(path: Path) -> str:
    return path.read_text()


def rows(*steps: int) -> list[dict[str, float]]:
    return [{"timesteps": s, "ep_rew_mean": s / 1000, "ep_rew_std": 0.5, "ep_len_mean": 20.0, "episodes": 4,
             "failures": 0, "wall_s": s / 100, "steps_per_s": 100.0} for s in steps]


def write_curve(run: Path, *steps: int) -> None:
    (run / "curve.csv").write_text(csv_text(rows(*steps), COLUMNS))


def test_a_save_leaves_the_model_the_files_beside_it_the_curve_and_the_pointer_naming_them(tmp_path: Path) -> None:
    checkpoint.save(tmp_path, Model(1024), rows(1024), COLUMNS, beside={"world": {"falls": 0}})
    checkpoint.save(tmp_path, Model(2048), rows(1024, 2048), COLUMNS, beside={"world": {"falls": 3}})
    ckpt = tmp_path / "ckpt"
    assert sorted(p.name for p in ckpt.iterdir()) == ["model_2048.zip", "state.json", "world_2048.json"]
    assert json.loads((ckpt / "state.json").read_text()) == {
        "timesteps": 2048, "rows": 2, "model": "model_2048.zip", "world": "world_2048.json"}
    assert checkpoint.named_files(json.loads((ckpt / "state.json").read_text())) == ["model_2048.zip", "world_2048.json"]
    assert read_curve(tmp_path / "curve.csv") == rows(1024, 2048)

    start = checkpoint.resume(tmp_path, load, beside=("world",))
    assert (start.model, start.steps, start.beside) == ("weights at 2048", 2048, {"world": {"falls": 3}})
    assert start.rows == rows(1024, 2048) and start.note() == "resumed from checkpoint at 2048 steps"


def test_rows_written_after_the_checkpoint_are_rolled_back_and_said(tmp_path: Path) -> None:
    checkpoint.save(tmp_path, Model(1024), rows(1024), COLUMNS)
    write_curve(tmp_path, 1024, 2048, 3072)
    start = checkpoint.resume(tmp_path, load)
    assert start.rows == rows(1024)
    assert start.note(", the robot as it was there") == (
        "resumed from checkpoint at 1024 steps, the robot as it was there (rolled back 2 curve rows written after it)")


def test_without_a_checkpoint_a_run_starts_afresh_and_says_what_it_discarded(tmp_path: Path) -> None:
    start = checkpoint.resume(tmp_path, load)
    assert (start.model, start.rows, start.steps, start.note()) == (None, [], 0, "fresh start")
    write_curve(tmp_path, 1024, 2048)
    start = checkpoint.resume(tmp_path, load)
    assert (start.model, start.rows, start.note()) == (None, [], "no checkpoint: discarded 2 curve rows")


def test_a_checkpoint_that_does_not_match_its_curve_or_lacks_a_file_is_an_error_naming_the_run(tmp_path: Path) -> None:
    checkpoint.save(tmp_path, Model(2048), rows(1024, 2048), COLUMNS)
    with pytest.raises(ReproError, match="names no world file; delete the run with `repro clean`"):
        checkpoint.resume(tmp_path, load, beside=("world",))
    write_curve(tmp_path, 2048)
    with pytest.raises(ReproError, match=r"curve.csv has 1 rows up to the checkpoint at 2048 steps, expected 2"):
        checkpoint.resume(tmp_path, load)


class Crash(BaseException):
    """A kill -9 between two writes: nothing after it runs (BaseException: no handler takes it)."""


@pytest.mark.parametrize("survived", range(7))
def test_a_crash_after_any_write_of_a_save_resumes_the_old_checkpoint_or_the_new_one(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, survived: int) -> None:
    """A save writes the model, the world, the curve, the pointer, then removes the old files (2):
    cut it after each of those steps (and not at all); the run resumes with one checkpoint and its
    own rows, and its next save leaves that checkpoint alone, without a file a cut write left."""
    checkpoint.save(tmp_path, Model(1024), rows(1024), COLUMNS, beside={"world": {"falls": 0}})
    write_curve(tmp_path, 1024, 2048)  # and a row after the checkpoint
    done = []

    def counted(step):
        def wrapper(*args, **kwargs):
            if len(done) == survived:
                raise Crash
            done.append(step)
            return step(*args, **kwargs)
        return wrapper

    for name in ("atomic_write_bytes", "atomic_write_json", "atomic_write_text"):
        monkeypatch.setattr(checkpoint, name, counted(getattr(checkpoint, name)))
    monkeypatch.setattr(Path, "unlink", counted(Path.unlink))
    try:
        checkpoint.save(tmp_path, Model(3072), rows(1024, 2048, 3072), COLUMNS, beside={"world": {"falls": 2}})
    except Crash:
        assert survived < 6
    monkeypatch.undo()
    start = checkpoint.resume(tmp_path, load, beside=("world",))
    if survived < 4:  # the pointer is not written yet: the old checkpoint, and the rows it counts
        assert (start.model, start.beside["world"], [r["timesteps"] for r in start.rows]) == (
            "weights at 1024", {"falls": 0}, [1024])
    else:
        assert (start.model, start.beside["world"], [r["timesteps"] for r in start.rows]) == (
            "weights at 3072", {"falls": 2}, [1024, 2048, 3072])
    (tmp_path / "ckpt" / ".model_5120.zip.x1y2.tmp").write_bytes(b"half a model")  # a write killed midway
    checkpoint.save(tmp_path, Model(4096), rows(1024, 4096), COLUMNS, beside={"world": {"falls": 5}})  # resumed on
    assert sorted(p.name for p in (tmp_path / "ckpt").iterdir()) == ["model_4096.zip", "state.json", "world_4096.json"]

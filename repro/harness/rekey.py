"""Re-key runs made before behaviour versions: the one-time migration to behaviour version 1.

Until behaviour versions, a run key hashed the source bytes of seven training modules and the raw
bytes of the run's data files. A run folder keyed that way at the code of LEGACY_COMMIT computes
exactly what behaviour version 1 computes (tests/test_golden.py's digests were made at that commit
and hold at version 1), so it is moved, not retrained: its folder takes the new key's name and its
config.json the new key's record, with the old key beside it. Its curve, metadata and policy are
not touched. A folder of any other code, data or library versions stays stale.
"""

import hashlib
import subprocess
import tomllib
from pathlib import Path
from typing import Any

from repro import paths
from repro.behaviour import BEHAVIOUR
from repro.files import CONFIG_FILE, atomic_write_json, read_json
from repro.harness.cache import (
    LABELS,
    canonical_json,
    config_record,
    data_content,
    library_versions,
    lock_holder,
    run_dir,
    run_folders,
    run_lock,
)
from repro.settings import RunSettings

LEGACY_COMMIT = "48e1fff1c80fe8da55e8ab786c1a1343821ceae8"
LEGACY_CODE = "e7fb04dc67bbba213122c6d2adf1fd2833e15c0a26211ab55e189f7601ca454a"  # its seven modules' digest
RANGES_FIGURE = "fig12"  # Fig. 12's range folders are named after their source run


def _legacy_file(relative: str) -> bytes | None:
    """A data file as it was at LEGACY_COMMIT (None outside a git checkout that has the commit)."""
    try:
        return subprocess.run(["git", "show", f"{LEGACY_COMMIT}:{relative}"], cwd=paths.ROOT, capture_output=True,
                              check=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        return None


def _file_now(legacy_name: str) -> bytes | None:
    """The bytes a LEGACY_COMMIT path names today (URDFs by file name, wherever they live now)."""
    from repro.sim.robots import load_robot, robot_names

    if legacy_name.startswith("urdf/"):
        urdfs = {load_robot(name).urdf_path for name in robot_names()}
        found = [path for path in urdfs if path.name == legacy_name.removeprefix("urdf/")]
        return found[0].read_bytes() if found else None
    path = paths.PACKAGE_DIR.parent / legacy_name
    return path.read_bytes() if path.is_file() else None


def _legacy_data_digest(config: RunSettings, read: Any) -> str | None:
    """The old key's data digest: sha256 over (path, sha256 of bytes) of the run's robot table,
    gait, rewards.toml and URDF (if in the checkout), sorted by path; `read` gives a file's bytes by its path."""
    from repro.sim.robots import load_robot

    urdf = load_robot(config.robot).urdf_path
    files = [f"repro/data/robots/{config.robot}.toml", f"repro/data/gaits/{config.gait}.toml", "repro/data/rewards.toml"]
    if "pybullet_data" not in urdf.parts:  # pybullet_data's URDF (the A1's) came with its pinned version
        files.append(f"urdf/{urdf.name}")  # where the project's URDFs were at LEGACY_COMMIT
    digest = hashlib.sha256()
    for name in sorted(files):
        data = read(name)
        if data is None:
            return None
        digest.update(name.encode() + b"\0")
        digest.update(hashlib.sha256(data).digest())
    return digest.hexdigest()


def legacy_key_holds(folder: Path, record: dict[str, Any]) -> bool:
    """Whether `folder` is a run keyed by LEGACY_COMMIT's code, data and this machine's libraries,
    and its data then parses to what the run reads now."""
    if "behaviour" in record or record.get("code") != LEGACY_CODE or record.get("versions") != library_versions():
        return False
    config = RunSettings.from_dict(record["config"])
    settings = {k: v for k, v in record["config"].items() if k not in LABELS}
    old_key = hashlib.sha256(canonical_json({"config": settings, "code": record["code"], "data": record["data"],
                                             "versions": record["versions"]}).encode()).hexdigest()
    if old_key != record.get("key") or not folder.name.endswith(old_key[:12]):
        return False
    if _legacy_data_digest(config, _file_now) == record["data"]:
        return True  # the data files are byte for byte those of the old key
    if _legacy_data_digest(config, _legacy_file) != record["data"]:
        return False
    return data_content(config, parse=_legacy_table) == data_content(config)  # the URDF's digest is checked above


def _legacy_table(path: Path) -> dict[str, Any]:
    """A data file of the package as LEGACY_COMMIT had it, parsed (it exists there: its digest matched)."""
    return tomllib.loads(_legacy_file(path.relative_to(paths.ROOT).as_posix()).decode())


def rekey(dry_run: bool = False) -> list[tuple[Path, Path]]:
    """Move every legacy run of LEGACY_COMMIT's code to its behaviour-version key; (from, to) per run."""
    moved = []
    for folder in run_folders():
        try:
            record = read_json(folder / CONFIG_FILE)
        except (OSError, ValueError):
            continue
        if not isinstance(record, dict) or lock_holder(folder) is not None or not legacy_key_holds(folder, record):
            continue  # a run training now is left alone: rekey it once it has finished
        config = RunSettings.from_dict(record["config"])
        target = run_dir(config)
        if target.exists():
            continue  # already there (a twin re-keyed or retrained): leave this one stale
        moved.append((folder, target))
        if dry_run:
            continue
        with run_lock(folder):
            new_record = {**config_record(config), "rekeyed_from": {
                "key": record["key"], "code": record["code"], "data": record["data"], "commit": LEGACY_COMMIT,
                "behaviour": BEHAVIOUR}}
            atomic_write_json(folder / CONFIG_FILE, new_record)
            folder.rename(target)
        _move_ranges(folder.name, target.name)
    return moved


def _move_ranges(old_name: str, new_name: str) -> None:
    """Fig. 12's ranges of a re-keyed source run follow it: folder name and recorded source."""
    ranges = paths.results_dir() / RANGES_FIGURE / old_name
    if not (ranges / CONFIG_FILE).exists() or ranges.parent.joinpath(new_name).exists():
        return
    record = read_json(ranges / CONFIG_FILE)
    if record.get("source_run") == old_name:
        atomic_write_json(ranges / CONFIG_FILE, {**record, "source_run": new_name})
        ranges.rename(ranges.parent / new_name)

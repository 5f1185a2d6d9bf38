"""A hostile user's input, full disks and odd files: each promise of docs/robustness.md that such a user
broke once, through the CLI. Full disks are real small tmpfs mounts where this process may mount
one (root), and a write failing with ENOSPC where it may not."""

import errno
import json
import os
import subprocess
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path

import pytest
from helpers import CONFIG, SPEC, write_run, write_zip

from repro import paths
from repro.errors import ReproError
from repro.files import CONFIG_FILE, CURVE_FILE, META_FILE, POLICY_FILE, digest_mismatch, file_digests, read_json
from repro.harness.cache import run_dir, run_state
from repro.harness.launch import failure_message
from repro.harness.spec import expand, load_spec

NO_SPACE = "No space left on device"


def _spec(tmp_path: Path, name: str = "hostile", steps: int = 2048, extra_ppo: str = "") -> tuple[Path, list[Path]]:
    """A one-run spec (smoke steps `steps`) and its run folders."""
    spec = tmp_path / f"{name}.toml"
    spec.write_text(SPEC.format(steps=steps) + extra_ppo)
    return spec, [run_dir(c) for c in expand(load_spec(str(spec)), smoke=True)]


def _quiet(result: subprocess.CompletedProcess) -> str:
    """Both streams, asserted free of tracebacks."""
    text = result.stdout + result.stderr
    assert "Traceback" not in text, text
    return text


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 2 MB tmpfs, for a real full disk; skipped where this process may not mount one."""
    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = os.geteuid() == 0 and subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(disk)],
                                                   capture_output=True).returncode == 0
    if not mounted:
        pytest.skip("mounting a tmpfs needs root; the ENOSPC tests below cover the same code")
    yield disk
    subprocess.run(["umount", "-l", str(disk)], capture_output=True)


def fill(disk: Path, leave: int = 0) -> Path:
    """Fill `disk` to its last byte (then free `leave` bytes); returns the filler file."""
    filler = disk / "filler"
    fd = os.open(filler, os.O_WRONLY | os.O_CREAT)
    try:
        for chunk in (2**16, 2**12, 1):
            try:
                while True:
                    os.write(fd, b"\0" * chunk)
            except OSError as exc:
                assert exc.errno == errno.ENOSPC
    finally:
        os.close(fd)
    if leave:
        os.truncate(filler, filler.stat().st_size - leave)
    return filler


def _temps(folder: Path) -> list[Path]:
    return [p for p in folder.rglob(".*") if ".tmp" in p.name]


# --- names that become paths ---------------------------------------------------------------------

def test_a_spec_named_dots_is_refused_and_clean_never_reaches_beside_results(tmp_path: Path, repro_main) -> None:
    mydata = tmp_path / "mydata"
    mydata.mkdir()
    (mydata / META_FILE).write_text("{}")  # looks like a run folder to a figure named '..'
    spec = tmp_path / "...toml"
    spec.write_text(SPEC.format(steps=2048))
    for command in (("run", str(spec), "--smoke"), ("clean", str(spec)), ("list", str(spec)), ("plot", str(spec))):
        result = repro_main(*command)
        assert result.returncode == 2 and "'..' is '.' or '..'" in result.stderr, result.stderr
    assert (mydata / META_FILE).exists() and not (tmp_path / "results").exists()
    hidden = tmp_path / ".hidden.toml"
    hidden.write_text(SPEC.format(steps=2048))
    assert "starts with '.'" in repro_main("run", str(hidden), "--smoke").stderr


@pytest.mark.parametrize("labels", [{"figure": ".."}, {"name": "../../mydata"}, {"figure": "a/b"}, {"name": ""}])
def test_a_run_folder_is_one_folder_below_its_figure_whatever_its_config_says(labels: dict[str, str]) -> None:
    with pytest.raises(ReproError, match="allowed: one file name"):
        run_dir(replace(CONFIG, **labels))


# --- done means complete by the run's own steps ------------------------------------------------

def test_a_finished_run_with_a_short_curve_or_no_config_is_flagged_never_a_cache_hit_nor_plotted(
        tmp_path: Path, repro_main, repro) -> None:
    spec, (folder,) = _spec(tmp_path)
    (config,) = expand(load_spec(str(spec)), smoke=True)
    write_run(config, [1.0, 2.0])
    assert run_state(folder).state == "done"
    curve = (folder / CURVE_FILE).read_text()
    (folder / CURVE_FILE).write_text("".join(curve.splitlines(keepends=True)[:2]))  # cut cleanly after 1 of 2 rows

    status = repro_main("status")
    assert "corrupt (curve.csv: short, ends at 1,024 of the run's 2,048 steps)" in status.stdout
    run = repro("run", str(spec), "--smoke", "--no-train")
    assert run.returncode == 1 and "FAILED" in run.stdout and "short" in run.stdout and "--force" in run.stdout
    plot = repro_main("plot", str(spec), "--smoke")
    assert plot.returncode == 0 and "1 run(s) not plotted" in plot.stdout and "short" in plot.stdout

    (folder / CURVE_FILE).write_text(curve)
    (folder / CONFIG_FILE).unlink()
    assert run_state(folder).state == "corrupt"
    assert "config.json: missing, though meta.json says complete" in repro_main("status").stdout


def test_the_committed_cache_has_no_short_curve_and_no_unfinished_result(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("REPRO_RESULTS", str(paths.ROOT / "results"))  # read only
    from repro.harness.cache import run_folders

    finished = [f for f in run_folders() if read_json(f / META_FILE).get("status") == "complete"]
    assert len(finished) > 100
    assert [(f, run_state(f).describe()) for f in finished if run_state(f).state != "done"] == []


# --- full disks: the old file survives, exit 2 with a hint --------------------------------------

def _plotted_spec(tmp_path: Path) -> Path:
    spec, _ = _spec(tmp_path)
    for config in expand(load_spec(str(spec)), smoke=True):
        write_run(config, [1.0, 2.0])
    return spec


def test_plot_on_a_full_disk_keeps_the_old_figure_and_exits_2(tmp_path: Path, small_disk: Path,
                                                              monkeypatch: pytest.MonkeyPatch, repro) -> None:
    spec = _plotted_spec(tmp_path)
    monkeypatch.setenv("REPRO_FIGURES", str(small_disk / "figures"))
    assert repro("plot", str(spec), "--smoke").returncode == 0
    old = {p.name: p.read_bytes() for p in (small_disk / "figures").iterdir()}
    assert sorted(old) == ["hostile_smoke.pdf", "hostile_smoke.png"]
    fill(small_disk)
    result = repro("plot", str(spec), "--smoke")
    assert result.returncode == 2 and NO_SPACE in _quiet(result) and "free some space" in result.stderr
    assert {p.name: p.read_bytes() for p in (small_disk / "figures").iterdir() if not p.name.startswith(".")} == old
    assert not _temps(small_disk / "figures")


@pytest.mark.parametrize("failing", [".png", ".pdf"])
def test_plot_whose_write_fails_with_enospc_keeps_the_old_png_and_pdf(failing: str, tmp_path: Path,
                                                                      monkeypatch: pytest.MonkeyPatch, repro_main) -> None:
    from matplotlib.figure import Figure

    spec = _plotted_spec(tmp_path)
    assert repro_main("plot", str(spec), "--smoke").returncode == 0
    figures = paths.figures_dir()
    old = {p.name: p.read_bytes() for p in figures.iterdir()}
    real = Figure.savefig

    def savefig_until_full(self: Figure, fname: Path, **kwargs: object) -> None:
        real(self, fname, **kwargs)
        if Path(fname).suffix == failing:  # the other one is written whole, yet must not replace its old file alone
            Path(fname).write_bytes(Path(fname).read_bytes()[:100])  # what a full disk leaves, then the error
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(fname))

    monkeypatch.setattr(Figure, "savefig", savefig_until_full)
    for config in expand(load_spec(str(spec)), smoke=True):
        write_run(config, [5.0, 9.0])  # another figure: a replaced file would show
    result = repro_main("plot", str(spec), "--smoke")
    assert result.returncode == 2 and NO_SPACE in result.stderr and "Traceback" not in result.stderr
    assert {p.name: p.read_bytes() for p in figures.iterdir()} == old


def test_init_on_a_full_disk_leaves_no_empty_spec_and_completes_once_space_is_freed(small_disk: Path, repro) -> None:
    filler = fill(small_disk, leave=20_000)  # room for a few specs, not all
    workspace = small_disk / "ws"
    result = repro("init", str(workspace))
    assert result.returncode == 2 and NO_SPACE in _quiet(result)
    written = [p for p in workspace.rglob("*.toml") if p.is_file()]
    for path in written:
        source = paths.PAPER_SPECS_DIR / path.relative_to(workspace / "experiments")
        assert path.read_bytes() == source.read_bytes(), f"{path} is not whole"
    assert not _temps(workspace) and not (workspace / paths.MARKER).exists()
    filler.unlink()
    assert repro("init", str(workspace)).returncode == 0
    listed = repro("list", "fig10", cwd=workspace)
    assert listed.returncode == 0, listed.stderr


def test_init_whose_writes_fail_with_enospc_leaves_no_partial_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                    repro_main) -> None:
    import repro.files

    calls = {"n": 0}
    real = os.fsync

    def fsync(fd: int) -> None:  # where a delayed allocation reports the full disk
        calls["n"] += 1
        if calls["n"] > 3:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd)

    monkeypatch.setattr(repro.files.os, "fsync", fsync)
    result = repro_main("init", str(tmp_path / "ws"))
    assert result.returncode == 2 and NO_SPACE in result.stderr and "free some space" in result.stderr
    files = [p for p in (tmp_path / "ws").rglob("*") if p.is_file()]
    assert len(files) == 3 and all(p.stat().st_size > 0 for p in files)


def test_training_on_a_full_disk_says_so_with_a_hint_not_a_bug(tmp_path: Path, small_disk: Path, repro) -> None:
    spec, _ = _spec(tmp_path)
    result = repro("run", str(spec), "--smoke", "--jobs", "1", results=small_disk / "results")  # a checkpoint is ~7 MB
    (line,) = [line for line in _quiet(result).splitlines() if line.startswith("FAILED")]
    assert result.returncode == 1 and NO_SPACE in line and "rerun" in line
    assert "a bug" not in line and "worker process died" not in line


@pytest.mark.parametrize(("damage", "said"), [
    (lambda results, folder: results.mkdir() or (results / folder.parent.name).write_text("not a folder"),
     "a file stands where a folder belongs"),
    (lambda results, folder: (folder / ".lock").mkdir(parents=True), "a folder stands where a file belongs"),
])
def test_a_file_where_a_folder_belongs_is_the_users_to_fix_not_a_dead_worker(
        damage: Callable[[Path, Path], None], said: str, tmp_path: Path, repro) -> None:
    spec, (folder,) = _spec(tmp_path)
    damage(tmp_path / "results", folder)
    result = repro("run", str(spec), "--smoke", "--jobs", "1")
    (line,) = [line for line in _quiet(result).splitlines() if line.startswith("FAILED")]
    assert result.returncode == 1 and said in line and "worker process died" not in line


def test_failures_outside_a_runs_own_handling_are_the_users_or_a_bug() -> None:
    users = failure_message(OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "results/fig7/run/curve.csv"))
    assert users.startswith(f"results/fig7/run/curve.csv: {NO_SPACE}; free some space") and "bug" not in users
    assert failure_message(PermissionError(errno.EACCES, "Permission denied", "x")).startswith("x: Permission denied")
    assert "a bug in repro" in failure_message(ZeroDivisionError("division by zero"))


def test_clean_keeps_a_run_whose_lock_is_a_folder_and_says_why(tmp_path: Path, repro_main) -> None:
    spec, (folder,) = _spec(tmp_path)
    (config,) = expand(load_spec(str(spec)), smoke=True)
    write_run(config, [1.0, 2.0])
    (folder / ".lock").mkdir()
    result = repro_main("clean", str(spec))
    assert result.returncode == 0 and f"kept {folder.name}" in result.stdout and "is a directory" in result.stdout.lower()
    assert folder.is_dir()


# --- damaged files -------------------------------------------------------------------------------

def test_a_curve_with_timesteps_beyond_any_run_is_corrupt_and_not_plotted(tmp_path: Path, repro_main) -> None:
    spec, (folder,) = _spec(tmp_path)
    (config,) = expand(load_spec(str(spec)), smoke=True)
    write_run(config, [1.0, 2.0])
    text = (folder / CURVE_FILE).read_text().replace("\n2048,", "\n100000000000000000000000,")
    (folder / CURVE_FILE).write_text(text)
    plot = repro_main("plot", str(spec), "--smoke")
    assert plot.returncode == 0 and "not plotted" in plot.stdout and "timesteps 100000000000000000000000" in plot.stdout


def test_status_reads_no_more_of_a_meta_json_than_a_run_writes(tmp_path: Path, repro_main) -> None:
    spec, (folder,) = _spec(tmp_path)
    (config,) = expand(load_spec(str(spec)), smoke=True)
    write_run(config, [1.0, 2.0])
    (folder / META_FILE).unlink()
    (folder / META_FILE).symlink_to("/dev/zero")
    result = repro_main("status")
    assert result.returncode == 0 and "corrupt (meta.json: not a regular file)" in result.stdout


# --- export ------------------------------------------------------------------------------------

def test_export_never_overwrites_a_folder_or_an_unrelated_file(tmp_path: Path, repro_main) -> None:
    policy = tmp_path / "policy.zip"
    write_zip(policy)
    important = tmp_path / "important.txt"
    important.write_text("keep me")
    other = tmp_path / "other.pt"
    other.write_bytes(b"someone else's model")
    for out, said in ((tmp_path, "is a folder"), (important, "ending in .pt"), (other, "refusing to overwrite")):
        result = repro_main("export", str(policy), "--out", str(out))
        assert result.returncode == 2 and said in result.stderr and "Traceback" not in result.stderr
    assert important.read_text() == "keep me" and other.read_bytes() == b"someone else's model"


# --- digests ----------------------------------------------------------------------------------

def test_a_run_without_digests_is_unverified_until_they_are_recorded_then_an_edit_is_caught(repro_main) -> None:
    folder = write_run(CONFIG, [1.0, 2.0])
    assert "[unverified]" in repro_main("status").stdout
    recorded = repro_main("status", "--record-digests")
    assert "recorded the digests of 1 done run that had none" in recorded.stdout
    assert "unverified" not in recorded.stdout.split("had none")[1]
    assert read_json(folder / META_FILE)["digests"] == file_digests(folder)
    assert "recorded the digests of 0 done runs" in repro_main("status", "--record-digests").stdout

    (folder / CURVE_FILE).write_text((folder / CURVE_FILE).read_text().replace(",1.0,1.0,", ",9.0,1.0,", 1))
    assert digest_mismatch(folder / CURVE_FILE) is not None and run_state(folder).state == "corrupt"
    assert "curve.csv: sha256" in repro_main("status").stdout and "(tampered or corrupt)" in repro_main("status").stdout


def test_help_of_the_loading_commands_says_a_policy_runs_code(repro_main) -> None:
    for command in ("evaluate", "export", "replay", "render"):
        result = repro_main(command, "--help")
        assert "loading one runs any code it carries" in " ".join(result.stdout.split()), command


def test_loaders_refuse_a_policy_whose_digest_differs(tmp_path: Path, repro_main) -> None:
    folder = write_run(CONFIG, [1.0, 2.0])
    meta = read_json(folder / META_FILE)
    (folder / META_FILE).write_text(json.dumps({**meta, "digests": {POLICY_FILE: "0" * 64}}))
    for command in (("export", str(folder)), ("evaluate", CONFIG.gait, "--policy", str(folder / POLICY_FILE))):
        result = repro_main(*command)
        assert result.returncode == 2 and "policy.zip: sha256" in result.stderr and "never used" in result.stderr

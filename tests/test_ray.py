"""`repro run --backend ray` on a real local Ray instance: the same cache as the local backend, a run
whose worker dies keeps its last checkpoint and resumes, and clear errors without Ray."""

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from helpers import SPEC  # one INL k_b = 0.5 biped stepping run, smoke-sized

from repro.files import read_curve
from repro.harness.cache import run_dir
from repro.harness.spec import expand, load_spec
from repro.paths import ROOT

pytest.importorskip("ray", reason="Ray is not installed (pip install -e '.[ray]'); the Ray backend is untested")

TIME_COLUMNS = ("wall_s", "steps_per_s")


def _learned(folder: Path) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in TIME_COLUMNS} for row in read_curve(folder / "curve.csv")]


def _weights(folder: Path) -> dict:
    from stable_baselines3 import PPO

    return PPO.load(folder / "policy.zip", device="cpu").policy.state_dict()


def test_ray_backend_fills_the_same_cache_as_the_local_one(tmp_path: Path, repro) -> None:
    spec = tmp_path / "two.toml"
    spec.write_text(SPEC.format(steps=2048).replace("k_b = [0.5]", "k_b = [0.5, 1.0]"))
    args = ("run", str(spec), "--smoke", "--jobs", "2")
    by_ray = repro(*args, "--backend", "ray", results=tmp_path / "ray" / "results")
    assert by_ray.returncode == 0, by_ray.stdout + by_ray.stderr
    assert sum(line.startswith("done ") for line in by_ray.stdout.splitlines()) == 2
    by_local = repro(*args, results=tmp_path / "local" / "results")
    assert by_local.returncode == 0, by_local.stdout + by_local.stderr

    ray_runs = sorted((tmp_path / "ray" / "results" / "two").iterdir())
    local_runs = sorted((tmp_path / "local" / "results" / "two").iterdir())
    assert [p.name for p in ray_runs] == [p.name for p in local_runs] and len(ray_runs) == 2
    for mine, theirs in zip(ray_runs, local_runs):
        assert (mine / "config.json").read_bytes() == (theirs / "config.json").read_bytes()
        assert _learned(mine) == _learned(theirs) and [r["timesteps"] for r in _learned(mine)] == [1024, 2048]
        a, b = _weights(mine), _weights(theirs)
        assert a.keys() == b.keys() and all((a[k] == b[k]).all() for k in a)
        meta = json.loads((mine / "meta.json").read_text())
        assert meta["status"] == "complete" and meta["backend"] == "ray" and meta["driver"] == meta["hostname"]
        assert not (mine / "ckpt").exists() and (mine / "worker.log").is_file(), "a finished run drops its checkpoint"
        assert set(meta["digests"]) == {"curve.csv", "policy.zip"}

    again = repro(*args, "--backend", "ray", results=tmp_path / "ray" / "results")
    assert again.returncode == 0 and again.stdout.splitlines()[-1].startswith("2 runs: 2 cache hit")
    assert "Started a local Ray instance" not in again.stderr, "nothing to train, so no Ray started"


def test_a_run_whose_worker_dies_keeps_its_checkpoint_others_finish_and_rerun_resumes(tmp_path: Path, repro) -> None:
    spec = tmp_path / "kill.toml"
    spec.write_text(SPEC.format(steps=6144))
    victim, other = (run_dir(c) for c in expand(load_spec(str(spec)), smoke=True, seeds=2))
    command = [sys.executable, "-m", "repro.cli", "run", str(spec), "--smoke", "--seeds", "2", "--backend", "ray"]
    runner = subprocess.Popen(command, cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300  # generous: a loaded 2-core machine starts Ray slowly
    while not all((victim / name).exists() for name in ("ckpt/state.json", "progress.json", "meta.json")):
        assert time.monotonic() < deadline and runner.poll() is None, "no checkpoint reached the driver"
        time.sleep(0.1)
    pid = json.loads((victim / "meta.json").read_text())["pid"]
    os.kill(pid, signal.SIGKILL)  # as if its node died
    out, err = runner.communicate(timeout=400)

    assert runner.returncode == 1, out + err
    assert list(Path(tempfile.gettempdir()).glob(f"repro-ray-{pid}-*")), "the killed task left its temp folder"
    failed = next(line for line in out.splitlines() if line.startswith("FAILED"))
    assert victim.name.rsplit("-", 1)[0] in failed and "Ray task lost" in failed and "rerun to resume" in failed
    assert json.loads((other / "meta.json").read_text())["status"] == "complete"
    meta = json.loads((victim / "meta.json").read_text())
    assert meta["status"] == "failed" and "Ray task lost" in meta["error"]
    checkpoint = json.loads((victim / "ckpt" / "state.json").read_text())["timesteps"]
    assert 1024 <= checkpoint < 6144

    resumed = repro(*command[3:])
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert f"resuming at {checkpoint:,} steps" in resumed.stdout and "1 cache hit" in resumed.stdout
    assert [r["timesteps"] for r in _learned(victim)] == list(range(1024, 6144 + 1, 1024))
    meta = json.loads((victim / "meta.json").read_text())
    assert meta["status"] == "complete" and meta["resumed_from_steps"] == checkpoint
    assert [attempt["status"] for attempt in meta["previous_attempts"]] == ["failed"]
    assert not (victim / "ckpt").exists(), "a finished run drops its checkpoint"
    assert not list(Path(tempfile.gettempdir()).glob(f"repro-ray-{pid}-*")), "the next task removed the leftover"


def test_a_private_ray_instance_trains_at_normal_priority(monkeypatch: pytest.MonkeyPatch) -> None:
    """Ray's default worker niceness (15) lets any other process starve the training tasks."""
    import ray

    from repro.harness.ray_backend import WORKER_NICENESS, RayBackend

    monkeypatch.delenv(WORKER_NICENESS, raising=False)
    backend = RayBackend()
    backend._connect()
    try:
        assert ray.get(ray.remote(lambda: os.nice(0)).remote(), timeout=120) == os.nice(0)
    finally:
        backend.shutdown()
        os.environ.pop(WORKER_NICENESS, None)  # _connect set it in this process


def test_without_ray_the_backend_says_how_to_install_it(tmp_path: Path) -> None:
    code = "import sys; sys.modules['ray'] = None; from repro.cli import main; " \
           "sys.exit(main(['run', 'fig7', '--smoke', '--backend', 'ray']))"  # `import ray` fails as if not installed
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "--backend ray needs Ray, which is not installed here" in result.stderr and ".[ray]" in result.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--address", "auto"], "--address auto is a Ray cluster's address; it needs --backend ray"),
        (["--backend", "ray", "--address", "127.0.0.1:1"],  # nothing listens on port 1: refused at once
         "--backend ray could not connect to 127.0.0.1:1: [Errno 111] Connection refused; start a cluster"),
    ],
)
def test_a_bad_address_is_a_usage_error(args: list[str], message: str, repro) -> None:
    result = repro("run", "fig7", "--smoke", *args)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert message in result.stderr


def test_two_nodes_sharing_no_disk_a_worker_node_killed_mid_run_loses_nothing_and_resumes(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, repro) -> None:
    """A head (the driver's node, no CPUs for tasks) and a worker node with a temp folder and a results
    folder of its own (no disk shared with the driver): the run trains on the worker node, the node is
    killed once a checkpoint reached the driver, and a rerun on a new node resumes from that checkpoint."""
    from ray.cluster_utils import Cluster

    monkeypatch.setenv("RAY_worker_niceness", "0")  # read by each raylet: trainings at normal priority

    def node_disk(name: str) -> dict:
        disk = tmp_path / name
        (disk / "tmp").mkdir(parents=True)
        return {"env_vars": {"TMPDIR": str(disk / "tmp"), "REPRO_RESULTS": str(disk / "results")}}

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0}, enable_token_auth=False)
    try:
        node = cluster.add_node(num_cpus=1, **node_disk("node1"))
        spec = tmp_path / "nodes.toml"
        spec.write_text(SPEC.format(steps=6144))
        (folder,) = (run_dir(c) for c in expand(load_spec(str(spec)), smoke=True))
        command = [sys.executable, "-m", "repro.cli", "run", str(spec), "--smoke", "--backend", "ray",
                   "--address", cluster.address, "--jobs", "1"]
        runner = subprocess.Popen(command, cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 120
        while not (folder / "ckpt" / "state.json").exists():
            assert time.monotonic() < deadline and runner.poll() is None, "no checkpoint reached the driver"
            time.sleep(0.1)
        trained_there = list((tmp_path / "node1" / "tmp").glob("repro-ray-*"))
        cluster.remove_node(node, allow_graceful=False)  # the node dies: raylet, workers and all
        out, err = runner.communicate(timeout=120)
        assert runner.returncode == 1 and "Traceback" not in out + err, out + err
        assert trained_there, "the run trained in the worker node's own temp folder"
        failed = next(line for line in out.splitlines() if line.startswith("FAILED"))
        assert "Ray task lost" in failed and "rerun to resume" in failed, failed
        checkpoint = json.loads((folder / "ckpt" / "state.json").read_text())["timesteps"]
        assert 1024 <= checkpoint < 6144
        assert [r["timesteps"] for r in _learned(folder)][-1] >= checkpoint, "the checkpoint's rows are kept"

        cluster.add_node(num_cpus=1, **node_disk("node2"))
        resumed = repro(*command[3:], timeout=180)
        assert resumed.returncode == 0, resumed.stdout + resumed.stderr
        assert f"resuming at {checkpoint:,} steps" in resumed.stdout
        assert [r["timesteps"] for r in _learned(folder)] == list(range(1024, 6144 + 1, 1024))
        meta = json.loads((folder / "meta.json").read_text())
        assert meta["status"] == "complete" and meta["resumed_from_steps"] == checkpoint
        assert meta["digests"]["policy.zip"] and not (folder / "ckpt").exists()
        for disk in ("node1", "node2"):
            assert not (tmp_path / disk / "results").exists(), "no node wrote a results folder of its own"
    finally:
        cluster.shutdown()


def test_every_file_a_checkpoint_names_travels_with_it_both_ways(tmp_path: Path) -> None:
    """An online run keeps its robot (world_N.json) beside its model: each new checkpoint reaches the
    driver with both, the driver's folder then holds that checkpoint alone, and a resumed run's
    task gets both back."""
    from repro.files import CURVE_COLUMNS
    from repro.harness import ray_backend
    from repro.rl import checkpoint

    class Model:
        def __init__(self, steps: int) -> None:
            self.num_timesteps = steps

        def save(self, path) -> None:
            path.write(f"weights at {self.num_timesteps}".encode())

    def row(steps: int) -> dict:
        return {"timesteps": steps, "ep_rew_mean": 1.0, "ep_rew_std": 0.0, "ep_len_mean": 9.0, "episodes": 1,
                "failures": 0, "wall_s": 1.0, "steps_per_s": 10.0}

    worker, driver, sent = tmp_path / "worker" / "run", tmp_path / "driver" / "run", {}
    worker.mkdir(parents=True)
    for steps in (330, 660):
        checkpoint.save(worker, Model(steps), [row(s) for s in range(330, steps + 1, 330)], CURVE_COLUMNS,
                        beside={"world": {"falls": steps // 330}})
        ray_backend._write_files(driver, ray_backend._checkpoint_copy(worker, sent))
    assert sorted(p.name for p in (driver / "ckpt").iterdir()) == ["model_660.zip", "state.json", "world_660.json"]
    shipped = ray_backend._resume_files(driver)
    assert json.loads(shipped["ckpt/world_660.json"]) == {"falls": 2} and shipped["ckpt/model_660.zip"] == b"weights at 660"
    resumed = tmp_path / "resumed" / "run"
    ray_backend._write_files(resumed, shipped)
    start = checkpoint.resume(resumed, lambda path: path.read_text(), beside=("world",))
    assert (start.model, start.beside, len(start.rows)) == ("weights at 660", {"world": {"falls": 2}}, 2)

"""What several test modules share: a one-run spec, synthetic run folders written as the trainer
writes them, and a CLI run caught at its first checkpoint."""

import io
import json
import math
import os
import signal
import subprocess
import sys
import time
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from repro.analysis import adaptation
from repro.files import (
    CONFIG_FILE,
    CURVE_FILE,
    META_FILE,
    POLICY_FILE,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
)
from repro.harness.cache import run_dir
from repro.settings import RunSettings
from repro.harness.spec import expand, load_spec
from repro.paths import ROOT

# One INL biped stepping run; its [smoke] block sets the steps (format it with steps=N).
SPEC = """\
title = "one biped stepping run"
kind = "curves"
robot = "biped"
gaits = ["biped_stepping"]
methods = ["INL"]
k_b = [0.5]
steps = 1_000_000

[smoke]
steps = {steps}

[smoke.ppo]
buffer_size = 1024
batch_size = 256
n_envs = 1  # as in the experiments' smoke blocks: every rollout ends an episode, no NaN curve rows
"""

CURVE_HEADER = "timesteps,ep_rew_mean,ep_rew_std,ep_len_mean,episodes,failures,wall_s,steps_per_s\n"
COMMIT = "0123456789abcdef0123456789abcdef01234567"
CONFIG = expand(load_spec("fig7"), smoke=True)[0]  # a run config for folders written by hand


def write_run(config: RunSettings, rewards: Sequence[float], lengths: Sequence[float] | None = None) -> Path:
    """A complete run folder: config, meta (complete), one curve row per PPO iteration (the last at the
    run's steps at least, as a finished run's curve reaches them), a policy zip."""
    folder = run_dir(config)
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_json(folder / CONFIG_FILE, {"config": config.to_dict()})
    atomic_write_json(folder / META_FILE, {"status": "complete", "git_commit": COMMIT, "git_dirty": False})
    lengths = [1000.0] * len(rewards) if lengths is None else lengths
    step = config.ppo["buffer_size"]
    steps = [(i + 1) * step for i in range(len(rewards))]
    steps[-1] = max(steps[-1], config.steps)
    rows = [f"{t},{r},1.0,{n},4,0,{i},1000" for i, (t, r, n) in enumerate(zip(steps, rewards, lengths))]
    atomic_write_text(folder / CURVE_FILE, CURVE_HEADER + "\n".join(rows) + "\n")
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr("policy.pth", b"weights")
    atomic_write_bytes(folder / POLICY_FILE, buffer.getvalue())
    return folder


def rows(config: RunSettings) -> int:
    """How many curve rows a run of this length logs (one per buffer, the last one may overshoot)."""
    return math.ceil(config.steps / config.ppo["buffer_size"])


def ramp(n: int, top: float, tau: float, start: float = 0.0, seed: int = 0, noise: float = 5.0) -> list[float]:
    """start -> top with time constant tau (in rows), plus a little seeded noise."""
    i = np.arange(n)
    rng = np.random.default_rng(seed)
    return list(start + (top - start) * (1 - np.exp(-i / tau)) + rng.normal(0, noise, n))


def write_range(config: RunSettings, period: tuple[float, float], amplitude: tuple[float, float],
                settings: dict | None = None) -> Path:
    """range.csv + config.json as repro.analysis.adaptation writes them, for one source run."""
    out = adaptation.output_dir(run_dir(config))
    out.mkdir(parents=True, exist_ok=True)
    lines = ["knob,low,high,gait,robot,source_run,smoke"]
    for knob, (low, high) in (("period", period), ("amplitude", amplitude)):
        lines.append(f"{knob},{low},{high},{config.gait},{config.robot},{run_dir(config).name},{config.smoke}")
    atomic_write_text(out / "range.csv", "\n".join(lines) + "\n")
    atomic_write_json(out / CONFIG_FILE, {**adaptation.range_config(config),
                                          "settings": settings or adaptation.settings(config.smoke)})
    return out


def start_and_wait_for_a_checkpoint(spec: Path, folder: Path) -> subprocess.Popen:
    """`repro run SPEC --smoke` in its own session (a terminal's process group), once it checkpointed."""
    runner = subprocess.Popen(
        [sys.executable, "-m", "repro.cli", "run", str(spec), "--smoke", "--jobs", "1"], cwd=ROOT,
        env=dict(os.environ, PYTHONPATH=str(ROOT)), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
        # a terminal's Ctrl-C reaches a foreground job; a suite started in the background (`cmd &`)
        # inherits SIGINT ignored, which Python keeps, so give the child the default disposition
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 120
    while not ((folder / "ckpt" / "state.json").exists() and (folder / "curve.csv").exists()):
        assert time.monotonic() < deadline and runner.poll() is None, "no checkpoint before the run ended"
        time.sleep(0.05)
    return runner


def curve_text(rows: int) -> str:
    return CURVE_HEADER + "".join(f"{1024 * i},1.5,0.5,100.0,3,0,{i}.0,1000.0\n" for i in range(1, rows + 1))


def write_zip(path: Path) -> None:
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("policy.pth", b"weights" * 100)


def run_folder(tmp_path: Path, **files: str) -> Path:
    folder = tmp_path / "fig7" / "run-0123456789ab"
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps({"config": CONFIG.to_dict()}))
    for name, text in files.items():
        (folder / name.replace("__", "/")).parent.mkdir(parents=True, exist_ok=True)
        (folder / name.replace("__", "/")).write_text(text)
    return folder


def zero_action_episode(env: Any, steps: int = 1000) -> tuple[int, bool, dict[str, Any]]:
    """The env played from reset(seed=0) with zero actor output: (steps taken, terminated, last info)."""
    env.reset(seed=0)
    for step in range(1, steps + 1):
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        if terminated or truncated:
            break
    return step, terminated, info

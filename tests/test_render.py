"""render(): a filmstrip of the moving robot, an animation, a policy with its run config, clear errors."""

import json
import sys

import numpy as np
import pytest
from PIL import Image

from repro.analysis import render as render_module
from repro.analysis.render import FILMSTRIP_FRAMES, FRAME_H, FRAME_W, LABEL_PX, render
from repro.errors import ReproError


def _tiles(path) -> list[np.ndarray]:
    """The filmstrip's frames without their caption band (captions differ anyway)."""
    strip = np.asarray(Image.open(path).convert("RGB"), dtype=float)
    return [strip[LABEL_PX:, i * FRAME_W:(i + 1) * FRAME_W] for i in range(FILMSTRIP_FRAMES)]


def _changes(tiles: list[np.ndarray]) -> list[float]:
    """Mean absolute pixel change from each frame to the next."""
    return [float(np.mean(np.abs(b - a))) for a, b in zip(tiles, tiles[1:])]


def test_a_robot_standing_still_gives_still_frames(tmp_path) -> None:
    """The contrast for the test below: without leg motion the frames hardly change."""
    [png] = render("a1_stand", out=tmp_path / "stand.png")
    assert max(_changes(_tiles(png))) < 0.1


def test_feedforward_filmstrip_shows_the_robot_moving(tmp_path) -> None:
    files = render("a1_trot", out=tmp_path / "trot.png", animation="gif")
    assert files == [tmp_path / "trot.png", tmp_path / "trot.gif"]
    assert Image.open(files[0]).size == (FILMSTRIP_FRAMES * FRAME_W, FRAME_H + LABEL_PX)
    tiles = _tiles(files[0])
    assert np.std(tiles[0]) > 10.0, "the frame is blank"
    changes = _changes(tiles)
    assert min(changes) > 0.3, f"consecutive frames (1/8 cycle apart) barely differ: {np.round(changes, 2)}"
    gif = Image.open(files[1])
    assert gif.size == (FRAME_W, FRAME_H) and gif.n_frames == 1 + (60 + 2 * 60) // 4  # settle + 2 cycles, 25 fps


def test_policy_plays_with_its_run_config(tmp_path) -> None:
    from stable_baselines3 import PPO

    from repro.sim.env import InstructionEnv

    # An untrained policy for INL-RO (46 observations): the config must switch the method, or it cannot load.
    PPO("MlpPolicy", InstructionEnv("a1_trot", method="INL-RO"), n_steps=64, batch_size=64,
        policy_kwargs={"net_arch": [8]}, device="cpu").save(tmp_path / "policy.zip")
    run = {"figure": "figx", "name": "INL-RO_a1_trot_s0", "robot": "a1", "gait": "a1_trot", "method": "INL-RO",
           "k_b": 0.5, "reward": "walk", "steps": 64, "seed": 0, "ppo": {}, "smoke": True, "checkpoint_every": 64}
    (tmp_path / "config.json").write_text(json.dumps({"key": "k", "config": run}))  # as a run folder holds it
    [png] = render("a1_trot", policy=tmp_path / "policy.zip", out=tmp_path / "p.png")
    assert Image.open(png).size == (FILMSTRIP_FRAMES * FRAME_W, FRAME_H + LABEL_PX)

    (tmp_path / "config.json").write_text(json.dumps({"config": {**run, "method": "INL"}}))
    with pytest.raises(ReproError, match=r"observes \(46,\) values but method 'INL'"):
        render("a1_trot", policy=tmp_path / "policy.zip", out=tmp_path / "p.png")
    with pytest.raises(ReproError, match=r"config.json: key 'gait' = 'a1_trot'.*allowed here: 'a1_pace'"):
        render("a1_pace", policy=tmp_path / "policy.zip", out=tmp_path / "p.png")


def test_bad_requests_fail_before_simulating(tmp_path, monkeypatch) -> None:
    with pytest.raises(ReproError, match="animation = 'avi'; allowed: gif, mp4"):
        render("a1_trot", out=tmp_path / "x.png", animation="avi")
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails
    monkeypatch.setattr(render_module.shutil, "which", lambda _: None)
    with pytest.raises(ReproError, match="pip install imageio-ffmpeg"):
        render("a1_trot", out=tmp_path / "x.png", animation="mp4")
    with pytest.raises(ReproError, match="policy .*nothing.zip: file not found"):
        render("a1_trot", policy=tmp_path / "nothing.zip", out=tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()

"""Pictures of a gait on the ground: a filmstrip PNG like the paper's Figs. 10/11, optionally a GIF/MP4.

Side view from the camera the env's rgb_array mode uses (repro.sim.camera: PyBullet's TinyRenderer in
DIRECT mode, no display needed; ~40 ms a frame, so never on the training path). Files go to
paper_figures/ (REPRO_FIGURES) unless `out` says where, never to the current directory.
Without a policy the robot plays the feedforward alone (k_b = 0); with a policy.zip it plays the
PPO policy's deterministic actions in the env of the run's config.json (INL, k_b 0.5 if there is
none). The filmstrip starts after the gait has settled (the
same settle as the hung-robot checks) and spans one cycle, or `seconds` (an online policy's turn or
walk shows over an episode, 3.3 s); the animation covers the whole run. Captions give the time, the
heading (yaw) and the distance from the start.
"""

import shutil
import subprocess
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from repro import paths
from repro.analysis.gait_plot import settle_s
from repro.errors import ReproError
from repro.files import atomic_output
from repro.rl.policy import UNTRAINED, load_policy, run_settings
from repro.sim.build import gait_env, make_env
from repro.sim.camera import FRAME_H, FRAME_W, Camera
from repro.sim.feedforward import load_gait
from repro.sim.robots import CONTROL_DT_S

LABEL_PX = 18  # a caption band above each filmstrip frame, so captions never touch the picture
FILMSTRIP_FRAMES = 8
ANIMATION_EVERY = 4  # control steps per animation frame: 25 frames per second of simulated time
ANIMATION_CYCLES = 2
ANIMATIONS = ("gif", "mp4")
MAX_SECONDS = 60.0  # a filmstrip's span; its 8 frames would be seconds apart past this


def _ffmpeg() -> str:
    """An ffmpeg executable for MP4s, from imageio-ffmpeg or the PATH."""
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except ImportError:
        exe = shutil.which("ffmpeg")
        if exe is None:
            raise ReproError("animation 'mp4' needs ffmpeg: `pip install imageio-ffmpeg` (or install ffmpeg), "
                             "or use animation 'gif'") from None
        return exe


def _filmstrip(frames: list[np.ndarray], captions: list[str], out: Path) -> Path:
    strip = Image.new("RGB", (FRAME_W * len(frames), FRAME_H + LABEL_PX), "white")
    draw = ImageDraw.Draw(strip)
    for i, (frame, caption) in enumerate(zip(frames, captions)):
        strip.paste(Image.fromarray(frame), (i * FRAME_W, LABEL_PX))
        draw.text((i * FRAME_W + 4, 3), caption, fill="black")
    with atomic_output(out) as temp:  # whole or not at all: a full disk leaves the old file
        strip.save(temp)
    return out


def _animation(frames: list[np.ndarray], kind: str, out: Path, ffmpeg: str | None) -> Path:
    fps = 1.0 / (ANIMATION_EVERY * CONTROL_DT_S)
    if kind == "gif":
        images = [Image.fromarray(f) for f in frames]
        with atomic_output(out) as temp:
            images[0].save(temp, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
        return out
    command = [ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24",
               "-s", f"{FRAME_W}x{FRAME_H}", "-r", f"{fps:g}", "-i", "-", "-pix_fmt", "yuv420p"]
    with atomic_output(out) as temp:
        done = subprocess.run([*command, str(temp)], input=np.stack(frames).tobytes(), capture_output=True)
        if done.returncode != 0:
            raise ReproError(f"ffmpeg failed writing {out}: {done.stderr.decode(errors='replace').strip()}")
    return out


def render(gait: str, policy: Path | None = None, out: Path | None = None, animation: str | None = None,
           seconds: float | None = None) -> list[Path]:
    """Filmstrip PNG of one settled cycle or of `seconds` after the settle (plus an animation of the
    run); returns the files written."""
    if animation is not None and animation not in ANIMATIONS:
        raise ReproError(f"animation = {animation!r}; allowed: {', '.join(ANIMATIONS)} (or none)")
    ffmpeg = _ffmpeg() if animation == "mp4" else None  # fail before simulating, not after
    gait_spec = load_gait(gait)
    settings = run_settings(gait, policy)
    out = out or paths.figures_dir() / f"render_{gait}.png"
    if out.suffix == f".{animation}":  # --out x.mp4 names the animation; the filmstrip goes beside it
        out = out.with_suffix(".png")
    out.parent.mkdir(parents=True, exist_ok=True)
    settle = int(round(settle_s(gait_spec) / CONTROL_DT_S))
    if seconds is not None and not 0.0 < seconds <= MAX_SECONDS:
        raise ReproError(f"seconds = {seconds:g}; allowed: more than 0, at most {MAX_SECONDS:g}")
    cycle = int(round(gait_spec.period_s / CONTROL_DT_S))
    span = cycle if seconds is None else max(1, int(round(seconds / CONTROL_DT_S)))
    snap_steps = {settle + round(k * span / FILMSTRIP_FRAMES) for k in range(FILMSTRIP_FRAMES)}
    n_steps = settle + (max(ANIMATION_CYCLES * cycle, span) if animation else span)

    if settings is not None:
        env = make_env(settings, max_steps=n_steps + 1)
    else:  # the feedforward alone, or a policy.zip beside no config.json: as an untrained INL policy's
        env = gait_env(gait, **({} if policy is None else UNTRAINED), max_steps=n_steps + 1)
    try:
        model = None if policy is None else load_policy(policy, env)
        camera = Camera(env.sim)
        obs, info = env.reset(seed=0)
        start_xy = info["base_pos"][:2].copy()
        zero = np.zeros(env.action_space.shape)
        strip, captions, movie, fell_at = [], [], [], None
        for step in range(n_steps + 1):
            if step in snap_steps:
                strip.append(camera.frame())
                fallen = "" if fell_at is None else f", fell at {fell_at * CONTROL_DT_S:.2f} s"
                distance = float(np.linalg.norm(info["base_pos"][:2] - start_xy))
                captions.append(f"t {step * CONTROL_DT_S:.2f} s yaw {info['rpy_deg'][2]:+.0f} deg {distance:.2f} m{fallen}")
            if animation and step % ANIMATION_EVERY == 0:
                movie.append(strip[-1] if step in snap_steps else camera.frame())
            if step == n_steps:
                break
            action = zero if model is None else model.predict(obs, deterministic=True)[0]
            obs, _, terminated, _, info = env.step(action)
            if terminated and fell_at is None:
                fell_at = step + 1  # keep simulating: the picture shows what happens after a fall too
    finally:
        env.close()
    written = [_filmstrip(strip, captions, out)]
    if animation:
        written.append(_animation(movie, animation, out.with_suffix(f".{animation}"), ffmpeg))
    return written

"""The envs and policies through the RL ecosystem's own libraries: Gymnasium (registry, TimeLimit,
rendering, RecordVideo, vector envs, wrappers), stable-baselines3 (check_env, SubprocVecEnv,
TensorBoard), rl-baselines3-zoo, and a TorchScript export that loads with torch alone; and the
README's "Use it from your own code" snippets, run as written."""

import dataclasses
import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import repro
from repro.errors import ReproError
from repro.paths import ROOT

ENV_IDS = ["repro/A1-v0", "repro/Biped-v0"]


def _python(code: str, cwd: Path | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=cwd or ROOT, capture_output=True,
                          text=True, timeout=timeout)


# --- registration -------------------------------------------------------------------------------

def test_import_repro_registers_both_ids_without_loading_the_simulator_or_torch() -> None:
    """`import repro` alone (as the zoo's --gym-packages does) makes the ids; pybullet and torch wait
    for an env, and an env without render_mode loads no camera code even while it steps."""
    done = _python("""
        import sys
        import gymnasium as gym
        import repro
        assert "pybullet" not in sys.modules and "torch" not in sys.modules, "imported too early"
        for env_id in ("repro/A1-v0", "repro/Biped-v0"):
            env = gym.make(env_id)
            env.reset(seed=0)
            for _ in range(3):
                env.step(env.action_space.sample())
            assert env.render() is None
            env.close()
        assert "pybullet" in sys.modules and "repro.sim.camera" not in sys.modules
        print("ok")
    """)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"


@pytest.mark.parametrize(("env_id", "factory"), [("repro/A1-v0", "make_a1"), ("repro/Biped-v0", "make_biped")])
def test_spec_has_a_string_entry_point_the_time_limit_and_round_trips_through_json(env_id: str, factory: str) -> None:
    spec = gym.spec(env_id)
    assert spec.entry_point == f"repro.sim.env:{factory}"
    assert spec.max_episode_steps == repro.MAX_EPISODE_STEPS == 1000
    assert gym.envs.registration.EnvSpec.from_json(spec.to_json()) == spec
    env = gym.make(env_id, method="IML-RO", k_b=1.0, reward="walk", period_scale=1.2, action_origin="reset_pose")
    assert json.loads(env.spec.to_json())["kwargs"]["action_origin"] == "reset_pose"  # the made env's spec too
    inner = env.unwrapped
    assert (inner.method.name, inner.reward_mix.name, inner.period_scale) == ("IML-RO", "walk", 1.2)
    assert inner.observation_space.shape == (46,)
    env.close()


def test_time_limit_truncates_once_exactly_at_step_1000_and_max_episode_steps_sets_the_length() -> None:
    env = gym.make("repro/Biped-v0", gait="biped_stand", k_b=0.0)
    assert [type(w).__name__ for w in _wrappers(env)].count("TimeLimit") == 1
    env.reset(seed=0)
    flags = [env.step(np.zeros(12))[2:4] for _ in range(1000)]
    assert flags[-1] == (False, True)
    assert not any(terminated or truncated for terminated, truncated in flags[:-1])
    env.close()
    longer = gym.make("repro/Biped-v0", gait="biped_stand", k_b=0.0, max_episode_steps=1200)
    longer.reset(seed=0)
    truncated_at = [step for step in range(1, 1201) if longer.step(np.zeros(12))[3]]
    assert truncated_at == [1200]  # the env adds no limit of its own under the registered ids
    longer.close()


def _wrappers(env: gym.Env) -> list[gym.Env]:
    chain = [env]
    while hasattr(chain[-1], "env"):
        chain.append(chain[-1].env)
    return chain


def _gait_of(robot: str) -> str:
    """A gait of `robot` other than its stepping one (what make_* makes without a gait), if it has one."""
    from repro.sim.feedforward import gait_names, load_gait

    mine = [g for g in gait_names() if load_gait(g).robot == robot]
    return next((g for g in mine if g != f"{robot}_stepping"), mine[0])


@pytest.mark.parametrize("robot", ["a1", "biped", "light_biped", "narrow_biped", "narrow_torsion_biped",
                                   "round_biped", "torsion_biped"])
def test_gymnasium_make_reaches_every_robot_by_its_gait_or_by_robot(robot: str) -> None:
    """The robot follows the gait, under either id; `robot=` alone makes that robot's stepping gait."""
    from repro.sim.robots import load_robot, robot_names

    assert robot in robot_names()
    n_joints = load_robot(robot).n_joints
    for env_id, keywords, gait in [("repro/Biped-v0", {"gait": _gait_of(robot)}, _gait_of(robot)),
                                   ("repro/A1-v0", {"gait": _gait_of(robot), "robot": robot}, _gait_of(robot)),
                                   ("repro/Biped-v0", {"robot": robot}, f"{robot}_stepping")]:
        env = gym.make(env_id, **keywords)
        try:
            assert (env.unwrapped.robot.name, env.unwrapped.gait.name) == (robot, gait)
            assert env.action_space.shape == (n_joints,) and env.reset(seed=0)[0].shape == (34,)
            assert np.isfinite(env.step(np.zeros(n_joints, np.float32))[0]).all()
            assert json.loads(env.spec.to_json())["kwargs"] == keywords  # what the zoo records and replays with
        finally:
            env.close()


def test_a_gait_of_another_robot_than_robot_is_refused_with_the_gaits_robot_named() -> None:
    with pytest.raises(ReproError, match="gait 'torsion_biped_walk' is for robot 'torsion_biped', not 'biped'; "
                                         "leave robot out"):
        gym.make("repro/Biped-v0", gait="torsion_biped_walk", robot="biped")


def test_sb3_trains_ppo_on_the_adapted_robot_of_a_registered_id() -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    envs = make_vec_env("repro/Biped-v0", n_envs=2, env_kwargs={"gait": "torsion_biped_walk"}, seed=0)
    assert {robot.name for robot in envs.get_attr("robot")} == {"torsion_biped"}
    model = PPO("MlpPolicy", envs, n_steps=32, batch_size=32, n_epochs=1, seed=0).learn(64)
    assert model.num_timesteps == 64 and model.observation_space.shape == (34,)
    envs.close()


def test_rl_zoo3_env_kwargs_reach_the_adapted_robot() -> None:
    """--env-kwargs as the zoo parses it (rl_zoo3.utils.StoreDict: key:python-literal) into gymnasium.make."""
    import argparse

    zoo_utils = pytest.importorskip("rl_zoo3.utils")
    parser = argparse.ArgumentParser()
    parser.add_argument("--env-kwargs", type=str, nargs="+", action=zoo_utils.StoreDict)
    for argv, robot in ((["--env-kwargs", "gait:'torsion_biped_walk'", "k_b:0.5"], "torsion_biped"),
                        (["--env-kwargs", "robot:'narrow_torsion_biped'", "k_b_joints:{'hip_roll': 0.0}"],
                         "narrow_torsion_biped")):
        kwargs = parser.parse_args(argv).env_kwargs
        env = gym.make("repro/Biped-v0", **kwargs)
        try:
            assert env.unwrapped.robot.name == robot
            env.reset(seed=0)
            env.step(np.zeros(env.action_space.shape, np.float32))
        finally:
            env.close()


# --- rendering ----------------------------------------------------------------------------------

def _robot_pixels(env: gym.Env, dx: float) -> np.ndarray:
    """Where the robot is in the rgb_array frame with its base moved `dx` m forward: the pixels that
    change when it is lifted 50 m out of the picture (the camera follows x and y, not z)."""
    import pybullet as p

    sim = env.unwrapped.sim
    pos, quat = p.getBasePositionAndOrientation(sim.robot_id, physicsClientId=sim.client)
    frames = []
    for lift in (0.0, 50.0):
        p.resetBasePositionAndOrientation(sim.robot_id, [pos[0] + dx, pos[1], pos[2] + lift], quat,
                                          physicsClientId=sim.client)
        frames.append(env.render().astype(int))
    p.resetBasePositionAndOrientation(sim.robot_id, pos, quat, physicsClientId=sim.client)
    return np.abs(frames[0] - frames[1]).sum(axis=2) > 30


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_rgb_array_frames_come_from_a_camera_that_follows_the_robot(env_id: str) -> None:
    env = gym.make(env_id, render_mode="rgb_array")
    assert env.metadata["render_modes"] == ["human", "rgb_array"] and env.metadata["render_fps"] == 100
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (240, 320, 3) and frame.std() > 10.0
    here, ahead = _robot_pixels(env, 0.0), _robot_pixels(env, 3.0)
    assert 0.01 < here.mean() < 0.5, "the robot is not in the picture"
    assert (here & ahead).sum() / (here | ahead).sum() > 0.95, "3 m further on, the robot left the picture"
    env.close()


def test_unknown_render_mode_is_an_error_and_human_without_a_display_a_warning(monkeypatch) -> None:
    import pybullet as p

    with pytest.raises(ReproError, match=r"render_mode 'rgb'; allowed: human, rgb_array \(or None\)"):
        gym.make("repro/A1-v0", render_mode="rgb")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = gym.make("repro/A1-v0", render_mode="human")
    with pytest.warns(UserWarning, match="render_mode 'human' opens PyBullet's GUI, which needs a display"):
        env.reset(seed=0)
    assert env.step(np.zeros(12))[0].shape == (34,) and env.render() is None
    assert all(p.getConnectionInfo(c)["connectionMethod"] != p.GUI for c in range(8) if p.isConnected(c))
    env.close()


def test_check_env_of_sb3_and_gymnasium_with_rendering() -> None:
    from gymnasium.utils.env_checker import check_env as gym_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("repro/A1-v0", render_mode="rgb_array")
    sb3_check_env(env.unwrapped)  # its render check closes the env and then steps it, so it is left out
    gym_check_env(env.unwrapped)  # with Gymnasium's render check
    env.close()


def test_record_video_writes_a_playable_mp4(tmp_path: Path) -> None:
    import imageio.v2 as imageio

    env = gym.wrappers.RecordVideo(gym.make("repro/A1-v0", gait="a1_trot", render_mode="rgb_array",
                                            max_episode_steps=30),
                                   str(tmp_path), episode_trigger=lambda episode: True)
    env.reset(seed=0)
    truncated = False
    while not truncated:
        _, _, terminated, truncated, _ = env.step(np.zeros(12))
        assert not terminated
    env.close()
    [video] = tmp_path.glob("*.mp4")
    reader = imageio.get_reader(video)
    frames = [frame for frame in reader]
    assert reader.get_meta_data()["fps"] == 100
    # the reset's frame and one per step (moviepy 1 may write the last one twice)
    assert len(frames) in (31, 32) and frames[0].shape == (240, 320, 3)
    assert np.abs(frames[-1].astype(int) - frames[0]).mean() > 0.5  # the legs moved


def test_repro_render_mp4_writes_under_paper_figures_not_the_current_folder(tmp_path: Path) -> None:
    import imageio.v2 as imageio

    figures, cwd = tmp_path / "figures", tmp_path / "cwd"
    cwd.mkdir()
    done = subprocess.run([sys.executable, "-m", "repro.cli", "render", "a1_trot", "--mp4"], cwd=cwd,
                          env=dict(os.environ, REPRO_FIGURES=str(figures)), capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in figures.iterdir()) == ["render_a1_trot.mp4", "render_a1_trot.png"]
    assert not list(cwd.iterdir())
    frames = [frame for frame in imageio.get_reader(figures / "render_a1_trot.mp4")]  # list() asks len(): inf
    assert len(frames) == 1 + (60 + 2 * 60) // 4 and frames[0].shape == (240, 320, 3)  # settle + 2 cycles, 25 fps


# --- vector envs and wrappers -------------------------------------------------------------------

@pytest.mark.parametrize("mode", ["sync", "async"])
def test_gymnasium_make_vec(mode: str) -> None:
    envs = gym.make_vec("repro/A1-v0", num_envs=2, vectorization_mode=mode, gait="a1_trot", max_episode_steps=5)
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (2, 34)
    for step in range(1, 6):
        obs, rewards, terminated, truncated, _ = envs.step(np.zeros((2, 12), np.float32))
        assert obs.shape == (2, 34) and rewards.shape == (2,) and not terminated.any()
        assert truncated.all() == (step == 5)
    envs.close()


def test_sb3_subproc_vec_env() -> None:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    # "repro:" makes each fresh worker process import repro (Gymnasium's module:id form) before the id is looked up
    envs = make_vec_env("repro:repro/Biped-v0", n_envs=2, vec_env_cls=SubprocVecEnv, env_kwargs={"gait": "biped_walk"})
    obs = envs.reset()
    for _ in range(3):
        obs, rewards, dones, _ = envs.step(np.zeros((2, 12), np.float32))
    assert obs.shape == (2, 34) and rewards.shape == (2,) and not dones.any()
    envs.close()


def test_record_episode_statistics_counts_the_time_limited_episode() -> None:
    env = gym.wrappers.RecordEpisodeStatistics(gym.make("repro/A1-v0", max_episode_steps=20))
    env.reset(seed=0)
    total = 0.0
    for _ in range(20):
        _, reward, _, truncated, info = env.step(np.zeros(12))
        total += reward
    assert truncated and info["episode"]["l"] == 20 and info["episode"]["r"] == pytest.approx(total)
    env.close()


# --- a project training: TensorBoard and export -------------------------------------------------

@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    """A smoke run of Fig. 6's IML-RO (two PPO updates) with the ML-Agents mean scale, so the actor
    ends in the project's Scale layer; the folder holds config.json as a launched run's does."""
    from repro.harness.spec import expand, load_spec
    from repro.rl.train import train

    config = next(c for c in expand(load_spec("fig6"), smoke=True) if c.method == "IML-RO")
    config = dataclasses.replace(config, steps=2048, ppo={**config.ppo, "action_mean_scale": 1 / 3})
    folder = tmp_path_factory.mktemp("run")
    train(config, folder)
    (folder / "config.json").write_text(json.dumps({"key": "k", "config": dataclasses.asdict(config)}))
    return folder


def test_training_writes_tensorboard_scalars(trained: Path) -> None:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    [run] = (trained / "tb").iterdir()
    events = EventAccumulator(str(run))
    events.Reload()
    scalars = events.Tags()["scalars"]
    assert {"rollout/ep_rew_mean", "rollout/ep_len_mean", "train/loss", "train/approx_kl", "train/std"} <= set(scalars)
    assert [e.step for e in events.Scalars("rollout/ep_len_mean")] == [1024, 2048]


def test_export_gives_predicts_actions_and_loads_with_torch_alone(trained: Path, tmp_path: Path) -> None:
    import torch
    from stable_baselines3 import PPO

    model = PPO.load(trained / "policy.zip", device="cpu")
    with torch.no_grad():  # push some means past +-1, so that the export's clip is tested too
        model.policy.action_net[0].bias[:4] += torch.tensor([3.0, -3.0, 2.0, -2.0])
    model.save(tmp_path / "policy.zip")
    (tmp_path / "config.json").write_text((trained / "config.json").read_text())
    done = subprocess.run([sys.executable, "-m", "repro.cli", "export", str(tmp_path)], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "policy.pt").is_file()

    env = gym.make("repro/A1-v0", gait="a1_stepping", method="IML-RO")
    obs = [env.reset(seed=0)[0]]
    rng = np.random.default_rng(0)
    for _ in range(40):
        obs.append(env.step(rng.uniform(-1, 1, 12))[0])
    env.close()
    obs = np.array(obs)
    expected = model.predict(obs, deterministic=True)[0]
    assert (np.abs(expected) == 1.0).any(), "no action reached the clip"
    np.save(tmp_path / "obs.npy", obs)
    alone = _python(f"""
        import sys
        sys.modules["repro"] = sys.modules["stable_baselines3"] = None  # neither may be needed
        import json
        import numpy as np
        import torch
        extra = {{"repro.json": ""}}
        actor = torch.jit.load({str(tmp_path / "policy.pt")!r}, _extra_files=extra)
        obs = torch.as_tensor(np.load({str(tmp_path / "obs.npy")!r}))
        with torch.no_grad():
            np.save({str(tmp_path / "batch.npy")!r}, actor(obs).numpy())
            np.save({str(tmp_path / "one.npy")!r}, actor(obs[7]).numpy())
        about = json.loads(extra["repro.json"])
        print(about["observation_size"], about["action_size"], about["run"]["method"], about["run"]["gait"])
    """, cwd=tmp_path)
    assert alone.returncode == 0, alone.stderr
    assert alone.stdout.split() == ["46", "12", "IML-RO", "a1_stepping"]
    np.testing.assert_array_equal(np.load(tmp_path / "batch.npy"), expected)
    np.testing.assert_array_equal(np.load(tmp_path / "one.npy"), model.predict(obs[7], deterministic=True)[0])


def test_export_refuses_bad_input_with_a_message(tmp_path: Path, capsys) -> None:
    from repro.cli import main

    (tmp_path / "not_a_zip.zip").write_text("hello")
    (tmp_path / "empty.zip").write_bytes(b"PK\x05\x06" + b"\x00" * 18)  # a valid zip with nothing in it
    cases = [(tmp_path, f"{tmp_path}: no policy.zip in this folder"),
             (tmp_path / "missing.zip", "missing.zip: no such file or folder"),
             (tmp_path / "not_a_zip.zip", "not_a_zip.zip: not a zip file"),
             (tmp_path / "empty.zip", "empty.zip: not a stable-baselines3 PPO policy")]
    for source, message in cases:
        assert main(["export", str(source)]) == 2
        assert message in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.zip", "not_a_zip.zip"]  # nothing written


# --- the README's snippets ----------------------------------------------------------------------

SNIPPET = re.compile(r"<!-- snippet: (\w+) -->\n```(python|bash)\n(.*?)```", re.S)


def test_readme_snippets_run_as_written(tmp_path: Path, trained: Path) -> None:
    """Gymnasium + RecordVideo, SB3, export + torch, the zoo (train a few thousand steps, replay), and
    TensorBoard over a results/ folder that holds one run (the smoke run above), in one folder."""
    import imageio.v2 as imageio

    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("## Use it from your own code"):]
    snippets = SNIPPET.findall(section[:section.index("\n## ", 1)])
    assert [name for name, _, _ in snippets] == ["gymnasium", "sb3", "export", "zoo", "tensorboard"]
    (tmp_path / "results" / "fig6").mkdir(parents=True)
    (tmp_path / "results" / "fig6" / "run").symlink_to(trained)
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    outputs = {}
    for name, language, code in snippets:
        command = [sys.executable, "-c", code] if language == "python" else ["bash", "-euo", "pipefail", "-c", code]
        done = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=180)
        assert done.returncode == 0, f"snippet {name}:\n{done.stdout[-2000:]}\n{done.stderr[-3000:]}"
        outputs[name] = done.stdout
    assert sum(1 for _ in imageio.get_reader(tmp_path / "videos" / "rl-video-episode-0.mp4")) in (51, 52)
    assert re.search(r"tensor\(\[( *-?\d\.\d+,?){12}\]\)$", " ".join(outputs["export"].split()))  # 12 actions, no graph
    assert re.search(r"total_timesteps +\| 2048 ", outputs["zoo"])  # the zoo trained 2048 steps
    assert "Episode Length 1000" in outputs["zoo"]  # and replayed its policy for a whole episode
    zoo_args = (tmp_path / "logs" / "ppo" / "repro-A1-v0_1" / "repro-A1-v0" / "args.yml").read_text()
    assert "a1_trot" in zoo_args  # with the env keywords given to the training
    assert {"rollout/ep_rew_mean", "train/loss"} <= set(outputs["tensorboard"].split())

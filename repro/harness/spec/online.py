"""Specs of kind 'online' (paper Sec. VI.B): one robot learning on intermittent episodes, never reset;
one run per task and seed."""

from typing import Annotated, Any, Literal

from pydantic import AfterValidator, Field, model_validator

from repro.harness.spec.base import PlotTable, SpecFile
from repro.harness.spec.fields import (
    DEFAULT_SEEDS,
    DEFAULT_SMOKE_SEEDS,
    IML_METHODS,
    METHODS,
    Gait,
    JointRatios,
    KbValue,
    Mix,
    Robot,
    RunNamePart,
    Seeds,
    gaits_of,
    some,
)
from repro.harness.spec.ppo import PPO_FILE, PpoOverrides, load_ppo_defaults, merge_ppo, one_update
from repro.harness.spec.profiles import LITERAL
from repro.schema import Table, Within
from repro.settings import RunSettings
from repro.sim.action import OBSERVATIONS

ONLINE_CHECKPOINT_EPISODES = 10  # at most ~1 simulated minute of learning lost to a crash


def _whole_control_steps(least: int) -> AfterValidator:
    """Seconds that are a whole number (at least `least`) of control steps."""
    def check(seconds: float) -> float:
        from repro.sim.robots import CONTROL_DT_S

        count = round(seconds / CONTROL_DT_S)
        if abs(count * CONTROL_DT_S - seconds) > 1e-9 or count < least:
            raise ValueError(f"a whole number of {CONTROL_DT_S:g} s control steps{f' (at least {least})' if least else ''}"
                             ", in seconds")
        return seconds
    return AfterValidator(check)


Seconds = Annotated[float, Within(0.0, 3600.0), _whole_control_steps(0)]
Minutes = Annotated[float, Within(1e-3, 24 * 60.0)]


class EpisodeTable(Table):
    """An online run's episode (paper Sec. VI.B: about 5.5 s), in seconds of simulated time: the robot
    learns for `learn_s`, then walks on the feedforward alone while PPO updates (`update_s`, simulated
    time, not wall-clock) and for `recover_s` more; `start_s` of feedforward alone come before the first
    episode (stepping in place)."""

    learn_s: Annotated[float, Within(0.0, 3600.0), _whole_control_steps(2)]
    update_s: Seconds
    recover_s: Seconds
    start_s: Seconds


EPISODE_KEYS = tuple(EpisodeTable.model_fields)
EPISODE_STEPS = tuple(key.replace("_s", "_steps") for key in EPISODE_KEYS)  # RunSettings.online's keys


class TaskTable(Table):
    """[tasks.NAME] of an online spec: what the robot is rewarded for and which joints learn."""

    reward: Mix
    k_b: KbValue
    k_b_joints: JointRatios = {}


class OnlineSmokeTable(Table):
    """[smoke] of an online spec: fewer simulated minutes and seeds."""

    minutes: Minutes
    seeds: Seeds = DEFAULT_SMOKE_SEEDS
    ppo: PpoOverrides = PpoOverrides()


def _one_episode_per_update(table: str, ppo: dict[str, Any], learn_steps: int) -> None:
    """One robot, and each PPO update right after the episode it learns from: one rollout = one episode."""
    if ppo["n_envs"] != 1 or ppo["buffer_size"] != learn_steps:
        raise ValueError(f"[{table}] n_envs = {ppo['n_envs']}, buffer_size = {ppo['buffer_size']}; allowed for "
                         f"kind 'online': n_envs = 1 and buffer_size = {learn_steps} (one robot; one update per "
                         f"episode of learn_s = {learn_steps} control steps)")


class OnlineSpec(SpecFile):
    """A spec of kind 'online' (paper Sec. VI.B): one robot learning on intermittent episodes, never reset."""

    kind: Literal["online"]
    robot: Robot
    gait: Gait = Field(description="one gait of the robot: one robot learns")
    method: Literal[tuple(m for m in METHODS if m not in IML_METHODS)]  # between episodes it walks on the feedforward
    minutes: Minutes
    episode: EpisodeTable
    tasks: Annotated[dict[RunNamePart, TaskTable], some(
        f"one or more tables [tasks.NAME] with {', '.join(sorted(TaskTable.model_fields))}")]
    observation: Literal[OBSERVATIONS] = "paper"
    seeds: Seeds = DEFAULT_SEEDS
    ppo: PpoOverrides = Field(PpoOverrides(), description=f"PPO settings over those of {PPO_FILE.name}")
    smoke: OnlineSmokeTable | None = None  # None: the full minutes and one seed
    plot: PlotTable = PlotTable()

    def episode_steps(self) -> dict[str, int]:
        """[episode] in control steps (RunSettings.online)."""
        from repro.sim.robots import CONTROL_DT_S

        return {name: round(getattr(self.episode, key) / CONTROL_DT_S) for key, name in zip(EPISODE_KEYS, EPISODE_STEPS)}

    def settings(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """The merged PPO settings of the full and the smoke runs."""
        ppo = merge_ppo(load_ppo_defaults(), self.ppo)
        return ppo, merge_ppo(ppo, self.smoke.ppo if self.smoke else PpoOverrides())

    @model_validator(mode="after")
    def _across_keys(self) -> "OnlineSpec":
        gaits_of(self.robot, "gait", [self.gait])
        learn = self.episode_steps()["learn_steps"]
        for table, settings in zip(("ppo", "smoke.ppo"), self.settings()):
            one_update(table, settings)
            _one_episode_per_update(table, settings, learn)
        return self

    def not_replayable(self) -> str | None:
        return ("kind 'online': its policies learned on one robot that is never reset; film one with "
                "`repro render GAIT --policy RUN/policy.zip --seconds 3.3 [--mp4]`")

    def runs(self, smoke: bool = False, seeds: int | None = None) -> list[RunSettings]:
        """One run per task and seed (run name METHOD_GAIT_TASK_sN); the task is a label, its settings
        are keyed. Without [smoke], the smoke runs learn the full minutes with one seed."""
        episode = self.episode_steps()
        ppo, smoke_ppo = self.settings()
        smoke_table = self.smoke or OnlineSmokeTable(minutes=self.minutes)
        minutes, count, settings = (smoke_table.minutes, smoke_table.seeds, smoke_ppo) if smoke else \
            (self.minutes, self.seeds, ppo)
        learn = episode["learn_steps"]
        return [
            RunSettings(figure=self.figure, name=f"{self.method}_{self.gait}_{name}_s{seed}{'_smoke' if smoke else ''}",
                        robot=self.robot, gait=self.gait, method=self.method, k_b=task.k_b, reward=task.reward,
                        steps=_learning_steps(minutes, episode), seed=seed, ppo=dict(settings), smoke=smoke,
                        checkpoint_every=learn if smoke else ONLINE_CHECKPOINT_EPISODES * learn, variant=name,
                        profile=self.profile or LITERAL, observation=self.observation,
                        k_b_joints=dict(task.k_b_joints), online=dict(episode))
            for name, task in self.tasks.items() for seed in range(seeds if seeds is not None else count)
        ]


def _learning_steps(minutes: float, episode: dict[str, int]) -> int:
    """Simulated minutes -> learning steps of the whole number of episodes closest to them (at least 1)."""
    from repro.sim.robots import CONTROL_DT_S

    episode_s = sum(episode[name] for name in EPISODE_STEPS if name != "start_steps") * CONTROL_DT_S
    return max(1, round(minutes * 60.0 / episode_s)) * episode["learn_steps"]

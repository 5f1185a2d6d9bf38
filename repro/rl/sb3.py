"""The seam between the trainers and stable-baselines3: the one class that touches SB3's private members.

The trainers drive SB3's PPO further than its public API reaches: a rollout loop and an update of
their own (repro.rl.train.InstructionPPO), a loop of one update per episode that never resets the
robot (repro.rl.online), and a single first update under a microscope (repro.analysis.probe). What
that needs of SB3's internals is named here once, under public names, so an SB3 release that moves
them breaks this module and nothing else. The one private hook overridden elsewhere is on the
policy, not the algorithm: InstructionPolicy._get_constructor_parameters (repro/rl/train.py), SB3's
way for a policy to save its own constructor argument. tests/test_sb3_seam.py holds both to that;
stable-baselines3 is pinned exactly in pyproject.toml for the same reason, and tests/test_train.py
compares the rollout and update built on these members with SB3's own, bit for bit.
"""

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback


class PPOInternals(PPO):
    """SB3's PPO with the members of its base classes that the trainers need, which SB3 keeps private.

    It relies on, in stable-baselines3's BaseAlgorithm:
    - `_last_obs`, `_last_episode_starts`: the observations and episode-start flags the next rollout
      step starts from. A rollout loop reads and advances them; an online run sets them to the
      robot it restored from a checkpoint (SB3 itself would reset the env).
    - `_setup_learn`: learn()'s set-up (timestep counters, episode buffers, the first env reset, the
      logger, the callback), for the loops that call collect_rollouts and train themselves.
    - `_update_current_progress_remaining`, `_current_progress_remaining`: the progress (1 at the
      start, 0 at the end) that the learning-rate and clip-range schedules read.
    - `_update_learning_rate`: the optimizer's learning rate from its schedule, once per update.
    - `_n_updates`: the count of gradient epochs, which SB3's logger reports.
    - `_excluded_save_params`: the attributes a saved model leaves out.
    """

    unsaved: tuple[str, ...] = ()  # attributes of a subclass that belong to this process, not to a saved model

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), *self.unsaved]

    @property
    def next_obs(self) -> np.ndarray:
        """The observation of every env that the next rollout step acts on."""
        return self._last_obs  # type: ignore[return-value]

    @property
    def episode_starts(self) -> np.ndarray:
        """Per env, whether `next_obs` starts an episode (the buffer's episode_starts)."""
        return self._last_episode_starts  # type: ignore[return-value]

    def advance_rollout(self, obs: np.ndarray, episode_starts: np.ndarray) -> None:
        """What the next rollout step starts from: each env's observation and whether it begins an episode."""
        self._last_obs, self._last_episode_starts = obs, episode_starts

    def start_from(self, obs: np.ndarray) -> None:
        """Start the next rollout from `obs` (n_envs observations) as new episodes, without an env reset."""
        self.advance_rollout(obs.astype(np.float32), np.ones(len(obs), dtype=bool))

    def begin_learning(self, steps: int, reset_num_timesteps: bool = True,
                       tb_log_name: str = "run") -> tuple[int, BaseCallback]:
        """learn()'s set-up for `steps` more steps: returns the total steps to train to and the callback.
        Resets the envs on a fresh start (reset_num_timesteps), and otherwise only if the next rollout
        has no start yet (from start_from or an earlier learn)."""
        return self._setup_learn(steps, None, reset_num_timesteps=reset_num_timesteps, tb_log_name=tb_log_name)

    def advance_progress(self, total_steps: int) -> None:
        """After a rollout: the schedules' progress at num_timesteps of `total_steps`, as learn() sets it."""
        self._update_current_progress_remaining(self.num_timesteps, total_steps)

    @property
    def progress_remaining(self) -> float:
        """1 at the start of training, 0 at its end: what the schedules are evaluated at."""
        return self._current_progress_remaining

    def update_learning_rate(self, optimizer: torch.optim.Optimizer) -> None:
        """Set `optimizer`'s learning rate from the schedule at the current progress (and log it)."""
        self._update_learning_rate(optimizer)

    def count_update_epoch(self) -> None:
        """One more pass over the rollout done (SB3 counts passes, not minibatches)."""
        self._n_updates += 1

    @property
    def update_epochs(self) -> int:
        """Gradient epochs so far (SB3's n_updates)."""
        return self._n_updates

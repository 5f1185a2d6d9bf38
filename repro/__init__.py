"""repro: a PyBullet reproduction of instruction learning (Ye et al.).

Data flows one way: experiment spec -> run configs -> PPO runs cached in results/ -> figures.

Importing the package registers the gymnasium ids repro/A1-v0 and repro/Biped-v0 (what
`gymnasium.make` and rl-baselines3-zoo's `--gym-packages repro` expect) by string entry points,
so neither pybullet nor torch is imported until an env is made.
"""

import gymnasium as _gym

__version__ = "0.1.0"

MAX_EPISODE_STEPS = 1000  # the paper's episode length; Gymnasium's TimeLimit truncates the registered ids there

for _env_id, _factory in (("repro/A1-v0", "make_a1"), ("repro/Biped-v0", "make_biped")):
    if _env_id not in _gym.registry:  # a reload (importlib.reload, the zoo's re-import) registers nothing twice
        _gym.register(_env_id, entry_point=f"repro.env:{_factory}", max_episode_steps=MAX_EPISODE_STEPS)

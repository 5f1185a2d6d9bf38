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
        _gym.register(_env_id, entry_point=f"repro.sim.env:{_factory}", max_episode_steps=MAX_EPISODE_STEPS)


class _RenamedModule:
    """Import hook for module paths of the package before it had layers: a policy.zip pickles its
    policy class by module path (repro.train.InstructionPolicy), and the committed policies must
    keep loading. `import repro.train` gives the module now at repro.rl.train."""

    RENAMED = {"repro.train": "repro.rl.train"}

    @classmethod
    def find_spec(cls, name: str, path: object = None, target: object = None) -> object:
        if name not in cls.RENAMED:
            return None
        import importlib.machinery

        return importlib.machinery.ModuleSpec(name, cls)

    @classmethod
    def create_module(cls, spec: object) -> object:
        import importlib

        return importlib.import_module(cls.RENAMED[spec.name])  # type: ignore[attr-defined]

    @staticmethod
    def exec_module(module: object) -> None:
        """The module is the one already imported under its new name: nothing to run."""


import sys as _sys  # noqa: E402

_sys.meta_path.append(_RenamedModule)

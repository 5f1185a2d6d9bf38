"""The PPO settings: repro/data/ppo.toml declared as a model, the overrides a spec's tables may give,
and the checks that one PPO update can use a merged set."""

from typing import Annotated, Any, Literal, get_args, get_origin

from pydantic import AfterValidator, Field, create_model
from pydantic.fields import FieldInfo

from repro import paths
from repro.schema import Table, Within, load_table

PPO_FILE = paths.DATA_DIR / "ppo.toml"


def _not_normalised(normalise: bool) -> bool:
    if normalise:
        raise ValueError("false (observations are SI units; normalising them is not implemented)")
    return normalise


# Bounds that keep every setting within what torch, float32 and this kind of machine take (each far
# beyond any study): a value past them fails here, with its key, not as an allocation of terabytes,
# a float32 overflow or a run that diverges at once and is cached as a result.
MAX_WIDTH, MAX_LAYERS = 4096, 16  # a 4096 x 4096 layer is 64 MB of float32 weights, x4 with Adam and gradients
MAX_BUFFER = 2**20  # samples per update: ~51x the paper's; observations, actions and values fit in < 1 GB
MAX_ENVS = 128  # PyBullet worlds in one process (each ~20 MB); docs/performance.md measured 8-32
MAX_EPOCHS = 1000
MAX_SMOOTHING = 10_000  # curve rows in one smoothing window
LOG_STD_INIT_RANGE = (-10.0, 1.0)  # std e^-10 .. e: above it, exploration is noise on actions in [-1, 1]
# (and the divergence rule of repro/rl/train.py, log_std > 2, would stop the run at its first update)
LayerWidths = Annotated[list[Annotated[int, Within(1, MAX_WIDTH)]],
                        Field(min_length=1, max_length=MAX_LAYERS, description="hidden layer widths")]


class PpoSettings(Table):
    """repro/data/ppo.toml, every setting with its type and range (the file says why each value);
    each Literal lists the values repro/rl/train.py builds."""

    batch_size: Annotated[int, Within(2, MAX_BUFFER)]
    buffer_size: Annotated[int, Within(2, MAX_BUFFER)]
    learning_rate: Annotated[float, Within(1e-12, 1e3)]  # 1e3 diverges in one update; ~3e37 overflows torch's float
    ent_coef: Annotated[float, Within(0.0, 1.0)]  # the paper's 0.005; 1e300 overflows the loss
    clip_range: Annotated[float, Within(1e-12, 100.0)]  # the paper's 0.2; 1e308 overflows float32
    gae_lambda: Annotated[float, Within(0.0, 1.0)]
    n_epochs: Annotated[int, Within(1, MAX_EPOCHS)]
    actor_hidden: LayerWidths
    critic_hidden: LayerWidths
    gamma: Annotated[float, Within(0.0, 1.0)]
    lr_schedule: Literal["constant", "linear"]
    normalize_observations: Annotated[bool, AfterValidator(_not_normalised)]
    activation: Literal["tanh", "relu", "silu", "elu"]
    log_std_init: Annotated[float, Within(*LOG_STD_INIT_RANGE)]
    max_grad_norm: Annotated[float, Within(1e-12, 1e12)]  # ML-Agents' "no clip" is 1e9
    vf_coef: Annotated[float, Within(0.0, 1e3)]
    n_envs: Annotated[int, Within(1, MAX_ENVS)]
    adam_eps: Annotated[float, Within(1e-12, 1.0)]
    action_mean_scale: Annotated[float, Within(1e-3, 1e3)]
    ratio: Literal["joint", "per_dim"]
    value_loss: Literal["mse", "clipped_max"]
    entropy: Literal["sum", "mean"]
    advantage_norm: Literal["minibatch", "buffer"]
    matmul_precision: Literal["float32", "bfloat16"]


PPO_CHOICES: dict[str, tuple[Any, ...]] = {
    name: get_args(setting.annotation) for name, setting in PpoSettings.model_fields.items()
    if get_origin(setting.annotation) is Literal
}
# a spec's [ppo], [variants.NAME] and [smoke.ppo]: any of the settings, each over the one below it
PpoOverrides = create_model("PpoOverrides", __base__=Table, **{
    name: (setting.annotation, FieldInfo.merge_field_infos(setting, default=None))
    for name, setting in PpoSettings.model_fields.items()})


def load_ppo_defaults() -> dict[str, Any]:
    """repro/data/ppo.toml: the paper's PPO settings plus the ones it leaves out."""
    return load_table(PpoSettings, PPO_FILE).model_dump()


def merge_ppo(base: dict[str, Any], overrides: Table) -> dict[str, Any]:
    """`base` updated by the PPO settings a table gives."""
    return {**base, **overrides.model_dump(exclude_unset=True, include=set(PpoSettings.model_fields))}


def one_update(table: str, ppo: dict[str, Any]) -> None:
    """Settings one PPO update can use; `table` is the one whose merge made them."""
    if ppo["batch_size"] > ppo["buffer_size"]:
        raise ValueError(f"[{table}] batch_size = {ppo['batch_size']} exceeds buffer_size = {ppo['buffer_size']}; "
                         "allowed: batch_size <= buffer_size (a minibatch is part of one update's samples)")
    if ppo["buffer_size"] % ppo["n_envs"]:
        raise ValueError(f"[{table}] buffer_size = {ppo['buffer_size']} is not a multiple of n_envs = "
                         f"{ppo['n_envs']}; allowed: buffer_size = n_steps * n_envs")


def short_of_one_update(key: str, steps: int, ppo: dict[str, Any]) -> str:
    """What is wrong with `steps` training runs under `ppo`: fewer than one update ('' if nothing)."""
    buffer = ppo["buffer_size"]
    return f"key '{key}' = {steps} is less than one PPO update (buffer_size = {buffer}); allowed: >= {buffer}" \
        if steps < buffer else ""

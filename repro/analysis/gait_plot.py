"""Gait inspection: what a feedforward commands, and what it does to the feet of the hung robot.

`repro gait list` / `repro gait show` call `list_gaits` and `show_gait`; tests/test_gaits.py checks the
same hung-robot run (`run_hung`) with numbers, so the picture in docs/gaits.md and the test agree.
Each gait file states the foot lift its design should give (`hung_lift_cm`, one number per foot).
Lift = foot height above the lowest foot position seen once the gait has settled (the stance, or for
the bound the pushing foot), on the robot hung by its base, feedforward alone (k_b = 0).
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from repro import paths
from repro.errors import ReproError
from repro.files import atomic_output
from repro.sim.feedforward import Gait, gait_names, load_gait
from repro.sim.robots import CONTROL_DT_S


def list_gaits() -> list[dict]:
    """One row per gait for `repro gait list`."""
    rows = []
    for name in gait_names():
        gait = load_gait(name)
        rows.append(
            {"name": name, "robot": gait.robot, "period_s": gait.period_s, "reward": gait.reward,
             "description": gait.description}
        )
    return rows


def settle_s(gait: Gait) -> float:
    """Time before the hung feet repeat: one-off moves (the hop's raised leg) plus one cycle."""
    return gait.one_off_end_s + gait.period_s


@dataclass(frozen=True)
class HungRun:
    """Feedforward alone on the robot hung by its base: per control step, from the zero pose."""

    gait: Gait
    feet: tuple[str, ...]
    joint_names: tuple[str, ...]
    t_s: np.ndarray
    theta_ref_rad: np.ndarray
    feet_z_m: np.ndarray
    settle_steps: int

    @property
    def lift_m(self) -> np.ndarray:
        """Foot heights above the lowest foot position of the settled part (all steps, per foot)."""
        return self.feet_z_m - self.feet_z_m[self.settle_steps:].min()

    @property
    def settled_lift_m(self) -> np.ndarray:
        """`lift_m` of the settled cycles only: what the tests measure."""
        return self.lift_m[self.settle_steps:]


def run_hung(name: str, cycles: float = 2.0) -> HungRun:
    """Play gait `name` with k_b = 0 on the hung robot: settle, then `cycles` cycles."""
    from repro.sim.build import gait_env  # local: listing gaits must not start the simulator

    gait = load_gait(name)
    settle = int(round(settle_s(gait) / CONTROL_DT_S))
    n_steps = settle + int(round(cycles * gait.period_s / CONTROL_DT_S))
    env = gait_env(name, fixed_base=True, max_steps=n_steps)
    try:
        _, info = env.reset(seed=0)
        zero_action = np.zeros(env.action_space.shape)
        refs, feet_z = [info["theta_ref"]], [info["feet_z"]]
        for _ in range(n_steps):
            _, _, terminated, _, info = env.step(zero_action)
            if terminated:
                raise ReproError(f"gait '{name}': the hung robot terminated at step {len(refs)}: {info['failure']}")
            refs.append(info["theta_ref"])
            feet_z.append(info["feet_z"])
    finally:
        env.close()
    return HungRun(
        gait=gait,
        feet=env.robot.feet,
        joint_names=env.robot.joint_names,
        t_s=np.arange(n_steps + 1) * CONTROL_DT_S,
        theta_ref_rad=np.array(refs),
        feet_z_m=np.array(feet_z),
        settle_steps=settle,
    )


def _leg_and_kind(joint: str) -> tuple[str, str]:
    """'FR_hip_pitch' -> ('FR', 'hip_pitch'): joints group by kind, legs get a colour."""
    leg, kind = joint.split("_", 1)
    return leg, kind


def show_gait(name: str, out: Path | None = None) -> Path:
    """PNG of the joint references (one row per moving joint kind) over the hung run, feet below."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = run_hung(name)
    gait = run.gait
    out = out or paths.figures_dir() / f"gait_{name}.png"  # docs/img/ only when asked (--out)
    out.parent.mkdir(parents=True, exist_ok=True)
    moving = [j for j in range(len(run.joint_names)) if np.ptp(run.theta_ref_rad[:, j]) > 1e-9]
    kinds = list(dict.fromkeys(_leg_and_kind(run.joint_names[j])[1] for j in moving))
    legs = list(dict.fromkeys(_leg_and_kind(j)[0] for j in run.joint_names))
    colours = dict(zip(legs, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    styles = dict(zip(legs, ["-", "--", "-.", ":"]))
    fig, axes = plt.subplots(len(kinds) + 1, 1, figsize=(8.0, 1.7 * len(kinds) + 2.6), sharex=True, squeeze=False)
    axes = axes[:, 0]
    settle_t = run.t_s[run.settle_steps]
    for ax, kind in zip(axes, kinds):
        for j in moving:
            leg, joint_kind = _leg_and_kind(run.joint_names[j])
            if joint_kind == kind:
                ax.plot(run.t_s, np.degrees(run.theta_ref_rad[:, j]), styles[leg], color=colours[leg], label=leg)
        ax.set_ylabel(f"{kind}\nref (deg)")
        ax.legend(loc="upper right", fontsize=7, ncol=len(legs))
    ax = axes[-1]
    stated = gait.hung_lift_cm
    for i, foot in enumerate(run.feet):
        leg = foot.split("_")[0]  # feet are named <leg>_<link>, like the joints
        ax.plot(run.t_s, 100.0 * run.lift_m[:, i], styles[leg], color=colours[leg], label=foot)
        if foot in stated:
            ax.axhline(stated[foot], color=colours[leg], lw=0.6, alpha=0.6)
    ax.set_ylabel("foot lift,\nhung (cm)")
    ax.set_xlabel("time (s); thin lines: lift stated in the design")
    ax.legend(loc="upper right", fontsize=7, ncol=len(run.feet))
    for a in axes:
        a.axvspan(0.0, settle_t, color="0.9", zorder=0)
        a.grid(alpha=0.3)
    axes[0].set_title(
        f"{name}: {gait.description}\nperiod {gait.period_s} s, reward '{gait.reward}'; grey = settling, not measured",
        fontsize=9,
    )
    fig.tight_layout()
    try:
        with atomic_output(out) as temp:
            fig.savefig(temp, dpi=90)
    finally:
        plt.close(fig)
    return out

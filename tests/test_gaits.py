"""Every gait moves the hung robot's feet as its design says: which feet lift together, which
alternate, which lead, how high. Feedforward alone (k_b = 0) through the real InstructionEnv."""

from dataclasses import dataclass
from functools import cache

import numpy as np
import pytest

from repro import paths
from repro.analysis.gait_plot import HungRun, list_gaits, run_hung
from repro.errors import ReproError
from repro.sim.feedforward import gait_names, load_gait
from repro.sim.robots import CONTROL_DT_S


@dataclass(frozen=True)
class Pattern:
    """What the feet of a gait must do once settled; feet named as in the robot table."""

    together: tuple[tuple[str, str], ...] = ()  # lift signals correlate > 0.9
    alternate: tuple[tuple[str, str], ...] = ()  # correlation < -0.5 or disjoint lift windows
    leads: tuple[tuple[str, str], ...] = ()  # first foot peaks, the second half a cycle later
    held_above_cm: tuple[tuple[str, float], ...] = ()  # lift never drops below this
    cycles: tuple[str, ...] = ()  # rises and returns to the stance every cycle
    still: bool = False  # no foot moves


_DIAGONAL = Pattern(
    together=(("FR_toe", "RL_toe"), ("FL_toe", "RR_toe")), alternate=(("FR_toe", "FL_toe"), ("RL_toe", "RR_toe"))
)
_BIPED_ALTERNATE = Pattern(alternate=(("L_foot", "R_foot"),), leads=(("L_foot", "R_foot"),))
PATTERNS = {
    "a1_stand": Pattern(still=True),
    "a1_stepping": _DIAGONAL,
    "a1_trot": _DIAGONAL,
    "a1_pace": Pattern(
        together=(("FR_toe", "RR_toe"), ("FL_toe", "RL_toe")), alternate=(("FR_toe", "FL_toe"), ("RR_toe", "RL_toe"))
    ),
    "a1_bound": Pattern(
        together=(("FR_toe", "FL_toe"), ("RR_toe", "RL_toe")),
        alternate=(("FR_toe", "RR_toe"), ("FL_toe", "RL_toe")),
        leads=(("FR_toe", "RR_toe"), ("FL_toe", "RL_toe")),
    ),
    "a1_pronk": Pattern(together=(("FR_toe", "FL_toe"), ("FR_toe", "RR_toe"), ("FR_toe", "RL_toe"))),
    "biped_stand": Pattern(still=True),
    "biped_stepping": _BIPED_ALTERNATE,
    "biped_walk": _BIPED_ALTERNATE,
    "biped_level_walk": _BIPED_ALTERNATE,
    "biped_march_walk": _BIPED_ALTERNATE,
    "biped_jump": Pattern(together=(("L_foot", "R_foot"),)),
    "biped_hop": Pattern(held_above_cm=(("L_foot", 8.0),), cycles=("R_foot",)),
    "narrow_biped_stand": Pattern(still=True),
    "narrow_biped_stepping": _BIPED_ALTERNATE,
    "narrow_biped_walk": _BIPED_ALTERNATE,
    "round_biped_stand": Pattern(still=True),
    "round_biped_stepping": _BIPED_ALTERNATE,
    "round_biped_walk": _BIPED_ALTERNATE,
    "light_biped_stand": Pattern(still=True),
    "light_biped_stepping": _BIPED_ALTERNATE,
    "light_biped_walk": _BIPED_ALTERNATE,
    "torsion_biped_stand": Pattern(still=True),
    "torsion_biped_stepping": _BIPED_ALTERNATE,
    "torsion_biped_walk": _BIPED_ALTERNATE,
    "torsion_biped_level_walk": _BIPED_ALTERNATE,
    "torsion_biped_march_walk": _BIPED_ALTERNATE,
    "torsion_biped_jump": Pattern(together=(("L_foot", "R_foot"),)),
    "torsion_biped_hop": Pattern(held_above_cm=(("L_foot", 8.0),), cycles=("R_foot",)),
    "narrow_torsion_biped_stand": Pattern(still=True),
    "narrow_torsion_biped_stepping": _BIPED_ALTERNATE,
    "narrow_torsion_biped_walk": _BIPED_ALTERNATE,
}
# Table I of the paper: the default reward of each gait.
TABLE_I_REWARD = {
    "biped_walk": "walk", "biped_level_walk": "walk", "biped_march_walk": "walk", "a1_trot": "walk",
    "a1_pace": "walk", "a1_bound": "walk", "biped_hop": "hop_pronk", "a1_pronk": "hop_pronk", "biped_jump": "jump",
    "a1_stepping": "stepping", "biped_stepping": "stepping",
    "narrow_biped_walk": "walk", "narrow_biped_stepping": "stepping",
    "round_biped_walk": "walk", "round_biped_stepping": "stepping", "light_biped_walk": "walk", "light_biped_stepping": "stepping",
    "torsion_biped_walk": "walk", "torsion_biped_stepping": "stepping", "torsion_biped_level_walk": "walk",
    "torsion_biped_march_walk": "walk", "torsion_biped_hop": "hop_pronk", "torsion_biped_jump": "jump",
    "narrow_torsion_biped_walk": "walk", "narrow_torsion_biped_stepping": "stepping",
}
LIFT_TOLERANCE = 0.2  # relative, with a floor of 0.5 cm


@cache
def hung(name: str) -> HungRun:
    return run_hung(name)


def _lift(run: HungRun, foot: str) -> np.ndarray:
    return run.settled_lift_m[:, run.feet.index(foot)]


def _cycle_slices(run: HungRun) -> list[slice]:
    steps = int(round(run.gait.period_s / CONTROL_DT_S))
    n = len(run.settled_lift_m)
    return [slice(k, k + steps) for k in range(0, n - steps + 1, steps)]


@pytest.mark.parametrize("name", gait_names())
def test_feet_follow_the_gait_pattern(name: str) -> None:
    assert name in PATTERNS, f"gait '{name}' has no foot pattern in tests/test_gaits.py: add one"
    pattern, run = PATTERNS[name], hung(name)
    lift = run.settled_lift_m
    if pattern.still:
        assert np.ptp(lift, axis=0).max() < 0.002, f"{name}: feet move {np.ptp(lift, axis=0)} m"
        return
    for a, b in pattern.together:
        r = np.corrcoef(_lift(run, a), _lift(run, b))[0, 1]
        assert r > 0.9, f"{name}: {a} and {b} should lift together, correlation {r:.2f}"
    for a, b in pattern.alternate:
        la, lb = _lift(run, a), _lift(run, b)
        r = np.corrcoef(la, lb)[0, 1]
        up_a, up_b = la > 0.25 * la.max(), lb > 0.25 * lb.max()
        overlap = np.mean(up_a & up_b) / min(np.mean(up_a), np.mean(up_b))
        assert r < -0.5 or overlap < 0.05, f"{name}: {a}, {b} should alternate: correlation {r:.2f}, overlap {overlap:.2f}"
    for a, b in pattern.leads:
        for cycle in _cycle_slices(run):
            peak_a, peak_b = np.argmax(_lift(run, a)[cycle]), np.argmax(_lift(run, b)[cycle])
            lag = (peak_b - peak_a) * CONTROL_DT_S / run.gait.period_s
            assert peak_a < peak_b and abs(lag - 0.5) < 0.1, f"{name}: {b} should peak half a cycle after {a}, lag {lag:.2f}"
    for foot, floor_cm in pattern.held_above_cm:
        lowest = 100.0 * _lift(run, foot).min()
        assert lowest > floor_cm, f"{name}: {foot} should stay held above {floor_cm} cm, drops to {lowest:.1f} cm"
    for foot in pattern.cycles:
        for cycle in _cycle_slices(run):
            seg = 100.0 * _lift(run, foot)[cycle]
            assert seg.min() < 0.3 and seg.max() > 3.0, f"{name}: {foot} should cycle, spans {seg.min():.1f}..{seg.max():.1f} cm"


@pytest.mark.parametrize("name", gait_names())
def test_peak_lift_matches_the_design(name: str) -> None:
    gait, run = load_gait(name), hung(name)
    stated = gait.hung_lift_cm
    if not gait.segments:
        assert stated == {}, f"{name}: a gait without segments cannot promise a lift"
        return
    peaks = 100.0 * run.settled_lift_m.max(axis=0)
    for foot, peak in zip(run.feet, peaks):
        tolerance = max(LIFT_TOLERANCE * stated[foot], 0.5)
        assert abs(peak - stated[foot]) <= tolerance, f"{name}: {foot} lifts {peak:.2f} cm, design says {stated[foot]} cm"


def _peak_cm(name: str) -> float:
    return 100.0 * hung(name).settled_lift_m.max()


def test_march_walk_lifts_higher_and_level_walk_lower_than_walk() -> None:
    walk = _peak_cm("biped_walk")
    assert _peak_cm("biped_march_walk") >= 1.5 * walk
    assert _peak_cm("biped_level_walk") <= 0.5 * walk


def test_defaults_follow_table_i() -> None:
    rows = {row["name"]: row for row in list_gaits()}
    for name, reward in TABLE_I_REWARD.items():
        assert rows[name]["reward"] == reward, name
    assert load_gait("a1_bound").feedback_weights[[0, 3, 6, 9]].tolist() == [0.0] * 4  # no hip-roll feedback


# --- validation: a bad gait file names the file, the key and the value ------------------------------

GOOD = """name = "{name}"
robot = "a1"
period_s = {period}
reward = "walk"
hung_lift_cm = {{ {lift} }}

[[segments]]
shape = "{shape}"
start = 0.0
duration = 0.5
delta_deg = {delta}
joints = {{ {joint} = 1.0, FR_knee = -2.0 }}
"""
GOOD_ARGS = dict(period=0.6, shape="sine", delta=10.0, joint="FR_hip_pitch",
                 lift="FR_toe = 3.9, FL_toe = 0, RR_toe = 0, RL_toe = 0")


@pytest.fixture
def gaits_dir(tmp_path, monkeypatch):
    monkeypatch.setattr(paths, "GAITS_DIR", tmp_path)
    load_gait.cache_clear()
    yield tmp_path
    load_gait.cache_clear()


def _write(directory, name: str, **changes) -> str:
    path = directory / f"{name}.toml"
    path.write_text(GOOD.format(name=name, **{**GOOD_ARGS, **changes}))
    return str(path)


def test_the_template_itself_is_valid(gaits_dir) -> None:
    _write(gaits_dir, "ok")
    assert load_gait("ok").hung_lift_cm["FR_toe"] == 3.9


@pytest.mark.parametrize(
    "changes, needles",
    [
        (dict(joint="FR_hip_pich"), ["'joints'", "'FR_hip_pich'", "did you mean 'FR_hip_pitch'"]),
        (dict(delta=60.0), ["'FR_knee'", "-120.0", "[-94.5, 7.5]"]),
        (dict(period=0), ["'period_s'", "= 0", "> 0"]),
        (dict(shape="cosine"), ["'shape'", "'cosine'", "allowed: sine, ramp"]),
        (dict(shape="ramp"), ["'FR_hip_pitch'", "10 deg", "repeat = false"]),
        (dict(lift="FR_toe = 3.9, FL_foot = 1"), ["'hung_lift_cm'", "'FL_foot': 1", "FR_toe, FL_toe, RR_toe, RL_toe"]),
    ],
    ids=["unknown joint", "outside range", "period <= 0", "unknown shape", "non-periodic ramp", "bad lift table"],
)
def test_bad_gait_files_say_what_is_wrong(gaits_dir, changes: dict, needles: list[str]) -> None:
    path = _write(gaits_dir, "bad", **changes)
    with pytest.raises(ReproError) as caught:
        load_gait("bad")
    message = str(caught.value)
    for needle in [path, *needles]:
        assert needle in message, f"{needle!r} missing from: {message}"

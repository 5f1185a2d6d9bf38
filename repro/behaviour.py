"""The behaviour version: the one number in a run key that stands for the code.

A run key holds the run's resolved settings, its parsed data and the library versions, and this
number in place of the source code. Bump it by hand, with a line below, whenever a change makes a
run produce different numbers on purpose; tests/test_golden.py fails on any change that does so
without a bump. Refactors, comments and renames leave it (and every cached run) alone.

Changelog (version: what changed, why, which runs it stales)
  1: the code of commit 48e1fff (Figs. 5-7 at 3 seeds, part of Figs. 8 and 9); runs keyed before
     behaviour versions existed at that code were re-keyed to version 1, none retrained.
"""

BEHAVIOUR = 1

# Options added after behaviour version 1, each with the value that reproduces the behaviour from
# before it existed ("ppo.NAME" for a PPO setting, "NAME" for a run setting): a run whose resolved
# value equals it keeps its key. Any other value, a changed default included, enters the key.
BASELINES: dict[str, object] = {
    "action_origin": "range_middle",  # Eq. (8)'s literal mapping of IML's a_fb = 0
    "observation": "paper",  # Eq. (4)'s observation, as in Secs. IV-V
    "k_b_joints": {},  # no per-joint-kind ratios: k_b alone
    "online": {},  # an episodic run with resets (not Sec. VI.B's online learning)
}

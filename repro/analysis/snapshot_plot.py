"""Snapshot figures (Figs. 10/11, kind 'snapshots'): a repro.analysis.render filmstrip of one
complete seed of each gait. The simulator and the policy's libraries load only when there is a policy
to show; without them every other figure still draws.
"""

import importlib.util
from pathlib import Path

from repro import paths
from repro.analysis.figure_parts import SMOKE_LABEL
from repro.files import POLICY_FILE
from repro.harness.cache import policy_unavailable
from repro.harness.elsewhere import result_dir
from repro.harness.spec import Spec, expand

POLICY_NEEDS = ("torch", "stable_baselines3")  # what a snapshot's policy loads with


def plot_snapshots(spec: Spec, smoke: bool) -> list[Path]:
    """One repro.analysis.render filmstrip per gait, of the lowest-numbered complete seed that kept its
    policy (a run copied from a study may not have one)."""
    configs = expand(spec, smoke=smoke)
    written: list[Path] = []
    for gait in dict.fromkeys(c.gait for c in configs):
        mine = sorted((c for c in configs if c.gait == gait), key=lambda c: c.seed)
        unavailable = {c.name: policy_unavailable(result_dir(c)) for c in mine}
        done = [c for c in mine if unavailable[c.name] is None]
        if not done:
            states_text = "; ".join(f"{name} ({why})" for name, why in unavailable.items())
            print(f"{spec.figure} {gait}: no complete run to render: {states_text}")
            continue
        out = paths.figures_dir() / f"{spec.figure}_{gait}{'_smoke' if smoke else ''}.png"
        lacking = [name for name in POLICY_NEEDS if importlib.util.find_spec(name) is None]
        if lacking:  # a reading-only install (no training stack) still draws every other figure
            print(f"{spec.figure} {gait}: not rendered: loading a policy needs {', '.join(lacking)}, not installed "
                  f"here; {out} {'kept as drawn before' if out.is_file() else 'not drawn'}")
            continue
        from repro.analysis.render import (
            render,  # the simulator, only when there is a policy to show
        )

        out.parent.mkdir(parents=True, exist_ok=True)
        written += render(gait, result_dir(done[0]) / POLICY_FILE, out, None)
        print(f"{spec.figure} {gait}: wrote {out} from {done[0].name}{' (' + SMOKE_LABEL + ')' if smoke else ''}")
    return written

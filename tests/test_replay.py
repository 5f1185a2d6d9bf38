"""`repro replay FIG`: every finished policy of a figure replayed beside its gait's feedforward."""

import csv
import json
import re
from pathlib import Path

import pytest
from helpers import SPEC

from repro.analysis.replay import BEHAVIOUR_COLUMNS, COLUMNS, curve_name
from repro.harness.cache import run_dir
from repro.harness.spec import expand, load_spec

LINE = re.compile(r"^  (?P<what>.+?)\s+(?P<length>\d+) steps \((?P<state>fell|up)\s*\) return\s+(?P<ret>-?[\d.]+) ")


def _lines(stdout: str) -> dict[str, tuple[int, str, float]]:
    return {m["what"]: (int(m["length"]), m["state"], float(m["ret"])) for m in map(LINE.match, stdout.splitlines()) if m}


def test_replay_plays_each_finished_policy_beside_the_feedforward_and_keeps_the_numbers(tmp_path: Path, repro) -> None:
    spec = tmp_path / "study.toml"
    spec.write_text(SPEC.format(steps="1024\nseeds = 2"))
    results = tmp_path / "results"
    trained = repro("run", str(spec), "--smoke", "--seeds", "1", results=results)  # seed 1 stays missing
    assert trained.returncode == 0, trained.stdout + trained.stderr

    done = repro("replay", str(spec), "--smoke", results=results)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("study (SHORTENED smoke runs): each policy replayed (deterministic")
    lines = _lines(done.stdout)
    # the stepping feedforward alone steps in place for the whole episode (docs/findings.md: return 1,363)
    assert lines["biped_stepping feedforward alone"][:2] == (1000, "up")
    assert lines["biped_stepping feedforward alone"][2] == pytest.approx(1362.6, abs=0.05)
    seed0, seed1 = expand(load_spec(str(spec)), smoke=True)
    assert "not replayed: INL_kb0.5_biped_stepping_s1_smoke (missing)" in done.stdout

    # the same episode as `repro evaluate` with that run's policy
    evaluated = repro("evaluate", "biped_stepping", "--policy", str(run_dir(seed0) / "policy.zip"), results=results)
    row = evaluated.stdout.splitlines()[2].split()
    played = lines[f"{seed0.name} episode 0"]
    assert (played[0], "yes" if played[1] == "fell" else "no") == (int(row[1]), row[2])
    assert played[2] == pytest.approx(float(row[3]), abs=0.05)
    assert f"{curve_name(seed0)}: 1 seed(s), mean length {played[0]}" in done.stdout

    out = results / "replays" / "study_smoke.csv"
    assert f"wrote {out}" in done.stdout
    rows = list(csv.DictReader(out.open()))
    assert tuple(rows[0]) == COLUMNS
    assert [(r["run"], r["seed"], r["length"]) for r in rows] == [
        ("feedforward alone", "", "1000"), (seed0.name, "0", str(played[0]))]
    assert float(rows[1]["return_per_step"]) == pytest.approx(float(rows[1]["return"]) / played[0])
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["smoke"] is True and meta["actions"].startswith("deterministic")
    assert set(meta["runs"]) == {seed0.name}
    assert run_dir(seed0).name.endswith(meta["runs"][seed0.name]["key"][:12])
    assert {"git_commit", "versions", "command"} <= set(meta)

    # a run whose policy.zip is gone (a study's, not kept by git) is not dropped from the CSV it is in
    kept = out.read_bytes()
    policy = run_dir(seed0) / "policy.zip"
    policy.rename(tmp_path / "policy.zip")
    refused = repro("replay", str(spec), "--smoke", results=results)
    assert refused.returncode == 2 and "Traceback" not in refused.stderr
    assert f"{out} holds the replays of {seed0.name}, whose policy.zip is not here" in refused.stderr
    assert out.read_bytes() == kept
    record = out.with_suffix(".json")
    saved = record.read_bytes()
    record.write_text("{ cut off")  # the record of what the CSV holds is unreadable: say so, keep both files
    refused = repro("replay", str(spec), "--smoke", results=results)
    assert refused.returncode == 2 and "Traceback" not in refused.stderr
    assert f"{record}: unreadable" in refused.stderr and out.read_bytes() == kept
    record.write_bytes(saved)
    (tmp_path / "policy.zip").rename(policy)
    assert repro("replay", str(spec), "--smoke", results=results).returncode == 0
    assert out.read_bytes() == kept  # the same episode again: replays are deterministic

    # the behaviour replays: per policy 2 episodes from varied starts, deterministic and noisy, beside the feedforward
    done = repro("replay", str(spec), "--smoke", "--behaviour", "--episodes", "2", results=results)
    assert done.returncode == 0, done.stderr
    v2 = results / "replays" / "study_smoke_v2.csv"
    assert f"wrote {v2}" in done.stdout and "not replayed: INL_kb0.5_biped_stepping_s1_smoke (missing)" in done.stdout
    rows = list(csv.DictReader(v2.open()))
    assert tuple(rows[0]) == BEHAVIOUR_COLUMNS
    assert [(r["run"], r["actions"], r["start"]) for r in rows] == [
        ("feedforward alone", "deterministic", "0"), ("feedforward alone", "deterministic", "1"),
        (seed0.name, "deterministic", "0"), (seed0.name, "deterministic", "1"),
        (seed0.name, "noise", "0"), (seed0.name, "noise", "1")]
    ff = rows[:2]
    # the stepping feedforward steps in place from either start: up 1000 steps, each foot in the air ~48%,
    # 1.2 touchdowns per second per foot, left and right in turn
    assert [r["length"] for r in ff] == ["1000.0", "1000.0"] and ff[0]["return"] != ff[1]["return"]
    assert all(float(r["min_foot_air_pct"]) > 40 and float(r["touchdown_hz"]) == pytest.approx(1.2, abs=0.1)
               and float(r["alternation"]) > 0.9 for r in ff)
    meta = json.loads(v2.with_suffix(".json").read_text())
    assert (meta["version"], meta["episodes"], meta["start_spread_rad"]) == (2, 2, 0.05)
    assert set(meta["runs"]) == {seed0.name} and meta["runs"][seed0.name]["key"] == json.loads(
        out.with_suffix(".json").read_text())["runs"][seed0.name]["key"]


def test_replay_of_a_derived_figure_names_its_sources(repro) -> None:
    done = repro("replay", "fig12")
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "kind 'adaptation' trains no policies of its own; replay its source figure(s) instead: repro replay fig8 fig9" \
        in done.stderr

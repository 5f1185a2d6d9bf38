"""Robot data that is copied, not derived: narrow_biped must stay the biped but for its soles.

narrow_biped (docs/robots.md, "The narrow-feet variant") is a copy of the biped's URDF, robot table
and three gait files. An edit to the biped's legs, gains or gaits made in one copy only would turn
the narrow-feet studies into a comparison of two different robots; these tests fail first.
"""

import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from repro import paths
from repro.paths import ROOT

URDF_DIR = ROOT / "urdf"
FEET = ("L_foot", "R_foot")
WIDE_SOLE_M, NARROW_SOLE_M = 0.11, 0.06  # the soles' width (y), docs/robots.md


def _toml(path: Path) -> dict:
    with path.open("rb") as handle:
        return tomllib.load(handle)


def _differences(wide: ET.Element, narrow: ET.Element, where: str = "") -> list[tuple[str, str, str, str]]:
    """(element path, attribute, wide value, narrow value) wherever the two trees differ; the trees
    must have the same elements in the same order."""
    here = f"{where}/{wide.tag}[{wide.get('name', '')}]"
    assert narrow.tag == wide.tag and len(narrow) == len(wide), f"structure differs at {here}"
    found = [(here, key, wide.get(key, ""), narrow.get(key, ""))
             for key in sorted(set(wide.attrib) | set(narrow.attrib)) if wide.get(key) != narrow.get(key)]
    for a, b in zip(wide, narrow):
        found += _differences(a, b, here)
    return found


def test_the_narrow_feet_urdf_differs_from_the_bipeds_only_in_the_soles() -> None:
    wide = ET.parse(URDF_DIR / "ranger_max.urdf").getroot()
    narrow = ET.parse(URDF_DIR / "ranger_max_narrow_feet.urdf").getroot()
    differences = _differences(wide, narrow)
    assert ("/robot[ranger_max]", "name", "ranger_max", "ranger_max_narrow_feet") in differences
    in_feet = [d for d in differences if any(f"/link[{foot}]/" in d[0] for foot in FEET)]
    assert len(in_feet) == len(differences) - 1, f"outside the feet: {set(differences) - set(in_feet)}"

    boxes = {(d[2], d[3]) for d in in_feet if d[1] == "size"}
    assert boxes == {("0.2400 0.1100 0.0400", "0.2400 0.0600 0.0400")}  # visual and collision, both feet
    assert sum(d[1] == "size" for d in in_feet) == 4
    inertia = {d[1]: (float(d[2]), float(d[3])) for d in in_feet if d[0].endswith("/inertia[]")}
    assert set(inertia) == {"ixx", "izz"}  # iyy has no width term: it is about the sole's width axis
    for foot in FEET:
        mass = float(wide.find(f"link[@name='{foot}']/inertial/mass").get("value"))
        # a box's ixx = m (w^2 + h^2) / 12 and izz = m (l^2 + w^2) / 12: narrowing w changes both alike
        # (1.2 kg: 1.2 / 12 * (0.11^2 - 0.06^2) = 0.00085 kg m^2)
        expected = mass / 12 * (WIDE_SOLE_M**2 - NARROW_SOLE_M**2)
        for axis in ("ixx", "izz"):
            assert inertia[axis][0] - inertia[axis][1] == pytest.approx(expected, abs=1e-6)


def test_the_narrow_biped_table_is_the_bipeds_but_for_name_and_urdf() -> None:
    robots = paths.DATA_DIR / "robots"
    wide, narrow = _toml(robots / "biped.toml"), _toml(robots / "narrow_biped.toml")
    assert set(wide) == set(narrow)
    differ = {key for key in wide if wide[key] != narrow[key]}
    assert differ == {"name", "description", "urdf"}
    assert narrow["urdf"] == "ranger_max_narrow_feet.urdf"


@pytest.mark.parametrize("gait", ["stand", "stepping", "walk"])
def test_each_narrow_biped_gait_is_the_bipeds_on_the_other_robot(gait: str) -> None:
    gaits = paths.DATA_DIR / "gaits"
    wide, narrow = _toml(gaits / f"biped_{gait}.toml"), _toml(gaits / f"narrow_biped_{gait}.toml")
    assert (narrow["name"], narrow["robot"]) == (f"narrow_biped_{gait}", "narrow_biped")
    assert {k: v for k, v in narrow.items() if k not in ("name", "robot")} == \
        {k: v for k, v in wide.items() if k not in ("name", "robot")}

"""One change to a preset: `omr.Robot(preset=..., **fields)` and a scenario dict's
`robot = {"preset": ..., ...}` give the preset with those fields changed (nested dicts
merge, lists replace), compared with the preset's own values read back field by field."""

import pytest

import omr

HEAD = {"name": "x", "duration": 1.0, "reference": {"type": "circle", "radius": 1.0, "period": 10.0}}


def test_robot_from_a_preset_with_one_coefficient_changed():
    walker = omr.Robot.preset("walker").to_dict()
    r = omr.Robot(preset="walker", ground={"rolling_coulomb": 0.0}).to_dict()
    assert r["ground"]["rolling_coulomb"] == 0.0
    assert {k: v for k, v in r["ground"].items() if k != "rolling_coulomb"} == \
        {k: v for k, v in walker["ground"].items() if k != "rolling_coulomb"}
    assert {k: v for k, v in r.items() if k != "ground"} == {k: v for k, v in walker.items() if k != "ground"}
    assert r["name"] == "walker"


def test_the_paper_preset_is_the_walker_without_coulomb_rolling_resistance():
    assert "paper" in omr.Robot.presets()
    assert omr.Robot(preset="walker", name="paper", ground={"rolling_coulomb": 0.0}) == omr.Robot.preset("paper")
    assert omr.Robot.preset("walker").to_dict()["ground"]["rolling_coulomb"] > 0.0


def test_other_presets_lists_and_kinds():
    y = omr.Robot(preset="youbot", mass=30.0, footprint=(0.3, 0.2))
    assert (y.mass, y.footprint, y.wheel_radius, y.name) == (30.0, (0.3, 0.2), omr.Robot.preset("youbot").wheel_radius, "youbot")
    omni = omr.Robot(preset="walker", wheels={"kind": "omni", "angles_deg": [0.0, 120.0, 240.0], "distance": 0.3})
    assert omni.wheel_count == 3 and omni.to_dict()["wheels"] == {"kind": "omni", "angles_deg": [0.0, 120.0, 240.0], "distance": 0.3}
    # Without a preset the walker's values and the name "custom", as before.
    assert omr.Robot(mass=50.0).name == "custom" and omr.Robot(mass=50.0).inertia == omr.Robot.preset("walker").inertia


def test_a_bad_preset_or_field_is_named():
    with pytest.raises(ValueError, match=r"^preset: .*r2d2.*walker"):
        omr.Robot(preset="r2d2")
    with pytest.raises(TypeError, match=r"^preset"):
        omr.Robot(preset=3)
    with pytest.raises(ValueError, match=r"rolling_colomb"):
        omr.Robot(preset="walker", ground={"rolling_colomb": 0.0})
    with pytest.raises(ValueError, match=r"ground\.mu"):
        omr.Robot(preset="walker", ground={"mu": -1.0})


def test_a_scenario_dict_robot_with_a_preset_and_fields():
    sc = omr.Scenario(dict(HEAD, robot={"preset": "walker", "mass": 95.0, "ground": {"rolling_coulomb": 0.0}}))
    want = omr.Robot(preset="walker", mass=95.0, ground={"rolling_coulomb": 0.0})
    assert sc.robot == want
    assert omr.Scenario(dict(HEAD, robot={"preset": "youbot"})).robot == omr.Robot.preset("youbot")
    with pytest.raises(ValueError, match="r2d2"):
        omr.Scenario(dict(HEAD, robot={"preset": "r2d2", "mass": 1.0}))

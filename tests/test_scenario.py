"""Scenario files: bundled ones load; bad ones fail with one line naming file, field, value, expectation."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from drake_prepush.cli import main
from drake_prepush.errors import ScenarioError
from drake_prepush.scenario import bundled_scenarios, load_scenario, scenario_from_dict

BUNDLED = ["square", "t_shape", "l_shape", "sim_square", "sim_t_shape", "sim_l_shape"]


def test_bundled_scenarios_are_listed_and_load():
    assert set(BUNDLED) <= set(bundled_scenarios())
    for name in BUNDLED:
        scenario = load_scenario(name)
        assert scenario.name == name
        assert [p.name for p in scenario.pushers] == ["floor", "ceiling", "left_wall", "right_wall"]


def test_numerical_study_shares_one_parameter_set():
    """docs/mechanics.md section 4: m = 0.5 kg, g = 9.81, mu_p = 0.8, mu_s F_N = 40 N, r = 0.01 m, e = 0.6."""
    for name in ("square", "t_shape", "l_shape"):
        s = load_scenario(name)
        assert (s.object.mass_kg, s.gravity_mps2, s.grasp.friction_budget_N) == (0.5, 9.81, 40.0)
        assert (s.grasp.pad_radius_m, s.grasp.pressure_constant) == (0.01, 0.6)
        assert all(p.friction == 0.8 for p in s.pushers)


def test_table_ii_objects():
    masses = {"sim_square": 0.121, "sim_t_shape": 0.047, "sim_l_shape": 0.012}
    for name, mass in masses.items():
        assert load_scenario(name).object.mass_kg == mass


def test_t_shape_centre_of_mass_and_contacts():
    t = load_scenario("t_shape")
    np.testing.assert_allclose(t.object.center_of_mass, [-0.0144, 0.0], atol=1e-4)  # E6
    contacts = {p.name: p.contacts for p in t.pushers}
    np.testing.assert_allclose(contacts["floor"], [[-0.05, -0.05], [-0.02, -0.05]])   # E5
    np.testing.assert_allclose(sorted(contacts["right_wall"][:, 1]), [-0.015, 0.015])
    np.testing.assert_allclose(contacts["right_wall"][:, 0], [0.05, 0.05])


def test_round_trip_through_dict():
    for name in BUNDLED:
        scenario = load_scenario(name)
        again = scenario_from_dict(scenario.to_dict())
        assert again.to_dict() == scenario.to_dict()


def test_an_object_metres_wide_loads_with_a_warning_about_units_and_a_bundled_one_without(caplog):
    data = load_scenario("square").to_dict()
    data["object"]["vertices"] = [[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]]   # mm read as m
    for key in ("pieces", "center_of_mass"):
        data["object"].pop(key, None)
    with caplog.at_level("WARNING", logger="drake_prepush.scenario"):
        scenario_from_dict(data, "mm.yaml")
        assert "mm.yaml: field 'object.vertices': the object is 100 m across; vertices are in metres " \
               "(were they given in millimetres?)" in caplog.text
        caplog.clear()
        for name in bundled_scenarios():
            load_scenario(name)
        assert "across" not in caplog.text


def write(tmp_path, data, name="bad.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def base_data():
    return yaml.safe_load(open(_square_path()))


def _square_path():
    from drake_prepush.scenario import models_dir
    return str(models_dir() / "scenarios" / "square.yaml")


BAD = [
    ("object.vertices", [[0, 0], [0.1, 0.1], [0.1, 0], [0, 0.1]], "simple polygon"),
    ("object.vertices", [[0, 0], [0.05, 0], [0.1, 0]], "non-zero area"),   # clockwise input is reoriented
    ("object.mass_kg", -0.5, "positive number in kg"),
    ("pushers", [{"name": "floor", "normal": [0, 1], "friction": -0.2}], "positive number"),
    ("grasp.friction_budget_N", "forty", "finite number in N"),
    ("problem.start", [0.3, 0.0, 0.0], "pad centre"),
    ("problem.goal", [0.0, 0.0], "3 finite numbers"),
    ("grasp.pad_radius_m", 0.06, "pad small enough"),
]


@pytest.mark.parametrize("field, value, expected", BAD)
def test_bad_fields_are_named(tmp_path, field, value, expected):
    data = base_data()
    *path, key = field.split(".")
    target = data
    for part in path:
        target = target[part]
    target[key] = value
    file = write(tmp_path, data)
    with pytest.raises(ScenarioError) as error:
        load_scenario(file)
    message = str(error.value)
    assert str(file) in message and expected in message
    top_field = field if field != "pushers" else "pushers[0].friction"
    assert top_field in message


def test_missing_field(tmp_path):
    data = base_data()
    del data["grasp"]["friction_budget_N"]
    with pytest.raises(ScenarioError, match=r"grasp\.friction_budget_N' is missing"):
        load_scenario(write(tmp_path, data))


def test_unknown_name_and_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="unknown scenario 'cube'.*square"):
        load_scenario("cube")
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "nothing.yaml")


def test_not_yaml(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("name: [unclosed\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(path)


@pytest.mark.parametrize("args, expected", [
    (["cones", "--scenario", "nope"], "unknown scenario"),
    (["cones", "--pad", "0.2,0"], "--pad '0.2,0'"),
    (["cones", "--pad", "zero"], "expected 2 comma-separated finite numbers"),
])
def test_cli_errors_are_one_line_without_traceback(args, expected, capfd):
    # In this process (an exception escaping main would fail the test itself); capfd holds what the
    # C++ side writes to fd 2 as well. The process boundary (`python -m drake_prepush.cli`, its exit
    # code) is tested by test_cli_simulate and test_experiment_campaign.
    assert main(args) == 2
    err = capfd.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0]


def test_cli_bad_scenario_file(tmp_path, capfd):
    data = base_data()
    data["object"]["mass_kg"] = -1
    path = write(tmp_path, data)
    assert main(["cones", "--scenario", str(path)]) == 2
    err = capfd.readouterr().err
    assert "Traceback" not in err
    assert "object.mass_kg" in err and "-1" in err


def test_a_face_touches_at_a_point_only_where_it_meets_a_single_vertex():
    square = load_scenario("square")
    assert not any(pusher.touches_at_a_point for pusher in square.pushers)    # each face meets an edge
    tilted = load_scenario("square").to_dict()
    tilted["object"]["vertices"] = [[-0.05, -0.04], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]]   # floor: a corner
    for key in ("pieces", "center_of_mass"):
        tilted["object"].pop(key, None)
    tilted = scenario_from_dict(tilted, "tilted")
    assert [pusher.touches_at_a_point for pusher in tilted.pushers] == [True, False, False, False]

"""Plan files are checked against the station's scenario before anything is simulated."""

import copy
import json

import pytest

from tests.systems.sim_plans import handmade_plan
from drake_prepush.cli import main
from drake_prepush.errors import InputError
from drake_prepush.scenario import load_scenario
from drake_prepush.systems.planfile import check_plan_matches, parse_plan, station_scenario_for


@pytest.fixture(scope="module")
def square_plan(square):
    return handmade_plan(square, [0.0, 0.0, 0.0], [("floor", 0.005, 0.5, 0.0, 0.0)])


def test_matching_plan_passes(square, square_plan):
    plan = parse_plan(square_plan)
    assert station_scenario_for(plan, None).name == "sim_square"
    check_plan_matches(plan, square)


def test_plan_for_another_scenario_names_the_field(square_plan):
    plan = parse_plan(square_plan)
    with pytest.raises(InputError, match=r"another scenario.*'scenario\.name' = \"sim_square\".*sim_t_shape"):
        check_plan_matches(plan, load_scenario("sim_t_shape"))


def test_changed_mass_names_the_field(square, square_plan):
    data = copy.deepcopy(square_plan)
    data["scenario"]["object"]["mass_kg"] = 0.5
    with pytest.raises(InputError, match=r"'scenario\.object\.mass_kg' = 0\.5.*has 0\.121"):
        check_plan_matches(parse_plan(data), square)


def test_start_outside_the_object_is_refused(square_plan):
    data = copy.deepcopy(square_plan)
    data["start"] = [0.2, 0.0, 0.0]
    with pytest.raises(InputError, match=r"field 'start' = \[0\.2, 0\.0, 0\.0\].*must lie on the object"):
        parse_plan(data)


def test_cli_refuses_with_one_line_and_exit_2(tmp_path, square_plan, capsys):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(square_plan))
    assert main(["simulate", str(path), "--scenario", "sim_l_shape"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "another scenario" in err[0]
    data = copy.deepcopy(square_plan)
    data["start"] = [0.0, -0.3, 0.0]
    path.write_text(json.dumps(data))
    assert main(["simulate", str(path)]) == 2
    assert "field 'start'" in capsys.readouterr().err


def test_segment_cutting_the_notch_of_the_l_is_reported():
    from drake_prepush.plan import make_plan
    from drake_prepush.systems.planfile import segments_leaving_region

    scenario = load_scenario("sim_l_shape")
    # From the vertical arm (x < -0.015) to the foot (z < -0.015): both states on the L, the straight
    # path across the notch.
    start, end = [-0.0225, 0.01, 0.0], [0.02, -0.0225, 0.0]
    twist = [(end[0] - start[0]) / 2.0, (end[1] - start[1]) / 2.0, 0.0]
    data = make_plan(scenario, start, end, method="handmade", solver="none", status="handmade",
                     solve_time_s=0.0, pushers=[0, 0], twists=[twist, [0.0, 0.0, 0.0]], durations=[2.0, 0.5])
    assert segments_leaving_region(parse_plan(data)) == [0]

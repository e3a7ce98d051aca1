"""Plan files: one validator (PlanError naming the field), the atomic writer, the executor's view,
and the check against the station's scenario before anything is simulated."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from drake_prepush.cli import main
from drake_prepush.errors import PrepushError
from drake_prepush.plan import (
    PlanError, check_plan, check_plan_matches, executable_plan, load_executable, load_plan, station_scenario_for,
    validate_plan, write_plan)
from drake_prepush.scenario import load_scenario
from tests.systems.sim_plans import handmade_plan


@pytest.fixture(scope="module")
def sim_plan(sim_square):
    return handmade_plan(sim_square, [0.0, 0.0, 0.0], [("floor", 0.005, 0.5, 0.0, 0.0)])


def test_write_is_atomic_and_round_trips(two_push_plan, tmp_path):
    path = tmp_path / "sub" / "plan.json"
    write_plan(two_push_plan, path)
    assert [p.name for p in path.parent.iterdir()] == ["plan.json"]   # no temporary left behind
    assert load_plan(path) == json.loads(json.dumps(two_push_plan))
    assert check_plan(load_plan(path)).ok


def test_write_failure_leaves_old_file(two_push_plan, tmp_path):
    path = tmp_path / "plan.json"
    write_plan(two_push_plan, path)
    broken = dict(two_push_plan, solve_time_s=float("nan"))   # not JSON (allow_nan=False)
    with pytest.raises(ValueError):
        write_plan(broken, path)
    assert load_plan(path)["solve_time_s"] == two_push_plan["solve_time_s"]
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]


def test_load_plan_errors_name_file_and_field(tmp_path, two_push_plan):
    missing = tmp_path / "nope.json"
    with pytest.raises(PlanError, match="nope.json: plan file not found"):
        load_plan(missing)
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(PlanError, match=r"bad.json: not valid JSON \(line 1"):
        load_plan(bad)
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps(dict(two_push_plan, schema="other/2")))
    with pytest.raises(PlanError, match="field 'schema'"):
        load_plan(wrong)
    plan = copy.deepcopy(two_push_plan)
    plan["segments"][1]["twist"] = [1, 2]
    with pytest.raises(PlanError, match=r"segments\[1\].twist"):
        validate_plan(plan)
    plan = copy.deepcopy(two_push_plan)
    del plan["states"][-1]
    with pytest.raises(PlanError, match="field 'states'"):
        validate_plan(plan)


@pytest.mark.parametrize("change, message", [
    (lambda p: p["segments"][0].__setitem__("duration_s", 0.0),
     r"field 'segments\[0\]\.duration_s' = 0\.0: expected a positive number of seconds"),
    (lambda p: p["segments"][0].__setitem__("pusher", "floor"),
     r"field 'segments\[0\]\.pusher' = 'floor': expected an integer index in 0\.\.3"),
    (lambda p: p["segments"][1].__setitem__("pusher", 4), r"field 'segments\[1\]\.pusher' = 4"),
    (lambda p: p["segments"][1].__setitem__("pusher", True), r"field 'segments\[1\]\.pusher' = True"),
    (lambda p: p.__setitem__("goal", [0.0, 0.2, 0.0]), r"field 'goal' = \[0\.0, 0\.2, 0\.0\].*must lie on the object"),
    (lambda p: p["scenario"]["object"].__setitem__("mass_kg", -1.0), "the stored scenario is invalid"),
    (lambda p: p.__setitem__("reached", 1), "field 'reached'"),
])
def test_one_set_of_rules_one_error_class(two_push_plan, change, message):
    plan = copy.deepcopy(two_push_plan)
    change(plan)
    for read in (validate_plan, executable_plan):
        with pytest.raises(PlanError, match=message):
            read(plan, "p.json")
    assert issubclass(PlanError, PrepushError)


def test_executable_view_of_a_written_plan(two_push_plan, tmp_path, square):
    path = write_plan(two_push_plan, tmp_path / "plan.json")
    plan = load_executable(path)
    assert plan.source == str(path) and plan.method == "nlp" and plan.scenario.to_dict() == square.to_dict()
    np.testing.assert_array_equal(plan.states, two_push_plan["states"])
    np.testing.assert_array_equal(plan.start, two_push_plan["start"])
    assert [s.pusher for s in plan.segments] == [0, 2]
    assert [s.duration_s for s in plan.segments] == [0.5, 0.5]
    np.testing.assert_array_equal(plan.segments[1].end_state, two_push_plan["states"][2])
    assert plan.planned_goal_distance == two_push_plan["goal_distance"]


def test_matching_plan_passes(sim_square, sim_plan):
    plan = executable_plan(sim_plan)
    assert station_scenario_for(plan, None).name == "sim_square"
    check_plan_matches(plan, sim_square)


def test_plan_for_another_scenario_names_the_field(sim_plan):
    plan = executable_plan(sim_plan)
    with pytest.raises(PlanError, match=r"another scenario.*'scenario\.name' = \"sim_square\".*sim_t_shape"):
        check_plan_matches(plan, load_scenario("sim_t_shape"))


def test_changed_mass_names_the_field(sim_square, sim_plan):
    data = copy.deepcopy(sim_plan)
    data["scenario"]["object"]["mass_kg"] = 0.5
    with pytest.raises(PlanError, match=r"'scenario\.object\.mass_kg' = 0\.5.*has 0\.121"):
        check_plan_matches(executable_plan(data), sim_square)


def test_start_outside_the_object_is_refused(sim_plan):
    data = copy.deepcopy(sim_plan)
    data["start"] = [0.2, 0.0, 0.0]
    with pytest.raises(PlanError, match=r"field 'start' = \[0\.2, 0\.0, 0\.0\].*must lie on the object"):
        executable_plan(data)


def test_cli_refuses_with_one_line_and_exit_2(tmp_path, sim_plan, capsys):
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(sim_plan))
    assert main(["simulate", str(path), "--scenario", "sim_l_shape"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "another scenario" in err[0]
    data = copy.deepcopy(sim_plan)
    data["start"] = [0.0, -0.3, 0.0]
    path.write_text(json.dumps(data))
    assert main(["simulate", str(path)]) == 2
    assert "field 'start'" in capsys.readouterr().err

"""Plan files: rollout, reached only when every check passes, atomic round trip, tamper detection."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from drake_prepush import mechanics
from drake_prepush.plan import (SCHEMA, PlanError, check_plan, load_plan, make_plan, rollout, validate_plan,
                                write_plan)
from drake_prepush.scenario import load_scenario


@pytest.fixture(scope="module")
def square():
    return load_scenario("square")


def stable_push(scenario, pusher, state, weights, speed=0.001):
    """A twist of the exact motion cone at `state` (unit scaled norm times `speed`)."""
    direction = mechanics.exact_cone_twists(scenario, pusher, np.asarray(state)[:2], np.asarray(weights))[0]
    return speed * direction


@pytest.fixture(scope="module")
def two_push_plan(square):
    start = np.array([0.01, 0.0, 0.0])
    first = stable_push(square, 0, start, [0.2, 0.3, 0.3, 0.2])
    middle = start + 0.5 * first
    second = stable_push(square, 2, middle, [0.25, 0.25, 0.25, 0.25])
    end = middle + 0.5 * second
    return make_plan(square, start, end, method="nlp", solver="snopt", status="kSolutionFound",
                     solve_time_s=0.01, pushers=[0, 2], twists=[first, second], durations=[0.5, 0.5],
                     probabilities=[[0.97, 0.01, 0.01, 0.01], [0.01, 0.01, 0.97, 0.01]],
                     extra={"variables": "xi-p-P-T"})


def test_make_plan_fields_and_rollout(two_push_plan, square):
    plan = two_push_plan
    assert plan["schema"] == SCHEMA
    for key in ("scenario", "start", "goal", "weights", "epsilon", "method", "solver", "status",
                "solve_time_s", "segments", "states", "goal_distance", "reached", "probabilities"):
        assert key in plan
    assert plan["scenario"] == square.to_dict()
    assert len(plan["states"]) == 3 and plan["states"][0] == plan["start"]
    for n, segment in enumerate(plan["segments"]):
        expected = np.array(segment["start_state"]) + segment["duration_s"] * np.array(segment["twist"])
        np.testing.assert_allclose(segment["end_state"], expected, atol=1e-15)
        assert segment["end_state"] == plan["states"][n + 1]
    assert plan["segments"][1]["pusher_name"] == "left_wall"
    assert plan["goal_distance"] == pytest.approx(0.0, abs=1e-15)
    assert plan["reached"] is True
    assert check_plan(plan).ok


def test_rollout_helper():
    states = rollout([0, 0, 0], [[1, 0, 0], [0, 2, 1]], [0.5, 0.25])
    np.testing.assert_allclose(states, [[0, 0, 0], [0.5, 0, 0], [0.5, 0.5, 0.25]])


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


@pytest.mark.parametrize("tamper, message", [
    (lambda p: p["states"][2].__setitem__(0, p["states"][2][0] + 1e-3), "differs from the rollout"),
    (lambda p: p["segments"][0]["twist"].__setitem__(1, -p["segments"][0]["twist"][1]), "stable-push"),
    (lambda p: p.__setitem__("goal_distance", 0.5), "goal_distance"),
    (lambda p: p["segments"][1].__setitem__("pusher", 3), "right_wall"),
    (lambda p: p.__setitem__("weights", dict(p["weights"], lambda_s=0.5)), "weights.lambda_s"),
])
def test_tampered_plan_fails_check(two_push_plan, tamper, message):
    plan = copy.deepcopy(two_push_plan)
    tamper(plan)
    report = check_plan(plan)
    assert not report.ok
    assert any(message in failure for failure in report.failures), report.failures


def test_reached_requires_checks(square):
    # A twist outside the exact cone: a plan may end exactly at the goal, yet it is not reached.
    start = np.array([0.0, 0.0, 0.0])
    twist = np.array([0.0, 0.01, 0.0])   # gripper slides up relative to the object: the floor would pull
    assert not mechanics.exact_membership(square, 0, start[:2], twist).inside
    plan = make_plan(square, start, start + twist, method="nlp", solver="snopt", status="x", solve_time_s=0,
                     pushers=[0], twists=[twist], durations=[1.0])
    assert plan["goal_distance"] == 0.0
    assert plan["reached"] is False
    assert plan["check_failures"]
    forged = dict(plan, reached=True)
    assert any("reached = true" in f for f in check_plan(forged).failures)


def test_far_goal_is_not_reached_but_valid(square):
    start = np.array([0.0, 0.0, 0.0])
    twist = stable_push(square, 0, start, [0.25] * 4)
    plan = make_plan(square, start, [0.03, 0.03, 0.0], method="rrt", solver="-", status="budget",
                     solve_time_s=0, pushers=[0], twists=[twist], durations=[0.2])
    assert plan["reached"] is False and check_plan(plan).ok
    assert plan["goal_distance"] == pytest.approx(square.weights.goal_distance(plan["states"][-1],
                                                                               [0.03, 0.03, 0.0]))


def test_state_outside_the_pad_region_fails(square):
    # A floor push at (0, -0.035) slides the pad straight down: 1 cm takes it off the pad region.
    start = np.array([0.0, -0.035, 0.0])
    twist = stable_push(square, 0, start, [0.25] * 4, speed=0.01)
    assert twist[1] < -0.0099
    plan = make_plan(square, start, start, method="nlp", solver="snopt", status="x", solve_time_s=0,
                     pushers=[0], twists=[twist], durations=[1.0])
    assert any("state 1" in f and "leaves the pad region" in f for f in plan["check_failures"])
    assert plan["reached"] is False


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


def test_make_plan_rejects_bad_pusher(square):
    with pytest.raises(PlanError, match="pusher index 7"):
        make_plan(square, [0, 0, 0], [0, 0, 0], method="nlp", solver="s", status="x", solve_time_s=0,
                  pushers=[7], twists=[[0, 0, 0]], durations=[1])


def test_segment_cutting_a_corner_fails_even_when_its_states_are_inside():
    """On the T, a straight push from the stem to the lower bar passes outside the pad region
    near the junction although both of its states are inside."""
    t_shape = load_scenario("t_shape")
    start, end = np.array([0.0, -0.004, 0.0]), np.array([-0.035, -0.02, 0.0])
    region = t_shape.pad_region
    assert np.all(region.contains(np.array([start[:2], end[:2]])))
    plan = make_plan(t_shape, start, end, method="nlp", solver="snopt", status="x", solve_time_s=0,
                     pushers=[2], twists=[end - start], durations=[1.0])
    assert any("segment 0" in f and "leaves the pad region" in f for f in check_plan(plan).failures)
    assert plan["reached"] is False

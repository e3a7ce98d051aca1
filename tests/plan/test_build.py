"""make_plan: the rollout, `reached` only when every check passes, checked on the Scenario in memory."""

from __future__ import annotations

import numpy as np
import pytest

from drake_prepush import mechanics
from drake_prepush.plan import SCHEMA, PlanError, check_plan, make_plan
from drake_prepush.plan import file as plan_file
from drake_prepush.scenario import load_scenario
from tests.plan.conftest import stable_push


def test_make_plan_fields_and_rollout(two_push_plan, square):
    plan = two_push_plan
    assert plan["schema"] == SCHEMA
    for key in ("scenario", "start", "goal", "weights", "epsilon", "method", "solver", "status",
                "solve_time_s", "segments", "states", "goal_distance", "reached", "probabilities"):
        assert key in plan
    assert plan["scenario"] == square.to_dict()
    assert plan["weights"] == square.to_dict()["weights"]
    assert len(plan["states"]) == 3 and plan["states"][0] == plan["start"]
    for n, segment in enumerate(plan["segments"]):
        expected = np.array(segment["start_state"]) + segment["duration_s"] * np.array(segment["twist"])
        np.testing.assert_allclose(segment["end_state"], expected, atol=1e-15)
        assert segment["end_state"] == plan["states"][n + 1]
    assert plan["segments"][1]["pusher_name"] == "left_wall"
    assert plan["goal_distance"] == pytest.approx(0.0, abs=1e-15)
    assert plan["reached"] is True
    assert check_plan(plan).ok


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


def test_make_plan_rejects_bad_pusher(square):
    with pytest.raises(PlanError, match="pusher index 7"):
        make_plan(square, [0, 0, 0], [0, 0, 0], method="nlp", solver="s", status="x", solve_time_s=0,
                  pushers=[7], twists=[[0, 0, 0]], durations=[1])


@pytest.mark.parametrize("duration", [0.0, -0.5])
def test_make_plan_rejects_a_duration_the_file_would_refuse(square, duration):
    with pytest.raises(PlanError, match=r"durations\[1\] = .*expected a positive number of seconds"):
        make_plan(square, [0, 0, 0], [0, 0, 0], method="nlp", solver="s", status="x", solve_time_s=0,
                  pushers=[0, 0], twists=[[0, 0, 0], [0, 0, 0]], durations=[1.0, duration])


def test_candidates_are_checked_without_reparsing_the_scenario(monkeypatch, square):
    """make_plan checks against the Scenario in memory: the stored scenario is never parsed back,
    and the verdict is the one the file's own check gives."""
    t_shape = load_scenario("t_shape")
    start, end = np.array([0.0, -0.004, 0.0]), np.array([-0.035, -0.02, 0.0])
    twist = stable_push(square, 0, [0.0, 0.0, 0.0], [0.25] * 4)
    calls = []
    original = plan_file.scenario_from_dict
    monkeypatch.setattr(plan_file, "scenario_from_dict", lambda *a, **k: calls.append(a) or original(*a, **k))
    plans = [make_plan(t_shape, start, end, method="nlp", solver="s", status="x", solve_time_s=0,
                       pushers=[2], twists=[end - start], durations=[1.0]),
             make_plan(square, [0, 0, 0], [0.0, 0.0, 0.0], method="nlp", solver="s", status="x", solve_time_s=0,
                       pushers=[0], twists=[twist], durations=[0.5])]
    assert calls == []
    for plan in plans:
        report = check_plan(plan, check_reached=False)
        assert report.failures == plan.get("check_failures", [])
    assert len(calls) == 2

"""check_plan: tamper detection, containment of states and of the straight paths between them."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from drake_prepush.plan import check_plan, make_plan, segments_leaving_region
from drake_prepush.scenario import load_scenario
from tests.plan.conftest import stable_push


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


def test_malformed_plan_is_one_failure_not_an_exception(two_push_plan):
    plan = copy.deepcopy(two_push_plan)
    plan["segments"][0]["duration_s"] = 0.0
    report = check_plan(plan)
    assert len(report.failures) == 1 and "segments[0].duration_s" in report.failures[0]


def test_state_outside_the_pad_region_fails(square):
    # A floor push at (0, -0.035) slides the pad straight down: 1 cm takes it off the pad region.
    start = np.array([0.0, -0.035, 0.0])
    twist = stable_push(square, 0, start, [0.25] * 4, speed=0.01)
    assert twist[1] < -0.0099
    plan = make_plan(square, start, start, method="nlp", solver="snopt", status="x", solve_time_s=0,
                     pushers=[0], twists=[twist], durations=[1.0])
    assert any("state 1" in f and "leaves the pad region" in f for f in plan["check_failures"])
    assert plan["reached"] is False


def test_segment_cutting_a_corner_fails_even_when_its_states_are_inside(t_shape):
    """On the T, a straight push from the stem to the lower bar passes outside the pad region
    near the junction although both of its states are inside."""
    start, end = np.array([0.0, -0.004, 0.0]), np.array([-0.035, -0.02, 0.0])
    region = t_shape.pad_region
    assert np.all(region.contains(np.array([start[:2], end[:2]])))
    plan = make_plan(t_shape, start, end, method="nlp", solver="snopt", status="x", solve_time_s=0,
                     pushers=[2], twists=[end - start], durations=[1.0])
    assert any("segment 0" in f and "leaves the pad region" in f for f in check_plan(plan).failures)
    assert plan["reached"] is False
    assert segments_leaving_region(t_shape, plan["states"]) == [0]


def test_segment_cutting_the_notch_of_the_l_is_reported():
    scenario = load_scenario("sim_l_shape")
    # From the vertical arm (x < -0.015) to the foot (z < -0.015): both states on the L, the straight
    # path across the notch; the second segment stays put.
    start, end = [-0.0225, 0.01, 0.0], [0.02, -0.0225, 0.0]
    twist = [(end[0] - start[0]) / 2.0, (end[1] - start[1]) / 2.0, 0.0]
    data = make_plan(scenario, start, end, method="handmade", solver="none", status="handmade",
                     solve_time_s=0.0, pushers=[0, 0], twists=[twist, [0.0, 0.0, 0.0]], durations=[2.0, 0.5])
    assert segments_leaving_region(scenario, data["states"]) == [0]
    assert any(f.startswith("segment 0: the straight pad path") for f in data["check_failures"])

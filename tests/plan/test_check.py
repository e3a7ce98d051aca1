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


def _renamed(plan, name="my_square", **problem):
    """The plan with its scenario copy under a name that is not bundled (so the copy is trusted)."""
    plan = copy.deepcopy(plan)
    plan["scenario"]["name"] = name
    plan["scenario"]["problem"].update(problem)
    return plan


@pytest.mark.parametrize("edit, field", [
    (lambda s: s["problem"].__setitem__("epsilon", 1.0), "scenario.problem.epsilon"),
    (lambda s: s["pushers"][0].__setitem__("friction", 10.0), "scenario.pushers[0].friction"),
    (lambda s: s["object"].__setitem__("mass_kg", 0.4), "scenario.object.mass_kg"),
    (lambda s: s["weights"].__setitem__("lambda_theta", 0.2), "scenario.weights.lambda_theta"),
    (lambda s: s["pushers"][1].__setitem__("contacts", [[0.0, 0.05], [0.01, 0.05]]), "scenario.pushers[1].contacts"),
    (lambda s: s["problem"].__setitem__("speed_limit_mps", 1.0), "scenario.problem.speed_limit_mps"),
    (lambda s: s.__setitem__("name", "t_shape"), "scenario.object.vertices"),
    (lambda s: s.__setitem__("extra", 1), "scenario.extra"),
])
def test_a_plan_naming_a_bundled_scenario_is_judged_by_the_bundled_file(two_push_plan, edit, field):
    plan = copy.deepcopy(two_push_plan)
    edit(plan["scenario"])
    report = check_plan(plan)
    assert not report.ok and field in report.failures[0], report.failures
    assert "bundled" in report.scenario


def test_the_bundled_decides_epsilon_and_reached_even_when_the_copy_is_consistent(two_push_plan):
    # The copy's epsilon loosened to 1 with the plan's own epsilon and reached made to agree: the goal is
    # missed by 4.5e-3 against the bundled 1e-4, so reached = true is a failure, and not only the copy.
    plan = copy.deepcopy(two_push_plan)
    plan["goal"][0] += 0.005
    plan["epsilon"] = plan["scenario"]["problem"]["epsilon"] = 1.0
    plan["goal_distance"] = load_scenario("square").goal_distance(plan["states"][-1], plan["goal"])
    report = check_plan(plan)
    assert report.epsilon == 1e-4
    assert any("epsilon = 1.0 differs from the scenario's 0.0001" in f for f in report.failures)
    assert any(f.startswith("reached = true, but the rollout ends at distance") for f in report.failures)


def test_a_description_differing_from_the_bundled_one_is_not_a_difference(two_push_plan):
    plan = copy.deepcopy(two_push_plan)
    plan["scenario"]["description"] = "edited text"
    assert check_plan(plan).ok


def test_a_scenario_that_is_not_bundled_is_trusted_validated_and_said_so(two_push_plan):
    report = check_plan(_renamed(two_push_plan))
    assert report.ok, report.failures
    assert "trusted" in report.scenario and "'my_square'" in report.scenario
    broken = _renamed(two_push_plan)
    broken["scenario"]["object"]["pieces"] = [[[1.4, 0.0], [1.5, 0.0], [1.5, 0.1]]]   # not a cover
    report = check_plan(broken)
    assert len(report.failures) == 1 and "field 'scenario'" in report.failures[0] and "pieces" in report.failures[0]


def test_epsilon_comes_from_the_trusted_scenario_not_the_plan(two_push_plan):
    plan = _renamed(two_push_plan)
    plan["epsilon"] = 1.0
    report = check_plan(plan)
    assert report.failures == ["epsilon = 1.0 differs from the scenario's 0.0001",
                               "reached = true, but other checks fail"]


def test_a_pusher_name_must_match_its_index(two_push_plan):
    plan = copy.deepcopy(two_push_plan)
    plan["segments"][0]["pusher_name"] = "left_wall"
    report = check_plan(plan)
    assert report.failures == ["segments[0].pusher_name = 'left_wall' contradicts its index 0: pusher 0 of the "
                               "scenario is 'floor'", "reached = true, but other checks fail"]


def _faster(plan, factor):
    """The same rollout at `factor` times the speed (twists scaled, durations divided)."""
    plan = copy.deepcopy(plan)
    for segment in plan["segments"]:
        segment["twist"] = [factor * v for v in segment["twist"]]
        segment["duration_s"] = segment["duration_s"] / factor
    return plan


def test_twists_are_checked_against_the_scenario_speed_limit(two_push_plan, square):
    from drake_prepush.plan import peak_speeds

    twists = [s["twist"] for s in two_push_plan["segments"]]
    peak = float(np.max(peak_speeds(square, twists)))
    limit = square.problem.speed_limit_mps
    assert check_plan(_faster(two_push_plan, limit / peak)).ok          # at the limit
    fast = _faster(two_push_plan, 1.2 * limit / peak)
    report = check_plan(fast)
    assert report.failures and all("speed limit 0.06 m/s" in f for f in report.failures[:1]), report.failures
    assert check_plan(_renamed(fast, speed_limit_mps=0.1)).ok          # a scenario of its own, a higher limit

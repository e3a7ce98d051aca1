"""The NLP planner end to end: each variable set, non-convex objects, honest status, bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pydrake.solvers import SolutionResult

from drake_prepush import mechanics, nlp
from drake_prepush.errors import InputError, ScenarioError
from drake_prepush.plan import PlanError, check_plan
from drake_prepush.scenario import load_scenario

from tests.nlp.conftest import MARGIN, SQUARE_START


def test_default_variables_reach_the_goal_and_pass_the_check(square_plan, square):
    plan, info = square_plan
    assert plan["reached"] is True
    assert plan["goal_distance"] <= square.problem.epsilon
    report = check_plan(plan)
    assert report.ok, report.failures
    assert plan["start"] == SQUARE_START and plan["goal"] == square.problem.goal.tolist()
    assert plan["variables"] == "xi-p-P-T" and plan["method"] == "nlp" and plan["solver"] == "snopt"


def test_entropy_makes_p_nearly_one_hot(square_plan):
    _, info = square_plan
    assert np.min(info["max_p"]) >= 0.99


def test_time_convention_durations_add_up_to_T(square_plan, square):
    # delta = T / N: the N segments together last exactly the horizon T.
    plan, info = square_plan
    durations = [s["duration_s"] for s in plan["segments"]]
    assert sum(durations) == pytest.approx(plan["horizon_s"], rel=1e-12)
    assert 0.08 - 1e-9 <= plan["horizon_s"] <= 2.8 + 1e-9
    fixed, _ = nlp.plan_nlp(square, start=SQUARE_START, variables="xi-p-P")
    assert sum(s["duration_s"] for s in fixed["segments"]) == pytest.approx(square.problem.horizon_s)
    assert fixed["reached"] is True and check_plan(fixed).ok


def test_status_is_the_solver_result_name(square_plan):
    plan, info = square_plan
    names = {value.name for value in SolutionResult.__members__.values()}
    assert plan["status"] == info["relaxed_status"] and plan["status"] in names
    assert info["polish_status"].split("/")[0] in names


@pytest.mark.parametrize("name, start, region", [
    ("t_shape", [0.029, 0.003, 0.296], "cover"),
    ("l_shape", [-0.037, -0.039, -0.05], "cover"),
    ("l_shape", [-0.037, -0.039, -0.05], "sigmoid"),
    # On the junction line, in the bar beside the stem: the start is on the boundary of the
    # only cover piece that holds it (and in the blend's band); this used to fail.
    ("t_shape", [-0.03, -0.0169, -0.1513], "sigmoid"),
    ("t_shape", [-0.03, 0.02, 0.0], "cover"),
    # No rounding of the relaxed solve reaches the goal; a neighbouring sequence does.
    ("t_shape", [0.0291, 0.0033, -0.4561], "cover"),
])


def test_non_convex_objects(name, start, region):
    scenario = load_scenario(name)
    plan, info = nlp.plan_nlp(scenario, start=start, options=nlp.Options(region=region))
    assert plan["reached"] is True, (plan["goal_distance"], plan.get("check_failures"))
    report = check_plan(plan)
    assert report.ok, report.failures
    assert scenario.pad_region.contains(np.array(plan["states"])[:, :2]).all()


def test_without_polish_the_plan_is_still_checked(square):
    plan, info = nlp.plan_nlp(square, start=SQUARE_START, polish=False)
    assert info["polish_status"] is None and plan["kept"] == "rounded"
    report = check_plan(plan)
    assert report.ok, report.failures
    assert plan["reached"] == (plan["goal_distance"] <= plan["epsilon"])


@pytest.mark.slow
@pytest.mark.parametrize("variables", ["xi-p", "xi-p-T"])
def test_single_shooting_variable_sets(square, variables):
    plan, info = nlp.plan_nlp(square, start=SQUARE_START, variables=variables, restarts=0)
    assert check_plan(plan).ok
    assert plan["reached"] is True, plan["goal_distance"]


def test_bad_input_is_rejected_with_a_clear_message(square):
    with pytest.raises(ScenarioError, match="start"):
        nlp.plan_nlp(square, start=[0.2, 0.0, 0.0])
    with pytest.raises(ScenarioError, match="theta"):
        nlp.plan_nlp(square, goal=[0.0, 0.0, 2.0])
    with pytest.raises(InputError, match="steps"):
        nlp.plan_nlp(square, steps=0)
    with pytest.raises(PlanError, match="start .* grasp cannot hold"):
        nlp.plan_nlp(load_scenario("t_shape"), start=[0.037, 0.005, 0.0])
    with pytest.raises(InputError, match="variables"):
        nlp.plan_nlp(square, variables="xi")
    with pytest.raises(InputError, match="solver"):
        nlp.plan_nlp(square, solver="gurobi")


def test_bad_neighbours_are_rejected(square):
    with pytest.raises(InputError, match="neighbours = -1"):
        nlp.plan_nlp(square, start=SQUARE_START, neighbours=-1)


@pytest.mark.slow
def test_a_goal_beside_a_junction_is_reached_with_the_cover(t_shape):
    """0.5 mm from the junction, in the bar: inside the sigmoid blend's band, not the cover's."""
    goal = [-0.0305, 0.02, 0.0]
    assert t_shape.pad_region.smooth_constraints(goal[0], goal[1], t_shape.weights.sigmoid_alpha)[2] < 0
    plan, info = nlp.plan_nlp(t_shape, goal=goal)
    assert plan["reached"], plan["goal_distance"]
    assert check_plan(plan).ok


def test_force_margin_plan_keeps_every_push_inside_the_margin_and_passes_the_check(margin_plan, square):
    # Every executed twist (the rounded rollout, rebuilt at the state the plan reaches) needs a
    # pusher force with at least MARGIN of it on each friction-cone edge; the plan is still
    # checked independently and reached only if its rollout is.
    plan, info = margin_plan
    assert plan["force_margin"] == MARGIN
    report = check_plan(plan)
    assert report.ok, report.failures
    assert plan["reached"] is True, plan["goal_distance"]
    pushes = 0
    for segment in plan["segments"]:
        if not np.any(segment["twist"]):
            continue                    # a zero step needs no pusher force
        pushes += 1
        fraction = mechanics.edge_force_fraction(square, segment["pusher"], segment["start_state"][:2],
                                                 segment["twist"])
        assert fraction >= MARGIN - 1e-6, (segment, fraction)
        assert report.segments[plan["segments"].index(segment)].strictly_inside_at_start
    assert pushes >= 1


def test_default_plan_records_no_margin(square_plan):
    plan, _ = square_plan
    assert plan["force_margin"] == 0.0


def test_bad_constant_sequences_are_rejected(square):
    with pytest.raises(InputError, match="constant_sequences = -1"):
        nlp.plan_nlp(square, start=SQUARE_START, constant_sequences=-1)


def test_a_forced_long_horizon_without_the_time_to_build_it_keeps_its_coarse_plan(monkeypatch, square):
    # The N = 10 plan starts from an N = 5 one; when less of the budget is left than the N = 10 program's
    # build is estimated to take (builds are not cut short), the coarse plan is kept and says why.
    from drake_prepush.nlp import relax
    monkeypatch.setattr(relax, "build_estimate", lambda *args: 1e9)
    plan, info = relax.plan_nlp(square, steps=10, budget_s=60.0)
    assert plan["num_steps"] == 5 and plan["refine_skipped"].startswith("10 segments not planned: ")
    assert "their program's build alone was estimated at 1e+09 s" in plan["refine_skipped"]
    monkeypatch.setattr(relax, "build_estimate", lambda *args: 0.0)
    plan, _ = relax.plan_nlp(square, steps=10, budget_s=60.0)
    assert plan["num_steps"] == 10 and "refine_skipped" not in plan


def test_a_build_estimate_scales_a_cached_program_to_the_new_horizon(square):
    from drake_prepush.nlp import Options
    from drake_prepush.nlp.solver import build_estimate, cached_program, clear_cache
    clear_cache()
    for variables, power in (("xi-p", 2), ("xi-p-P-T", 1)):
        like = Options(variables=variables, num_steps=3)
        program, seconds = cached_program(square, like)
        assert seconds > 0 and program.build_time_s == seconds
        estimate = build_estimate(square, dataclasses.replace(like, num_steps=12), like)
        assert estimate == pytest.approx(seconds * 4 ** power)
        assert build_estimate(square, like, like) == 0.0          # cached: nothing to build
    clear_cache()
    assert build_estimate(square, Options(num_steps=12), Options(num_steps=3)) == 0.0   # nothing known

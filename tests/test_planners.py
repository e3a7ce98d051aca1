"""planners: the problem is checked once, every planner is called the same way and returns (plan, info)."""

from __future__ import annotations

import numpy as np
import pytest

from drake_prepush import planners
from drake_prepush.commands import plan as plan_command
from drake_prepush.errors import PrepushError
from drake_prepush.plan import check_plan


def test_defaults_are_the_scenarios_problem(square):
    problem = planners.problem(square)
    np.testing.assert_array_equal(problem.start, square.problem.start)
    np.testing.assert_array_equal(problem.goal, square.problem.goal)
    assert problem.steps == square.problem.num_steps and isinstance(problem.steps, int)
    assert problem.start.dtype == float and problem.scenario is square


@pytest.mark.parametrize("start, goal, steps, message", [
    ([0.2, 0.0, 0.0], None, None, r"start = \[0\.2, 0\.0, 0\.0\]: the pad centre \(x, z\) must lie on the object"),
    (None, [0.0, 0.0, 1.5], None, r"goal = \[0\.0, 0\.0, 1\.5\]: expected \|theta\| <="),
    ([0.0, float("nan"), 0.0], None, None, "start = .*expected 3 finite numbers"),
    (None, None, 0, "steps = 0: expected an integer N >= 1"),
    (None, None, 2.5, "steps = 2.5: expected an integer N >= 1"),
    (None, None, True, "steps = True: expected an integer N >= 1"),
])
def test_bad_problem_names_the_field(square, start, goal, steps, message):
    with pytest.raises(PrepushError, match=message):
        planners.problem(square, start, goal, steps)


def test_grasp_must_hold_at_start_and_goal(t_shape):
    # The T's centre of mass is at x = -0.0144 m; the grasp holds only for |x - c_x| < 0.0486 m.
    with pytest.raises(PrepushError, match=r"--start = \[0\.039, 0\.0, 0\.0\]: the grasp cannot hold"):
        planners.problem(t_shape, [0.039, 0.0, 0.0], names=("--start", "--goal", "--steps"))
    with pytest.raises(PrepushError, match="goal = .*the grasp cannot hold"):
        planners.problem(t_shape, None, [0.039, 0.0, 0.0])


def test_a_grasp_too_weak_for_the_weight_says_so_not_an_empty_interval(square):
    from drake_prepush.scenario import scenario_from_dict
    data = square.to_dict()
    data["grasp"]["friction_budget_N"] = 4.0     # below the 0.5 kg square's 4.905 N weight
    weak = scenario_from_dict(data, "weak")
    with pytest.raises(PrepushError, match=r"nor anywhere \(expected grasp.friction_budget_N above the object's "
                                           r"weight of 4.905 N; it is 4 N\)"):
        planners.problem(weak, [0.0, 0.0, 0.0], [0.01, 0.0, 0.0])


def test_unknown_method_is_a_clear_error(square):
    with pytest.raises(PrepushError, match="method 'gradient': expected one of nlp, rrt, minlp"):
        planners.plan("gradient", planners.problem(square))


def test_the_command_offers_exactly_the_registered_planners():
    assert sorted(plan_command.METHODS) == sorted(planners.PLANNERS) == sorted(planners.METHODS)


def test_every_planner_gets_the_same_call(monkeypatch, square):
    calls = {}

    def recorder(name):
        def planner(scenario, start, goal, *, steps, **options):
            calls[name] = (scenario, start, goal, steps, options)
            return {"method": name}, {"seen": name}
        return planner

    for name in planners.PLANNERS:
        monkeypatch.setitem(planners.PLANNERS, name, recorder(name))
    problem = planners.problem(square, steps=2)
    for name in planners.METHODS:
        assert planners.plan(name, problem, seed=7) == ({"method": name}, {"seen": name})
        scenario, start, goal, steps, options = calls[name]
        assert scenario is square and start is problem.start and goal is problem.goal
        assert steps == 2 and options == {"seed": 7}


def test_rrt_through_the_registry_returns_plan_and_tree(square):
    problem = planners.problem(square, [0.01, 0.0, 0.0])
    plan, info = planners.plan("rrt", problem, budget_s=120.0, step=0.01, goal_bias=0.1, seed=2, max_nodes=15)
    assert plan["method"] == "rrt" and plan["nodes"] == 15 == info["tree"].node_count
    assert plan["start"] == [0.01, 0.0, 0.0] and check_plan(plan).ok


def test_an_object_too_heavy_for_the_grasp_has_no_valid_start(square):
    """At 5 kg, m g = 49 N exceeds the square's 40 N friction budget: every method is refused up front."""
    from tests.conftest import vary
    heavy = vary(square, **{"object.mass_kg": 5.0})
    with pytest.raises(PrepushError, match="start = .*the grasp cannot hold"):
        planners.problem(heavy, steps=1)


def test_the_library_defaults_are_the_commands():
    """Called from Python without the command's options, a planner takes the defaults `prepush plan` gives."""
    import inspect

    from drake_prepush.rrt import plan_rrt

    signature = inspect.signature(plan_rrt).parameters
    checked = [option.dest for option in plan_command.METHOD_OPTIONS if "rrt" in option.methods]
    assert set(checked) == {"budget", "step", "goal_bias", "max_nodes"}
    for option in plan_command.METHOD_OPTIONS:
        if option.dest in checked:
            name = "budget_s" if option.dest == "budget" else option.dest
            assert signature[name].default == option.default_for("rrt"), name
    assert signature["seed"].default == 0


# A C lying open to the left, its bars joined by a column far to the right: the grasp holds near the centre
# of mass (x in about (-0.008, 0.089) m) but not at the column (pad x in (0.10, 0.11) m), so the region where
# it holds is two bars.
WIDE_C = [[-0.06, -0.06], [0.12, -0.06], [0.12, 0.06], [-0.06, 0.06], [-0.06, 0.03], [0.09, 0.03],
          [0.09, -0.03], [-0.06, -0.03]]


@pytest.fixture(scope="module")
def wide_c():
    from drake_prepush.experiments.shapes import shape_scenario
    return shape_scenario("wide_c", WIDE_C)


def test_bundled_regions_where_the_grasp_holds_are_one_part_each():
    from drake_prepush.plan.problem import holding_parts
    from drake_prepush.scenario import bundled_scenarios, load_scenario
    for name in bundled_scenarios():
        assert len(holding_parts(load_scenario(name))) == 1, name


@pytest.mark.parametrize("method", planners.METHODS)
def test_a_pair_across_where_the_grasp_cannot_hold_is_reported_unreachable_by_every_method(wide_c, method):
    from drake_prepush.plan.problem import holding_parts
    assert len(holding_parts(wide_c)) == 2
    start, goal = [0.0, 0.045, 0.0], [0.0, -0.045, 0.1]
    problem = planners.problem(wide_c, start, goal)
    plan, info = planners.plan(method, problem)
    assert not plan["reached"] and plan["segments"] == [] and plan["method"] == method
    assert plan["status"].startswith("unreachable: the start and the goal lie in different parts")
    assert "x in (-0.00" in plan["unreachable"] and "2 parts" in plan["unreachable"]
    assert info["unreachable"] == plan["unreachable"] and check_plan(plan).ok
    # The column itself is outside: a path through it would drop the object.
    with pytest.raises(PrepushError, match="the grasp cannot hold"):
        planners.problem(wide_c, [0.105, 0.0, 0.0], goal)


def test_a_pair_within_one_part_is_planned_as_before(wide_c):
    from drake_prepush.plan.problem import unreachable
    problem = planners.problem(wide_c, [0.0, 0.045, 0.0], [0.04, 0.04, 0.05])
    assert unreachable(problem) is None
    plan, _ = planners.plan("nlp", problem)
    assert plan["reached"] and "unreachable" not in plan


def test_the_command_says_why_an_unreachable_pair_is_not_planned(wide_c, tmp_path, capsys):
    import yaml
    from drake_prepush.cli import main
    path = tmp_path / "wide_c.yaml"
    path.write_text(yaml.safe_dump(wide_c.to_dict()))
    code = main(["plan", "--scenario", str(path), "--start=0,0.045,0", "--goal=0,-0.045,0.1",
                 "--out", str(tmp_path / "plan.json")])
    out = capsys.readouterr().out
    assert code == 1
    assert "did not reach the goal: unreachable, so nothing was planned: the start and the goal lie in " \
           "different parts of the pad region where the grasp holds" in out


# Two 6 x 6 cm lobes joined by a 1 cm neck: the pad (2 cm across) cannot pass it, so the region has two parts.
DUMBBELL = [[-0.08, -0.03], [-0.02, -0.03], [-0.02, -0.005], [0.02, -0.005], [0.02, -0.03], [0.08, -0.03],
            [0.08, 0.03], [0.02, 0.03], [0.02, 0.005], [-0.02, 0.005], [-0.02, 0.03], [-0.08, 0.03]]


@pytest.fixture(scope="module")
def dumbbell():
    from drake_prepush.scenario import load_scenario, scenario_from_dict
    data = load_scenario("u_shape").to_dict()
    data["name"], data["object"]["vertices"] = "dumbbell", DUMBBELL
    for key in ("pieces", "center_of_mass"):
        data["object"].pop(key)
    data["pushers"] = [{key: p[key] for key in ("name", "normal", "friction")} for p in data["pushers"]]
    data["problem"]["start"], data["problem"]["goal"] = [-0.045, 0.0, 0.0], [-0.035, -0.012, 0.1]
    return scenario_from_dict(data, "dumbbell")


def test_an_object_whose_neck_splits_the_pad_region_plans_within_a_part(dumbbell):
    assert len(dumbbell.pad_region.parts) == 2
    for start, goal in (([-0.045, 0.0, 0.0], [-0.035, -0.012, 0.1]), ([0.04, 0.01, 0.0], [0.035, -0.01, -0.1])):
        plan, _ = planners.plan("nlp", planners.problem(dumbbell, start, goal))
        assert plan["reached"] and check_plan(plan).ok and "unreachable" not in plan


@pytest.mark.parametrize("method", planners.METHODS)
def test_a_pair_across_a_neck_narrower_than_the_pad_is_unreachable_for_every_method(dumbbell, method):
    plan, info = planners.plan(method, planners.problem(dumbbell, [-0.04, 0.0, 0.0], [0.04, 0.0, 0.0]))
    assert not plan["reached"] and plan["segments"] == [] and check_plan(plan).ok
    assert plan["unreachable"] == info["unreachable"]
    assert plan["unreachable"].startswith("the start and the goal lie in different parts of the pad region "
                                          "(2 parts: a neck of the object is narrower than the pad's diameter")


def test_prepush_check_re_derives_an_unreachable_claim(wide_c, dumbbell, square):
    from drake_prepush.plan import check_against
    honest, _ = planners.plan("nlp", planners.problem(dumbbell, [-0.04, 0.0, 0.0], [0.04, 0.0, 0.0]))
    assert check_against(honest, dumbbell).ok
    # The same claim on a pair within one lobe, and on a plan with segments: each a failure naming the field.
    within = {**honest, "goal": [-0.035, -0.012, 0.1]}
    within["goal_distance"] = dumbbell.weights.goal_distance(within["start"], within["goal"])
    failures = check_against(within, dumbbell).failures
    assert any(f.startswith("unreachable = ") and "nothing rules a plan out" in f for f in failures), failures
    reached, _ = planners.plan("nlp", planners.problem(square))
    failures = check_against({**reached, "unreachable": "made up"}, square).failures
    assert failures == ["unreachable = 'made up', but the plan has 3 segment(s)"]

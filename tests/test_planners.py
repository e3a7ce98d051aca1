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

"""RRT-MC (drake_prepush.rrt), checked against docs/mechanics.md.

Trees are grown with a node budget (max_nodes) and a generous wall-time budget, so
every test sees the same tree on every machine.
"""

from __future__ import annotations

import numpy as np
import pytest

from drake_prepush import geometry, mechanics, planners
from drake_prepush.errors import InputError, PrepushError
from drake_prepush.geometry import sample_poses
from drake_prepush.plan import check_plan, load_plan
from drake_prepush.rrt import EDGE_DURATION_S, NodeCones, choose_pusher, grow_tree, plan_rrt

NODES = 40
GENEROUS_BUDGET_S = 120.0  # never binding: the node budget stops these trees


def grow(scenario, start=None, seed=3, max_nodes=NODES, **options):
    settings = dict(budget_s=GENEROUS_BUDGET_S, step=0.01, goal_bias=0.1, seed=seed, max_nodes=max_nodes)
    settings.update(options)
    start = scenario.problem.start if start is None else start
    return grow_tree(scenario, start, scenario.problem.goal, **settings)


@pytest.fixture(scope="module", params=["square", "t_shape", "l_shape"])
def rrt_run(request):
    """(scenario, start, plan, tree) of one plan_rrt run on each object, from a start that is not the
    scenario default; the tree tests and the plan test share it."""
    scenario = request.getfixturevalue(request.param)
    limit = scenario.problem.theta_limit_rad
    # Seed 13's first holding candidates grow in about 0.5 s on the three objects together.
    candidates = sample_poses(scenario.pad_region, np.random.default_rng(13), 20, limit)
    start = next(p for p in candidates if mechanics.grasp_margin(scenario, p[:2]) > 0)
    plan, info = plan_rrt(scenario, start, scenario.problem.goal, budget_s=GENEROUS_BUDGET_S, step=0.01,
                          goal_bias=0.1, seed=3, max_nodes=NODES)
    tree = info["tree"]
    assert tree.stop_reason == "max_nodes", "the fixture must stop on the node budget"
    return scenario, start, plan, tree


@pytest.fixture
def grown(rrt_run):
    """(scenario, start, tree) of `rrt_run`."""
    scenario, start, _, tree = rrt_run
    return scenario, start, tree


def test_root_is_the_requested_start(grown):
    scenario, start, tree = grown
    np.testing.assert_array_equal(tree.states[0], start)
    assert tree.parents[0] == -1 and tree.node_count == NODES


def test_every_edge_is_the_rollout_of_its_twist(grown):
    _, _, tree = grown
    for k in range(1, tree.node_count):
        np.testing.assert_array_equal(tree.states[k], tree.states[tree.parents[k]] + EDGE_DURATION_S * tree.twists[k])


def test_every_node_keeps_the_pad_on_the_object_and_the_grasp(grown):
    scenario, _, tree = grown
    region = scenario.pad_region
    assert np.all(region.contains(tree.states[:, :2]))
    assert np.all(np.abs(tree.states[:, 2]) <= scenario.problem.theta_limit_rad)
    for k in range(1, tree.node_count):
        assert geometry.segment_inside(region.polygon, tree.states[tree.parents[k], :2], tree.states[k, :2])
        assert mechanics.grasp_margin(scenario, tree.states[k, :2]) > 0


def test_every_node_strictly_lowers_the_goal_distance(grown):
    scenario, _, tree = grown
    goal = scenario.problem.goal
    for k in range(1, tree.node_count):
        child = scenario.weights.goal_distance(tree.states[k], goal)
        parent = scenario.weights.goal_distance(tree.states[tree.parents[k]], goal)
        assert child < parent
        assert tree.goal_distances[k] == child


def test_recorded_pusher_is_the_cone_that_holds_the_twist(grown):
    """Item 17 and fix E10: the index is the cone that contained (first such) or projected the twist."""
    scenario, _, tree = grown
    count = len(scenario.pushers)
    for k in range(1, tree.node_count):
        parent = tree.states[tree.parents[k]]
        pusher, twist, sampled = tree.pushers[k], tree.twists[k], tree.sampled_twists[k]
        assert mechanics.exact_membership(scenario, pusher, parent[:2], twist, rel_tol=1e-9).inside
        containing = [m for m in range(count) if mechanics.exact_membership(scenario, m, parent[:2], sampled).inside]
        if tree.projected[k]:
            assert containing == [], "a twist inside some cone must not be projected"
            distances = [NodeCones(scenario, parent).project_outside(m, sampled)[1] for m in range(count)]
            assert distances[pusher] == min(distances)
        else:
            np.testing.assert_array_equal(twist, sampled)
            assert pusher == containing[0]


def test_trees_use_more_than_pusher_zero(grown):
    """E10 recorded pusher 0 for every contained twist; the fixed planner uses what it found."""
    _, _, tree = grown
    assert len(set(tree.pushers[1:].tolist())) > 1


def test_anytime_history_is_monotone_and_ends_at_the_best_node(grown):
    _, _, tree = grown
    times = [row[0] for row in tree.history]
    best = [row[1] for row in tree.history]
    assert times == sorted(times) and best[0] == tree.goal_distances[0]
    assert all(b < a for a, b in zip(best[:-2], best[1:-1]))
    assert best[-1] == tree.goal_distances.min()
    assert tree.best_distance_at(0.0) <= tree.goal_distances[0]
    assert tree.best_distance_at(times[-1]) == tree.goal_distances.min()


def test_same_seed_same_tree_and_another_seed_another(square):
    first, second, other = grow(square, seed=5), grow(square, seed=5), grow(square, seed=6)
    for name in ("states", "parents", "pushers", "twists", "projected", "goal_distances"):
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name))
    assert first.iterations == second.iterations
    assert not np.array_equal(first.states, other.states)


def test_time_budget_stops_the_tree(square):
    tree = grow(square, max_nodes=None, budget_s=0.2)
    assert tree.stop_reason == "budget" and 0.2 <= tree.elapsed_s < 5.0


def test_a_plan_whose_tree_ran_out_of_budget_says_so_as_every_planner_does(square):
    plan, _ = plan_rrt(square, square.problem.start, square.problem.goal, budget_s=0.2, seed=1)
    assert not plan["reached"] and plan["stop_reason"] == "budget"
    assert plan["status"] == f"budget exhausted: best found d = {plan['goal_distance']:.3g}"


def test_goal_one_step_away_is_reached(square):
    """With goal bias 1 the first step heads for the goal; a goal one stable step away is hit exactly."""
    start = np.array([0.01, 0.0, 0.0])
    cones = NodeCones(square, start)
    twist = mechanics.exact_cone_twists(square, 0, start[:2], [[0.25, 0.25, 0.25, 0.25]])[0]
    metric = np.array([1.0, 1.0, square.weights.lambda_theta / square.weights.lambda_s])
    offset = 0.01 * twist / np.linalg.norm(twist * metric)   # exactly one step of 0.01
    assert cones.contains(0, offset)
    goal = start + offset
    tree = grow_tree(square, start, goal, budget_s=GENEROUS_BUDGET_S, step=0.01, goal_bias=1.0, seed=0)
    assert tree.stop_reason == "reached" and tree.reached
    assert tree.node_count == 2 and tree.pushers[1] == 0
    assert square.weights.goal_distance(tree.states[1], goal) <= square.problem.epsilon


def test_choose_pusher_keeps_a_contained_twist_with_its_own_cone(square):
    pad = np.array([0.0, 0.0])
    cones = NodeCones(square, pad)
    right = square.pusher_index("right_wall")
    twist = mechanics.exact_cone_twists(square, right, pad, [[0.25, 0.25, 0.25, 0.25]])[0]
    others = [m for m in range(len(square.pushers)) if m != right and cones.contains(m, twist)]
    assert others == [], "test set-up: the twist must be in the right wall's cone only"
    pusher, executed, projected, distance = choose_pusher(cones, twist)
    assert (pusher, projected, distance) == (right, False, 0.0)
    np.testing.assert_array_equal(executed, twist)


def test_choose_pusher_projects_onto_the_closest_cone(square):
    pad = np.array([0.02, -0.01])
    cones = NodeCones(square, pad)
    rng = np.random.default_rng(0)
    outside = next(x for x in rng.normal(size=(500, 3)) * [0.01, 0.01, 0.5]
                   if not any(cones.contains(m, x) for m in range(len(square.pushers))))
    pusher, executed, projected, distance = choose_pusher(cones, outside)
    assert projected and pusher >= 0
    assert mechanics.exact_membership(square, pusher, pad, executed, rel_tol=1e-9).inside
    distances = [cones.project_outside(m, outside)[1] for m in range(len(square.pushers))]
    assert distance == min(distances)
    # The closest point of the cone is no farther than the reference projection (to grid accuracy).
    assert distance <= mechanics.project_exact(square, pusher, pad, outside)[1] + 2e-3 * np.linalg.norm(
        outside * cones.scale)


def test_projection_of_a_contained_twist_is_the_twist(square):
    pad = np.array([-0.01, 0.03])
    cones = NodeCones(square, pad)
    twist = mechanics.exact_cone_twists(square, 1, pad, [[0.4, 0.1, 0.3, 0.2]])[0] * 0.02
    projection, distance = cones.project(1, twist)
    assert distance == 0.0
    np.testing.assert_array_equal(projection, twist)


def test_the_edge_test_rejects_cutting_the_t_corner(t_shape):
    """The exact segment test an edge must pass (geometry.segment_inside) on the T's junction."""
    polygon = t_shape.pad_region.polygon
    # Bar x in [-0.04, -0.03] (all z in +/-0.04) and stem x in [-0.03, 0.04], z in +/-0.005.
    a, b = np.array([-0.035, 0.03]), np.array([0.0, 0.0])
    assert t_shape.pad_region.contains(np.array([a, b])).all()
    assert not geometry.segment_inside(polygon, a, b)
    assert geometry.segment_inside(polygon, np.array([-0.035, 0.0]), np.array([0.03, 0.004]))
    assert geometry.segment_inside(polygon, b, b)


@pytest.mark.parametrize("option, value", [
    ("budget_s", 0.0), ("budget_s", -1.0), ("budget_s", float("nan")), ("budget_s", float("inf")),
    ("step", 0.0), ("step", -0.01), ("step", float("nan")),
    ("goal_bias", -0.1), ("goal_bias", 1.5), ("goal_bias", float("nan")),
    ("seed", -1), ("seed", 1.5), ("max_nodes", 0),
])
def test_bad_parameters_raise_input_error(square, option, value):
    settings = dict(budget_s=1.0, step=0.01, goal_bias=0.1, seed=0, max_nodes=10)
    settings[option] = value
    flag = {"budget_s": "--budget", "step": "--step", "goal_bias": "--goal-bias", "seed": "--seed",
            "max_nodes": "--max-nodes"}[option]
    with pytest.raises(InputError, match=flag):
        plan_rrt(square, square.problem.start, square.problem.goal, **settings)


def test_start_where_the_grasp_fails_is_refused(t_shape):
    # The T's centre of mass is at x = -0.0144 m; the grasp holds only for |x - c_x| < 0.0486 m.
    start = np.array([0.039, 0.0, 0.0])
    assert mechanics.grasp_margin(t_shape, start[:2]) <= 0
    with pytest.raises(PrepushError, match="grasp"):
        planners.plan("rrt", planners.problem(t_shape, start), budget_s=1.0, step=0.01, goal_bias=0.1, seed=0)


def test_start_off_the_object_is_refused(square):
    with pytest.raises(PrepushError, match="start"):
        planners.plan("rrt", planners.problem(square, [0.2, 0.0, 0.0]), budget_s=1.0, step=0.01, goal_bias=0.1,
                      seed=0)


def test_returned_plan_passes_check_plan(rrt_run):
    scenario, start, result, tree = rrt_run
    assert tree.best_index == result["rrt"]["best_node"]
    np.testing.assert_array_equal(result["states"], tree.states[tree.path_to(tree.best_index)])
    report = check_plan(result)
    assert report.ok, report.failures
    assert result["method"] == "rrt" and result["nodes"] == NODES and result["start"] == start.tolist()
    assert len(result["segments"]) >= 1
    tree_best = min(row[1] for row in result["best_distance_history"])
    assert result["goal_distance"] == pytest.approx(tree_best, abs=1e-12)
    assert result["reached"] == (result["goal_distance"] <= scenario.problem.epsilon)


def _cli_plan(tmp_path, name, *options):
    from drake_prepush import cli
    path = tmp_path / name
    code = cli.main(["plan", "--method", "rrt", "--out", str(path), *options])
    return code, path


def test_cli_same_seed_writes_the_same_checked_plan(tmp_path, capsys):
    options = ("--scenario", "t_shape", "--seed", "4", "--max-nodes", "40", "--budget", "120", "--step", "0.01")
    (first_code, first), (second_code, second) = _cli_plan(tmp_path, "a.json", *options), \
        _cli_plan(tmp_path, "b.json", *options)
    assert first_code == second_code and first_code in (0, 1)
    a, b = load_plan(first), load_plan(second)
    assert check_plan(a).ok
    for key in ("segments", "states", "goal_distance", "nodes", "iterations", "rrt"):
        assert a[key] == b[key], key
    assert a["nodes"] == 40 and a["status"] == "max_nodes"


@pytest.mark.parametrize("option, value", [("--step", "0"), ("--step", "-0.01"), ("--budget", "0"),
                                           ("--budget", "-3"), ("--goal-bias", "1.01"), ("--goal-bias", "-0.5"),
                                           ("--max-nodes", "0")])
def test_cli_bad_parameters_exit_2(tmp_path, capsys, option, value):
    code, path = _cli_plan(tmp_path, "bad.json", option, value)
    assert code == 2 and not path.exists()
    assert option in capsys.readouterr().err


def test_an_edge_faster_than_the_speed_limit_takes_longer(square):
    # A scenario of its own with a 5 mm/s limit: 1 s edges of step 0.01 m would be twice as fast. The plan
    # keeps the nodes (the same displacements) and stretches those edges so every twist meets the limit.
    import dataclasses

    from drake_prepush.plan import peak_speeds

    slow = square.with_changes(name="slow_square",
                               problem=dataclasses.replace(square.problem, speed_limit_mps=0.005))
    plan, info = plan_rrt(slow, (0.0, 0.0, 0.0), (-0.03, -0.02, 0.1), budget_s=GENEROUS_BUDGET_S, step=0.01,
                          goal_bias=0.5, seed=1, max_nodes=NODES)
    tree = info["tree"]
    assert len(plan["segments"]) >= 2, "the fixture must keep some edges"
    twists = np.array([s["twist"] for s in plan["segments"]])
    durations = np.array([s["duration_s"] for s in plan["segments"]])
    assert np.all(peak_speeds(slow, twists) <= 0.005 * (1 + 1e-12))
    assert np.all(durations > 1.5 * EDGE_DURATION_S)
    np.testing.assert_allclose(plan["states"], tree.states[tree.path_to(tree.best_index)], atol=1e-12)
    assert check_plan(plan).ok, check_plan(plan).failures

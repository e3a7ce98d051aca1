"""nlp.route: the piece graph of the cover, the shortest route, legs joined into one checked plan."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from drake_prepush import mechanics, planners
from drake_prepush.cli import main
from drake_prepush.nlp import route as route_module
from drake_prepush.nlp import cover_graph, find_route, plan_route
from drake_prepush.plan import check_plan, load_plan
from drake_prepush.scenario import load_scenario

# Arm to arm on the U and the C, end to end on the zig-zag: the goal lies two or four pieces away.
FAR_PAIRS = {
    "u_shape": ([-0.0325, 0.025, 0.0], [0.0325, 0.025, 0.1]),
    "c_shape": ([0.025, -0.0325, 0.0], [0.025, 0.0325, -0.1]),
    "zigzag": ([-0.04, -0.0425, 0.0], [0.04, 0.0425, 0.1]),
}


@pytest.fixture(scope="module")
def shapes():
    return {name: load_scenario(name) for name in FAR_PAIRS}


def test_graph_joins_the_pieces_that_overlap_where_the_grasp_holds(shapes, square):
    assert cover_graph(square) == {}   # convex: one piece
    u = shapes["u_shape"]
    edges = cover_graph(u)
    assert sorted(edges) == [(0, 1), (1, 2)]   # the arms meet the base, not each other
    pieces = [shapely.Polygon(p) for p in u.pad_region.cover_polygons]
    for (i, j), overlap in edges.items():
        assert overlap.area > 0 and pieces[i].buffer(1e-12).covers(overlap) and pieces[j].buffer(1e-12).covers(overlap)


@pytest.mark.parametrize("name, pieces", [("u_shape", (0, 1, 2)), ("c_shape", (1, 0, 2)), ("zigzag", (1, 4, 2, 0, 3))])
def test_route_goes_piece_by_piece_through_holding_overlaps(shapes, name, pieces):
    scenario = shapes[name]
    start, goal = (np.array(v) for v in FAR_PAIRS[name])
    route = find_route(scenario, start, goal)
    assert route.pieces == pieces and len(route.waypoints) == len(pieces) - 1
    region = scenario.pad_region
    assert region.cover_membership(start)[pieces[0]] and region.cover_membership(goal)[pieces[-1]]
    for k, waypoint in enumerate(route.waypoints):
        member = region.cover_membership(waypoint)
        assert member[pieces[k]] and member[pieces[k + 1]]
        assert mechanics.grasp_margin(scenario, waypoint[:2]) > 0
    thetas = [start[2], *route.waypoints[:, 2], goal[2]]
    assert np.all(np.diff(thetas) * np.sign(goal[2] - start[2]) > 0)   # interpolated, monotone
    hops = np.diff(np.vstack([start[:2], route.waypoints[:, :2], goal[:2]]), axis=0)
    assert route.length_m == pytest.approx(np.sum(np.hypot(*hops.T)))


def test_start_and_goal_in_one_piece_is_a_one_piece_route(square):
    route = find_route(square, square.problem.start, square.problem.goal)
    assert route.pieces == (0,) and route.waypoints.shape == (0, 3)


def test_a_spent_budget_yields_an_unreached_plan_that_says_so(shapes):
    start, goal = FAR_PAIRS["u_shape"]
    plan, info = plan_route(shapes["u_shape"], np.array(start), np.array(goal), steps=3, budget_s=0.0)
    assert not plan["reached"] and not info["reached"] and plan["segments"] == []
    assert plan["route"]["legs"][0]["skipped"] and check_plan(plan).ok


def test_a_route_cut_short_by_its_budget_states_its_own_distance(monkeypatch, shapes):
    # The budget lasts for the first leg only: the joined plan's status quotes the whole plan's goal
    # distance, not the status of its last leg (which reached its own aim).
    from drake_prepush.nlp import route as route_module
    left = iter([10.0])   # seconds left when the first leg starts; none after it
    monkeypatch.setattr(route_module, "_remaining", lambda budget_s, began: next(left, 0.0))
    start, goal = FAR_PAIRS["u_shape"]
    plan, _ = plan_route(shapes["u_shape"], np.array(start), np.array(goal), steps=3, budget_s=10.0)
    assert not plan["reached"] and plan["segments"]
    assert any(leg.get("skipped") == route_module.BUDGET_SPENT for leg in plan["route"]["legs"])
    assert plan["status"] == f"budget exhausted: best found d = {plan['goal_distance']:.3g}"


def test_a_direct_plan_kept_over_a_route_cut_short_says_the_budget_ran_out(monkeypatch, square):
    # The direct plan misses and comes closer than the route, which the budget stopped: the kept plan's
    # status says the budget ran out (it said its last solve's kSolutionFound).
    from drake_prepush.nlp import route as route_module
    direct = {"reached": False, "goal_distance": 0.02, "status": "kSolutionFound", "segments": [1]}
    routed = {"reached": False, "goal_distance": 0.05, "status": "kSolutionFound",
              "route": {"legs": [{"stopped": route_module.BUDGET_SPENT}]}}
    monkeypatch.setattr(route_module, "shares_piece", lambda *args: True)
    monkeypatch.setattr(route_module, "_constant_direct", lambda *args: None)
    monkeypatch.setattr(route_module, "plan_nlp", lambda *args, **kwargs: (dict(direct), {}))
    monkeypatch.setattr(route_module, "_chain_direct", lambda *args: None)
    monkeypatch.setattr(route_module, "plan_route", lambda *args, **kwargs: (dict(routed), {}))
    plan, _ = route_module.plan_auto(square, budget_s=5.0)
    assert plan["goal_distance"] == 0.02 and plan["route_tried"] == routed["route"]
    assert plan["status"] == "budget exhausted: best found d = 0.02"
    routed["route"]["legs"] = [{}]   # a route that ended by itself: the status is left as it was
    plan, _ = route_module.plan_auto(square, budget_s=5.0)
    assert plan["status"] == "kSolutionFound"


def test_given_steps_force_one_plan_of_that_many_segments(monkeypatch, shapes):
    calls = []

    def recorder(scenario, start, goal, *, steps, **options):
        calls.append((steps, options))
        return {"reached": False}, {}

    monkeypatch.setattr(route_module, "plan_nlp", recorder)
    start, goal = FAR_PAIRS["u_shape"]
    planners.plan("nlp", planners.problem(shapes["u_shape"], start, goal, 5), seed=2)
    assert calls == [(5, {"seed": 2})]
    planners.plan("nlp", planners.problem(shapes["u_shape"], start, goal, 5), budget_s=7.0)
    assert calls[-1] == (5, {"budget_s": 7.0})   # the budget goes on to plan_nlp
    assert planners.problem(shapes["u_shape"], start, goal).steps_given is False


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(FAR_PAIRS))
def test_the_default_command_reaches_goals_pieces_away(tmp_path, capsys, name):
    start, goal = FAR_PAIRS[name]
    out = tmp_path / "plan.json"
    code = main(["plan", "--scenario", name, "--start", ",".join(map(str, start)), "--goal",
                 ",".join(map(str, goal)), "--out", str(out)])
    printed = capsys.readouterr().out
    assert code == 0 and "reached the goal" in printed and "route: cover pieces" in printed
    plan = load_plan(out)
    report = check_plan(plan)
    assert report.ok and plan["reached"] and report.goal_distance <= plan["epsilon"]
    legs = plan["route"]["legs"]
    assert len(legs) == len(plan["route"]["pieces"]) and all(leg["joined"] for leg in legs)
    assert plan["num_steps"] == sum(leg["segments"] for leg in legs) > plan["scenario"]["problem"]["num_steps"]
    # Each leg starts where the one before it actually ended, in the route's next piece.
    pieces, region = plan["route"]["pieces"], load_scenario(name).pad_region
    ends = np.cumsum([leg["segments"] for leg in legs])
    for k, end in enumerate(ends[:-1]):
        assert legs[k]["piece"] == pieces[k] and region.cover_membership(plan["states"][end])[pieces[k + 1]]


def test_a_direct_plan_that_misses_is_retried_with_more_segments(square):
    """One segment cannot reach the square's default goal: by default the planner tries 2N, --steps 1 does not."""
    from tests.conftest import vary

    one = vary(square, **{"problem.num_steps": 1})
    forced, _ = planners.plan("nlp", planners.problem(one, steps=1))
    assert not forced["reached"] and forced["num_steps"] == 1 and "route" not in forced
    plan, _ = planners.plan("nlp", planners.problem(one))
    assert plan["reached"] and plan["num_steps"] == 2 and check_plan(plan).ok
    (leg,) = plan["route"]["legs"]
    assert [t["segments"] for t in leg["tries"]] == [2] and leg["joined"] and plan["route"]["pieces"] == [0]


def test_a_last_leg_that_misses_goes_on_to_long_horizons_while_a_budget_lasts(monkeypatch, square):
    """A pair that no plan reaches: after N, 2N and 3N (STEP_FACTORS) a last leg that cannot backtrack tries
    LONG_FACTORS times N, each warm-started from the leg's best plan so far, but only with a budget: without
    one the planner stops at 3N, as before."""
    template, _ = route_module.plan_nlp(square, steps=3)
    calls = []

    def fake(scenario, start, goal, *, steps, **options):
        warm = options.get("warm_start")
        calls.append((steps, None if warm is None else warm["goal_distance"]))
        return dict(template, reached=False, goal_distance=1.0 / steps, num_steps=steps), {}

    monkeypatch.setattr(route_module, "plan_nlp", fake)
    monkeypatch.setattr(route_module, "plan_constant", lambda *args, **kwargs: None)
    plan, _ = planners.plan("nlp", planners.problem(square), budget_s=60.0)
    assert route_module.STEP_FACTORS == (1, 2, 3) and route_module.LONG_FACTORS == (4, 6, 10)
    # The direct plan's miss and the leg's first are each followed by one chain link of N segments
    # (`nlp.chain`), which comes no closer (the fake's distance depends on N alone) and ends the chain.
    assert calls == [(3, None), (3, None), (6, None), (3, None), (9, None), (12, 1 / 9), (18, 1 / 12),
                     (30, 1 / 18)]
    assert plan["route"]["legs"][0]["segments"] == 30    # the closest try is the one joined
    calls.clear()
    planners.plan("nlp", planners.problem(square))
    assert calls == [(3, None), (3, None), (6, None), (3, None), (9, None)]


def test_a_leg_whose_single_pusher_tries_missed_searches_without_them_at_that_n(monkeypatch, square):
    """The leg's single-pusher plans were just polished and missed: its plan_nlp at the same aim and N is
    told to leave single-pusher roots out (constant_sequences 0); at 2N and 3N it is not (none were tried)."""
    template, _ = route_module.plan_nlp(square, steps=3)
    tried, calls = [], []

    def constant(scenario, start, goal, *, steps, pusher, **options):
        tried.append(pusher)
        return dict(template, reached=False, goal_distance=0.5)

    def fake(scenario, start, goal, *, steps, **options):
        calls.append((steps, options.get("constant_sequences")))
        return dict(template, reached=False, goal_distance=1.0 / steps, num_steps=steps), {}

    monkeypatch.setattr(route_module, "plan_constant", constant)
    monkeypatch.setattr(route_module, "plan_nlp", fake)
    plan_route(square, square.problem.start, square.problem.goal, steps=3)
    assert len(tried) == route_module.CONSTANT_TRIES
    # The nearest single-pusher miss (d = 0.5) goes on by chain links of N segments (`nlp.chain`): the
    # first comes closer (1/3), the second does not. After the search's first miss (at N, without
    # single-pusher roots) one more link comes no closer.
    assert calls == [(3, None), (3, None), (3, 0), (3, None), (6, None), (9, None)]


def test_a_legs_single_pusher_tries_hold_the_pad_in_the_legs_piece(monkeypatch, shapes):
    """A route leg's single-pusher polishes are planned with Options.region_piece = the leg's cover piece
    (linear half-planes instead of the smooth cover); a direct plan's keep the whole cover."""
    from drake_prepush.nlp.solver import SolveError

    seen = []

    def constant(scenario, start, goal, *, steps, pusher, options=None, **kwargs):
        seen.append(None if options is None else options.region_piece)
        return None

    def fails(*args, **kwargs):
        raise SolveError("no finite point (this test)")

    monkeypatch.setattr(route_module, "plan_constant", constant)
    monkeypatch.setattr(route_module, "plan_nlp", fails)
    u = shapes["u_shape"]
    start, goal = (np.array(pose) for pose in FAR_PAIRS["u_shape"])
    route = find_route(u, start, goal)
    plan, _ = plan_route(u, start, goal, steps=3)
    assert not plan["reached"] and seen == [route.pieces[0]] * route_module.CONSTANT_TRIES
    seen.clear()
    list(route_module._constant_plans(u, start, start + [0.0, 0.0, 0.1], 3, {}, exact=True))
    assert seen and set(seen) == {None}


def test_a_direct_plan_kept_over_a_worse_route_records_what_the_route_tried(monkeypatch, square):
    """The direct plan misses, the route after it comes out farther: the direct plan is returned, with the
    route's record (its legs' tries) as `route_tried`, so that a miss can say which horizons were tried."""
    from drake_prepush.commands.outcome import miss_line

    one, _ = route_module.plan_nlp(square, steps=1)      # one segment cannot reach the default goal
    assert not one["reached"]

    def fake(scenario, start, goal, *, steps, **options):
        return dict(one, goal_distance=2e-4 if steps == 3 else 0.5, num_steps=steps), {}

    monkeypatch.setattr(route_module, "plan_nlp", fake)
    monkeypatch.setattr(route_module, "plan_constant", lambda *args, **kwargs: None)
    plan, _ = planners.plan("nlp", planners.problem(square))
    assert plan["goal_distance"] == 2e-4 and "route" not in plan   # the joined route rolls out farther
    tries = plan["route_tried"]["legs"][0]["tries"]
    assert [t["segments"] for t in tries if "chain" not in t] == [6, 9]
    # The 6-segment miss went on by a 3-segment plan (kept: closer), then one that came no closer.
    assert tries[1]["chain"] == [2e-4, 2e-4] and tries[1]["stopped"] == "a link comes no closer"
    assert miss_line(plan).startswith("not reached: legs were planned with 6, 9 segments, a miss went on by "
                                      "plans from its end")


def test_an_overlap_near_the_grasp_limit_still_joins_the_route(shapes):
    """A G-shaped plate: its last corner lies where the grasp holds only in a sliver (x < 0.0445 m)."""
    from tests.conftest import vary

    g = vary(shapes["u_shape"], **{"object.vertices": [
        [-0.06, -0.06], [0.06, -0.06], [0.06, 0.0], [0.03, 0.0], [0.03, -0.03], [-0.03, -0.03], [-0.03, 0.03],
        [0.06, 0.03], [0.06, 0.06], [-0.06, 0.06]], "problem.start": [0.04, -0.015, 0.0],
        "problem.goal": [0.04, 0.045, 0.1]})
    route = find_route(g, g.problem.start, g.problem.goal)
    assert route is not None and len(route.pieces) == 4
    assert all(mechanics.grasp_margin(g, w[:2]) > 0 for w in route.waypoints)


def test_the_most_promising_single_pusher_plan_is_one_polish_without_a_relaxed_solve(square):
    """A leg's first tries (route._constant_leg): pushers ranked by their unsolved guess, then one short polish."""
    from drake_prepush.nlp import plan_constant

    # The pad straight up the object: the object slides down in the grasp, pushed by the ceiling.
    start, goal = np.array([0.0, -0.02, 0.0]), np.array([0.0, 0.02, 0.0])
    order = route_module.constant_order(square, start, goal, 3, {})
    assert sorted(order) == list(range(len(square.pushers)))
    assert square.pushers[order[0]].name == "ceiling"
    plan = plan_constant(square, start, goal, steps=3, pusher=order[0])
    assert plan["reached"] and check_plan(plan).ok and plan["solves"] == 1
    assert {s["pusher"] for s in plan["segments"]} == {order[0]} and plan["kept"] == "polished-constant"


def test_route_legs_record_their_single_pusher_tries(shapes):
    start, goal = FAR_PAIRS["u_shape"]
    plan, _ = planners.plan("nlp", planners.problem(shapes["u_shape"], start, goal))
    tries = [t for leg in plan["route"]["legs"] for t in leg.get("tries", [])]
    assert plan["reached"] and any("pusher" in t for t in tries)
    assert all(t["segments"] == 3 for t in tries if "pusher" in t)


def test_a_leg_that_cannot_go_on_sends_the_route_back_to_the_previous_legs_next_aim(monkeypatch, shapes):
    """The U, arm to arm: its last leg is made to fail whenever the leg before it ended at its first aim.
    The route plans that leg again to its next aim (recorded in `backtracks`), and the last leg, from the
    new end, reaches the goal: the joined plan is checked as a whole."""
    start, goal = FAR_PAIRS["u_shape"]
    real, calls = route_module._plan_leg, []

    def plan_leg(scenario, route, k, state, goal, *args):
        leg, plan = real(scenario, route, k, state, goal, *args)
        calls.append((k, leg["aim"]))
        if k == len(route.waypoints) and calls[-2] == (k - 1, 0):
            return {**leg, "counts": False}, None   # as if no plan from there passed its checks
        return leg, plan

    monkeypatch.setattr(route_module, "_plan_leg", plan_leg)
    plan, info = plan_route(shapes["u_shape"], np.array(start), np.array(goal), steps=3)
    assert plan["route"]["backtracks"] == [{"failed_leg": 2, "replanned_leg": 1, "aim": 1}]
    assert calls[:4] == [(0, 0), (1, 0), (2, 0), (1, 1)] and calls[-1][0] == 2
    assert plan["reached"] and info["reached"] and check_plan(plan).ok
    assert [leg["aim"] for leg in plan["route"]["legs"]][:2] == [0, 1]


def test_a_dead_end_with_no_aim_left_keeps_the_best_route_it_had(monkeypatch, shapes):
    """Every last leg fails: the route backtracks at most BACKTRACKS times, then returns an unreached plan
    that says why (its last leg did not count), never a half-joined one."""
    start, goal = FAR_PAIRS["u_shape"]
    real, calls = route_module._plan_leg, []

    def plan_leg(scenario, route, k, state, goal, *args):
        leg, plan = real(scenario, route, k, state, goal, *args)
        calls.append(k)
        if k == len(route.waypoints):
            return {**leg, "counts": False}, None
        return leg, plan

    monkeypatch.setattr(route_module, "_plan_leg", plan_leg)
    plan, _ = plan_route(shapes["u_shape"], np.array(start), np.array(goal), steps=3)
    assert len(plan["route"]["backtracks"]) == route_module.BACKTRACKS == 2
    assert calls == [0, 1, 2, 1, 2, 1, 2]
    assert not plan["reached"] and check_plan(plan).ok


def test_a_direct_plan_whose_single_pusher_guess_comes_closer_is_one_short_polish(monkeypatch):
    """A pair in one piece of the T whose best single-pusher guess (no solve) ends nearer the goal than the
    start: the default planner polishes that single-pusher sequence first and keeps it when it reaches: no
    relaxed solve. The README's default square problem has no such guess: its relaxed search runs as before.
    The paper's pipeline never takes the shortcut."""
    from drake_prepush.experiments.pairs import draw_pairs
    from drake_prepush.nlp import search

    t_shape = load_scenario("t_shape")
    start, goal = draw_pairs(t_shape, 10, 11)[0]
    assert route_module.shares_piece(t_shape, start, goal)
    ends = route_module.constant_ends(t_shape, start, goal, 3, {})
    assert ends.min() < t_shape.weights.goal_distance(start, goal)
    monkeypatch.setattr(search, "solve_relaxed", lambda a: pytest.fail("a relaxed solve"))
    plan, info = planners.plan("nlp", planners.problem(t_shape, start, goal))
    assert plan["reached"] and check_plan(plan).ok and plan["kept"] == info["kept"] == "polished-constant"
    assert len({segment["pusher"] for segment in plan["segments"]}) == 1 and plan["solves"] == 1
    assert plan["segments"][0]["pusher"] == int(np.argmin(ends))

    square = load_scenario("square")
    calls = []
    monkeypatch.setattr(route_module, "plan_constant", lambda *a, **k: calls.append(k) or None)
    ends = route_module.constant_ends(square, square.problem.start, square.problem.goal, 3, {})
    assert ends.min() >= square.weights.goal_distance(np.array(square.problem.start), np.array(square.problem.goal))
    assert route_module._constant_direct(square, planners.problem(square), {}) is None and calls == []
    assert route_module._constant_direct(t_shape, planners.problem(t_shape, start, goal), {"pipeline": "paper"}) is None
    assert calls == []


def test_a_last_leg_goes_on_from_its_nearest_single_pusher_miss(t_shape):
    """A T pair (bench_pairs seed 21, pair 2, rounded) across the junction: the last leg's four single-pusher
    polishes miss; the nearest goes on by one plan of N segments from its end, which reaches (`nlp.chain`),
    so the leg's full search is never run."""
    start, goal = [0.0178, -0.0021, 0.2709], [-0.0302, 0.0061, -0.2141]
    plan, _ = planners.plan("nlp", planners.problem(t_shape, start, goal))
    assert plan["reached"] and check_plan(plan).ok
    *_, last = plan["route"]["legs"]
    *constants, chained = last["tries"]
    assert len(constants) == route_module.CONSTANT_TRIES and all("pusher" in t and not t["reached"] for t in constants)
    assert chained["reached"] and chained["stopped"] == "a link reaches the goal" and len(chained["chain"]) == 1
    assert chained["segments"] == last["segments"] == 6     # the single-pusher plan's 3, then the link's 3
    assert min(t["goal_distance"] for t in constants) > t_shape.problem.epsilon


def test_a_miss_whose_search_used_the_whole_budget_says_so(monkeypatch, square):
    # The last try of the last leg ran until the budget was gone, so no leg record says "stopped": the
    # kept plan's status still says that the budget ran out, not its solver's kInfeasibleConstraints
    # (found on a held-out convex shape whose every pusher touches a corner).
    from drake_prepush.nlp import route as route_module
    routed = {"reached": False, "goal_distance": 0.05, "status": "kInfeasibleConstraints",
              "route": {"legs": [{"tries": [{"segments": 30}]}]}}
    monkeypatch.setattr(route_module, "shares_piece", lambda *args: False)
    monkeypatch.setattr(route_module, "plan_route", lambda *args, **kwargs: (dict(routed), {}))
    monkeypatch.setattr(route_module, "_remaining", lambda budget_s, began: 0.0)
    plan, _ = route_module.plan_auto(square, budget_s=5.0)
    assert plan["status"] == "budget exhausted: best found d = 0.05"
    plan, _ = route_module.plan_auto(square)   # no budget: the status is the search's own
    assert plan["status"] == "kInfeasibleConstraints"



def test_a_route_that_misses_leaves_a_reserve_for_one_long_direct_plan(monkeypatch, square):
    # With at least LONG_RESERVE_FROM_S of budget the route gets all but LONG_RESERVE_S of it, and when it
    # misses a direct plan of LONG_STEPS segments gets the rest; the better plan is kept and says so.
    from drake_prepush.nlp import route as route_module
    budgets = {}
    routed = {"reached": False, "goal_distance": 0.02, "status": "kSolutionFound", "route": {"legs": [{}]}}
    long = {"reached": True, "goal_distance": 1e-6, "status": "kSolutionFound", "segments": [1]}

    def fake_route(*args, budget_s=None, **kwargs):
        budgets["route"] = budget_s
        return dict(routed), {}

    def fake_nlp(*args, steps=None, budget_s=None, **kwargs):
        budgets["long"], budgets["steps"] = budget_s, steps
        return dict(long), {}

    monkeypatch.setattr(route_module, "shares_piece", lambda *args: False)
    monkeypatch.setattr(route_module, "plan_route", fake_route)
    monkeypatch.setattr(route_module, "plan_nlp", fake_nlp)
    plan, _ = route_module.plan_auto(square, budget_s=60.0)
    assert budgets["route"] == pytest.approx(60.0 - route_module.LONG_RESERVE_S, abs=0.5)
    assert budgets["steps"] == route_module.LONG_STEPS and budgets["long"] > route_module.LONG_RESERVE_S - 0.5
    assert plan["reached"] and plan["route_tried"] == routed["route"]
    assert plan["long_horizon"] == {"segments": route_module.LONG_STEPS, "reached": True, "goal_distance": 1e-6,
                                    "kept": True}
    budgets.clear()
    plan, _ = route_module.plan_auto(square, budget_s=30.0)      # too short a budget for a reserve
    assert "long" not in budgets and budgets["route"] == pytest.approx(30.0, abs=0.5) and not plan["reached"]
    plan, _ = route_module.plan_auto(square)                      # no budget: the route alone, as before
    assert "long" not in budgets and budgets["route"] is None

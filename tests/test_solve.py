"""The NLP planner end to end: each variable set, non-convex objects, rounding and honest status."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.solvers import SolutionResult

from drake_prepush import mechanics
from drake_prepush.nlp import relax as solve
from drake_prepush.errors import InputError, ScenarioError
from drake_prepush.nlp.program import Options
from drake_prepush.plan import PlanError, check_plan, switch_count
from drake_prepush.scenario import load_scenario

SQUARE_START = [0.015, -0.012, 0.05]


@pytest.fixture(scope="module")
def square():
    return load_scenario("square")


@pytest.fixture(scope="module")
def square_plan(square):
    return solve.plan_nlp(square, start=SQUARE_START)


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


def test_rounded_rollout_is_what_is_reported(square_plan, square):
    # mechanics.md 7 item 15: the executed twist of each segment is a stable push of the argmax
    # pusher at the *rounded* state, and the reported distance is the rounded rollout's.
    plan, info = square_plan
    assert plan["kept"] in ("rounded", "polished-eq10")   # the argmax sequence, not a fallback
    state = np.array(plan["start"])
    for n, segment in enumerate(plan["segments"]):
        assert segment["pusher"] == int(np.argmax(info["probabilities"][n]))   # Eq. 10
        np.testing.assert_allclose(segment["start_state"], state, atol=1e-15)
        assert mechanics.exact_membership(square, segment["pusher"], state[:2], segment["twist"]).inside
        state = state + segment["duration_s"] * np.array(segment["twist"])
    assert plan["goal_distance"] == pytest.approx(square.weights.goal_distance(state, plan["goal"]), abs=1e-15)


def test_time_convention_durations_add_up_to_T(square_plan, square):
    # delta = T / N: the N segments together last exactly the horizon T.
    plan, info = square_plan
    durations = [s["duration_s"] for s in plan["segments"]]
    assert sum(durations) == pytest.approx(plan["horizon_s"], rel=1e-12)
    assert 0.08 - 1e-9 <= plan["horizon_s"] <= 2.8 + 1e-9
    fixed, _ = solve.plan_nlp(square, start=SQUARE_START, variables="xi-p-P")
    assert sum(s["duration_s"] for s in fixed["segments"]) == pytest.approx(square.problem.horizon_s)
    assert fixed["reached"] is True and check_plan(fixed).ok


def test_status_is_the_solver_result_name(square_plan):
    plan, info = square_plan
    names = {value.name for value in SolutionResult.__members__.values()}
    assert plan["status"] == info["relaxed_status"] and plan["status"] in names
    assert info["polish_status"].split("/")[0] in names


def test_program_is_built_once(square):
    options = solve.Options(variables="xi-p-P", num_steps=2)
    first, build = solve.cached_program(square, options)
    again, rebuilt = solve.cached_program(square, options)
    assert again is first and rebuilt == 0.0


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
    plan, info = solve.plan_nlp(scenario, start=start, options=Options(region=region))
    assert plan["reached"] is True, (plan["goal_distance"], plan.get("check_failures"))
    report = check_plan(plan)
    assert report.ok, report.failures
    assert scenario.pad_region.contains(np.array(plan["states"])[:, :2]).all()


def test_without_polish_the_plan_is_still_checked(square):
    plan, info = solve.plan_nlp(square, start=SQUARE_START, polish=False)
    assert info["polish_status"] is None and plan["kept"] == "rounded"
    report = check_plan(plan)
    assert report.ok, report.failures
    assert plan["reached"] == (plan["goal_distance"] <= plan["epsilon"])


def test_ipopt_option(square):
    plan, info = solve.plan_nlp(square, start=SQUARE_START, solver="ipopt")
    assert plan["solver"] == "ipopt"
    assert check_plan(plan).ok
    assert plan["reached"] is True


@pytest.mark.slow
@pytest.mark.parametrize("variables", ["xi-p", "xi-p-T"])
def test_single_shooting_variable_sets(square, variables):
    plan, info = solve.plan_nlp(square, start=SQUARE_START, variables=variables, restarts=0)
    assert check_plan(plan).ok
    assert plan["reached"] is True, plan["goal_distance"]


def test_bad_input_is_rejected_with_a_clear_message(square):
    with pytest.raises(ScenarioError, match="start"):
        solve.plan_nlp(square, start=[0.2, 0.0, 0.0])
    with pytest.raises(ScenarioError, match="theta"):
        solve.plan_nlp(square, goal=[0.0, 0.0, 2.0])
    with pytest.raises(InputError, match="steps"):
        solve.plan_nlp(square, steps=0)
    with pytest.raises(PlanError, match="start .* grasp cannot hold"):
        solve.plan_nlp(load_scenario("t_shape"), start=[0.037, 0.005, 0.0])
    with pytest.raises(InputError, match="variables"):
        solve.plan_nlp(square, variables="xi")
    with pytest.raises(InputError, match="solver"):
        solve.plan_nlp(square, solver="gurobi")


@pytest.mark.parametrize("pusher", range(4))
def test_initial_guess_points_are_stable_pushes(square, pusher):
    # exact_cone_point scales the edge forces so the support wrench is on the limit surface.
    pad = np.array([0.012, -0.02])
    lam, twist_scaled = solve.exact_cone_point(square, pusher, pad, [0.01, -0.02, 0.005], speed_limit=0.06)
    u = mechanics.support_wrench(square, square.pushers[pusher], pad, square.grasp.friction_budget_N * lam)
    assert mechanics.limit_surface_value(square, u) == pytest.approx(1.0, abs=1e-9)
    assert np.all(lam >= 0)
    twist = twist_scaled / mechanics.scaling(square)
    assert mechanics.exact_membership(square, pusher, pad, twist).inside


def test_restart_waypoints_visit_the_pieces_of_a_non_convex_object():
    t_shape = load_scenario("t_shape")
    start, goal = np.array([0.03, 0.0, 0.0]), np.array([-0.035, 0.03, 0.1])
    points = solve.restart_waypoints(t_shape, start, goal, 3, np.random.default_rng(0))
    centres = [piece.mean(axis=0) for piece in t_shape.pad_region.pieces]
    assert len(points) == 3
    assert any(np.allclose(points[0][:2], c) for c in centres)
    assert all(t_shape.pad_region.contains(p[None, :2])[0] for p in points)
    assert all(p[2] == pytest.approx(0.05) for p in points)
    again = solve.restart_waypoints(t_shape, start, goal, 3, np.random.default_rng(0))
    assert all(np.array_equal(a, b) for a, b in zip(points, again))


def test_neighbour_sequences_change_one_segment_most_probable_first():
    p = np.array([[0.7, 0.2, 0.1], [0.1, 0.1, 0.8]])
    out = solve.neighbour_sequences([(0, 2), (0, 1)], p, limit=10)
    assert (0, 2) not in out and (0, 1) not in out                 # never a rounding again
    assert all(sum(a != b for a, b in zip(seq, (0, 2))) == 1 or sum(a != b for a, b in zip(seq, (0, 1))) == 1
               for seq in out)
    assert out[0] == (1, 2)                                        # p[0, 1] = 0.2 is the largest change
    assert len(set(out)) == len(out)
    assert solve.neighbour_sequences([(0, 2)], p, limit=1) == [(1, 2)]
    assert solve.neighbour_sequences([(0, 2)], p, limit=0) == []


def test_bad_neighbours_are_rejected(square):
    with pytest.raises(InputError, match="neighbours = -1"):
        solve.plan_nlp(square, start=SQUARE_START, neighbours=-1)


def test_stage_two_does_not_stall_at_uniform_probabilities():
    """Uniform p is stationary for the entropy term; these L starts used to end there (max p 0.25)."""
    scenario = load_scenario("l_shape")
    for start in ([-0.0327, 0.0064, 0.4078], [-0.0337, 0.0122, -0.4705]):
        plan, info = solve.plan_nlp(scenario, start=start)
        assert np.median(info["max_p"]) >= 0.99, info["probabilities"]
        assert plan["reached"]


def test_a_goal_beside_a_junction_is_reached_with_the_cover(t_shape):
    """0.5 mm from the junction, in the bar: inside the sigmoid blend's band, not the cover's."""
    goal = [-0.0305, 0.02, 0.0]
    assert t_shape.pad_region.smooth_constraints(goal[0], goal[1], t_shape.weights.sigmoid_alpha)[2] < 0
    plan, info = solve.plan_nlp(t_shape, goal=goal)
    assert plan["reached"], plan["goal_distance"]
    assert check_plan(plan).ok


# --- force_margin (formulation.Options.force_margin) ----------------------------------------------

MARGIN = 0.1


@pytest.fixture(scope="module")
def margin_plan(square):
    return solve.plan_nlp(square, start=SQUARE_START, options=solve.Options(force_margin=MARGIN))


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


@pytest.mark.parametrize("margin", [0.0, 0.05, 0.2])
def test_exact_cone_point_honours_the_margin(square, margin):
    rng = np.random.default_rng(2)
    pad = np.array([0.01, -0.015])
    for pusher in range(len(square.pushers)):
        for target in rng.normal(size=(5, 3)):
            lam, xi = solve.exact_cone_point(square, pusher, pad, 0.01 * target, 0.06, margin)
            assert np.all(lam >= margin * lam.sum() - 1e-12)
            if margin == 0.0:
                continue
            # The guessed (scaled) twist is the stable push of that force, so strictly inside the cone.
            twist = xi / mechanics.scaling(square)
            assert mechanics.edge_force_fraction(square, pusher, pad, twist) >= margin - 1e-7
    assert np.all(solve.margin_directions(margin) >= margin - 1e-15)
    np.testing.assert_allclose(solve.margin_directions(margin).sum(axis=1), 1.0)


def test_initial_guess_satisfies_the_margin_constraints(square):
    program, _ = solve.cached_program(square, solve.Options(variables="xi-p-P", num_steps=3, force_margin=MARGIN))
    program.set_problem(SQUARE_START, square.problem.goal)
    guess = solve.initial_guess(program, SQUARE_START, square.problem.goal)
    prog = program.prog
    # The relaxed program holds pair forces c (formulation.Options.edge_pairs): one block of rows per pusher.
    assert program.pairs is not None
    rows = [b for b in prog.linear_constraints() if all(v.get_name().startswith("c(") for v in b.variables())]
    assert len(rows) == 3 * len(square.pushers)
    for binding in rows:
        assert prog.CheckSatisfied(binding, guess, 1e-12)


def test_fewer_switch_sequences_change_one_segment_to_a_neighbours_pusher():
    p = np.full((3, 4), 0.25)
    p[2, 0] = 0.9
    assert solve.fewer_switch_sequences((0, 0, 2), p, 4) == [(0, 0, 0)]
    sequences = solve.fewer_switch_sequences((2, 1, 0), np.full((3, 4), 0.25), 4)
    assert set(sequences) == {(2, 1, 1), (1, 1, 0), (2, 2, 0), (2, 0, 0)}
    assert all(switch_count(s) < 2 and sum(a != b for a, b in zip(s, (2, 1, 0))) == 1 for s in sequences)
    assert len(solve.fewer_switch_sequences((2, 1, 0), np.full((3, 4), 0.25), 2)) == 2
    assert solve.fewer_switch_sequences((1, 1, 1), p, 4) == []


def test_switch_polishes_keep_a_plan_with_fewer_switches_and_lower_cost():
    from drake_prepush.minlp.exact import plan_cost

    scenario = load_scenario("square")
    start = [0.013649953175490427, 0.011775160925940005, -0.04342149630186276]   # bench_nlp square start 11
    plain, _ = solve.plan_nlp(scenario, start, scenario.problem.goal, steps=3)
    pruned, _ = solve.plan_nlp(scenario, start, scenario.problem.goal, steps=3, switch_polishes=4)
    switches = [switch_count([s["pusher"] for s in plan["segments"]]) for plan in (plain, pruned)]
    assert plain["reached"] and pruned["reached"]
    assert switches[1] < switches[0], switches
    assert plan_cost(pruned) < plan_cost(plain)
    with pytest.raises(InputError, match="switch_polishes = -1: expected an integer >= 0"):
        solve.plan_nlp(scenario, start, scenario.problem.goal, steps=3, switch_polishes=-1)


def test_solve_log_records_every_solve_of_a_plan(square):
    """solve.SOLVE_LOG (scripts/profile_nlp.py): one record per solve, in pipeline order, whose
    times add up to the plan's solve time; off (None) by default."""
    assert solve.SOLVE_LOG is None
    solve.SOLVE_LOG = log = []
    try:
        plan, info = solve.plan_nlp(square, start=SQUARE_START)
    finally:
        solve.SOLVE_LOG = None
    stages = [record["stage"] for record in log]
    assert stages[:2] == ["blend", "relaxed"] and set(stages[2:]) == {"polish"}
    assert log[1]["status"] == info["relaxed_status"]
    assert sum(record["wall_s"] for record in log) == pytest.approx(plan["solve_time_s"], rel=1e-9)
    assert log[1]["variables"] > log[2]["variables"]   # the polish keeps one pusher per segment


def test_single_pusher_fallback_avoids_a_needless_switch(square):
    """prepush compare --seed 1, instance 0: the relaxed solve settles on pusher 1 for every segment,
    which cannot reach the goal; pusher 2 alone can (the exact program's optimum). Without the
    single-pusher fallbacks the plan that reaches the goal switches pushers."""
    start, goal = [0.000946, 0.036037, -0.04397], [-0.028467, 0.035892, 0.189877]
    with_constants, info = solve.plan_nlp(square, start=start, goal=goal)
    without, _ = solve.plan_nlp(square, start=start, goal=goal, constant_sequences=0)
    assert info["chosen"] == [1, 1, 1]
    assert with_constants["reached"] and without["reached"]
    assert with_constants["kept"] == "polished-constant"
    assert [s["pusher"] for s in with_constants["segments"]] == [2, 2, 2]
    assert switch_count([s["pusher"] for s in without["segments"]]) >= 1
    assert check_plan(with_constants).ok


def test_bad_constant_sequences_are_rejected(square):
    with pytest.raises(InputError, match="constant_sequences = -1"):
        solve.plan_nlp(square, start=SQUARE_START, constant_sequences=-1)


def test_profile_script_runs_and_accounts_for_every_stage():
    """scripts/profile_nlp.py on one square start: a table row per pipeline stage it ran."""
    script = Path(__file__).resolve().parents[1] / "scripts" / "profile_nlp.py"
    done = subprocess.run([sys.executable, str(script), "--starts", "1", "--objects", "square"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert any(line.startswith("square, N = 3: 1 plans, 1 reached") for line in lines), done.stdout
    rows = {line.split()[0]: line.split() for line in lines if line.strip().split(" ")[0] in ("blend", "relaxed", "polish")}
    assert set(rows) == {"blend", "relaxed", "polish"}, done.stdout
    assert all(int(row[4]) >= 1 for row in rows.values())          # evaluations were counted

"""The exact MINLP (Eq. 6-8): same builder as the relaxation, branch-and-bound vs enumeration, plans."""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pydrake.solvers import SnoptSolver
from pydrake.symbolic import Variable

from drake_prepush.experiments.compare import COMPARE_THETA_RAD, sample_instances
from drake_prepush.minlp import exact
from drake_prepush.plan import model as plan_model
from drake_prepush.minlp.branch_and_bound import BnbOptions, enumerate_binaries
from drake_prepush.cli import main
from drake_prepush.plan import check_plan, load_plan, plan_cost
from drake_prepush.scenario import load_scenario

pytestmark = pytest.mark.skipif(not SnoptSolver().available(), reason="SNOPT is not in this Drake build")

MODELS = Path(__file__).resolve().parents[2] / "models" / "scenarios"


def sequence_of(program, values_of):
    return tuple(int(m) for m in np.argmax(values_of(program.p), axis=1))


@pytest.fixture(scope="module")
def default_program(square):
    """The exact program of the square's own problem, N = 3 (read, never solved)."""
    return exact.build_exact(square, square.problem.start, square.problem.goal, 3)


def test_exact_program_is_the_relaxation_builder_with_binaries(square, default_program):
    program = default_program
    binaries = [v for v in program.prog.decision_variables() if v.get_type() == Variable.Type.BINARY]
    assert len(binaries) == 3 * len(square.pushers)                       # p_n^m, Eq. 6f
    assert set(program.terms) == {"goal", "path", "switches"}            # Eq. 6a (+ switch count)
    assert program.options.integer and program.options.cone == "exact"
    # Eq. 6b for every pusher, active or not: one speed (and cone) per (segment, pusher).
    assert program.speed.shape == (3, len(square.pushers))


def test_switch_term_counts_switches(square, default_program):
    program = default_program
    p = program.p
    env = {v: 0.0 for v in p.reshape(-1)}
    for n, m in enumerate((0, 0, 2)):   # one switch
        env[p[n, m]] = 1.0
    value = program.terms["switches"].Evaluate(env)
    assert value == pytest.approx(square.weights.lambda_kl * 1)


@pytest.mark.parametrize("seed", [pytest.param(11, marks=pytest.mark.slow), 12])   # 11: 3 s of CPU
def test_branch_and_bound_matches_enumeration_of_every_pusher_sequence(square_exact_n2, seed):
    """N = 2, four pushers: the 16 sequences, each the continuous program with p fixed."""
    instance = square_exact_n2(seed)
    program, tree = instance.program, instance.bnb
    every = enumerate_binaries(program.prog, BnbOptions(solver_options=exact.solver_settings(),
                                                        leaf_starts="program"))
    assert tree.status == "locally_optimal" and every.status == "enumerated"
    assert every.nodes == 16
    assert sequence_of(program, tree.result.GetSolution) == sequence_of(program, every.GetSolution)
    # Branch-and-bound leaves are also warm-started from node solutions, so it may find a
    # slightly better local optimum of the same leaf, never a worse one here.
    assert tree.result.cost <= every.cost * (1 + 1e-6)
    assert tree.result.cost == pytest.approx(every.cost, rel=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [7, 10])
def test_branch_and_bound_branches_when_switching_is_free(square, seed):
    """lambda_kl = 0: the constant-sequence seeds are not enough, the tree has to branch.

    On the square with two of its pushers (floor and left wall: 4 sequences at N = 2, against 16 with
    all four, a third of the solves). Without a switching cost, sequences come close to each other and
    which one a local leaf solve lands on can change with the process's history (variable ids). Over
    seeds 0-13 the enumeration's best sequence switched on 5 (0, 4, 7, 8, 10); on each the tree
    branched (5 to 7 nodes) and found that sequence, or on 0 and 4 its mirror image 0.4 % and 0.02 %
    cheaper (its leaves are also warm-started from node solutions), never a costlier one; that is what
    is asserted, on the two quickest.
    """
    from drake_prepush.experiments.scaling import scenario_with_pushers

    free = scenario_with_pushers(square.with_changes(weights=replace(square.weights, lambda_kl=0.0)), 2)
    assert [p.name for p in free.pushers] == ["floor", "left_wall"]
    start, goal = sample_instances(free, 1, seed)[0]
    program = exact.build_exact(free, start, goal, 2)
    tree = exact.solve_exact(program, "bnb")
    every = enumerate_binaries(program.prog, BnbOptions(solver_options=exact.solver_settings(),
                                                        leaf_starts="program"))
    assert every.nodes == 4
    assert tree.result.nodes > 1
    chosen = sequence_of(program, tree.result.GetSolution)
    assert chosen[0] != chosen[1]            # a switch pays off when it is free
    assert tree.result.cost <= every.cost * (1 + 1e-6)
    assert tree.result.cost == pytest.approx(every.cost, rel=0.02)


def test_minlp_plan_is_checked_and_reports_bounds(square):
    plan = exact.plan_minlp(square)
    assert plan["method"] == "minlp" and plan["solver"] == "bnb/snopt" and plan["status"] == "locally_optimal"
    report = check_plan(plan)
    assert report.ok, report.failures
    assert plan["bounds_are_local"] is True and plan["nodes"] >= 1
    assert plan["bound"] <= plan["objective"] + 1e-12 and plan["gap"] == 0.0
    # plan_cost is Eq. 6a on the rollout, recomputed here from the states.
    states = np.array(plan["states"])
    w = square.weights
    distance = square.goal_distance(states[-1], plan["goal"])
    path = np.sum(np.linalg.norm(np.diff(states[:, :2], axis=0), axis=1))
    pushers = [s["pusher"] for s in plan["segments"]]
    switches = sum(a != b for a, b in zip(pushers[:-1], pushers[1:]))
    assert plan["cost"] == pytest.approx(distance + w.lambda_p * path + w.lambda_kl * switches, rel=1e-12)
    # The solver's smoothed objective and the plan's exact cost agree closely.
    assert plan["cost"] == pytest.approx(plan["objective"], rel=0.02)
    assert plan["reached"] == (plan["goal_distance"] <= plan["epsilon"])


@pytest.fixture()
def barely_held_square(tmp_path):
    """The square at a mass where m g = 0.99975 mu_s F_N: the grasp holds only for |x| < 0.13 mm,
    with a grasp margin of at most 5e-4, below the 1e-3 every planned state must keep. A start
    and goal at x = 0 are valid input, yet no pusher sequence is feasible."""
    mass = 0.99975 * 40.0 / 9.81
    text = (MODELS / "square.yaml").read_text().replace("mass_kg: 0.5", f"mass_kg: {mass!r}")
    text = text.replace("start: [0.02, 0.01, 0.0]", "start: [0.0, 0.0, 0.0]")
    text = text.replace("goal: [-0.025, -0.02, 0.1]", "goal: [0.0, 0.01, 0.05]")
    path = tmp_path / "barely_held_square.yaml"
    path.write_text(text.replace("name: square", "name: barely_held_square"))
    return path


def test_no_feasible_pusher_sequence_is_reported_as_infeasible(barely_held_square, tmp_path):
    # One solve, through the command line: exit code 1 and plan_minlp's plan, as written.
    out = tmp_path / "plan.json"
    code = main(["plan", "--scenario", str(barely_held_square), "--method", "minlp", "--steps", "1",
                 "--out", str(out)])
    assert code == 1 and out.exists()
    plan = load_plan(out)
    assert plan["method"] == "minlp" and plan["scenario"]["name"] == "barely_held_square"
    assert plan["status"] == "infeasible" and plan["segments"] == [] and plan["reached"] is False
    assert plan["cost"] is None and plan["objective"] is None


def test_start_where_the_grasp_slips_is_bad_input(tmp_path):
    """At 5 kg, m g = 49 N exceeds the 40 N friction budget: no start is valid (exit 2)."""
    text = (MODELS / "square.yaml").read_text().replace("mass_kg: 0.5", "mass_kg: 5.0")
    path = tmp_path / "heavy_square.yaml"
    path.write_text(text.replace("name: square", "name: heavy_square"))
    from drake_prepush.errors import PrepushError
    with pytest.raises(PrepushError, match="the grasp cannot hold"):
        exact.plan_minlp(load_scenario(path), steps=1)
    assert main(["plan", "--scenario", str(path), "--method", "minlp", "--steps", "1"]) == 2


@pytest.mark.slow
def test_minlp_command_writes_a_plan_that_prepush_check_accepts(tmp_path, capsys):
    out = tmp_path / "minlp.json"
    code = main(["plan", "--scenario", "square", "--method", "minlp", "--steps", "2",
                 "--start", "0.01,0.0,0.0", "--goal", "-0.01,-0.01,0.05", "--out", str(out)])
    printed = capsys.readouterr().out
    assert "method minlp (bnb/snopt)" in printed and "bound" in printed and "(local)" in printed
    assert code in (0, 1)
    assert main(["check", str(out)]) == code   # check exits 1 for a valid plan that misses its goal


def test_bad_exact_solver_is_an_input_error(square):
    from drake_prepush.errors import InputError
    with pytest.raises(InputError, match="expected one of bnb, scip"):
        exact.plan_minlp(square, exact_solver="gurobi")
    assert main(["plan", "--method", "minlp", "--budget", "0"]) == 2


def test_sampled_instances_are_seeded_and_held(square):
    first = sample_instances(square, 4, 3)
    again = sample_instances(square, 4, 3)
    other = sample_instances(square, 4, 4)
    for (a, b), (c, d) in zip(first, again):
        np.testing.assert_array_equal(a, c)
        np.testing.assert_array_equal(b, d)
    assert not np.array_equal(first[0][0], other[0][0])
    longer = sample_instances(square, 9, 3)          # a prefix of a longer run is the same
    assert all((a == c).all() and (b == d).all() for (a, b), (c, d) in zip(first, longer[:4]))
    for start, goal in first:
        for pose in (start, goal):
            assert square.pad_region.contains(pose[None, :2])[0]
            assert abs(pose[2]) <= COMPARE_THETA_RAD


@pytest.mark.slow
def test_non_convex_object_uses_region_binaries():
    scenario = load_scenario("t_shape")
    program = exact.build_exact(scenario, scenario.problem.start, scenario.problem.goal, 3)
    pieces = len(scenario.pad_region.cover)
    assert pieces >= 2 and program.psi.shape == (3, pieces)
    plan = exact.plan_minlp(scenario)
    assert plan["status"] == "locally_optimal"
    assert check_plan(plan).ok
    # Every state of the plan is in some convex piece (Eq. 8).
    for state in plan["states"][1:]:
        inside = [np.all(A @ np.array(state[:2]) <= b + 1e-9) for A, b in scenario.pad_region.cover]
        assert any(inside)


def test_plan_cost_is_infinite_nowhere_and_counts_switches():
    plan = {"weights": {"lambda_s": 0.9, "lambda_theta": 0.1, "lambda_p": 0.1, "lambda_kl": 0.1},
            "goal": [0.0, 0.0, 0.0], "states": [[0.03, 0.04, 0.0], [0.0, 0.04, 0.0], [0.0, 0.0, 0.2]],
            "segments": [{"pusher": 0}, {"pusher": 1}]}
    expected = 0.1 * 0.2 + 0.1 * (0.03 + 0.04) + 0.1 * 1
    assert plan_cost(plan) == pytest.approx(expected)
    assert math.isfinite(plan_cost(plan))


def test_a_plan_seeds_a_feasible_point_of_the_exact_program(square, square_exact_n2):
    """seed_from_plan turns a checked plan into a point that satisfies every constraint of the
    exact program (the rollout, each executed push's force decomposition, idle pushers on the
    limit surface), with the plan's cost up to the solver's smoothing."""
    instance = square_exact_n2(11)
    program = instance.program
    plan = exact.plan_minlp(square, instance.start, instance.goal, steps=2, seed_with_relaxation=False)
    assignment, guess = exact.seed_from_plan(program, plan)
    prog = program.prog
    position = {v.get_id(): i for i, v in enumerate(prog.decision_variables())}
    for variable, value in assignment.items():
        assert guess[position[variable.get_id()]] == value
    assert prog.CheckSatisfied(prog.GetAllConstraints(), guess, 1e-6)
    cost = sum(binding.evaluator().Eval(guess[[position[v.get_id()] for v in binding.variables()]])[0]
               for binding in prog.GetAllCosts())
    assert cost == pytest.approx(plan["cost"], abs=1e-4)


@pytest.mark.parametrize("margin", [plan_model.THETA_MARGIN_RAD, 0.0])
def test_a_minlp_plan_to_a_goal_at_the_theta_limit_meets_the_limit_as_check_tests_it(square, margin, monkeypatch):
    # Without the margin the node solve ends 1.1e-6 rad past the limit here (and the rebuilt rollout
    # with it): the clip at the solver boundary puts it back; with the margin the bound never binds.
    monkeypatch.setattr(plan_model, "THETA_MARGIN_RAD", margin)
    limit = square.problem.theta_limit_rad
    plan = exact.plan_minlp(square, (0.0, 0.0, 0.0), (-0.02, 0.0, limit), budget_s=20)
    thetas = np.abs(np.array(plan["states"])[:, 2])
    assert thetas.max() <= limit and thetas.max() > limit - 1e-5
    report = check_plan(plan)
    assert report.ok, report.failures
    assert plan["reached"]


def test_within_theta_limit_scales_only_a_solver_sized_overshoot(square):
    limit = square.problem.theta_limit_rad
    state = np.array([0.0, 0.0, limit - 1e-3])
    twist = np.array([1e-3, -2e-3, (1e-3 + 1e-9) / 0.5])        # ends 1e-9 rad past the limit
    clipped = exact.within_theta_limit(square, state, twist, 0.5)
    assert abs(state[2] + 0.5 * clipped[2]) <= limit + 1e-15
    np.testing.assert_allclose(clipped / np.linalg.norm(clipped), twist / np.linalg.norm(twist), rtol=1e-12)
    far = np.array([0.0, 0.0, 0.1])                              # 0.049 rad past: left for check to report
    assert np.array_equal(exact.within_theta_limit(square, state, far, 0.5), far)
    inside = np.array([0.0, 0.0, -0.1])
    assert np.array_equal(exact.within_theta_limit(square, state, inside, 0.5), inside)


def test_a_spent_budget_covers_the_relaxation_seed_and_says_so(square):
    # --budget means the same for every method: wall-clock seconds of the whole call, the relaxation
    # that seeds branch-and-bound included; when it runs out the status says so.
    plan = exact.plan_minlp(square, budget_s=0.05)
    assert plan["status"].startswith("budget exhausted: ")
    if plan["segments"]:
        assert check_plan(plan).ok


def test_the_budget_counts_the_build_and_the_seed_on_the_budgets_clock(square, monkeypatch):
    # The program's build and the relaxation seed come out of the budget, read from clock.now (CPU
    # seconds inside cpu_budgets): a bean's 2.4 s build was not counted and a 5 s call took 8.7 CPU s.
    import drake_prepush.nlp as nlp_package

    clock = {"t": 100.0}
    monkeypatch.setattr(exact, "now", lambda: clock["t"])
    built = exact.build_exact

    def slow_build(*args, **kwargs):
        clock["t"] += 3.0
        return built(*args, **kwargs)

    given = {}
    planned = nlp_package.plan_nlp

    def seed(*args, budget_s=None, **kwargs):
        given["seed"] = budget_s
        result = planned(*args, budget_s=budget_s, **kwargs)
        clock["t"] += 1.5
        return result

    solved = exact.solve_exact

    def solve(*args, budget_s=None, **kwargs):
        given["bnb"] = budget_s
        return solved(*args, budget_s=budget_s, **kwargs)

    monkeypatch.setattr(exact, "build_exact", slow_build)
    monkeypatch.setattr(nlp_package, "plan_nlp", seed)
    monkeypatch.setattr(exact, "solve_exact", solve)
    exact.plan_minlp(square, budget_s=10.0)
    assert given == {"seed": pytest.approx(7.0), "bnb": pytest.approx(5.5)}

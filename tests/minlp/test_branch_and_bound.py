"""Branch-and-bound over the binaries of a MathematicalProgram, against exhaustive enumeration."""

import math

import numpy as np
import pytest
from pydrake import symbolic as sym
from pydrake.solvers import MathematicalProgram, SnoptSolver

from drake_prepush.minlp.branch_and_bound import BnbOptions, assignments, branch_and_bound, enumerate_binaries
from drake_prepush.minlp.relaxed import RelaxedProgram
from tests.minlp.programs import one_hot_program

pytestmark = pytest.mark.skipif(not SnoptSolver().available(), reason="SNOPT is not in this Drake build")


def dot(a, b):
    """a . b for object arrays (numpy's matmul warns on Expressions)."""
    return sum(u * v for u, v in zip(a, b))


def mode_selection(seed: int, groups: int = 3, size: int = 4, switching: float = 0.2):
    """One-hot choice of a target per stage; x_g within 0.1 of the chosen target.

    Convex in x for fixed binaries, so each leaf has one optimum and enumeration is exact.
    The switching term sum (1 - p_{g+1} . p_g) makes the relaxation non-convex.
    """
    rng = np.random.default_rng(seed)
    prog = MathematicalProgram()
    p = prog.NewBinaryVariables(groups * size, "p").reshape(groups, size)
    x = prog.NewContinuousVariables(groups, "x")
    prog.AddBoundingBoxConstraint(-2, 2, x)
    targets = rng.uniform(-1.5, 1.5, (groups, size))
    costs = rng.uniform(0, 1, (groups, size))
    for g in range(groups):
        prog.AddLinearEqualityConstraint(np.ones((1, size)), [1.0], p[g])
        prog.AddLinearConstraint(x[g] - dot(p[g], targets[g]) <= 0.1)
        prog.AddLinearConstraint(x[g] - dot(p[g], targets[g]) >= -0.1)
        prog.AddCost(dot(p[g], costs[g]))
    prog.AddCost(sum(sym.sqrt(1 + (x[g] - 1) ** 2) for g in range(groups))
                 + sum(sym.exp(x[g + 1] - x[g]) for g in range(groups - 1)))
    if switching:
        prog.AddCost(switching * sum(1 - dot(p[g + 1], p[g]) for g in range(groups - 1)))
    return prog, p, x, targets, costs


def brute_force_cost(targets, costs, switching, grid=401):
    """Independent reference: all 64 assignments, each a grid search over the x boxes."""
    groups, size = targets.shape
    best = math.inf
    for picks in np.ndindex(*(size,) * groups):
        axes = [np.linspace(targets[g, k] - 0.1, targets[g, k] + 0.1, grid if g == 0 else 21)
                for g, k in enumerate(picks)]
        mesh = np.meshgrid(*axes, indexing="ij")
        value = sum(np.sqrt(1 + (m - 1) ** 2) for m in mesh) + sum(
            np.exp(mesh[g + 1] - mesh[g]) for g in range(groups - 1))
        fixed = sum(costs[g, k] for g, k in enumerate(picks)) + switching * sum(
            picks[g + 1] != picks[g] for g in range(groups - 1))
        best = min(best, float(value.min()) + fixed)
    return best


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("switching", [0.0, 0.2])
def test_matches_exhaustive_enumeration(seed, switching):
    prog, p, x, _, _ = mode_selection(seed, switching=switching)
    tree = branch_and_bound(prog)
    every = enumerate_binaries(prog)
    assert tree.status == "locally_optimal" and every.status == "enumerated"
    assert tree.cost == pytest.approx(every.cost, abs=1e-7)
    np.testing.assert_array_equal(tree.GetSolution(p), every.GetSolution(p))
    assert tree.bound <= tree.cost + 1e-12 and tree.gap == 0.0
    assert tree.bounds_are_local
    # The search must not degenerate into enumeration: 64 leaves, far fewer nodes.
    assert tree.nodes < 64 and tree.leaf_solves < 2 * 64


def test_enumeration_agrees_with_a_grid_search():
    prog, p, x, targets, costs = mode_selection(3, switching=0.2)
    every = enumerate_binaries(prog)
    reference = brute_force_cost(targets, costs, 0.2)
    # The grid over-estimates the continuous minimum by at most its resolution effect.
    assert every.cost <= reference + 1e-9
    assert every.cost == pytest.approx(reference, abs=2e-4)


def test_solution_is_integral_and_feasible():
    prog, p, x, targets, _ = mode_selection(1)
    result = branch_and_bound(prog)
    chosen = result.GetSolution(p)
    assert set(np.unique(chosen)) <= {0.0, 1.0}
    np.testing.assert_array_equal(chosen.sum(axis=1), 1.0)
    xs = result.GetSolution(x)
    selected = (chosen * targets).sum(axis=1)
    assert np.all(np.abs(xs - selected) <= 0.1 + 1e-6)


def test_relaxed_copy_keeps_every_binding_and_boxes_binaries():
    prog, p, x, _, _ = mode_selection(0)
    relaxed = RelaxedProgram(prog)
    assert len(relaxed.binary_index) == p.size
    assert all(v.get_type() == sym.Variable.Type.CONTINUOUS for v in relaxed.prog.decision_variables())
    assert len(relaxed.prog.GetAllConstraints()) == len(prog.GetAllConstraints()) + 1   # + the [0, 1] box
    assert len(relaxed.prog.GetAllCosts()) == len(prog.GetAllCosts())
    assert [list(g) for g in relaxed.groups] == [list(relaxed.position(v) for v in row) for row in p]
    assert sum(1 for _ in assignments(prog)) == 4 ** 3


def test_python_function_constraints_carry_over():
    """Evaluators without a symbolic form (custom gradients) work: they are re-bound, not re-built."""
    prog, b, x = one_hot_program(2, 2, -3, 3)
    # x0 * x1 >= 1 as a Python function; binary b0 rewards x0 + x1 small, b1 x0 - x1.
    prog.AddConstraint(lambda v: np.array([v[0] * v[1]]), [1.0], [np.inf], x)
    prog.AddCost(b[0] * (x[0] + x[1]) + b[1] * (2 + (x[0] - x[1]) ** 2) + 0.1 * (x[0] ** 2 + x[1] ** 2))
    prog.SetInitialGuess(x, [-2.0, -0.5])   # on the branch x < 0 of the hyperbola
    tree = branch_and_bound(prog)
    every = enumerate_binaries(prog)
    assert tree.status == "locally_optimal"
    assert tree.cost == pytest.approx(every.cost, abs=1e-6)
    np.testing.assert_array_equal(tree.GetSolution(b), every.GetSolution(b))
    # b0 at the box corner x = (-3, -3): cost -6 + 1.8 = -4.2 beats b1 (at least 2).
    np.testing.assert_array_equal(tree.GetSolution(b), [1.0, 0.0])
    np.testing.assert_allclose(tree.GetSolution(x), [-3.0, -3.0], atol=1e-6)
    assert tree.cost == pytest.approx(-4.2, abs=1e-6)


def test_infeasible_for_every_assignment():
    prog, b, x = one_hot_program(3, 1)
    prog.AddConstraint(x[0] * x[0] >= 2 + b[0] - b[1])   # |x| <= 1 cannot reach sqrt(1), sqrt(2), sqrt(3)...
    prog.AddLinearConstraint(x[0] >= 0.5 * b[1] + 1.5)   # ... and b1 needs x >= 2
    prog.AddCost(x[0] ** 2)
    result = branch_and_bound(prog)
    assert result.status == "infeasible"
    assert not result.found and math.isinf(result.cost)
    with pytest.raises(ValueError, match="no feasible point"):
        result.GetSolution(x)


def test_node_and_time_limits_report_an_open_search():
    prog, p, x, _, _ = mode_selection(2, groups=4, switching=0.2)
    limited = branch_and_bound(prog, BnbOptions(node_limit=1))
    assert limited.status == "node_limit" and limited.nodes == 1
    # The root's rounding gives an incumbent; the bound is the root relaxation's cost.
    assert limited.found and limited.bound <= limited.cost
    timed = branch_and_bound(prog, BnbOptions(time_limit_s=0.0))
    assert timed.status == "time_limit" and timed.nodes == 0 and not timed.found
    assert math.isinf(timed.gap)


def test_program_without_binaries_is_one_nlp():
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(1, "x")
    prog.AddBoundingBoxConstraint(0, 3, x)
    prog.AddCost((x[0] - 2) ** 2 + 1)
    result = branch_and_bound(prog)
    assert result.status == "locally_optimal" and result.nodes == 1
    assert result.cost == pytest.approx(1.0) and result.GetSolution(x[0]) == pytest.approx(2.0, abs=1e-6)


def test_local_solver_choice_is_checked():
    prog, *_ = mode_selection(0)
    with pytest.raises(ValueError, match="expected one of snopt, ipopt"):
        branch_and_bound(prog, BnbOptions(solver="gurobi"))


def test_seeds_full_and_partial():
    prog, p, x, _, _ = mode_selection(4)
    reference = enumerate_binaries(prog)
    best = reference.GetSolution(p)
    full = {v: float(best[g, k]) for g in range(3) for k in range(4) for v in [p[g, k]]}
    seeded = branch_and_bound(prog, seeds=[full])
    assert seeded.history[0][1] == pytest.approx(reference.cost)   # the first incumbent is the seed's
    assert seeded.cost == pytest.approx(reference.cost)
    partial = {p[0, k]: float(best[0, k]) for k in range(4)}       # a dive: stage 0 fixed, the rest rounded
    dived = branch_and_bound(prog, seeds=[partial])
    assert dived.cost == pytest.approx(reference.cost)
    with pytest.raises(ValueError, match="0 or 1"):
        branch_and_bound(prog, seeds=[{p[0, 0]: 0.5}])


def test_rounding_hook_overrides_where_fixings_allow():
    prog, p, x, _, _ = mode_selection(4)
    reference = enumerate_binaries(prog)
    best = reference.GetSolution(p)
    calls = []

    def propose(get):
        calls.append(get(p[0]))                    # values at the node point are readable
        return {v: float(best[g, k]) for g in range(3) for k in range(4) for v in [p[g, k]]}

    result = branch_and_bound(prog, rounding=propose)
    assert calls and len(calls[0]) == 4
    assert result.history[0][1] == pytest.approx(reference.cost)   # the first leaf is the proposal
    assert result.cost == pytest.approx(reference.cost)


def test_progress_lines_come_from_the_shared_clock(monkeypatch):
    from drake_prepush import clock

    monkeypatch.setattr(clock, "PROGRESS_AFTER_S", 0.0)
    monkeypatch.setattr(clock, "PROGRESS_EVERY_S", 0.0)
    prog, *_ = mode_selection(1)
    lines = []
    tree = branch_and_bound(prog, progress=lines.append)
    assert len(lines) == tree.nodes >= 1
    assert lines[0].startswith("minlp branch-and-bound: node 1, ") and "leaf solves, best cost = " in lines[0]
    assert branch_and_bound(prog).cost == tree.cost      # reporting changes nothing

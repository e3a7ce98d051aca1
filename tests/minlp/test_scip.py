"""Translation of MathematicalPrograms to SCIP, against known global optima."""

import math

import numpy as np
import pytest
from pydrake import symbolic as sym
from pydrake.solvers import MathematicalProgram, SnoptSolver

pytest.importorskip("pyscipopt", reason="SCIP is the optional extra drake_prepush[exact] (pip install pyscipopt)")

from drake_prepush.minlp import scip  # noqa: E402
from drake_prepush.minlp.branch_and_bound import enumerate_binaries  # noqa: E402
from tests.minlp.programs import one_hot_program  # noqa: E402


def test_global_minimum_where_a_local_solver_stops_at_a_local_one():
    # cos(x) + 0.05 x on [0, 4 pi]: minima near pi (global) and 3 pi (local).
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(1, "x")[0]
    prog.AddBoundingBoxConstraint(0, 4 * np.pi, x)
    prog.AddCost(sym.cos(x) + 0.05 * x)
    prog.SetInitialGuess(x, 9.0)
    grid = np.linspace(0, 4 * np.pi, 400001)
    values = np.cos(grid) + 0.05 * grid
    result = scip.solve(prog, time_limit_s=20, relative_gap=1e-7)
    assert result.certified and not result.bounds_are_local
    assert result.GetSolution(x) == pytest.approx(grid[values.argmin()], abs=1e-3)
    assert result.cost == pytest.approx(values.min(), abs=1e-6)
    assert result.bound <= result.cost + 1e-9 and result.gap <= 1e-6
    if SnoptSolver().available():
        local = SnoptSolver().Solve(prog)
        assert local.GetSolution(x) > 2.5 * np.pi   # the local solver is fooled; SCIP is not


def small_minlp():
    """One-hot b, sqrt / abs / exp / log / division / sin / bilinear terms (known optimum below)."""
    prog = MathematicalProgram()
    b = prog.NewBinaryVariables(3, "b")
    y = prog.NewContinuousVariables(2, "y")
    prog.AddBoundingBoxConstraint([0.1, -2], [3, 2], y)
    prog.AddLinearEqualityConstraint(np.ones((1, 3)), [1.0], b)
    prog.AddConstraint(y[0] * y[1] + b[0] <= 1.0)
    prog.AddConstraint(sym.sqrt(y[0]) + abs(y[1]) >= 0.5 + b[2])
    prog.AddCost(sym.exp(-y[0]) + sym.log(1 + y[0]) / y[0] + (y[1] - 1) ** 2 + 0.3 * b[1]
                 + sym.sin(y[1]) * b[0])
    prog.AddCost(2 * b[2] - b[0] + 1.5)      # a linear cost with a constant offset
    prog.SetInitialGuess(y, [1.0, 0.5])
    return prog, b, y


def grid_optimum():
    y0, y1 = np.meshgrid(np.linspace(0.1, 3, 581), np.linspace(-2, 2, 801))
    best = (math.inf, None)
    for k in range(3):
        b = np.eye(3)[k]
        feasible = (y0 * y1 + b[0] <= 1.0) & (np.sqrt(y0) + abs(y1) >= 0.5 + b[2])
        f = (np.exp(-y0) + np.log(1 + y0) / y0 + (y1 - 1) ** 2 + 0.3 * b[1] + np.sin(y1) * b[0]
             + 2 * b[2] - b[0] + 1.5)
        f = np.where(feasible, f, np.inf)
        if f.min() < best[0]:
            best = (float(f.min()), k)
    return best


def test_small_minlp_matches_grid_and_enumeration():
    prog, b, y = small_minlp()
    result = scip.solve(prog, time_limit_s=30, relative_gap=1e-6)
    reference, choice = grid_optimum()
    assert result.certified
    assert np.argmax(result.GetSolution(b)) == choice
    # The grid can only over-estimate the minimum (it samples feasible points).
    assert result.cost <= reference + 1e-6 and result.cost == pytest.approx(reference, abs=1e-3)
    if SnoptSolver().available():
        every = enumerate_binaries(prog)
        assert result.cost == pytest.approx(every.cost, abs=1e-5)


def test_infeasible_program_is_reported():
    prog, b, x = one_hot_program(2, 1)
    prog.AddConstraint(x[0] * x[0] + b[0] >= 2.5)
    prog.AddCost(x[0])
    result = scip.solve(prog, time_limit_s=10)
    assert result.status == "infeasible" and not result.found and not result.certified
    assert math.isinf(result.cost)


def test_refuses_unbounded_variables_by_name():
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2, "x")
    prog.AddBoundingBoxConstraint(-1, 1, x[0])
    prog.AddCost(x[0] ** 2 + x[1] ** 2)
    with pytest.raises(scip.ScipTranslationError, match=r"finite bounds.*x\(1\)"):
        scip.translate(prog)


def test_refuses_python_function_constraints_with_their_description():
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2, "x")
    prog.AddBoundingBoxConstraint(-1, 1, x)
    prog.AddConstraint(lambda v: np.array([v[0] * v[1]]), [0.1], [np.inf], x, description="my custom cone")
    with pytest.raises(scip.ScipTranslationError, match="my custom cone.*no symbolic form"):
        scip.translate(prog)


def test_refuses_unsupported_functions():
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(1, "x")
    prog.AddBoundingBoxConstraint(-1, 1, x)
    prog.AddCost(sym.tanh(x[0]))
    with pytest.raises(scip.ScipTranslationError, match="Tanh"):
        scip.translate(prog)


def test_translation_counts_and_bounds():
    prog, b, y = small_minlp()
    translation = scip.translate(prog)
    lower, upper = scip.variable_bounds(prog)
    np.testing.assert_allclose(lower, [0, 0, 0, 0.1, -2])
    np.testing.assert_allclose(upper, [1, 1, 1, 3, 2])
    assert [v.vtype() for v in translation.scip_variables] == ["BINARY"] * 3 + ["CONTINUOUS"] * 2
    assert translation.nonlinear_constraints == 2
    # The nonlinear cost is split into one epigraph per nonlinear term (0.3 b1 stays linear).
    assert sorted(str(term) for _, term in translation.epigraphs) == [
        "(b(0) * sin(y(1)))", "(log((1 + y(0))) / y(0))", "exp((-1 * y(0)))", "pow((-1 + y(1)), 2)"]
    assert translation.objective_constant == pytest.approx(1.5)


@pytest.mark.slow
@pytest.mark.skipif(not SnoptSolver().available(), reason="the warm start comes from branch-and-bound (SNOPT)")
def test_exact_program_translates_and_scip_keeps_the_warm_start(square_exact_n2):
    """The exact MINLP of the square (N = 2) goes to SCIP as is: every variable is boxed, every
    term symbolic. Warm-started from branch-and-bound, SCIP's incumbent is no worse and its
    bound (global) is below it. (A 1 s budget: SCIP stops on its time limit at 1 s as at 5 s.)"""
    from drake_prepush.minlp import exact

    instance = square_exact_n2(11)
    program, bnb = instance.program, instance.bnb
    translation = scip.translate(program.prog)
    assert len(translation.scip_variables) == program.prog.num_vars()
    assert translation.nonlinear_constraints > 0 and translation.nonlinear_costs > 0
    outcome = exact.solve_exact(program, "scip", budget_s=1.0, warm=bnb.result)
    result = outcome.result
    assert result.found and not result.bounds_are_local
    assert result.cost <= bnb.result.cost + 1e-6
    assert result.bound <= result.cost + 1e-9
    assert outcome.extra["warm_start"] == "bnb"


@pytest.mark.skipif(not SnoptSolver().available(), reason="the warm start comes from branch-and-bound (SNOPT)")
def test_plan_command_with_scip(tmp_path, capsys):
    from drake_prepush.cli import main

    out = tmp_path / "scip.json"
    code = main(["plan", "--method", "minlp", "--exact-solver", "scip", "--steps", "1", "--budget", "5",
                 "--start", "0.01,0.0,0.0", "--goal", "0.0,-0.005,0.02", "--out", str(out)])
    printed = capsys.readouterr().out
    assert code in (0, 1)
    assert "method minlp (scip)" in printed and "(global)" in printed
    assert main(["check", str(out)]) == code   # check exits 1 for a valid plan that misses its goal

"""Global optimisation of a Drake MathematicalProgram with SCIP (optional extra: ``pip install '.[exact]'``).

`translate` walks the program and builds the same problem in SCIP (pyscipopt):

* variables keep their type (binary, integer, continuous) and get the bounds
  of the program's bounding-box constraints (intersected). SCIP's spatial
  branch-and-bound needs a finite box on every variable, so a variable without
  one is refused, by name;
* linear constraints (LinearConstraint, LinearEqualityConstraint) go in as
  linear rows from their A, lower and upper bounds;
* every other constraint and every cost must evaluate symbolically
  (ExpressionConstraint / ExpressionCost via their expressions, quadratic and
  other built-in evaluators via Evaluator.Eval on Variables). The expression
  trees are walked with `Expression.get_kind()` / `Unapply()` and rebuilt from
  SCIP's operators: + * / pow sqrt exp log sin cos abs, constants, variables.
  A Python-function evaluator (custom gradients) has no symbolic form and is
  refused with its description;
* SCIP's objective is linear: linear costs go in directly, each nonlinear cost
  term f (a cost that is a sum is split into its terms) becomes an epigraph
  variable t >= f(x) in the objective.

`solve` then runs SCIP to global optimality (within its gap tolerance) or to
a time limit, and reports the incumbent, SCIP's *global* dual bound and the gap.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.solvers import (BoundingBoxConstraint, LinearConstraint, LinearCost, LinearEqualityConstraint,
                             MathematicalProgram)
from pydrake.symbolic import Expression, ExpressionKind, Variable

from drake_prepush.errors import PrepushError
from drake_prepush.minlp.solution import solution_getter

INSTALL_HINT = "pip install 'drake_prepush[exact]' (or: pip install pyscipopt)"


class ScipTranslationError(PrepushError):
    """The program cannot be handed to SCIP as it is (message says what and why)."""


def _pyscipopt():
    try:
        import pyscipopt
    except ImportError:
        raise PrepushError(f"SCIP is not installed: {INSTALL_HINT}") from None
    return pyscipopt


def available() -> bool:
    """True when pyscipopt imports (the optional `exact` extra is installed)."""
    try:
        import pyscipopt  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass
class Translation:
    """A SCIP model built from a program, with the variable map back to Drake."""

    model: object                      # pyscipopt.Model
    variables: np.ndarray              # original decision variables (Drake order)
    scip_variables: list               # SCIP variable of each, same order
    objective_constant: float          # constant part of the costs (in SCIP's objective offset)
    nonlinear_costs: int
    nonlinear_constraints: int
    epigraphs: list = field(default_factory=list)   # (SCIP variable t, Drake Expression f) with t >= f


def variable_bounds(prog: MathematicalProgram) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) of every decision variable from the bounding-box constraints (intersection)."""
    variables = list(prog.decision_variables())
    index = {v.get_id(): i for i, v in enumerate(variables)}
    lower = np.full(len(variables), -np.inf)
    upper = np.full(len(variables), np.inf)
    for binding in prog.bounding_box_constraints():
        evaluator = binding.evaluator()
        for v, lo, hi in zip(binding.variables(), evaluator.lower_bound(), evaluator.upper_bound()):
            i = index[v.get_id()]
            lower[i] = max(lower[i], lo)
            upper[i] = min(upper[i], hi)
    for i, v in enumerate(variables):
        if v.get_type() == Variable.Type.BINARY:
            lower[i], upper[i] = max(lower[i], 0.0), min(upper[i], 1.0)
    return lower, upper


class _ExpressionBuilder:
    """Rebuilds Drake symbolic expressions with SCIP operators."""

    def __init__(self, ps, scip_of: dict):
        self.ps = ps
        self.scip_of = scip_of     # Variable id -> SCIP variable

    def __call__(self, expression):
        if isinstance(expression, (float, int, np.floating, np.integer)):
            return float(expression)
        if isinstance(expression, Variable):
            return self.variable(expression)
        return self.walk(expression)

    def variable(self, variable: Variable):
        try:
            return self.scip_of[variable.get_id()]
        except KeyError:
            raise ScipTranslationError(
                f"variable {variable.get_name()} appears in an expression but is not a decision variable "
                "of the program") from None

    def walk(self, e: Expression):
        ps = self.ps
        kind = e.get_kind()
        _, args = e.Unapply()
        if kind == ExpressionKind.Constant:
            return float(args[0])
        if kind == ExpressionKind.Var:
            return self.variable(args[0])
        if kind == ExpressionKind.Add:    # args: constant, then terms
            total = float(args[0])
            for term in args[1:]:
                total = total + self.walk(term)
            return total
        if kind == ExpressionKind.Mul:    # args: constant, then factors
            product = float(args[0])
            for factor in args[1:]:
                product = product * self.walk(factor)
            return product
        if kind == ExpressionKind.Div:
            return self.walk(args[0]) / self.walk(args[1])
        if kind == ExpressionKind.Pow:
            base, exponent = args
            if exponent.get_kind() == ExpressionKind.Constant:
                value = float(exponent.Evaluate())
                if value == int(value):
                    return self.walk(base) ** int(value)
                return self.walk(base) ** value
            # x^y = exp(y log x), valid where x > 0 (where a real x^y with variable y is defined).
            return ps.exp(self.walk(exponent) * ps.log(self.walk(base)))
        unary = {
            ExpressionKind.Sqrt: ps.sqrt, ExpressionKind.Exp: ps.exp, ExpressionKind.Log: ps.log,
            ExpressionKind.Sin: ps.sin, ExpressionKind.Cos: ps.cos, ExpressionKind.Abs: abs,
        }
        if kind in unary:
            return unary[kind](self.walk(args[0]))
        raise ScipTranslationError(
            f"SCIP translation supports + * / pow sqrt exp log sin cos abs; this expression uses "
            f"{str(kind).split('.')[-1]}: {_short(e)}")


def _short(value) -> str:
    text = str(value)
    return text if len(text) <= 120 else text[:117] + "..."


def _symbolic(binding, what: str) -> list:
    """The binding's outputs as Expressions of its variables, or a clear refusal."""
    evaluator = binding.evaluator()
    if hasattr(evaluator, "expressions"):          # ExpressionConstraint
        return list(evaluator.expressions())
    if hasattr(evaluator, "expression"):           # ExpressionCost
        return [evaluator.expression()]
    try:
        return list(evaluator.Eval(binding.variables()))
    except Exception as error:  # noqa: BLE001  (pydrake raises RuntimeError/TypeError variants)
        description = evaluator.get_description() or type(evaluator).__name__
        raise ScipTranslationError(
            f"the {what} '{description}' ({type(evaluator).__name__}) has no symbolic form for SCIP "
            f"({str(error).splitlines()[0]}); build the program with symbolic expressions") from None


def _add_rows(model, expressions, lower, upper, name: str) -> None:
    for row, (expr, lo, hi) in enumerate(zip(expressions, lower, upper)):
        if isinstance(expr, float):
            if expr < lo - 1e-9 or expr > hi + 1e-9:
                raise ScipTranslationError(f"constraint {name}[{row}] is the constant {expr}, outside [{lo}, {hi}]")
            continue
        if lo == hi:
            model.addCons(expr == lo, name=f"{name}_{row}_eq")
            continue
        if np.isfinite(lo):
            model.addCons(expr >= lo, name=f"{name}_{row}_lo")
        if np.isfinite(hi):
            model.addCons(expr <= hi, name=f"{name}_{row}_hi")


def translate(prog: MathematicalProgram) -> Translation:
    """Builds the SCIP model of `prog` (see the module docstring). Raises ScipTranslationError."""
    ps = _pyscipopt()
    model = ps.Model()
    variables = np.array(list(prog.decision_variables()))
    lower, upper = variable_bounds(prog)
    unbounded = [v.get_name() for v, lo, hi in zip(variables, lower, upper)
                 if not (np.isfinite(lo) and np.isfinite(hi))]
    if unbounded:
        shown = ", ".join(unbounded[:6]) + (f" and {len(unbounded) - 6} more" if len(unbounded) > 6 else "")
        raise ScipTranslationError(
            f"SCIP needs finite bounds on every variable; no bounding box for {shown}")
    empty = [v.get_name() for v, lo, hi in zip(variables, lower, upper) if lo > hi]
    if empty:
        raise ScipTranslationError(f"the bounding boxes of {', '.join(empty[:6])} are empty (lower > upper)")
    vtype = {Variable.Type.BINARY: "B", Variable.Type.INTEGER: "I", Variable.Type.CONTINUOUS: "C"}
    scip_variables = []
    for v, lo, hi in zip(variables, lower, upper):
        if v.get_type() not in vtype:
            raise ScipTranslationError(f"variable {v.get_name()} has type {v.get_type()}, not supported by SCIP")
        scip_variables.append(model.addVar(name=v.get_name(), vtype=vtype[v.get_type()], lb=lo, ub=hi))
    scip_of = {v.get_id(): s for v, s in zip(variables, scip_variables)}
    build = _ExpressionBuilder(ps, scip_of)

    nonlinear_constraints = 0
    for number, binding in enumerate(prog.GetAllConstraints()):
        evaluator = binding.evaluator()
        name = f"c{number}"
        if isinstance(evaluator, BoundingBoxConstraint):
            continue                                   # already the variable bounds
        if isinstance(evaluator, (LinearConstraint, LinearEqualityConstraint)):
            A = evaluator.GetDenseA()
            xs = [scip_of[v.get_id()] for v in binding.variables()]
            rows = [ps.quicksum(float(a) * x for a, x in zip(A[r], xs) if a != 0.0) for r in range(A.shape[0])]
            rows = [row if not isinstance(row, (int, float)) and len(row.terms) else 0.0 for row in rows]
            _add_rows(model, rows, evaluator.lower_bound(), evaluator.upper_bound(), name)
            continue
        expressions = [build(e) for e in _symbolic(binding, "constraint")]
        _add_rows(model, expressions, evaluator.lower_bound(), evaluator.upper_bound(), name)
        nonlinear_constraints += 1

    objective, constant, nonlinear_costs, epigraphs = _add_costs(ps, model, prog, build, scip_of)
    # pyscipopt turns the constant into SCIP's objective offset: reported values include it.
    model.setObjective(objective + constant, "minimize")
    return Translation(model=model, variables=variables, scip_variables=scip_variables,
                       objective_constant=constant, nonlinear_costs=nonlinear_costs,
                       nonlinear_constraints=nonlinear_constraints, epigraphs=epigraphs)


def _add_costs(ps, model, prog: MathematicalProgram, build, scip_of: dict):
    """(linear objective, constant, number of nonlinear costs, epigraphs) of prog's costs in `model`:
    linear costs as they are, every nonlinear term through an epigraph variable (or a cone)."""
    objective = ps.Expr()
    constant = 0.0
    nonlinear_costs = 0
    epigraphs = []
    for number, binding in enumerate(prog.GetAllCosts()):
        evaluator = binding.evaluator()
        if isinstance(evaluator, LinearCost):
            constant += float(evaluator.b())
            objective = objective + ps.quicksum(
                float(c) * scip_of[v.get_id()] for c, v in zip(evaluator.a(), binding.variables()) if c != 0.0)
            continue
        (expression,) = _symbolic(binding, "cost")
        # A sum is split into one epigraph per nonlinear term: t_i >= f_i(x) for each term lets
        # SCIP recognise each convex piece (e.g. c sqrt(dx^2 + dz^2 + eps^2) <= t is a second-order
        # cone), where one epigraph over the whole sum hides that structure and weakens its bound.
        offset, terms = _separable_terms(expression)
        constant += offset
        for part, (coefficient, base) in enumerate(terms):
            term = coefficient * base
            scaled_root = _scaled_sqrt(coefficient, base)
            value = build(term) if scaled_root is None else None
            if isinstance(value, float):
                constant += value
            elif value is not None and _is_linear(value):
                objective = objective + value
            elif scaled_root is not None:
                # t >= c sqrt(q) with c > 0 as t >= 0 and q <= (t / c)^2: a second-order cone SCIP
                # recognises (as sqrt(q) it would underestimate the concave sqrt by secants).
                coefficient, argument = scaled_root
                epigraph = model.addVar(name=f"cost{number}_{part}", lb=0.0, ub=model.infinity())
                model.addCons(build(argument) - (epigraph * (1.0 / coefficient)) ** 2 <= 0.0,
                              name=f"cost{number}_{part}_cone")
                objective = objective + epigraph
                epigraphs.append((epigraph, term))
                nonlinear_costs += 1
            else:
                # Epigraph: SCIP minimises a linear objective, so minimise t with t >= f(x).
                epigraph = model.addVar(name=f"cost{number}_{part}", lb=-model.infinity(), ub=model.infinity())
                model.addCons(epigraph - value >= 0.0, name=f"cost{number}_{part}_epigraph")
                objective = objective + epigraph
                epigraphs.append((epigraph, term))
                nonlinear_costs += 1
    return objective, constant, nonlinear_costs, epigraphs


def _separable_terms(expression: Expression, coefficient: float = 1.0):
    """(constant, [(c_i, f_i)]) with expression = constant + sum_i c_i f_i, distributing constant
    factors over sums (c * (a + b) -> c a + c b), so each nonlinear term gets its own epigraph."""
    kind = expression.get_kind()
    _, args = expression.Unapply()
    if kind == ExpressionKind.Constant:
        return coefficient * float(args[0]), []
    if kind == ExpressionKind.Add:
        constant, terms = coefficient * float(args[0]), []
        for term in args[1:]:
            c, t = _separable_terms(term, coefficient)
            constant += c
            terms += t
        return constant, terms
    if kind == ExpressionKind.Mul and len(args) == 2:
        return _separable_terms(args[1], coefficient * float(args[0]))
    return 0.0, [(coefficient, expression)]


def _scaled_sqrt(coefficient: float, base: Expression):
    """(c, q) when c * base is c * sqrt(q) with c > 0 and q a polynomial (a smoothed norm's sum
    of squares plus a constant); else None."""
    if coefficient <= 0 or base.get_kind() != ExpressionKind.Sqrt:
        return None
    (argument,) = base.Unapply()[1]
    return (coefficient, argument) if argument.is_polynomial() else None


def _is_linear(value) -> bool:
    """True for a pyscipopt Expr of degree <= 1 (GenExpr, the nonlinear kind, is not an Expr)."""
    import pyscipopt
    return isinstance(value, pyscipopt.Expr) and value.degree() <= 1


@dataclass
class ScipResult:
    """SCIP's answer. `bound` is SCIP's *global* dual bound; status is SCIP's own name
    ("optimal", "timelimit", "infeasible", "gaplimit", ...)."""

    status: str
    cost: float                        # incumbent objective (inf without a feasible solution)
    bound: float                       # global lower bound on the optimum
    gap: float                         # (cost - bound) / max(|cost|, 1e-12); 0 when certified
    nodes: int
    time_s: float
    solution: np.ndarray | None        # values of the original decision variables
    decision_variables: np.ndarray
    bounds_are_local: bool = False
    messages: list = field(default_factory=list)

    @property
    def found(self) -> bool:
        return self.solution is not None

    @property
    def certified(self) -> bool:
        """A global optimum within SCIP's gap tolerance ("gaplimit" is SCIP stopping at limits/gap)."""
        return self.status in ("optimal", "gaplimit")

    def GetSolution(self, variables):
        if self.solution is None:
            raise ValueError(f"SCIP found no feasible point (status {self.status})")
        return solution_getter(self.decision_variables, self.solution)(variables)


def solve(prog: MathematicalProgram, *, time_limit_s: float = 60.0, relative_gap: float = 1e-4,
          threads: int = 1, verbose: bool = False, seed: int = 0) -> ScipResult:
    """Translates and solves `prog` with SCIP; the dual bound is global (spatial branch-and-bound).

    relative_gap: SCIP's limits/gap (stop once (cost - bound)/|cost| is below it).
    The program's initial guess, when complete and feasible, is offered to SCIP as
    a starting solution.
    """
    start = time.perf_counter()
    translation = translate(prog)
    model = translation.model
    if not verbose:
        model.hideOutput()
    model.setParam("limits/time", float(max(time_limit_s - (time.perf_counter() - start), 1.0)))
    model.setParam("limits/gap", float(relative_gap))
    model.setParam("randomization/randomseedshift", int(seed))
    if threads > 1:
        model.setParam("parallel/maxnthreads", int(threads))
    messages = _offer_initial_guess(prog, translation)
    model.optimize()
    status = model.getStatus()
    has_solution = model.getNSols() > 0
    if has_solution:
        best = model.getBestSol()
        values = np.array([model.getSolVal(best, v) for v in translation.scip_variables])
        cost = float(model.getSolObjVal(best))
    else:
        values, cost = None, math.inf
    bound = float(model.getDualbound()) if status != "infeasible" else math.inf
    if has_solution and math.isfinite(bound):
        gap = max(0.0, cost - bound) / max(abs(cost), 1e-12)
    else:
        gap = math.inf
    return ScipResult(status=status, cost=cost, bound=bound, gap=gap, nodes=int(model.getNNodes()),
                      time_s=time.perf_counter() - start, solution=values,
                      decision_variables=translation.variables, messages=messages)


def _offer_initial_guess(prog: MathematicalProgram, translation: Translation) -> list:
    """Hands the program's initial guess to SCIP as a starting solution.

    A complete guess (e.g. a branch-and-bound incumbent) also gets values for the
    epigraph variables (each cost evaluated at the guess), so SCIP can accept it as
    a primal solution outright; otherwise SCIP treats it as a partial solution and
    tries to complete it. SCIP checks it either way: an infeasible guess is dropped.
    """
    guess = np.asarray(prog.GetInitialGuess(translation.variables), dtype=float).reshape(-1)
    if np.all(np.isnan(guess)):
        return []
    model = translation.model
    solution = model.createPartialSol()
    for v, value in zip(translation.scip_variables, guess):
        if np.isfinite(value):
            if v.vtype() in ("BINARY", "INTEGER"):
                value = round(value)
            model.setSolVal(solution, v, float(min(max(value, v.getLbOriginal()), v.getUbOriginal())))
    complete = bool(np.all(np.isfinite(guess)))
    if complete:
        environment = {v: float(x) for v, x in zip(translation.variables, guess)}
        for epigraph, term in translation.epigraphs:
            model.setSolVal(solution, epigraph, float(term.Evaluate(environment)) + 1e-9)
    model.addSol(solution)
    return [f"offered the program's initial guess as a {'complete' if complete else 'partial'} solution"]

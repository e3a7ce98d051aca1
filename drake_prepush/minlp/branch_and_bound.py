"""Best-first branch-and-bound over the binary variables of any Drake MathematicalProgram.

Each node relaxes the binaries to [0, 1], fixes the branching decisions made
so far with bounding boxes, and solves the resulting *continuous* program with
a local NLP solver (SNOPT by default, warm-started from the parent's solution).
Incumbents come from rounding node solutions (argmax within one-hot groups,
nearest integer elsewhere) and re-solving with every binary fixed; a node is
pruned when its relaxed cost cannot beat the incumbent.

**The bounds are local.** The node programs are non-convex (bilinear dynamics,
curved motion cones), so a node's "bound" is the cost of a *local* optimum of
its relaxation, not a certified lower bound: pruning by bound and by
"infeasible" can discard the global optimum, and a gap of 0 means "no open
node looks better from where the local solver landed", not a certificate.
`BnbResult.bounds_are_local` says so, and a closed tree is reported as
status "locally_optimal", never "optimal"; `drake_prepush.minlp.scip` gives a global
certificate for small programs. Leaf solves are local as well: a leaf's cost
is the best local optimum found from its warm starts.

Heuristics a caller can add (`branch_and_bound` arguments): `seeds`, binary
assignments tried before the root; `root_starts`, more initial guesses of the
root relaxation; `rounding`, a problem-specific rounding of node points.

The program is never modified: `RelaxedProgram` builds a continuous copy with
one new variable per original decision variable and re-binds every original
constraint and cost evaluator to the copies, so any evaluator type (linear,
symbolic expression, Python function with its own gradient) carries over.
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.solvers import MathematicalProgram, MathematicalProgramResult, SolutionResult, SolverOptions
from pydrake.symbolic import Variable

from drake_prepush.clock import Clock, now
from drake_prepush.minlp.relaxed import RelaxedProgram, make_solver
from drake_prepush.minlp.solution import solution_getter

# Solution results that mean "this node has no feasible point the solver could find".
_INFEASIBLE = (SolutionResult.kInfeasibleConstraints, SolutionResult.kInfeasibleOrUnbounded)


@dataclass(frozen=True)
class BnbOptions:
    """Limits and tolerances of the search. Costs are in the program's units."""

    solver: str = "snopt"                 # local NLP solver of the node problems: snopt or ipopt
    solver_options: SolverOptions | None = None
    node_limit: int = 1000                # node relaxations solved (leaf solves not counted)
    time_limit_s: float = 60.0            # s, wall clock
    absolute_gap: float = 1e-9            # stop when incumbent - bound <= this ...
    relative_gap: float = 1e-6            # ... or <= this * |incumbent|
    integrality_tol: float = 1e-6         # a binary within this of 0 or 1 counts as integral
    feasibility_tol: float = 1e-6         # constraint tolerance of a leaf point the solver left at its iteration limit
    leaf_starts: str = "both"             # leaf re-solve warm starts: "node", "program" or "both"
    leaf_retries: int = 2                 # re-solves of a cached leaf from cheaper node points (see _Search.leaf)


@dataclass
class BnbResult:
    """What the search found.

    status: "locally_optimal" (tree closed within the gap, but under local bounds: see the module doc),
    "node_limit" / "time_limit" (stopped early; `cost` is the best incumbent if any),
    "infeasible" (tree closed, no node feasible for the local solver).
    `bound` is the smallest relaxed cost among open nodes (or the incumbent when
    the tree closed); it is a local bound. `binaries` holds the incumbent's
    binary values (original order of `binary_variables`).
    """

    status: str
    cost: float
    bound: float
    gap: float
    nodes: int
    leaf_solves: int
    time_s: float
    solution: np.ndarray | None           # values of original.decision_variables(), or None
    binaries: np.ndarray | None
    binary_variables: np.ndarray
    decision_variables: np.ndarray
    bounds_are_local: bool = True
    unreliable_nodes: int = 0             # node solves that failed for a reason other than infeasibility
    errors: list = field(default_factory=list)    # first line of each solver exception
    history: list = field(default_factory=list)   # (time_s, incumbent cost) each time it improved

    @property
    def found(self) -> bool:
        return self.solution is not None

    def GetSolution(self, variables):
        """Values of original variables (a Variable or an array of them) at the incumbent."""
        if self.solution is None:
            raise ValueError(f"branch-and-bound found no feasible point (status {self.status})")
        return solution_getter(self.decision_variables, self.solution)(variables)


@dataclass(order=True)
class _Node:
    bound: float
    tie: tuple
    lower: np.ndarray = field(compare=False)
    upper: np.ndarray = field(compare=False)
    warm: np.ndarray = field(compare=False)


class _Getter:
    """Values of original variables or expressions of them at a point of the relaxed program."""

    def __init__(self, relaxed: RelaxedProgram, values: np.ndarray):
        self.relaxed, self.values = relaxed, values
        self._environment = None

    def __call__(self, item):
        if isinstance(item, Variable):
            return float(self.values[self.relaxed.position(item)])
        if isinstance(item, np.ndarray):
            return np.vectorize(self, otypes=[float])(item)
        if self._environment is None:
            originals = self.relaxed.original.decision_variables()
            self._environment = {v: float(x) for v, x in zip(originals, self.values)}
        return float(item.Evaluate(self._environment)) if hasattr(item, "Evaluate") else float(item)


class _Search:
    def __init__(self, prog: MathematicalProgram, options: BnbOptions, rounding=None):
        self.options = options
        self.rounding = rounding
        self.relaxed = RelaxedProgram(prog)
        self.solver = make_solver(options.solver)
        self.solver_options = options.solver_options
        self.leaf_cache: dict = {}
        self.leaf_retries: dict = {}
        self.leaf_solves = 0
        self.unreliable = 0
        self.errors: list = []
        self.best_cost = math.inf
        self.best_x: np.ndarray | None = None
        self.history: list = []
        self.start = now()

    def elapsed(self) -> float:
        return now() - self.start

    def solve(self, lower, upper, warm) -> MathematicalProgramResult | None:
        """Solves the node program; None when the solver raised (e.g. NaN in an evaluator)."""
        self.relaxed.set_binary_bounds(lower, upper)
        guess = np.array(warm, dtype=float)
        b = self.relaxed.binary_index
        guess[b] = np.clip(guess[b], lower, upper)
        try:
            return self.solver.Solve(self.relaxed.prog, guess, self.solver_options)
        except RuntimeError as error:
            self.errors.append(str(error).splitlines()[0])
            return None

    def round(self, values: np.ndarray, lower, upper) -> np.ndarray:
        """Binary values (binary order): argmax within one-hot groups, nearest elsewhere, then the
        caller's `rounding` overrides where they respect the node's fixings."""
        b = self.relaxed.binary_index
        out = np.clip(np.round(values[b]), lower, upper)
        where = {int(p): j for j, p in enumerate(b)}
        for group in self.relaxed.groups:
            slots = np.array([where[int(p)] for p in group])
            allowed = upper[slots] > 0.5
            scores = np.where(allowed, values[group], -np.inf)
            chosen = slots[int(np.argmax(scores))]
            out[slots] = 0.0
            out[chosen] = 1.0
        if self.rounding is not None:
            where_variable = {int(p): j for j, p in enumerate(b)}
            overrides = self.rounding(_Getter(self.relaxed, values))
            proposal = out.copy()
            for variable, value in dict(overrides).items():
                proposal[where_variable[self.relaxed.position(variable)]] = float(value)
            if np.all((proposal >= lower) & (proposal <= upper)):
                out = proposal
        return out

    def leaf(self, assignment: np.ndarray, warm: np.ndarray, extra_starts=(), warm_cost: float = math.inf) -> float:
        """Solves the program with every binary fixed; updates the incumbent; returns its cost (inf if infeasible).

        Leaves are cached by assignment. A cached leaf is solved again only from a node
        solution whose relaxed cost (`warm_cost`) is below the leaf's known cost: the leaf
        solve is local too, and such a node point suggests a better local optimum nearby.
        """
        key = tuple(int(v) for v in assignment)
        if key in self.leaf_cache:
            known = self.leaf_cache[key]
            tolerance = max(self.options.absolute_gap, self.options.relative_gap * abs(known))
            if not (warm_cost < known - tolerance) or self.leaf_retries.get(key, 0) >= self.options.leaf_retries:
                return known
            self.leaf_retries[key] = self.leaf_retries.get(key, 0) + 1
            starts = [warm]
        else:
            starts = {"node": [warm], "program": [self.relaxed.initial_guess],
                      "both": [warm, self.relaxed.initial_guess]}[self.options.leaf_starts] + list(extra_starts)
        unique = []
        for start in starts:
            if not any(np.array_equal(start, other) for other in unique):
                unique.append(start)
        starts = unique
        best_cost, best_x = math.inf, None
        for start in starts:
            result = self.solve(assignment, assignment, start)
            self.leaf_solves += 1
            if result is None:
                continue
            x = result.GetSolution(self.relaxed.variables)
            # A leaf only has to be feasible to be an incumbent: a point the solver returned
            # at its iteration limit counts if it satisfies every constraint.
            usable = result.is_success() or (
                result.get_solution_result() == SolutionResult.kIterationLimit
                and self.relaxed.prog.CheckSatisfied(self.relaxed.prog.GetAllConstraints(), x,
                                                     self.options.feasibility_tol))
            if usable and result.get_optimal_cost() < best_cost:
                best_cost, best_x = result.get_optimal_cost(), x
        self.leaf_cache[key] = min(best_cost, self.leaf_cache.get(key, math.inf))
        if best_x is not None and best_cost < self.best_cost:
            best_x = best_x.copy()
            best_x[self.relaxed.binary_index] = assignment
            self.best_cost, self.best_x = best_cost, best_x
            self.history.append((self.elapsed(), best_cost))
        return self.leaf_cache[key]

    def closed(self, bound: float) -> bool:
        """True when a node with this relaxed cost cannot improve the incumbent by more than the gap."""
        if not math.isfinite(self.best_cost):
            return False
        tolerance = max(self.options.absolute_gap, self.options.relative_gap * abs(self.best_cost))
        return bound >= self.best_cost - tolerance


def branch_and_bound(prog: MathematicalProgram, options: BnbOptions | None = None,
                     root_starts=(), seeds=(), rounding=None, progress=None) -> BnbResult:
    """Minimises `prog` over its binary variables by best-first branch-and-bound (local node solves).

    The program's initial guess (continuous and binary) warm-starts the root.
    root_starts: further initial guesses (values of prog.decision_variables()) from
    which the root relaxation is also solved. Because node solves are local, one
    root solve can land in a poor local optimum whose cost then (wrongly) prunes the
    tree; every root solution's rounding becomes an incumbent candidate, the best
    root solution is branched on, and the root bound is the smallest root cost.
    seeds: binary assignments, each a mapping {binary Variable: 0 or 1} or a pair
    (mapping, initial guess of prog.decision_variables()) to warm-start it, tried before the
    root (a problem-specific primal heuristic; a good incumbent early prunes most of
    the tree). A seed that covers every binary is solved as a leaf; a partial one is a
    dive: the other binaries are relaxed, the solution rounded and that leaf solved.
    rounding: optional problem-specific rounding, called with a getter of values at a
    node point (`get(variable or expression or array)`); it returns {binary Variable:
    0 or 1} overrides of the default rounding (used where they respect the node's fixings).
    progress: None (silent) or a callable given a line past about 2 s, then every 2 s (node, leaf
    solves, best cost, elapsed: `drake_prepush.clock.Clock`, the NLP search's reporter).
    See the module docstring for what the bound means.
    """
    options = options or BnbOptions()
    search = _Search(prog, options, rounding)
    clock = Clock(options.time_limit_s, progress, "minlp branch-and-bound")
    relaxed = search.relaxed
    count = len(relaxed.binary_index)
    counter = itertools.count()
    open_nodes: list[_Node] = []
    heapq.heappush(open_nodes, _Node(-math.inf, (0, next(counter)), np.zeros(count), np.ones(count),
                                     relaxed.initial_guess.copy()))
    _try_seeds(search, seeds)
    nodes = 0
    status = None
    while open_nodes:
        if nodes >= options.node_limit:
            status = "node_limit"
            break
        if search.elapsed() >= options.time_limit_s:
            status = "time_limit"
            break
        node = heapq.heappop(open_nodes)
        if search.closed(node.bound):
            continue
        nodes += 1
        clock.report(f"node {nodes}", search.leaf_solves, search.best_cost, measure="cost", counted="leaf solves")
        if count and np.all(node.lower == node.upper):
            search.leaf(node.lower, node.warm)
            continue
        starts = [node.warm]
        if nodes == 1:   # the root is popped first
            # From the incumbent (when seeds gave one) the local solver can only go down, so the
            # root's local bound is at most the incumbent's cost instead of a poor local optimum's.
            starts += list(root_starts) + ([search.best_x.copy()] if search.best_x is not None else [])
        for child in _expand(search, node, starts, counter):
            heapq.heappush(open_nodes, child)
    return _result(prog, search, open_nodes, nodes, status)


def _try_seeds(search: "_Search", seeds) -> None:
    """Solves the seeds of `branch_and_bound` before the root: full ones as leaves, partial ones as dives."""
    relaxed = search.relaxed
    b = relaxed.binary_index
    count = len(b)
    for seed in seeds:
        if search.elapsed() >= search.options.time_limit_s:
            break
        seed, start = seed if isinstance(seed, tuple) else (seed, relaxed.initial_guess)
        start = np.asarray(start, dtype=float)
        values = np.full(count, np.nan)
        for variable, value in dict(seed).items():
            values[np.flatnonzero(b == relaxed.position(variable))[0]] = float(value)
        given = ~np.isnan(values)
        if not np.all((values[given] == 0.0) | (values[given] == 1.0)):
            raise ValueError("a seed must give binary variables the value 0 or 1")
        if np.all(given):
            search.leaf(values, start)
            continue
        # A partial seed is a dive: relax the binaries it leaves free, round, solve the leaf.
        lower, upper = np.where(given, values, 0.0), np.where(given, values, 1.0)
        result = search.solve(lower, upper, start)
        if result is not None and result.get_solution_result() not in _INFEASIBLE:
            x = result.GetSolution(relaxed.variables)
            search.leaf(search.round(x, lower, upper), x,
                        warm_cost=result.get_optimal_cost() if result.is_success() else math.inf)


def _expand(search: "_Search", node: "_Node", starts: list, counter) -> list:
    """Solves a node's relaxation from each start, offers its roundings as incumbents, and returns its
    two children (most fractional binary fixed), or none when it is pruned or integral."""
    b = search.relaxed.binary_index
    variables = search.relaxed.variables
    solved, failed, infeasible = [], [], 0
    for start in starts:
        result = search.solve(node.lower, node.upper, start)
        if result is not None and result.get_solution_result() in _INFEASIBLE:
            infeasible += 1
        elif result is not None and result.is_success():
            solved.append((result.get_optimal_cost(), result.GetSolution(variables)))
        else:
            failed.append(result.GetSolution(variables) if result is not None else start.copy())
    if not solved and infeasible == len(starts):
        return []   # locally infeasible: pruned (a local verdict, like the bound)
    if solved:
        cost, x = min(solved, key=lambda item: item[0])
        bound = max(node.bound, cost)
    else:
        # Iteration limit, solver error...: keep the parent's bound and branch anyway.
        search.unreliable += 1
        x = failed[0]
        x[b] = np.clip(x[b], node.lower, node.upper)
        bound = node.bound
        cost = math.inf
    if len(b) == 0:
        if cost < search.best_cost:
            search.best_cost, search.best_x = cost, x.copy()
            search.history.append((search.elapsed(), cost))
        return []
    # Incumbents from rounding (an integral solution rounds to itself).
    for value, candidate in sorted(solved, key=lambda item: item[0]):
        search.leaf(search.round(candidate, node.lower, node.upper), candidate, warm_cost=value)
    if not solved:
        search.leaf(search.round(x, node.lower, node.upper), x)
    if search.closed(bound):
        return []
    values = x[b]
    free = node.lower < node.upper
    fractionality = np.where(free, np.minimum(values - node.lower, node.upper - values), -1.0)
    if fractionality.max() <= search.options.integrality_tol:
        return []   # integral at a local optimum of the node: its rounding leaf covers it
    j = int(np.argmax(np.where(free, 0.5 - np.abs(values - 0.5), -1.0)))   # most fractional
    depth = -int(np.sum(~free)) - 1
    children = []
    for value in ((1.0, 0.0) if values[j] >= 0.5 else (0.0, 1.0)):
        lower, upper = node.lower.copy(), node.upper.copy()
        lower[j] = upper[j] = value
        # Ties (equal bounds) go deeper first, and to the child the relaxation leans to.
        children.append(_Node(bound, (depth, next(counter)), lower, upper, x))
    return children


def _result(prog: MathematicalProgram, search: "_Search", open_nodes: list, nodes: int,
            status: str | None) -> BnbResult:
    """The BnbResult of a finished search: status, incumbent, bound over the nodes left open, gap."""
    b = search.relaxed.binary_index
    found = search.best_x is not None
    if status is None:
        status = "locally_optimal" if found else "infeasible"
    open_bounds = [n.bound for n in open_nodes if not search.closed(n.bound)]
    if status == "locally_optimal":
        bound = search.best_cost
    elif open_bounds:
        bound = min(open_bounds)
        bound = min(bound, search.best_cost) if found else bound
    else:
        bound = search.best_cost if found else math.inf
    cost = search.best_cost if found else math.inf
    gap = _gap(cost, bound)
    binaries = search.best_x[b] if found else None
    originals = np.array(list(prog.decision_variables()))
    return BnbResult(status=status, cost=float(cost), bound=float(bound), gap=gap, nodes=nodes,
                     leaf_solves=search.leaf_solves, time_s=search.elapsed(), solution=search.best_x,
                     binaries=binaries, binary_variables=originals[b], decision_variables=originals,
                     unreliable_nodes=search.unreliable, errors=search.errors, history=search.history)


def _gap(cost: float, bound: float) -> float:
    """(cost - bound) / max(|cost|, 1e-12); inf without an incumbent or a finite bound; 0 when closed."""
    if not (math.isfinite(cost) and math.isfinite(bound)):
        return math.inf
    return max(0.0, cost - bound) / max(abs(cost), 1e-12)


def assignments(prog: MathematicalProgram):
    """Every binary assignment consistent with the one-hot groups (binary order), for enumeration."""
    relaxed = RelaxedProgram(prog)
    b = relaxed.binary_index
    where = {int(p): j for j, p in enumerate(b)}
    grouped = {where[int(p)] for g in relaxed.groups for p in g}
    loose = [j for j in range(len(b)) if j not in grouped]
    choices = [[where[int(p)] for p in g] for g in relaxed.groups]
    for picks in itertools.product(*choices):
        for bits in itertools.product((0.0, 1.0), repeat=len(loose)):
            values = np.zeros(len(b))
            values[list(picks)] = 1.0
            values[loose] = bits
            yield values


def enumerate_binaries(prog: MathematicalProgram, options: BnbOptions | None = None, starts=()) -> BnbResult:
    """Solves the continuous program for every binary assignment (the exhaustive reference).

    Each leaf is solved from the program's initial guess and from every one of
    `starts` (values of prog.decision_variables()); the best local optimum counts.
    Honest but exponential.
    """
    options = options or BnbOptions()
    search = _Search(prog, options)
    complete = True
    for values in assignments(prog):
        if search.elapsed() >= options.time_limit_s:
            complete = False
            break
        search.leaf(values, search.relaxed.initial_guess, starts)
    found = search.best_x is not None
    status = ("enumerated" if found else "infeasible") if complete else "time_limit"
    b = search.relaxed.binary_index
    originals = np.array(list(prog.decision_variables()))
    cost = search.best_cost if found else math.inf
    return BnbResult(status=status, cost=float(cost), bound=float(cost), gap=0.0 if found else math.inf,
                     nodes=len(search.leaf_cache), leaf_solves=search.leaf_solves, time_s=search.elapsed(),
                     solution=search.best_x, binaries=search.best_x[b] if found else None,
                     binary_variables=originals[b], decision_variables=originals,
                     unreliable_nodes=0, errors=search.errors, history=search.history)

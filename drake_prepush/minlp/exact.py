"""The exact mixed-integer program of [P] Eq. 6-8, solved by branch-and-bound or SCIP, as a plan.

The program comes from the SAME builder as the relaxation
(`formulation.build_program` with ``integer=True``), so the two share every
variable, constraint and cost term that they have in common:

* p_n^m binary with sum_m p_n^m = 1 (Eq. 6e-6f); the twist of every pusher,
  active or not, stays in its exact motion cone (Eq. 6b for every m: an
  inactive pusher satisfies it with speed 0);
* the cost is Eq. 6a: the goal distance and path length of the relaxation
  (the entropy term vanishes for binary p) plus lambda_kl * (number of pusher
  switches), the exact counterpart of the KL term;
* containment: for a convex object the exact half-planes (Eq. 7); for a
  non-convex one, binary region variables psi_{l,n} (sum_l psi_{l,n} = 1) with
  big-M containment over the overlapping convex pieces `Region.cover` (Eq. 8; the builder's
  ``region="binary"``). Why big-M and not the printed bilinear
  psi_l (A_l p - b_l) <= 0: for binary psi both are the same set, but big-M is
  linear in (p, psi), so the continuous relaxation a branch-and-bound node
  solves is a polytope in (p, psi) rather than a non-convex bilinear set, and
  SCIP needs no spatial branching on the products. M is the largest violation
  of each half-plane over the pad region's bounding box (every piece lies in
  it), so it is finite and as tight as that box allows; with such an M the
  big-M relaxation is the McCormick relaxation of the bilinear form.

Costs of plans from different methods are compared with `plan_cost`, which
evaluates Eq. 6a exactly (no smoothing) on a plan's rounded rollout, so the
relaxation's rounded plan and the exact plan are measured with one ruler.

Solvers:

* ``bnb``: `branch_and_bound.branch_and_bound` with SNOPT node solves. Its
  bounds are LOCAL (node problems are non-convex); `extra["bounds_are_local"]`
  in the plan says so.
* ``scip``: `scip.solve` on the same program, a global optimum or a gap.
  SCIP needs a finite box on every variable; the states P_1..P_N get the pad
  region's bounding box (implied by the constraints) and the theta limit less
  THETA_MARGIN_RAD, so that the written plan meets the limit exactly.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from drake_prepush import mechanics
from drake_prepush import nlp as formulation
from drake_prepush.clock import now
from drake_prepush.files import quote
from drake_prepush.minlp.branch_and_bound import BnbOptions, BnbResult, branch_and_bound
from drake_prepush.minlp.solution import solution_getter
from drake_prepush.errors import InputError
from drake_prepush.nlp import Options, Program, build_program
from drake_prepush.plan import BUDGET_STATUS, budget_status, make_plan, plan_cost, problem
from drake_prepush.plan.model import THETA_CLIP_RAD, THETA_MARGIN_RAD, theta_bound, within_theta_limit  # noqa: F401 (re-exported)
from drake_prepush.scenario import Scenario

EXACT_SOLVERS = ("bnb", "scip")


def exact_options(scenario: Scenario, steps: int, variables: str = "xi-p-P-T",
                  base: Options | None = None) -> Options:
    """Builder options of the exact program: integer p and, for non-convex objects, binary regions."""
    # SCIP needs the builder's symbolic cone (expressions; a Python evaluator has none), as Options() builds it.
    options = replace(base or Options(), variables=variables, num_steps=int(steps), integer=True, pushers=None)
    if not scenario.pad_region.is_convex:
        options = replace(options, region="binary")
    return options


def build_exact(scenario: Scenario, start, goal, steps: int, variables: str = "xi-p-P-T",
                base: Options | None = None) -> Program:
    """The MINLP of Eq. 6-8 for one problem, with state bounds for SCIP and the paper's initial guess."""
    from drake_prepush.nlp import initial_guess

    program = build_program(scenario, start, goal, exact_options(scenario, steps, variables, base))
    add_state_bounds(program)
    initial_guess(program, start, goal)
    return program


def add_state_bounds(program: Program) -> None:
    """Bounding boxes on the state variables P_1..P_N (transcription only): the pad region's box and
    the theta limit less THETA_MARGIN_RAD. The box is implied by the containment constraints; SCIP
    needs it explicitly."""
    if not program.options.transcription:
        return
    x0, z0, x1, z1 = program.scenario.pad_region.bounds
    limit = theta_bound(program.scenario)
    states = np.asarray(program.P[1:])
    lower = np.tile([x0, z0, -limit], len(states))
    upper = np.tile([x1, z1, limit], len(states))
    program.prog.AddBoundingBoxConstraint(lower, upper, states.reshape(-1))


def _solution_arrays(program: Program, get) -> dict:
    """p, lam, speed, T at a solution given `get(variables) -> values` (binaries rounded)."""
    p = np.rint(get(program.p)).astype(float)
    speed = None if program.speed is None else get(program.speed)
    T = float(program.T) if isinstance(program.T, float) else float(get(program.T))
    return {"p": p, "lam": program.lam_values(get), "speed": speed, "T": T}


def plan_from(program: Program, arrays: dict, start, goal, *, solver: str, status: str, time_s: float,
               extra: dict) -> dict:
    """The executed plan of a binary solution: rebuild each twist at its rolled-out state, then check."""
    from drake_prepush.nlp import rounded_rollout

    scenario, steps = program.scenario, program.num_steps
    pushers = np.argmax(arrays["p"], axis=1)
    rows = np.arange(steps)
    lam = arrays["lam"][rows, pushers]
    speeds = None if arrays["speed"] is None else arrays["speed"][rows, pushers]
    durations = np.full(steps, arrays["T"] / steps)
    twists = []
    state = np.asarray(start, dtype=float)
    for n in range(steps):   # one segment at a time: each twist is rebuilt at the state the clipped plan reaches
        twist = rounded_rollout(scenario, state, pushers[n:n + 1], lam[n:n + 1],
                                None if speeds is None else speeds[n:n + 1], durations[n:n + 1],
                                program.options.cone)[0][0]
        twists.append(within_theta_limit(scenario, state, twist, durations[n]))
        state = state + durations[n] * twists[-1]
    plan = make_plan(scenario, start, goal, method="minlp", solver=solver, status=status, solve_time_s=time_s,
                     pushers=pushers, twists=twists, durations=durations,
                     extra={**extra, "horizon_s": float(arrays["T"]), "variables": program.options.variables})
    plan["cost"] = plan_cost(plan)
    return plan


def _no_plan(scenario: Scenario, start, goal, *, solver: str, status: str, time_s: float, extra: dict) -> dict:
    """An honest empty plan (no segment) for an instance without a feasible pusher sequence."""
    plan = make_plan(scenario, start, goal, method="minlp", solver=solver, status=status, solve_time_s=time_s,
                     pushers=[], twists=np.zeros((0, 3)), durations=np.zeros(0), extra=extra)
    plan["cost"] = None   # JSON has no inf: no feasible sequence found
    return plan


# Node and leaf solves (set here, not inherited from the relaxation's defaults, which are tuned
# for its own job). Optimality 1e-4 is ample for costs compared to 1%. SNOPT's default budget
# of 5000 total minor iterations stops many leaves (fixed pushers) far from feasible (violations
# ~1e-3) where 50000 lets the same solves converge in a few tenths of a second; a leaf that
# fails can cost the branch-and-bound its incumbent.
NODE_OPTIMALITY_TOL = 1e-4
NODE_FEASIBILITY_TOL = 1e-7
NODE_MAJOR_ITERATIONS = 500
NODE_MINOR_ITERATIONS = 50000


def solver_settings(solver: str = "snopt"):
    """SolverOptions of the node and leaf solves (see the NODE_* constants)."""
    from drake_prepush.nlp import SolverSettings

    return SolverSettings(solver=solver, optimality_tol=NODE_OPTIMALITY_TOL, feasibility_tol=NODE_FEASIBILITY_TOL,
                          major_iterations=NODE_MAJOR_ITERATIONS,
                          minor_iterations=NODE_MINOR_ITERATIONS).drake_options()[1]


@dataclass
class ExactSolve:
    """One exact solve: the solver's result, the plan extras and the binary solution arrays."""

    status: str
    solver: str                 # "bnb/snopt", "scip", ...
    found: bool
    time_s: float               # wall clock, s
    cpu_s: float                # process CPU time, s (comparable on a loaded machine)
    extra: dict
    arrays: dict | None         # p, lam, speed, T (see _solution_arrays), None without a solution
    result: object              # BnbResult or ScipResult


def solve_exact(program: Program, exact_solver: str = "bnb", *, solver: str = "snopt", budget_s: float = 60.0,
                node_limit: int = 1000, relative_gap: float = 1e-4, seed: int = 0,
                warm: BnbResult | None = None, warm_plans=(), progress=None) -> ExactSolve:
    """Solves a built exact program by branch-and-bound or SCIP.

    SCIP alone rarely finds a feasible point of this program within a minute (its
    equality constraints are non-convex), so it starts from a branch-and-bound
    incumbent: `warm` if given, else a fresh branch-and-bound run (its time is
    counted). SCIP's incumbent is then never worse, and its dual bound is global.
    warm_plans: plans (e.g. the relaxation's rounded plan) whose pusher sequence and
    rollout seed branch-and-bound: a feasible plan of the exact program is an
    incumbent candidate, so the result is never worse than it (up to the leaf solve).
    """
    if exact_solver not in EXACT_SOLVERS:
        raise InputError(f"exact solver {quote(exact_solver)}: expected one of {', '.join(EXACT_SOLVERS)}")
    began, began_cpu = time.perf_counter(), time.process_time()
    if exact_solver == "bnb" or warm is None:
        bnb = branch_and_bound(program.prog, BnbOptions(
            solver=solver, solver_options=solver_settings(solver), node_limit=node_limit,
            time_limit_s=budget_s, relative_gap=relative_gap),
            seeds=[seed_from_plan(program, plan) for plan in warm_plans if plan and plan["segments"]]
            + constant_sequences(program), rounding=region_rounding(program), progress=progress)
    else:
        bnb = warm
    if exact_solver == "bnb":
        extra = {"exact_solver": "bnb", "objective": _finite(bnb.cost), "bound": _finite(bnb.bound),
                 "gap": _finite(bnb.gap), "nodes": bnb.nodes, "leaf_solves": bnb.leaf_solves,
                 "bounds_are_local": True, "unreliable_nodes": bnb.unreliable_nodes}
        result, name = bnb, f"bnb/{solver}"
    else:
        from drake_prepush.minlp import scip

        bnb_time = time.perf_counter() - began
        if bnb.found:
            program.prog.SetInitialGuessForAllVariables(bnb.solution)
        result = scip.solve(program.prog, time_limit_s=budget_s, relative_gap=relative_gap, seed=seed)
        extra = {"exact_solver": "scip", "objective": _finite(result.cost), "bound": _finite(result.bound),
                 "gap": _finite(result.gap), "nodes": result.nodes, "bounds_are_local": False,
                 "certified": result.certified, "warm_start": "bnb" if bnb.found else "none",
                 "warm_start_time_s": bnb_time}
        name = "scip"
    get = result.GetSolution if result.found else None
    if exact_solver == "scip" and result.found:
        # SCIP's point satisfies the constraints to its own tolerance (1e-6), enough for a
        # rebuilt rollout to drift; polish it with the binaries fixed (SNOPT, warm-started
        # there) so the plan is as precise as a branch-and-bound leaf.
        polished = polish_leaf(program, result.solution, solver)
        if polished is not None:
            extra["polished_objective"] = polished[0]
            get = solution_getter(program.prog.decision_variables(), polished[1])
    elapsed, cpu = time.perf_counter() - began, time.process_time() - began_cpu
    extra["cpu_time_s"] = cpu
    arrays = _solution_arrays(program, get) if get is not None else None
    return ExactSolve(status=result.status, solver=name, found=result.found, time_s=elapsed, cpu_s=cpu, extra=extra,
                      arrays=arrays, result=result)


def polish_leaf(program: Program, values: np.ndarray, solver: str = "snopt"):
    """(cost, values) of the program re-solved with its binaries fixed at `values` (rounded), from
    `values`; None when that solve fails. `values` follow program.prog.decision_variables()."""
    from drake_prepush.minlp.branch_and_bound import _Search

    search = _Search(program.prog, BnbOptions(solver=solver, solver_options=solver_settings(solver),
                                              leaf_starts="node"))
    start = np.asarray(values, dtype=float)
    cost = search.leaf(np.rint(start[search.relaxed.binary_index]), start)
    return (float(cost), search.best_x) if search.best_x is not None else None


def plan_minlp(scenario: Scenario, start=None, goal=None, *, steps: int | None = None, solver: str = "snopt",
               exact_solver: str = "bnb", budget_s: float = 60.0, seed: int = 0,
               variables: str = "xi-p-P-T", node_limit: int = 1000, relative_gap: float = 1e-4,
               base: Options | None = None, seed_with_relaxation: bool = True, progress=None) -> dict:
    """Plans with the exact MINLP; returns the plan dict (method "minlp").

    seed_with_relaxation: also solve the relaxation (`solve.plan_nlp`) first and seed
    branch-and-bound with its rounded plan (a feasible point of the exact program), so
    the exact plan is never worse than the relaxation's; its time is included in
    solve_time_s (and reported as relaxation_seed_time_s).
    budget_s: seconds of the whole call on the budgets' clock (`clock.now`), as for every planner, the
    program's build included: the relaxation seed gets what the build left of it (`plan_nlp(budget_s=...)`)
    and branch-and-bound what is left after the seed (each at least 1 % of it);
    progress: progress lines of the relaxation (`plan_nlp`) and of branch-and-bound.

    exact_solver: "bnb" (local node solves with `solver`, default SNOPT) or "scip"
    (global, warm-started from branch-and-bound; see `solve_exact`). The plan's
    extras: exact_solver, cost (Eq. 6a of the plan, `plan_cost`), objective (the
    solver's), bound, gap, nodes, bounds_are_local. Without a feasible pusher
    sequence the status is "infeasible" (or the solver's limit status) and the
    plan has no segment, so it is never reached.
    """
    if exact_solver not in EXACT_SOLVERS:
        raise InputError(f"exact solver {quote(exact_solver)}: expected one of {', '.join(EXACT_SOLVERS)}")
    if not (budget_s > 0):
        raise InputError(f"budget {quote(budget_s)}: expected a positive number of seconds")
    checked = problem(scenario, start, goal, steps)
    start, goal, steps = checked.start, checked.goal, checked.steps
    call_began, began = now(), time.perf_counter()

    def left() -> float:
        return max(budget_s - (now() - call_began), 0.01 * budget_s)

    program = build_exact(scenario, start, goal, steps, variables, base)
    build_time = time.perf_counter() - began
    warm_plans, seed_time = [], 0.0
    if seed_with_relaxation:
        from drake_prepush.errors import PrepushError
        from drake_prepush.nlp import plan_nlp

        began = time.perf_counter()
        try:
            warm_plans = [plan_nlp(scenario, start, goal, steps=steps, variables=variables, budget_s=left(),
                                   progress=progress)[0]]
        except PrepushError:
            warm_plans = []   # the relaxation failed: branch-and-bound runs on its own seeds
        seed_time = time.perf_counter() - began
    outcome = solve_exact(program, exact_solver, solver=solver, budget_s=left(), node_limit=node_limit,
                          relative_gap=relative_gap, seed=seed, warm_plans=warm_plans, progress=progress)
    outcome.time_s += seed_time
    extra = {**outcome.extra, "build_time_s": build_time, "relaxation_seed_time_s": seed_time}
    if not outcome.found:
        status = f"{BUDGET_STATUS}: no plan found (time_limit)" if outcome.status == "time_limit" else outcome.status
        return _no_plan(scenario, start, goal, solver=outcome.solver, status=status,
                        time_s=outcome.time_s, extra=extra)
    plan = plan_from(program, outcome.arrays, start, goal, solver=outcome.solver, status=outcome.status,
                     time_s=outcome.time_s, extra=extra)
    if outcome.status == "time_limit":
        plan["status"] = budget_status(plan, " (time_limit)")
    return plan


def seed_from_plan(program: Program, plan: dict) -> tuple[dict, np.ndarray]:
    """(binary assignment, full initial guess) of the exact program from a plan's rollout.

    The plan's pushers fix p; its states, horizon and executed twists give P, T and, for
    each active pusher, the edge forces and speed of that stable push (the exact
    membership check's force decomposition); inactive pushers get speed 0 with edge
    forces that put the support on the limit surface; psi follows the segments' pieces.
    """
    from drake_prepush.nlp import edge_force_scale

    scenario, prog = program.scenario, program.prog
    N, K = program.p.shape
    saved = prog.initial_guess().copy()
    budget = scenario.grasp.friction_budget_N
    states = np.asarray(plan["states"], dtype=float)
    twists = np.asarray([segment["twist"] for segment in plan["segments"]], dtype=float)
    durations = np.asarray([segment["duration_s"] for segment in plan["segments"]], dtype=float)
    pushers = [int(segment["pusher"]) for segment in plan["segments"]]
    horizon = float(durations.sum())
    if not isinstance(program.T, float):
        low, high = formulation.HORIZON_BOUNDS_S
        prog.SetInitialGuess(program.T, min(max(horizon, low), high))
        step = min(max(horizon, low), high) / N
    else:
        step = program.T / N
    if program.options.transcription:
        prog.SetInitialGuess(np.asarray(program.P[1:]).reshape(-1), states[1:].reshape(-1))
    assignment = {}
    uniform = np.full(4, 0.25)
    for n in range(N):
        pad = states[n, :2]
        # The same displacement over this program's step: rescale the twist.
        twist = twists[n] * durations[n] / step
        for k in range(K):
            m = int(program.pusher_ids[n, k])
            active = m == pushers[n]
            assignment[program.p[n, k]] = float(active)
            if active:
                weights = mechanics.exact_membership(scenario, m, pad, twist).edge_weights / budget
                speed = float(np.linalg.norm(twist * program.scale))
            else:
                weights = edge_force_scale(scenario, m, pad, uniform) * uniform / budget
                speed = 0.0
            program.set_lam_guess(n, k, weights)
            prog.SetInitialGuess(program.speed[n, k], speed)
        prog.SetInitialGuess(program.p[n], [assignment[program.p[n, k]] for k in range(K)])
    psi = getattr(program, "psi", None)
    if psi is not None:
        pieces = program.scenario.pad_region.cover
        for n in range(N):
            # psi[n] holds segment n: the piece that holds both of its ends best.
            violation = [max(float(np.max(A @ states[n, :2] - b)), float(np.max(A @ states[n + 1, :2] - b)))
                         for A, b in pieces]
            chosen = int(np.argmin(violation))
            for piece in range(psi.shape[1]):
                assignment[psi[n, piece]] = float(piece == chosen)
            prog.SetInitialGuess(psi[n], [assignment[psi[n, piece]] for piece in range(psi.shape[1])])
    guess = prog.initial_guess().copy()
    prog.SetInitialGuessForAllVariables(saved)
    return assignment, guess


def constant_sequences(program: Program) -> list[dict]:
    """Seeds for branch-and-bound: one pusher for every segment, for each pusher.

    Why these: a switch costs lambda_kl (0.1 with the paper's weights), more than the
    goal distance and path length of most instances, so the optimum usually keeps one
    pusher; and the root relaxation, solved locally, often lands in a poor local
    optimum whose cost would otherwise prune the tree (the bounds are local).
    """
    N, K = program.p.shape
    return [{program.p[n, k]: float(k == m) for n in range(N) for k in range(K)} for m in range(K)]


def region_rounding(program: Program):
    """Rounding of the region binaries psi by where the states are, or None without psi.

    With psi relaxed the big-M containment is loose, so argmax(psi) often names a
    piece the node's state is not in; the piece the state is in (the least violated
    one) gives a leaf that keeps the node's path.
    """
    psi = getattr(program, "psi", None)
    if psi is None:
        return None
    pieces = program.scenario.pad_region.cover

    def rounding(get):
        overrides = {}
        for n in range(psi.shape[0]):
            ends = [np.array([get(program.P[i][0]), get(program.P[i][1])]) for i in (n, n + 1)]
            violation = [max(float(np.max(A @ end - b)) for end in ends) for A, b in pieces]
            chosen = int(np.argmin(violation))
            overrides.update({psi[n, l]: float(l == chosen) for l in range(psi.shape[1])})
        return overrides

    return rounding


def _finite(value: float):
    """JSON-safe number: None for inf/nan (a plan file never holds a non-finite number)."""
    return float(value) if math.isfinite(value) else None

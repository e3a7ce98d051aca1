"""Solve the entropy-relaxed NLP, round it (Eq. 10), polish it, and roll the rounded plan out.

Pipeline of `plan_nlp` (each step's time is reported; build apart from solve):

1. build (or reuse: one program per scenario, N, variable set and options) the
   program of `drake_prepush.formulation`, and pin the start and goal;
2. the paper's initial guess: states linearly interpolated from start to goal,
   finite-difference twists (P_{n+1} - P_n) / delta, uniform p. The exact cone
   cannot hold the same twist for every pusher, so each pusher starts at its
   exact-cone push best aligned with that twist, at the same speed;
3. stage 1 (ours, not the paper's): the same program without the entropy and
   KL terms, a pure blend, warm start for stage 2. At uniform p the entropy
   term outweighs the goal term tenfold, so without it the single solve makes
   p one-hot first and keeps whichever pusher is nearest;
4. stage 2: Eq. 14 with SNOPT (default) or IPOPT; the status reported is the
   solver's own SolutionResult name (loose tolerance: it only picks pushers);
5. rounding (Eq. 10): p_n* = argmax_m p_n^m; polish (on by default): re-solve
   with those pushers fixed (p = 1), warm-started, resumed once if stopped by
   the iteration limit. If that sequence does not reach the goal, fallback
   roundings are polished in turn: argmax of p * speed (the pusher that
   carried the step), the single-pusher sequences (up to `constant_sequences`,
   the pushers that carried most of the blend first: no switch, and the
   entropy term often settles on one pusher, not always one that can reach)
   and the two argmaxes of the stage-1 blend; then up to
   `neighbours` sequences one segment away from those (`neighbour_sequences`),
   each from the paper's initial guess. The plan's `kept` says which was
   executed ("rounded", "polished-eq10", "polished-neighbour", ...);
6. while the plan does not reach the goal, up to `restarts` more attempts from
   paths through waypoints (`restart_waypoints`);
7. rollout of the rounded plan from the start: each executed twist is rebuilt
   at the state the rounded plan actually reaches, as the stable push whose
   pusher force has the direction of the solver's edge forces (exact cone,
   `rounded_rollout`), so it is in the cone by construction; `plan.make_plan`
   rolls out, measures the exact goal distance and runs the independent
   checks. A plan is `reached` only if that rounded rollout is within epsilon
   and passes every check.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import nnls
from pydrake import symbolic as sym
from pydrake.solvers import IpoptSolver, SnoptSolver, SolverOptions

from drake_prepush import formulation, mechanics
from drake_prepush.errors import InputError, PrepushError
from drake_prepush.formulation import Options, Program, build_program, program_key

# Candidate pusher-force directions for the initial guess: a simplex lattice of edge weights.
_DIRECTIONS = np.array([(i, j, k, 4 - i - j - k) for i in range(5) for j in range(5 - i)
                        for k in range(5 - i - j)], dtype=float) / 4.0
from drake_prepush.plan import make_plan, require_grasp, switch_count
from drake_prepush.scenario import Scenario, check_pose

SOLVERS = ("snopt", "ipopt")


class SolveError(PrepushError):
    """The solver failed to return a usable solution; the message carries its status."""


@dataclass(frozen=True)
class SolverSettings:
    """Tolerances and limits passed to the solver."""

    solver: str = "snopt"
    optimality_tol: float = 1e-3     # relaxed solve: it only has to pick the pushers, the polish refines
    feasibility_tol: float = 1e-7
    major_iterations: int = 40       # SNOPT major iterations (IPOPT: 10 x this as max_iter), relaxed solve
    minor_iterations: int = 5000     # SNOPT total minor iterations
    polish_optimality_tol: float = 1e-4
    polish_major_iterations: int = 200

    def for_polish(self) -> "SolverSettings":
        return replace(self, optimality_tol=self.polish_optimality_tol,
                       major_iterations=self.polish_major_iterations)

    def drake_options(self) -> tuple:
        options = SolverOptions()
        if self.solver == "snopt":
            solver = SnoptSolver()
            sid = solver.solver_id()
            options.SetOption(sid, "Major optimality tolerance", self.optimality_tol)
            options.SetOption(sid, "Major feasibility tolerance", self.feasibility_tol)
            options.SetOption(sid, "Major iterations limit", self.major_iterations)
            options.SetOption(sid, "Iterations limit", self.minor_iterations)
        elif self.solver == "ipopt":
            solver = IpoptSolver()
            sid = solver.solver_id()
            options.SetOption(sid, "tol", self.optimality_tol)
            options.SetOption(sid, "constr_viol_tol", self.feasibility_tol)
            # An interior-point iteration does less than an SQP major iteration: allow 10 times more.
            options.SetOption(sid, "max_iter", 10 * self.major_iterations)
            options.SetOption(sid, "print_level", 0)
            options.SetOption(sid, "sb", "yes")
        else:
            raise InputError(f"solver {self.solver!r}: expected one of {', '.join(SOLVERS)}")
        if not solver.available():
            raise SolveError(f"solver {self.solver} is not available in this Drake build")
        return solver, options


BLEND_ITERATIONS = 30   # major iterations of the stage-1 blend (a warm start only)
NEIGHBOURS = 12         # polishes of pusher sequences one segment from the roundings (`neighbour_sequences`)
CONSTANT_SEQUENCES = 4  # polishes of single-pusher sequences when the Eq. 10 rounding misses (`plan_nlp`)
CONSTANT_MAJOR_ITERATIONS = 100  # their SNOPT major-iteration limit (no resume)
SWITCH_POLISHES = 0     # after a plan reaches the goal: polishes of sequences with fewer switches next to it
                        # (off by default: it would mask the KL term's own effect, `prepush experiment switching`)

_CACHE: dict = {}
_CACHE_LIMIT = 256


def cached_program(scenario: Scenario, options: Options) -> tuple[Program, float]:
    """The program for (scenario, options), built once and reused: (program, build time s, 0 if cached)."""
    key = program_key(scenario, options)
    program = _CACHE.get(key)
    if program is not None:
        return program, 0.0
    began = time.perf_counter()
    program = build_program(scenario, options=options)
    elapsed = time.perf_counter() - began
    if len(_CACHE) >= _CACHE_LIMIT:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = program
    return program, elapsed


def clear_cache() -> None:
    _CACHE.clear()


def _set(prog, variables, values) -> None:
    prog.SetInitialGuess(np.asarray(variables).reshape(-1), np.asarray(values, dtype=float).reshape(-1))


def initial_guess(program: Program, start, goal, waypoint=None) -> np.ndarray:
    """The paper's initialisation (Sec. V): linear interpolation, finite-difference twists, uniform p.

    With `waypoint` (3,) the states are interpolated start -> waypoint -> goal
    instead (used by the restarts of `plan_nlp`). Returns the initial-guess vector.
    """
    prog, scenario, N = program.prog, program.scenario, program.num_steps
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    prog.SetInitialGuessForAllVariables(np.zeros(prog.num_vars()))
    horizon = float(program.options.horizon_s or scenario.problem.horizon_s)
    if not isinstance(program.T, float):
        horizon = min(max(horizon, formulation.HORIZON_BOUNDS_S[0]), formulation.HORIZON_BOUNDS_S[1])
        prog.SetInitialGuess(program.T, horizon)
    delta = horizon / N
    fractions = np.linspace(0.0, 1.0, N + 1)[:, None]
    if waypoint is None:
        states = start + fractions * (goal - start)
    else:
        waypoint = np.asarray(waypoint, float)
        states = np.where(fractions <= 0.5, start + 2 * fractions * (waypoint - start),
                          waypoint + (2 * fractions - 1) * (goal - waypoint))
    _set(prog, program.start, start)
    _set(prog, program.goal, goal)
    if program.options.transcription:
        _set(prog, program.P[1:], states[1:])
    vmax = program.options.speed_limit_mps
    twist_scaled = np.clip((states[1:] - states[:-1]) / delta * program.scale, -vmax, vmax)
    K = program.pusher_ids.shape[1]
    speeds = np.zeros((N, K))
    for n in range(N):
        for k in range(K):
            m = int(program.pusher_ids[n, k])
            if program.options.cone == "exact":
                # The finite-difference twist is rarely a stable push for every pusher: start
                # each pusher at its best-aligned exact-cone direction with the same speed.
                lam, xi = exact_cone_point(scenario, m, states[n, :2], twist_scaled[n], vmax,
                                           program.options.force_margin)
                program.set_lam_guess(n, k, lam)
                if program.twist_variables:
                    _set(prog, program.xi[n, k], xi)
                speeds[n, k] = float(np.linalg.norm(xi))
            else:
                cone = mechanics.motion_cone(scenario, m, states[n, :2])
                weights = nnls(cone.scaled_edges.T, twist_scaled[n])[0] if cone.feasible else np.zeros(4)
                _set(prog, program.lam[n, k], np.minimum(weights, program.options.generator_max))
                _set(prog, program.xi[n, k], twist_scaled[n])
    if not isinstance(program.p[0, 0], float):
        _set(prog, program.p, np.full(program.p.shape, 1.0 / K))
    if program.speed is not None:
        program.set_speed_guess(speeds, np.full((N, K), 1.0 / K))
    return prog.initial_guess()


def margin_directions(force_margin: float = 0.0) -> np.ndarray:
    """The candidate edge-weight directions (sum 1) with every weight >= force_margin: the simplex
    lattice mapped affinely onto the smaller simplex f + (1 - 4 f) * lattice."""
    return force_margin + (1.0 - 4.0 * force_margin) * _DIRECTIONS


def edge_force_scale(scenario: Scenario, pusher: int, pad_xz, direction) -> float:
    """a > 0 such that pusher force a * sum_k d_k w_k puts the support on the limit surface (2.3)."""
    pusher = scenario.pushers[int(pusher)]
    q = mechanics.support_wrench(scenario, pusher, pad_xz, np.zeros(4))
    u = mechanics.support_wrench(scenario, pusher, pad_xz, direction) - q
    alpha = mechanics.limit_surface_value(scenario, u)
    gamma = mechanics.limit_surface_value(scenario, q) - 1.0
    beta = 0.5 * (mechanics.limit_surface_value(scenario, u + q) - alpha - gamma - 1.0)
    return float((-beta + np.sqrt(max(beta * beta - alpha * gamma, 0.0))) / alpha)


def exact_cone_point(scenario: Scenario, pusher: int, pad_xz, target_scaled,
                     speed_limit: float | None = None, force_margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(edge forces lam (4,) in friction budgets, scaled twist (3,)): the exact-cone push best aligned
    with a target scaled twist.

    force_margin f: only pusher forces whose edge weights are each at least f of their sum
    (Options.force_margin), i.e. the candidate lattice mapped into that smaller simplex."""
    if mechanics.grasp_margin(scenario, pad_xz) <= 0:
        return np.zeros(4), np.zeros(3)
    scale = mechanics.scaling(scenario)
    candidates = margin_directions(force_margin)
    directions = mechanics.exact_cone_twists(scenario, pusher, pad_xz, candidates) * scale
    best = int(np.argmax(directions @ np.asarray(target_scaled, float)))
    speed = float(np.linalg.norm(target_scaled))
    if speed_limit is not None:
        speed = min(speed, speed_limit)
    d = candidates[best]
    lam = edge_force_scale(scenario, pusher, pad_xz, d) * d / scenario.grasp.friction_budget_N
    return lam, speed * directions[best]


def _warm_start_polish(polish: Program, relaxed: dict, chosen, start, goal) -> None:
    """Initial guess of the polish from the relaxed solution's chosen pushers."""
    prog, scenario, N = polish.prog, polish.scenario, polish.num_steps
    prog.SetInitialGuessForAllVariables(np.zeros(prog.num_vars()))
    _set(prog, polish.start, start)
    _set(prog, polish.goal, goal)
    if not isinstance(polish.T, float):
        prog.SetInitialGuess(polish.T, relaxed["T"])
    states = relaxed["P"]
    if polish.options.transcription:
        _set(prog, polish.P[1:], states[1:])
    for n in range(N):
        m = int(chosen[n])
        twist = relaxed["xi"][n, m]
        # p_n^m xi_n^m was the relaxed step; with p = 1 keep the same displacement.
        if polish.twist_variables:
            _set(prog, polish.xi[n, 0], np.clip(relaxed["p"][n, m] * twist * polish.scale,
                                                -polish.options.speed_limit_mps, polish.options.speed_limit_mps))
        polish.set_lam_guess(n, 0, relaxed["lam"][n, m])
        if polish.speed is not None:
            prog.SetInitialGuess(polish.speed[n, 0], relaxed["p"][n, m] * relaxed["speed"][n, m])


# When a list, every solve of plan_nlp appends a record here: {"stage": "blend" | "relaxed" | "polish",
# "variables": number of decision variables, "wall_s", "cpu_s", "status"} (scripts/profile_nlp.py).
SOLVE_LOG: list | None = None


def _run(program: Program, settings: SolverSettings, stage: str):
    solver, options = settings.drake_options()
    began, cpu = time.perf_counter(), time.process_time()
    result = solver.Solve(program.prog, program.prog.initial_guess(), options)
    _run.last_cpu_s = time.process_time() - cpu   # CPU time: steadier than wall time on a shared machine
    wall = time.perf_counter() - began
    if SOLVE_LOG is not None:
        SOLVE_LOG.append({"stage": stage, "variables": program.prog.num_vars(), "wall_s": wall,
                          "cpu_s": _run.last_cpu_s, "status": result.get_solution_result().name})
    return result, wall


def rounded_rollout(scenario: Scenario, start, pushers, lam, speeds, durations,
                    cone: str = "exact") -> tuple[np.ndarray, np.ndarray]:
    """Rebuilds each executed twist at the state the rounded plan actually reaches, and rolls out.

    Exact cone: twist n = speed_n * xi_hat(lam_n, P_n), the stable push whose pusher
    force has the direction of the solver's edge forces lam_n (4,), at the rounded
    state P_n, with the solver's scaled speed (mechanics.exact_cone_twists). It is a
    stable push there by construction, not to the solver's tolerance.
    Polyhedral: twist n = sum_k lam_nk E_k(P_n). Returns (twists (N, 3), states (N+1, 3)).
    """
    state = np.asarray(start, dtype=float).copy()
    twists, states = [], [state.copy()]
    for n, m in enumerate(pushers):
        weights = np.maximum(np.asarray(lam[n], float), 0.0)
        if mechanics.grasp_margin(scenario, state[:2]) <= 0 or not np.any(weights):
            twist = np.zeros(3)
        elif cone == "exact":
            direction = mechanics.exact_cone_twists(scenario, int(m), state[:2], weights / weights.sum())[0]
            twist = float(speeds[n]) * direction
        else:
            twist = weights @ mechanics.motion_cone(scenario, int(m), state[:2]).edges
        twists.append(twist)
        state = state + durations[n] * twist
        states.append(state.copy())
    return np.array(twists), np.array(states)


def _validated_problem(scenario, start, goal, steps):
    region, limit = scenario.pad_region, scenario.problem.theta_limit_rad
    start = scenario.problem.start if start is None else np.asarray(start, dtype=float)
    goal = scenario.problem.goal if goal is None else np.asarray(goal, dtype=float)
    check_pose(region, start, limit, "start")
    check_pose(region, goal, limit, "goal")
    require_grasp(scenario, start, "start")
    require_grasp(scenario, goal, "goal")
    steps = scenario.problem.num_steps if steps is None else steps
    if isinstance(steps, bool) or int(steps) != steps or steps < 1:
        raise InputError(f"steps = {steps!r}: expected an integer N >= 1")
    return np.array(start, float), np.array(goal, float), int(steps)


def plan_nlp(scenario: Scenario, start=None, goal=None, *, steps: int | None = None,
             variables: str = "xi-p-P-T", solver: str = "snopt", horizon_s: float | None = None,
             polish: bool = True, restarts: int = 3, seed: int = 0, settings: SolverSettings | None = None,
             options: Options | None = None, neighbours: int = NEIGHBOURS,
             switch_polishes: int = SWITCH_POLISHES,
             constant_sequences: int = CONSTANT_SEQUENCES) -> tuple[dict, dict]:
    """Plans with the entropy-relaxed NLP; returns (plan dict, info dict).

    start, goal: (3,) states (default: the scenario's problem). steps: N.
    The first attempt uses the paper's initial guess; while the rounded plan
    does not reach the goal, up to `restarts` more attempts start from a path
    through a waypoint (`restart_waypoints`: convex-piece centres of a non-convex
    pad region, then points drawn from it, seeded by `seed`). Within an attempt,
    when no rounding reaches the goal, up to `neighbours` pusher sequences one
    segment away from them are polished too (`neighbour_sequences`); before the
    blend's roundings, up to `constant_sequences` single-pusher sequences (default 4:
    every pusher of the bundled scenarios, most carried in the blend first; first attempt
    only, at most CONSTANT_MAJOR_ITERATIONS major iterations each). Once a plan
    reaches the goal, up to `switch_polishes` (default 0) sequences next to it with
    fewer pusher switches are polished as well (`fewer_switch_sequences`), and of
    the plans that reach the goal the one of lowest Eq. 6a cost is kept. Every
    attempt's time counts in solve_time_s.
    info: build and solve times (relaxed, polish), the solver statuses, the
    relaxed probabilities and cost terms, max_p (per segment), attempts, and
    whether the polished or the plainly rounded plan was kept.
    Raises SolveError when the first relaxed solve returns no usable point.
    """
    if isinstance(neighbours, bool) or int(neighbours) != neighbours or neighbours < 0:
        raise InputError(f"neighbours = {neighbours!r}: expected an integer >= 0")
    if isinstance(switch_polishes, bool) or int(switch_polishes) != switch_polishes or switch_polishes < 0:
        raise InputError(f"switch_polishes = {switch_polishes!r}: expected an integer >= 0")
    if isinstance(constant_sequences, bool) or int(constant_sequences) != constant_sequences or constant_sequences < 0:
        raise InputError(f"constant_sequences = {constant_sequences!r}: expected an integer >= 0")
    if variables not in formulation.VARIABLE_SETS:
        raise InputError(f"variables {variables!r}: expected one of {', '.join(formulation.VARIABLE_SETS)}")
    start, goal, steps = _validated_problem(scenario, start, goal, steps)
    settings = replace(settings or SolverSettings(), solver=solver)
    base = options or Options()
    base = replace(base, variables=variables, num_steps=steps, horizon_s=horizon_s or base.horizon_s,
                   pushers=None)
    rng = np.random.default_rng(seed)
    waypoints = restart_waypoints(scenario, start, goal, max(0, int(restarts)), rng)
    best, info, spent = None, None, {"solve": 0.0, "build": 0.0, "cpu": 0.0}
    for attempt in range(1 + len(waypoints)):
        waypoint = None if attempt == 0 else waypoints[attempt - 1]
        try:
            plan, attempt_info = _plan_once(scenario, start, goal, steps, variables, solver, base, settings,
                                            polish, waypoint, neighbours=neighbours,
                                            switch_polishes=switch_polishes,
                                            # single-pusher fallbacks on the first attempt only
                                            constant_sequences=constant_sequences if attempt == 0 else 0)
        except SolveError:
            if attempt == 0:
                raise
            continue
        spent["solve"] += plan["solve_time_s"]
        spent["build"] += plan["build_time_s"]
        spent["cpu"] += attempt_info["relaxed_cpu_s"] + attempt_info["polish_cpu_s"]
        rank = _rank_by_cost if switch_polishes else _rank
        if best is None or rank(plan) < rank(best):
            best, info = plan, attempt_info
        if best["reached"]:
            break
    info["attempts"] = attempt + 1
    best["attempts"] = attempt + 1
    best["solve_time_s"] = info["solve_time_s"] = float(spent["solve"])
    best["build_time_s"] = info["build_time_s_total"] = float(spent["build"])
    best["solve_cpu_s"] = info["solve_cpu_s"] = float(spent["cpu"])
    return best, info


def restart_waypoints(scenario: Scenario, start, goal, count: int, rng) -> list:
    """Waypoints for the restarts. For a non-convex object: the corners of routes through each
    junction between slabs (nearest to the start-goal midpoint first), then the centroids of the
    pad region's convex pieces (not vertically convex: the overlaps of cover pieces, then their
    centroids); then seeded random points of the region."""
    region = scenario.pad_region
    theta = 0.5 * (start[2] + goal[2])
    middle = 0.5 * (start[:2] + goal[:2])
    candidates = []
    if not region.is_convex and not region.is_vertically_convex:
        # Any other shape: the middles of the overlaps between cover pieces (where a path
        # changes piece), then the pieces' centroids.
        candidates = sorted(region.junctions, key=lambda c: float(np.linalg.norm(c - middle)))
        centres = [p.mean(axis=0) for p in region.cover_polygons]
        candidates += sorted(centres, key=lambda c: float(np.linalg.norm(c - middle)))
    elif not region.is_convex:
        # First the corners of an L-shaped route through each junction: the middle of the
        # window two neighbouring slabs share, carried to the middle of either slab. A
        # straight line from the start rarely passes a junction of a T or an L, and a
        # segment must (whole segments are constrained to the region).
        slabs = region.slabs
        for left, right in zip(slabs[:-1], slabs[1:]):
            x_hat = left.x1
            window = 0.5 * (max(left.lo_at(x_hat), right.lo_at(x_hat)) + min(left.hi_at(x_hat), right.hi_at(x_hat)))
            for slab in (left, right):
                corner = np.array([0.5 * (slab.x0 + slab.x1), window])
                if region.contains(corner[None, :])[0]:
                    candidates.append(corner)
        candidates.sort(key=lambda c: float(np.linalg.norm(c - middle)))
        centres = []
        for piece in region.pieces:
            centre = piece.mean(axis=0)
            if region.contains(centre[None, :])[0]:
                centres.append(centre)
        candidates += sorted(centres, key=lambda c: float(np.linalg.norm(c - middle)))
    while len(candidates) < count:
        candidates.append(region.sample(rng, 1)[0])
    return [np.append(c, theta) for c in candidates[:count]]


def _rank(plan):
    return (not plan["reached"], "check_failures" in plan, plan["goal_distance"])


def _rank_by_cost(plan):
    """As _rank, but plans that reach the goal by their Eq. 6a cost (goal distance, path,
    switches: exact.plan_cost), used with switch polishes."""
    from drake_prepush.exact import plan_cost

    reached = plan["reached"]
    return (not reached, "check_failures" in plan, plan_cost(plan) if reached else plan["goal_distance"])


def _same(plan, sequence) -> bool:
    return tuple(segment["pusher"] for segment in plan["segments"]) == tuple(sequence)


def fewer_switch_sequences(sequence, probabilities, limit: int) -> list:
    """Sequences one segment from `sequence` with fewer pusher switches: a segment takes the
    pusher of the segment before or after it. Most probable first (p[n, m] of the relaxed solve);
    at most `limit`."""
    sequence = tuple(int(m) for m in sequence)
    scored = []
    for n in range(len(sequence)):
        for m in {sequence[n - 1] if n > 0 else None, sequence[n + 1] if n + 1 < len(sequence) else None}:
            if m is None or m == sequence[n]:
                continue
            changed = sequence[:n] + (m,) + sequence[n + 1:]
            if switch_count(changed) < switch_count(sequence):
                scored.append((-float(probabilities[n, m]), changed))
    out = []
    for _, changed in sorted(scored):
        if changed not in out and len(out) < limit:
            out.append(changed)
    return out


def neighbour_sequences(roundings, probabilities, limit: int, exclude=()) -> list:
    """Pusher sequences one segment away from the roundings, most probable change first.

    roundings: pusher sequences already tried; probabilities: (N, M) p of a relaxed
    solve (the blend's, which has not been driven one-hot). A change of segment n to
    pusher m scores p[n, m]. At most `limit` sequences, none of them a rounding or in
    `exclude` (sequences tried too, whose neighbours are not wanted).
    """
    seen = {tuple(int(m) for m in r) for r in list(roundings) + list(exclude)}
    scored = []
    for rank, rounding in enumerate(roundings):
        for n in range(len(rounding)):
            for m in range(probabilities.shape[1]):
                if m != rounding[n]:
                    sequence = tuple(int(v) for v in rounding[:n]) + (m,) + tuple(int(v) for v in rounding[n + 1:])
                    scored.append((-float(probabilities[n, m]), rank, sequence))
    out = []
    for _, _, sequence in sorted(scored):
        if sequence not in seen and len(out) < limit:
            seen.add(sequence)
            out.append(sequence)
    return out


def _sharpen_probabilities(program: Program, blend: dict) -> None:
    """Stage 2 starts from p proportional to the share of the blended step each pusher carried.

    Uniform p is a stationary point of the entropy term (its maximum) and, when the
    pushers' contributions balance, of the whole stage-2 cost: started there, the
    solver can stop with p uniform. The share p * speed breaks the tie towards the
    pushers that moved the pad; each speed is rescaled to keep p * speed (capped at
    the speed limit), so the blended step is kept where the cap allows.
    """
    if program.speed is None or not isinstance(program.p[0, 0], sym.Variable):
        return
    floor, vmax = program.options.probability_floor, program.options.speed_limit_mps
    share = blend["p"] * blend["speed"]
    total = share.sum(axis=1, keepdims=True)
    K = share.shape[1]
    uniform = np.full_like(share, 1.0 / K)
    fraction = np.divide(share, total, out=uniform, where=total > 1e-12)
    p = floor + (1.0 - K * floor) * fraction
    speed = np.minimum(vmax, blend["p"] * blend["speed"] / p)
    _set(program.prog, program.p, p)
    program.set_speed_guess(speed, p)


def _plan_once(scenario, start, goal, steps, variables, solver, base, settings, polish, waypoint,
               continuation=True, neighbours: int = 0, switch_polishes: int = 0, constant_sequences: int = 0):
    program, build_time = cached_program(scenario, base)
    program.set_problem(start, goal)
    initial_guess(program, start, goal, waypoint)
    solve_time = relaxed_cpu = 0.0
    blend_solution = None
    if continuation and "entropy" in program.terms:
        # Stage 1 without the entropy and KL terms: at uniform p the entropy term (lambda_e N log M)
        # outweighs the goal term by an order of magnitude, so a single solve makes p one-hot
        # first and settles on whatever pusher is nearest; the blend solved first shows which
        # pushers move the pad towards the goal, and stage 2 (the full Eq. 14) starts from it.
        weights = dataclasses.replace(scenario.weights, lambda_e=0.0, lambda_kl=0.0)
        blend, blend_build = cached_program(scenario.with_changes(weights=weights), base)
        blend.set_problem(start, goal)
        blend.prog.SetInitialGuessForAllVariables(program.prog.initial_guess())
        blend_result, blend_time = _run(blend, replace(settings, major_iterations=BLEND_ITERATIONS), "blend")
        build_time += blend_build
        solve_time += blend_time
        relaxed_cpu += _run.last_cpu_s
        x = blend_result.get_x_val()
        if np.all(np.isfinite(x)):
            program.prog.SetInitialGuessForAllVariables(x)
            blend_solution = blend.solution(blend_result)
            _sharpen_probabilities(program, blend_solution)
    result, stage_time = _run(program, settings, "relaxed")
    solve_time += stage_time
    relaxed_cpu += _run.last_cpu_s
    status = result.get_solution_result().name
    info = {"variables": variables, "solver": solver, "num_steps": steps, "build_time_s": build_time,
            "relaxed_solve_time_s": solve_time, "relaxed_status": status, "polish_status": None,
            "polish_build_time_s": 0.0, "polish_solve_time_s": 0.0, "kept": "rounded",
            "relaxed_cpu_s": relaxed_cpu, "polish_cpu_s": 0.0}
    relaxed = program.solution(result)
    if not np.all(np.isfinite(relaxed["xi"])) or not np.all(np.isfinite(relaxed["p"])):
        raise SolveError(f"the {solver} solve returned no usable point (status {status})")
    chosen = np.argmax(relaxed["p"], axis=1)                        # Eq. 10
    info.update({"probabilities": relaxed["p"], "max_p": relaxed["p"].max(axis=1),
                 "relaxed_terms": relaxed["terms"], "relaxed_T_s": relaxed["T"], "chosen": chosen.tolist()})

    def candidate(pushers, lam, speeds, horizon, label, extra_status):
        durations = np.full(steps, horizon / steps)
        twists, _ = rounded_rollout(scenario, start, pushers, lam, speeds, durations, base.cone)
        return make_plan(scenario, start, goal, method="nlp", solver=solver, status=status,
                         solve_time_s=0.0, pushers=pushers, twists=twists, durations=durations,
                         probabilities=relaxed["p"],
                         extra={"variables": variables, "relaxed_status": status,
                                "polish_status": extra_status, "kept": label,
                                "horizon_s": float(horizon), "force_margin": float(base.force_margin)})

    rows = np.arange(steps)
    # The relaxed step was p * xi; executing xi alone (p = 1) keeps that displacement by
    # scaling the speed (exact cone) or the edge weights (polyhedral) by p.
    p_chosen = relaxed["p"][rows, chosen]
    if base.cone == "exact":
        lam_chosen, speeds = relaxed["lam"][rows, chosen], relaxed["speed"][rows, chosen] * p_chosen
    else:
        lam_chosen, speeds = relaxed["lam"][rows, chosen] * p_chosen[:, None], None
    plans = [candidate(chosen, lam_chosen, speeds, relaxed["T"], "rounded", None)]

    if polish:
        # Eq. 10 first. If that pusher sequence cannot reach the goal, other roundings of the
        # same solve: the pushers that carried the largest share of each relaxed step
        # (p * speed: a low-probability pusher may have moved the pad in the blend), then the
        # same two roundings of the stage-1 blend (no entropy), which shows which pushers are
        # useful before the entropy term picks one. `kept` records which rounding was executed.
        candidates = [("eq10", relaxed, chosen)]
        if base.cone == "exact":
            candidates.append(("carried", relaxed, np.argmax(relaxed["p"] * relaxed["speed"], axis=1)))
            if blend_solution is not None and constant_sequences:
                # Single-pusher sequences (no switch, which Eq. 6a charges lambda_kl each), the
                # pushers that carried most of the blend's steps first: the entropy term often
                # settles on one pusher for every segment, but not always on one that can reach.
                share = (blend_solution["p"] * blend_solution["speed"]).sum(axis=0)
                candidates += [("constant", blend_solution, np.full(steps, m))
                               for m in np.argsort(-share, kind="stable")[:constant_sequences]]
            if blend_solution is not None:
                candidates.append(("blend", blend_solution, np.argmax(blend_solution["p"], axis=1)))
                candidates.append(("blend-carried", blend_solution,
                                   np.argmax(blend_solution["p"] * blend_solution["speed"], axis=1)))
        tried, statuses = set(), []
        scores = (blend_solution or relaxed)["p"]
        # Neighbours of the roundings only (a single-pusher fallback is no rounding of p).
        roundings = [c[2] for c in candidates if c[0] != "constant"]
        constants = [c[2] for c in candidates if c[0] == "constant"]
        candidates += [("neighbour", None, sequence)
                       for sequence in neighbour_sequences(roundings, scores, neighbours, exclude=constants)]
        pruned, k = False, 0
        while k < len(candidates):
            label, source, sequence = candidates[k]
            k += 1
            sequence = tuple(int(m) for m in sequence)
            key = (sequence, "guess") if label == "fewer-switches-guess" else sequence
            if key in tried or (key != sequence and any(p["reached"] and _same(p, sequence) for p in plans)):
                continue
            tried.add(key)
            polisher, polish_build = cached_program(scenario, replace(base, pushers=sequence))
            polisher.set_problem(start, goal)
            if source is None:   # a neighbour: from the paper's initial guess, as the relaxed solve was
                initial_guess(polisher, start, goal, waypoint)
            else:
                _warm_start_polish(polisher, source, sequence, start, goal)
            # A single-pusher fallback gets fewer iterations and no resume: it is a guess that
            # either reaches the goal quickly or cannot (that pusher's cone does not lead there).
            fallback = label == "constant"
            polish_settings = settings.for_polish()
            if fallback:
                polish_settings = replace(polish_settings, major_iterations=min(
                    polish_settings.major_iterations, CONSTANT_MAJOR_ITERATIONS))
            polish_result, polish_time = _run(polisher, polish_settings, "polish")
            polish_status = polish_result.get_solution_result().name
            statuses.append(polish_status)
            info["polish_build_time_s"] += polish_build
            info["polish_solve_time_s"] += polish_time
            info["polish_cpu_s"] += _run.last_cpu_s
            for resume in range(2):
                polished = polisher.solution(polish_result)
                if not np.all(np.isfinite(polished["lam"])):
                    break
                speeds = None if polished["speed"] is None else polished["speed"][:, 0]
                plans.append(candidate(np.array(sequence), polished["lam"][:, 0], speeds, polished["T"],
                                       f"polished-{label}", polish_status))
                if plans[-1]["reached"] or polish_status != "kIterationLimit" or resume == 1 or fallback:
                    break
                # Stopped by the iteration limit short of the goal: resume once from where it stopped.
                polisher.prog.SetInitialGuessForAllVariables(polish_result.get_x_val())
                polish_result, polish_time = _run(polisher, settings.for_polish(), "polish")
                polish_status = polish_result.get_solution_result().name
                statuses[-1] += f"+{polish_status}"
                info["polish_solve_time_s"] += polish_time
                info["polish_cpu_s"] += _run.last_cpu_s
            if plans[-1]["reached"] and not pruned:
                # The first plan that reaches the goal ends the search for one; then the
                # sequences with fewer switches next to it are polished too (Eq. 6a charges
                # lambda_kl per switch; the rounding of p often keeps a needless one) and the
                # plan of lowest Eq. 6a cost among those reaching the goal is kept (_rank_by_cost).
                pruned = True
                # Each from the relaxed solution and, failing that, from the paper's guess.
                fewer = fewer_switch_sequences(sequence, scores, switch_polishes)
                starts = (("fewer-switches", relaxed), ("fewer-switches-guess", None))
                candidates = candidates[:k] + [(name, start_from, s) for s in fewer for name, start_from in starts]
        info["polish_status"] = "/".join(statuses)
        plans[0]["polish_status"] = info["polish_status"]
        if blend_solution is not None:
            info["blend_probabilities"] = blend_solution["p"]

    # Keep the polished plan if it is valid (or better), else the plainly rounded one.
    best = min(plans, key=_rank_by_cost if switch_polishes else _rank)
    total = info["build_time_s"] + solve_time + info["polish_build_time_s"] + info["polish_solve_time_s"]
    best["solve_time_s"] = float(solve_time + info["polish_solve_time_s"])
    best["build_time_s"] = float(info["build_time_s"] + info["polish_build_time_s"])
    info["kept"] = best["kept"]
    info["total_time_s"] = total
    info["solve_time_s"] = best["solve_time_s"]
    info["goal_distance"] = best["goal_distance"]
    info["reached"] = best["reached"]
    return best, info

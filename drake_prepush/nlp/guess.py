"""Initial guesses of the NLP: the paper's (Sec. V), the restarts' waypoints and the polish's warm starts.

The exact cone cannot hold the same twist for every pusher, so in the paper's guess each pusher starts
at its exact-cone push best aligned with the finite-difference twist (`exact_cone_point`), at the same
speed. Stage 2 starts from the blend with p sharpened towards the pushers that carried its steps
(`sharpen_probabilities`); a polish starts from the relaxed solution of its pushers (`warm_start_polish`).
"""

from __future__ import annotations

import numpy as np
from pydrake import symbolic as sym
from scipy.optimize import nnls

from drake_prepush import mechanics
from drake_prepush.nlp.options import HORIZON_BOUNDS_S
from drake_prepush.nlp.program import Program
from drake_prepush.scenario import Scenario

# Candidate pusher-force directions for the initial guess: a simplex lattice of edge weights.
_DIRECTIONS = mechanics.simplex_lattice(4)


def set_guess(prog, variables, values) -> None:
    prog.SetInitialGuess(np.asarray(variables).reshape(-1), np.asarray(values, dtype=float).reshape(-1))


def straight_states(start, goal, steps: int, waypoint=None) -> np.ndarray:
    """(N+1, 3) the paper's guess of the states: evenly along the straight line from start to goal, or
    start -> waypoint over the first half and waypoint -> goal over the second."""
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    fractions = np.linspace(0.0, 1.0, steps + 1)[:, None]
    if waypoint is None:
        return start + fractions * (goal - start)
    waypoint = np.asarray(waypoint, float)
    return np.where(fractions <= 0.5, start + 2 * fractions * (waypoint - start),
                    waypoint + (2 * fractions - 1) * (goal - waypoint))


def finite_difference_twists(states, delta: float, scale, speed_limit: float) -> np.ndarray:
    """(N, 3) scaled twists that carry `states` from one to the next in `delta` seconds each, every
    component clipped to the speed limit."""
    return np.clip((states[1:] - states[:-1]) / delta * scale, -speed_limit, speed_limit)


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
        horizon = min(max(horizon, HORIZON_BOUNDS_S[0]), HORIZON_BOUNDS_S[1])
        prog.SetInitialGuess(program.T, horizon)
    delta = horizon / N
    states = straight_states(start, goal, N, waypoint)
    set_guess(prog, program.start, start)
    set_guess(prog, program.goal, goal)
    if program.options.transcription:
        set_guess(prog, program.P[1:], states[1:])
    vmax = program.options.tolerances.speed_limit_mps
    twist_scaled = finite_difference_twists(states, delta, program.scale, vmax)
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
                    set_guess(prog, program.xi[n, k], xi)
                speeds[n, k] = float(np.linalg.norm(xi))
            else:
                cone = mechanics.motion_cone(scenario, m, states[n, :2])
                weights = nnls(cone.scaled_edges.T, twist_scaled[n])[0] if cone.feasible else np.zeros(4)
                set_guess(prog, program.lam[n, k], np.minimum(weights, program.options.tolerances.generator_max))
                set_guess(prog, program.xi[n, k], twist_scaled[n])
    if not isinstance(program.p[0, 0], float):
        set_guess(prog, program.p, np.full(program.p.shape, 1.0 / K))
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
    scale = mechanics.scaling(scenario)
    candidates = margin_directions(force_margin)
    ray = mechanics.best_exact_ray(scenario, pusher, pad_xz, target_scaled, candidates)
    if ray is None:
        return np.zeros(4), np.zeros(3)
    speed = float(np.linalg.norm(target_scaled))
    if speed_limit is not None:
        speed = min(speed, speed_limit)
    d = candidates[ray.index]
    lam = edge_force_scale(scenario, pusher, pad_xz, d) * d / scenario.grasp.friction_budget_N
    return lam, speed * (ray.twist * scale)


def set_trajectory_guess(program: Program, solution: dict, start, goal) -> None:
    """Every variable 0, then the start, the goal, T and the states P_1..P_N of a solution-shaped dict."""
    prog = program.prog
    prog.SetInitialGuessForAllVariables(np.zeros(prog.num_vars()))
    set_guess(prog, program.start, start)
    set_guess(prog, program.goal, goal)
    if not isinstance(program.T, float):
        prog.SetInitialGuess(program.T, solution["T"])
    if program.options.transcription:
        set_guess(prog, program.P[1:], solution["P"][1:])


def warm_start_polish(polish: Program, relaxed: dict, chosen, start, goal) -> None:
    """Initial guess of the polish from the relaxed solution's chosen pushers."""
    prog, N = polish.prog, polish.num_steps
    set_trajectory_guess(polish, relaxed, start, goal)
    for n in range(N):
        m = int(chosen[n])
        twist = relaxed["xi"][n, m]
        # p_n^m xi_n^m was the relaxed step; with p = 1 keep the same displacement.
        if polish.twist_variables:
            vmax = polish.options.tolerances.speed_limit_mps
            set_guess(prog, polish.xi[n, 0], np.clip(relaxed["p"][n, m] * twist * polish.scale, -vmax, vmax))
        polish.set_lam_guess(n, 0, relaxed["lam"][n, m])
        if polish.speed is not None:
            prog.SetInitialGuess(polish.speed[n, 0], relaxed["p"][n, m] * relaxed["speed"][n, m])


def sharpen_probabilities(program: Program, blend: dict) -> None:
    """Stage 2 starts from p proportional to the share of the blended step each pusher carried.

    Uniform p is a stationary point of the entropy term (its maximum) and, when the
    pushers' contributions balance, of the whole stage-2 cost: started there, the
    solver can stop with p uniform. The share p * speed breaks the tie towards the
    pushers that moved the pad; each speed is rescaled to keep p * speed (capped at
    the speed limit), so the blended step is kept where the cap allows.
    """
    if program.speed is None or not isinstance(program.p[0, 0], sym.Variable):
        return
    floor, vmax = program.options.tolerances.probability_floor, program.options.tolerances.speed_limit_mps
    share = blend["p"] * blend["speed"]
    total = share.sum(axis=1, keepdims=True)
    K = share.shape[1]
    uniform = np.full_like(share, 1.0 / K)
    fraction = np.divide(share, total, out=uniform, where=total > 1e-12)
    p = floor + (1.0 - K * floor) * fraction
    speed = np.minimum(vmax, blend["p"] * blend["speed"] / p)
    set_guess(program.prog, program.p, p)
    program.set_speed_guess(speed, p)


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

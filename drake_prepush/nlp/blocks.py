"""The blocks of the NLP, added to a `Draft` in the order `program.build_program` calls them.

Each `add_*` function adds one block's variables, constraints or costs (see the docstring of
`drake_prepush.nlp.program` for the equations) and records what the later blocks read; the order of
every variable, constraint and cost in the built program is that order.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake import symbolic as sym
from pydrake.solvers import MathematicalProgram

from drake_prepush import mechanics
from drake_prepush.nlp.evaluators import (
    ConeResidual, CoverResidual, EdgeModel, ShootingCoverResidual, state_inputs)
from drake_prepush.nlp.options import HORIZON_BOUNDS_S, Options
from drake_prepush.plan.model import theta_bound
from drake_prepush.scenario import Scenario


def _as_expression(value) -> sym.Expression:
    return value if isinstance(value, sym.Expression) else sym.Expression(value)


def smooth_abs(value, eps: float):
    """s(r) = sqrt(r^2 + eps^2) - eps: within eps of |r|, smooth at 0."""
    return sym.sqrt(value * value + eps * eps) - eps


def smooth_norm(dx, dz, eps: float):
    return sym.sqrt(dx * dx + dz * dz + eps * eps) - eps


LOG_FLOOR = 1e-12   # below every probability bound (Tolerances.probability_floor)


def _guarded_log(value):
    """log(max(value, LOG_FLOOR)): log itself wherever a probability respects its bounds. SNOPT can
    evaluate a point outside them (a probability of -0.14 was seen on a held-out blob), where Drake's
    log raises and would end the whole plan."""
    return sym.log(sym.max(value, LOG_FLOOR))


def entropy(p) -> Any:
    """H(p) = -sum p log p (nats); generic over floats and Expressions (p > 0; `_guarded_log`)."""
    log = np.log if np.asarray(p).dtype != object else _guarded_log
    return -sum(v * log(v) for v in p)


def kl_divergence(p, q) -> Any:
    """KL(p || q) = sum p (log p - log q) >= 0, 0 iff p == q (p, q > 0; `_guarded_log`)."""
    log = np.log if np.asarray(p).dtype != object and np.asarray(q).dtype != object else _guarded_log
    return sum(a * (log(a) - log(b)) for a, b in zip(p, q))


@dataclass
class Draft:
    """The program under construction: what each block builder adds and the later ones read."""

    prog: MathematicalProgram
    scenario: Scenario
    options: Options
    N: int
    horizon: float
    pusher_ids: np.ndarray
    scale: np.ndarray
    twist_variables: bool
    start: Any = None
    goal: Any = None
    start_box: Any = None
    goal_box: Any = None
    T: Any = None
    lam: Any = None
    pairs: Any = None
    generators: Any = None
    xi: Any = None
    p: Any = None
    speed: Any = None
    carried: Any = None
    steps: Any = None       # (N, K, 3) p xi, scaled, with carried speeds
    P: Any = None
    psi: Any = None
    relief_box: Any = None

    @classmethod
    def new(cls, scenario: Scenario, options: Options) -> "Draft":
        N = int(options.num_steps or scenario.problem.num_steps)
        # Single shooting keeps xi as variables: as expressions of lam, speed and P_n, every rollout
        # state would nest all earlier ones and the expressions would grow without bound.
        return cls(prog=MathematicalProgram(), scenario=scenario, options=options, N=N,
                   horizon=float(options.horizon_s or scenario.problem.horizon_s),
                   pusher_ids=_pusher_ids(scenario, options, N), scale=mechanics.scaling(scenario),
                   twist_variables=options.twist_variables or not options.transcription)

    @property
    def K(self) -> int:
        return self.pusher_ids.shape[1]

    @property
    def relaxed_p(self) -> bool:
        return self.options.pushers is None and not self.options.integer


def _pusher_ids(scenario: Scenario, options: Options, N: int) -> np.ndarray:
    """(N, K) scenario pusher index of each (segment, slot): every pusher, or the fixed one."""
    M = len(scenario.pushers)
    if options.pushers is None:
        return np.tile(np.arange(M), (N, 1))
    fixed = [int(i) for i in options.pushers]
    if len(fixed) != N:
        raise ValueError(f"pushers = {fixed}: expected one pusher index per segment ({N})")
    if any(not 0 <= i < M for i in fixed):
        raise ValueError(f"pushers = {fixed}: expected indices in 0..{M - 1}")
    return np.array(fixed).reshape(N, 1)


def add_problem_variables(d: Draft, start, goal) -> None:
    """P_0 and the goal as variables pinned by bounding boxes (Program.set_problem), and T."""
    prog, scenario = d.prog, d.scenario
    d.start = prog.NewContinuousVariables(3, "P0")
    d.goal = prog.NewContinuousVariables(3, "goal")
    start = scenario.problem.start if start is None else start
    goal = scenario.problem.goal if goal is None else goal
    d.start_box = prog.AddBoundingBoxConstraint(np.asarray(start, float), np.asarray(start, float), d.start)
    d.goal_box = prog.AddBoundingBoxConstraint(np.asarray(goal, float), np.asarray(goal, float), d.goal)
    if d.options.free_time:
        d.T = prog.NewContinuousVariables(1, "T")[0]
        prog.AddBoundingBoxConstraint(*HORIZON_BOUNDS_S, d.T)
        prog.SetInitialGuess(d.T, min(max(d.horizon, HORIZON_BOUNDS_S[0]), HORIZON_BOUNDS_S[1]))
    else:
        d.T = d.horizon


def add_forces(d: Draft) -> None:
    """Each pusher's force: 3 pair forces (relaxed exact cone, xi expressions) or 4 edge forces."""
    prog, options, N, K = d.prog, d.options, d.N, d.K
    if options.edge_pairs and options.cone == "exact" and d.relaxed_p and not d.twist_variables:
        d.generators = {int(m): mechanics.edge_pair_generators(d.scenario.pushers[int(m)])
                        for m in np.unique(d.pusher_ids)}
        if any(g is None for g in d.generators.values()):
            d.generators = None
    tol = options.tolerances
    lam_max = tol.generator_max if options.cone == "polyhedral" else tol.pusher_force_max
    f = options.force_margin
    if d.generators is not None:
        # Pair forces c = (lam_1 + lam_2, lam_3 + lam_4, lam_1 - lam_2 + lam_3 - lam_4) (mechanics.
        # edge_pair_generators): c_1, c_2 in [2 f S, lam_max] and |c_3| <= (1 - 4 f) S, S = c_1 + c_2, is
        # exactly the set of pair forces of the 4 edge forces with lam_k >= f sum_j lam_j
        # (mechanics.edge_pair_split gives such a lam), with each contact's total c_i <= lam_max.
        d.pairs = prog.NewContinuousVariables(N * K * 3, "c").reshape(N, K, 3)
        prog.AddBoundingBoxConstraint(np.tile([0.0, 0.0, -2 * lam_max], N * K),
                                      np.tile([lam_max, lam_max, 2 * lam_max], N * K), d.pairs.reshape(-1))
        rows = [[1 - 4 * f, 1 - 4 * f, -1.0], [1 - 4 * f, 1 - 4 * f, 1.0]]
        if f > 0:
            rows += [[1 - 2 * f, -2 * f, 0.0], [-2 * f, 1 - 2 * f, 0.0]]
        rows = np.array(rows)
        for n in range(N):
            for k in range(K):
                prog.AddLinearConstraint(rows, np.zeros(len(rows)), np.full(len(rows), np.inf), d.pairs[n, k])
        return
    d.lam = prog.NewContinuousVariables(N * K * 4, "lam").reshape(N, K, 4)
    prog.AddBoundingBoxConstraint(0.0, lam_max, d.lam.reshape(-1))
    if f > 0:
        # lam_k - f sum_j lam_j >= 0 for each of a pusher's 4 edges: strictly inside the cone.
        margin_rows = np.eye(4) - f * np.ones((4, 4))
        for n in range(N):
            for k in range(K):
                prog.AddLinearConstraint(margin_rows, np.zeros(4), np.full(4, np.inf), d.lam[n, k])


def add_twists_and_probabilities(d: Draft) -> None:
    """xi (variables, or an array the cone block fills with expressions) and p with sum_m p = 1."""
    prog, options, N, K = d.prog, d.options, d.N, d.K
    vmax = options.tolerances.speed_limit_mps
    if d.twist_variables:
        d.xi = prog.NewContinuousVariables(N * K * 3, "xi").reshape(N, K, 3)
        prog.AddBoundingBoxConstraint(-vmax, vmax, d.xi.reshape(-1))
    else:
        d.xi = np.empty((N, K, 3), dtype=object)   # filled with expressions by _add_exact_cone
    if options.pushers is not None:
        d.p = np.ones((N, K))
    elif options.integer:
        d.p = prog.NewBinaryVariables(N * K, "p").reshape(N, K)
    else:
        d.p = prog.NewContinuousVariables(N * K, "p").reshape(N, K)
        prog.AddBoundingBoxConstraint(options.tolerances.probability_floor, 1.0, d.p.reshape(-1))
    if options.pushers is None:
        for n in range(N):
            prog.AddLinearEqualityConstraint(np.ones((1, K)), [1.0], d.p[n])   # Eq. 6e / 9


def add_speeds(d: Draft) -> None:
    """The exact cone's speeds: variables, or carried speeds w = p * speed with speed = w / p."""
    prog, options, N, K = d.prog, d.options, d.N, d.K
    vmax = options.tolerances.speed_limit_mps
    # The carried speed w = p * speed replaces speed as the variable where the product p * speed
    # appears only in the dynamics (p continuous and >= floor > 0, xi an expression).
    use_carried = (options.carried_steps and options.cone == "exact" and options.transcription
                   and not d.twist_variables and d.relaxed_p)
    if use_carried:
        d.carried = carried = prog.NewContinuousVariables(N * K, "w").reshape(N, K)
        prog.AddBoundingBoxConstraint(0.0, vmax, carried.reshape(-1))
        # w <= vmax p, i.e. speed = w / p <= vmax (linear).
        prog.AddLinearConstraint(np.hstack([np.eye(N * K), -vmax * np.eye(N * K)]), np.full(N * K, -np.inf),
                                 np.zeros(N * K), np.concatenate([carried.reshape(-1), d.p.reshape(-1)]))
        d.speed = np.array([[carried[n, k] / d.p[n, k] for k in range(K)] for n in range(N)], dtype=object)
        d.steps = np.empty((N, K, 3), dtype=object)   # p xi, scaled
    elif options.cone == "exact":
        d.speed = prog.NewContinuousVariables(N * K, "speed").reshape(N, K)
        prog.AddBoundingBoxConstraint(0.0, vmax, d.speed.reshape(-1))   # |xi_scaled| = speed <= vmax
    if options.variable_scaling:
        speed_variables = d.carried if use_carried else (d.speed if options.cone == "exact" else None)
        for v in ([] if speed_variables is None else speed_variables.reshape(-1)):
            prog.SetVariableScaling(v, vmax)


def _add_exact_cone(d: Draft, n: int, pad) -> None:
    """Eq. 6b with the exact cone at P_n for every pusher of segment n (docs/mechanics.md)."""
    scenario = d.scenario
    budget = scenario.grasp.friction_budget_N
    re = scenario.grasp.torsion_radius_m
    for k in range(d.K):
        m = int(d.pusher_ids[n, k])
        # lam is in units of the friction budget (dimensionless, O(1)) for conditioning.
        if d.twist_variables:
            residuals = mechanics.exact_cone_residuals(scenario, scenario.pushers[m], pad, budget * d.lam[n, k],
                                                       d.speed[n, k], d.xi[n, k] / d.scale)
            for residual in residuals:
                d.prog.AddConstraint(_as_expression(residual), 0.0, 0.0)
            continue
        if d.pairs is not None:
            u = mechanics.support_wrench_of(scenario, pad, budget * (d.pairs[n, k] @ d.generators[m]))
        else:
            u = mechanics.support_wrench(scenario, scenario.pushers[m], pad, budget * d.lam[n, k])
        d.prog.AddConstraint(_as_expression(mechanics.limit_surface_value(scenario, u)), 1.0, 1.0)
        # The scaled twist is the limit-surface normal times the speed (see exact_cone_residuals).
        speed = d.speed[n, k]
        d.xi[n, k] = np.array([speed * u[0], speed * u[1], speed * u[2] / re])
        if d.steps is not None:   # p xi = w (u_f, u_tau / (r e)), no division in the program
            w = d.carried[n, k]
            d.steps[n, k] = np.array([w * u[0], w * u[1], w * u[2] / re])


def _rate(d: Draft, n: int):
    """Blended state rate of segment n (Eq. 9): sum_m p xi, unscaled."""
    if d.steps is not None:
        return sum(d.steps[n, k] for k in range(d.K)) / d.scale
    return sum(d.p[n, k] * d.xi[n, k] for k in range(d.K)) / d.scale


def add_states_and_dynamics(d: Draft) -> None:
    """P_1..P_N: variables tied by Eq. 6d (transcription) or rollout expressions (single shooting),
    with the exact cone of each segment at the state it starts from."""
    prog, options, N = d.prog, d.options, d.N
    delta = d.T / N
    exact = options.cone == "exact"
    if not options.transcription:
        P = [np.array([_as_expression(v) for v in d.start])]
        for n in range(N):
            if exact:
                _add_exact_cone(d, n, np.array([P[n][0], P[n][1]], dtype=object))
            P.append(P[-1] + delta * _rate(d, n))   # single shooting: states are rollout expressions
        d.P = np.array(P, dtype=object)
        return
    P_vars = prog.NewContinuousVariables(N, 3, "P")
    d.P = P = np.vstack([d.start[None, :], P_vars])
    if options.variable_scaling:
        # SNOPT sees O(1) states (m and rad are 20-100 times smaller than the other variables).
        bounds = d.scenario.pad_region.bounds
        state_scale = 0.5 * float(max(bounds[2] - bounds[0], bounds[3] - bounds[1]))
        for v in P_vars.reshape(-1):
            prog.SetVariableScaling(v, state_scale)
    for n in range(N):
        if exact:
            _add_exact_cone(d, n, np.array([P[n][0], P[n][1]], dtype=object))
        step = _rate(d, n)
        for c in range(3):   # Eq. 6d as equality constraints (direct transcription)
            prog.AddConstraint(_as_expression(P[n + 1, c] - P[n, c] - delta * step[c]), 0.0, 0.0)


def add_polyhedral_cone(d: Draft) -> None:
    """cone="polyhedral": xi = sum_k lam_k E_k(P_n), one evaluator per segment (docs/mechanics.md)."""
    if d.options.cone != "polyhedral":
        return
    model = EdgeModel.build(d.scenario, d.pusher_ids[0]) if d.options.pushers is None else None
    for n in range(d.N):
        seg_model = model or EdgeModel.build(d.scenario, d.pusher_ids[n])
        state_vars, state_map = state_inputs(d.options, n, d.start, d.P, d.p, d.xi, d.T, d.N, d.scale)
        evaluator = ConeResidual(seg_model, d.K, len(state_vars), state_map)
        inputs = np.concatenate([state_vars, d.xi[n].reshape(-1), d.lam[n].reshape(-1)])
        d.prog.AddConstraint(evaluator, np.zeros(3 * d.K), np.zeros(3 * d.K), inputs,
                             description=f"polyhedral motion cone, segment {n}")


def add_region(d: Draft) -> None:
    """Segments of a non-convex pad region: binary pieces (Eq. 8) or the smooth cover (default)."""
    if d.scenario.pad_region.is_convex:
        return
    if d.options.region_piece is not None:
        _add_piece_region(d)
    elif d.options.region == "binary":
        _add_binary_region(d)
    else:
        _add_cover_region(d)


def _add_piece_region(d: Draft) -> None:
    """Every state P_1..P_N in cover piece `options.region_piece`, by its half-planes with the containment
    margin: the piece is convex, so with P_0 in it too every segment stays in it (and in the region)."""
    cover = d.scenario.pad_region.planning_cover   # inside the piece (`Region.planning_cover`)
    piece = d.options.region_piece
    if piece >= len(cover):
        raise ValueError(f"region_piece = {piece}: expected the index of one of the {len(cover)} cover pieces")
    A, b = cover[piece]
    margin_m = d.options.tolerances.containment_margin_m
    for n in range(1, d.N + 1):
        for i in range(len(b)):
            d.prog.AddConstraint(_as_expression(A[i, 0] * d.P[n][0] + A[i, 1] * d.P[n][1]), -np.inf, b[i] - margin_m)


def _add_binary_region(d: Draft) -> None:
    """Eq. 8 per segment: psi_{l,n} = 1 puts both ends of segment n in cover piece l, by big-M.

    Per segment rather than per state (sum_l psi = 1): a convex piece then holds the whole
    straight segment, so the pad never cuts a corner. The pieces are the region's overlapping
    cover (Region.cover): with the disjoint slabs a state would have to lie on the junction line
    inside both by the margin, which no state can, so no plan could cross a junction. P_0 (given,
    perhaps on a boundary) carries no margin.
    """
    prog, region, P, N = d.prog, d.scenario.pad_region, d.P, d.N
    margin_m = d.options.tolerances.containment_margin_m
    pieces = region.cover
    d.psi = prog.NewBinaryVariables(N, len(pieces), "psi")
    corners = np.array([[region.bounds[i], region.bounds[j]] for i in (0, 2) for j in (1, 3)])
    for n in range(N):
        prog.AddLinearEqualityConstraint(np.ones((1, len(pieces))), [1.0], d.psi[n])
        for end, margin in ((P[n], 0.0 if n == 0 else margin_m), (P[n + 1], margin_m)):
            for l, (A, b) in enumerate(pieces):
                # M: the largest violation of piece l's half-planes over the region's bounding box.
                big_m = np.max(corners @ A.T - b, axis=0) + margin
                for i in range(len(b)):
                    prog.AddConstraint(_as_expression(A[i, 0] * end[0] + A[i, 1] * end[1] - b[i]
                                                      + margin - big_m[i] * (1 - d.psi[n, l])), -np.inf, 0.0)


def _add_cover_region(d: Draft) -> None:
    """Every segment in one piece of the region's overlapping convex cover (Region.cover_value).

    The straight segment between two states in a non-convex region can leave it (cut the corner
    at a junction), so states alone are not enough: a smooth max over pieces of the smooth min of
    both ends' half-plane slacks, exact up to the smoothing (this replaces sampled interior
    points). P_0 is fixed, so segment 0 may only use the pieces that hold the start: `relief`
    (pinned by set_problem) is 0 for those and COVER_EXCLUDED for the others; P_0 may lie on
    their boundary, where a margin could not hold, so only P_1 is constrained (as the ends P_1, P_1).
    """
    prog, region, P, N, tol = d.prog, d.scenario.pad_region, d.P, d.N, d.options.tolerances
    relief = prog.NewContinuousVariables(len(region.cover), "relief")
    d.relief_box = prog.AddBoundingBoxConstraint(np.zeros(len(region.cover)), np.zeros(len(region.cover)),
                                                 relief)
    margin = np.full(N, tol.containment_margin_m)
    if d.options.transcription:
        inputs = np.concatenate([np.asarray(P[1:, :2]).reshape(-1), relief])
        prog.AddConstraint(CoverResidual(region, N, tol.cover_smoothing_m), margin,
                           np.full(N, np.inf), inputs, description="segments in the pad region's cover")
        return
    # Rollout states are functions of the steps: the same evaluator, chained through each state's map.
    state_vars, _ = state_inputs(d.options, N, d.start, P, d.p, d.xi, d.T, N, d.scale)
    position = {variable.get_id(): k for k, variable in enumerate(state_vars)}
    maps = []
    for n in range(1, N + 1):
        variables, state_map = state_inputs(d.options, n, d.start, P, d.p, d.xi, d.T, N, d.scale)
        maps.append((np.array([position[variable.get_id()] for variable in variables]), state_map))
    evaluator = ShootingCoverResidual(CoverResidual(region, N, tol.cover_smoothing_m), maps, len(state_vars))
    prog.AddConstraint(evaluator, margin, np.full(N, np.inf), np.concatenate([state_vars, relief]),
                       description="segments in the pad region's cover")


def add_state_constraints(d: Draft) -> None:
    """At P_1..P_N (P_0 is the given start): the convex region's half-planes or the sigmoid blend
    (Eq. 7, 11-12), the grasp holds (docs/mechanics.md), the |theta| limit."""
    region, tol = d.scenario.pad_region, d.options.tolerances
    limit = theta_bound(d.scenario)   # the limit less a margin above the solver's tolerance
    states = d.psi is None and (region.is_convex or d.options.region == "sigmoid")
    for n in range(1, d.N + 1):
        x, z, theta = d.P[n]
        if states:
            for g in region.smooth_constraints(x, z, d.scenario.weights.sigmoid_alpha):
                d.prog.AddConstraint(_as_expression(g), tol.containment_margin_m, np.inf)
        d.prog.AddConstraint(_as_expression(mechanics.grasp_margin(d.scenario, np.array([x, z], dtype=object))),
                             tol.grasp_margin_min, np.inf)
        d.prog.AddConstraint(_as_expression(theta), -limit, limit)


def add_costs(d: Draft) -> dict:
    """Eq. 14 with corrected signs; returns the terms (name -> Expression, weights included).

    Each term is added as one cost per segment (or pair of segments): Drake differentiates an
    expression with respect to all of its variables, so a single sum over N segments would cost
    N times more per gradient than its N pieces.
    """
    weights, tol, options, P, p, N = d.scenario.weights, d.options.tolerances, d.options, d.P, d.p, d.N
    g = P[N] - d.goal
    pieces = {"goal": (1.0, [weights.lambda_s * smooth_norm(g[0], g[1], tol.goal_smoothing)
                             + weights.lambda_theta * smooth_abs(g[2], tol.goal_smoothing)]),
              "path": (weights.lambda_p, [smooth_norm(P[n + 1][0] - P[n][0], P[n + 1][1] - P[n][1],
                                                      tol.path_smoothing) for n in range(N)])}
    if options.pushers is None and not options.integer:
        pieces["entropy"] = (weights.lambda_e, [entropy(p[n]) for n in range(N)])
        if N > 1:
            pieces["kl"] = (weights.lambda_kl, [kl_divergence(p[n + 1], p[n]) for n in range(N - 1)])
    elif options.pushers is None and options.integer and N > 1:
        # Number of switches between consecutive one-hot p (replaces KL for binary p).
        pieces["switches"] = (weights.lambda_kl, [1 - p[n + 1] @ p[n] for n in range(N - 1)])
    terms = {name: weight * sum(parts) for name, (weight, parts) in pieces.items()}
    for name, (weight, parts) in pieces.items():
        if weight == 0:
            continue
        for part in parts:
            if not _is_zero(part):
                d.prog.AddCost(_as_expression(weight * part))
    return terms


def _is_zero(expression) -> bool:
    return isinstance(expression, (int, float)) and expression == 0

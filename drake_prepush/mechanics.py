"""Motion cones of a line-contact pusher under an ellipsoidal limit surface and gravity.

Conventions (mechanics.md 1-2): the plane is (x, z) with z up, angles and
torques counter-clockwise, a x b = a_x b_z - a_z b_x. Wrenches are
(f_x, f_z, tau); twists are *state rates* (x_dot, z_dot, theta_dot): the pad
centre's velocity relative to the object in frame O (m/s) and the relative
angular rate (rad/s). The state P = (x, z, theta) is the pad (frame S) in O.

One implementation serves every planner: the functions taking a pad position
are written with numpy operations only, so `pad_xz` may hold floats,
`AutoDiffXd` or `symbolic.Expression` (numpy object arrays dispatch sqrt).
For a round pad with an isotropic limit surface the cone depends only on the
pad position, never on theta (mechanics.md 2.2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog, nnls

from drake_prepush.scenario import Pusher, Scenario


def cross2(a, b):
    """Planar cross product a x b = a_x b_z - a_z b_x (moment of force b applied at a)."""
    return a[0] * b[1] - a[1] * b[0]


def edge_wrenches(pusher: Pusher) -> np.ndarray:
    """(4, 3) unit pusher wrenches on the object, about O: the edges of the generalized friction cone.

    Order (mechanics.md 2.9): contact 1 with e = cos(b) n + sin(b) t, contact 1
    with -, contact 2 with +, contact 2 with -, where b = atan(mu_p).
    """
    beta = np.arctan(pusher.friction)
    rows = []
    for contact in pusher.contacts:
        for sign in (1.0, -1.0):
            force = np.cos(beta) * pusher.normal + sign * np.sin(beta) * pusher.tangent
            rows.append([force[0], force[1], cross2(contact, force)])
    return np.array(rows)


def gravity_wrench(scenario: Scenario) -> np.ndarray:
    """(3,) gravity wrench on the object about O: (m g_O, c_O x m g_O), N and N m."""
    force = scenario.object.mass_kg * scenario.gravity_vector
    return np.array([force[0], force[1], cross2(scenario.object.center_of_mass, force)])


def _about_pad(wrench, pad_xz):
    """Moves a wrench's moment from O to the pad centre: (f, tau - s x f). Generic scalars."""
    return np.array([wrench[0], wrench[1], wrench[2] - cross2(pad_xz, wrench[:2])], dtype=object
                    if _is_object(pad_xz) else float)


def _is_object(values) -> bool:
    return np.asarray(values).dtype == object


def _quadratic_form(a_diag, u, v):
    return a_diag[0] * u[0] * v[0] + a_diag[1] * u[1] * v[1] + a_diag[2] * u[2] * v[2]


def gravity_load(scenario: Scenario, pad_xz):
    """q: the normalised support wrench (about the pad, frame O) that holds gravity alone."""
    budget = scenario.grasp.friction_budget_N
    return -_about_pad(gravity_wrench(scenario), np.asarray(pad_xz)) / budget


def grasp_margin(scenario: Scenario, pad_xz):
    """1 - q^T A q: positive iff the grasp holds the object against gravity at this pad position.

    This is -gamma of mechanics.md 2.3; the grasp holds iff
    |s_x - c_x| < r e sqrt((mu_s F_N / (m g))^2 - 1) for vertical gravity.
    Generic over float, AutoDiffXd and Expression.
    """
    a_diag = np.diag(scenario.grasp.limit_surface_matrix)
    q = gravity_load(scenario, pad_xz)
    return 1.0 - _quadratic_form(a_diag, q, q)


def grasp_holding_half_width(scenario: Scenario) -> float:
    """m: the grasp holds iff |s_x - c_x| is below this (vertical gravity); inf without gravity."""
    weight = scenario.object.mass_kg * scenario.gravity_mps2
    ratio = scenario.grasp.friction_budget_N / weight if weight > 0 else np.inf
    if ratio <= 1:
        return 0.0
    return scenario.grasp.torsion_radius_m * np.sqrt(ratio ** 2 - 1)


@dataclass(frozen=True)
class EdgeSolution:
    """Per-edge solve of the force balance on the limit surface (mechanics.md 2.3-2.4).

    pusher_force_N[k]: a* (N), the magnitude of edge wrench k.
    support_wrench[k]: u_hat (normalised, frame O, about the pad), on the limit surface.
    twists[k]: the edge twist A u_hat as a state rate (m/s, m/s, rad/s).
    feasible: whether a stable push exists (the grasp holds: gamma < 0).
    """

    pusher_force_N: np.ndarray
    support_wrench: np.ndarray
    twists: np.ndarray
    feasible: bool


def solve_edges(scenario: Scenario, pusher: Pusher, pad_xz) -> tuple:
    """Closed-form edge solve, generic over scalar types.

    Returns (a, u_hat, twists, margin) with a (4,), u_hat (4, 3), twists (4, 3)
    and margin = 1 - q^T A q (the grasp holds iff margin > 0). When the grasp
    holds the chosen root a_+ is the unique positive one. When it does not,
    the values are meaningless (the square root may be of a negative number);
    callers must test `margin` (use `edge_solution` for floats).
    """
    pad_xz = np.asarray(pad_xz)
    budget = scenario.grasp.friction_budget_N
    a_diag = np.diag(scenario.grasp.limit_surface_matrix)
    q = gravity_load(scenario, pad_xz)
    gamma = _quadratic_form(a_diag, q, q) - 1.0
    forces, supports, twists = [], [], []
    for wrench in edge_wrenches(pusher):
        u = -_about_pad(wrench, pad_xz) / budget
        alpha = _quadratic_form(a_diag, u, u)
        beta_q = _quadratic_form(a_diag, u, q)
        discriminant = beta_q * beta_q - alpha * gamma
        a = (-beta_q + np.sqrt(discriminant)) / alpha
        u_hat = a * u + q
        forces.append(a)
        supports.append(u_hat)
        twists.append(a_diag * u_hat)
    dtype = object if _is_object(pad_xz) else float
    return (np.array(forces, dtype=dtype), np.array(supports, dtype=dtype),
            np.array(twists, dtype=dtype), -gamma)


def edge_solution(scenario: Scenario, pusher: Pusher, pad_xz) -> EdgeSolution:
    """Float edge solve with the feasibility verdict; never returns NaN twists."""
    pad_xz = np.asarray(pad_xz, dtype=float)
    a_diag = np.diag(scenario.grasp.limit_surface_matrix)
    q = gravity_load(scenario, pad_xz)
    if 1.0 - _quadratic_form(a_diag, q, q) <= 0:
        nothing = np.zeros((4, 3))
        return EdgeSolution(np.zeros(4), nothing, nothing, False)
    forces, supports, twists, _ = solve_edges(scenario, pusher, pad_xz)
    return EdgeSolution(forces, supports, twists, True)


def edge_twists(scenario: Scenario, pusher: Pusher, pad_xz) -> np.ndarray:
    """(4, 3) edge twists (state rates) of the motion cone; generic over scalar types.

    Warning: under gravity cone{edge twists} is only an approximation of the motion cone
    and can be far too large (for the floor at the reference parameters it is all of R^3).
    A planner that must produce physically stable pushes should constrain twists with the
    exact force balance instead: `support_wrench` + `limit_surface_value` (see below).
    """
    return solve_edges(scenario, pusher, pad_xz)[2]


def scaling(scenario: Scenario) -> np.ndarray:
    """(3,) multipliers (1, 1, r e) that turn a state rate into three velocities (m/s).

    In these coordinates the edge twists have unit norm, and distances between
    twists weigh rotation and translation alike (mechanics.md 2.5).
    """
    return np.array([1.0, 1.0, scenario.grasp.torsion_radius_m])


@dataclass(frozen=True)
class MotionCone:
    """The motion cone of one pusher at one pad position (floats).

    `edges` are the four edge twists of [C]/[P]. `contains` and `project` use the
    EXACT cone (the force balance on the limit surface, mechanics.md 2.6), because
    under gravity the polyhedral cone{edges} can be far too large: for the floor at
    the reference parameters it is all of R^3. The polyhedral versions are kept for
    parity with the paper as `contains_polyhedral` and `project_polyhedral`.
    """

    scenario: Scenario
    pusher: Pusher
    pad_xz: np.ndarray
    feasible: bool
    edges: np.ndarray          # (4, 3) state rates
    scale: np.ndarray          # (3,) see `scaling`

    @property
    def scaled_edges(self) -> np.ndarray:
        return self.edges * self.scale

    def solid_angle_sr(self) -> float:
        """Solid angle (sr) of the polyhedral cone in scaled coordinates; 0 when infeasible or flat."""
        if not self.feasible:
            return 0.0
        if self.polyhedral_is_everything:
            return 4 * np.pi
        return cone_solid_angle(self.scaled_edges)

    @property
    def degenerate(self) -> bool:
        """True when the cone is flat (e.g. mu_p -> 0 merges the two edges at each contact)."""
        return (not self.feasible) or self.solid_angle_sr() < 1e-9

    @property
    def polyhedral_is_everything(self) -> bool:
        """True when the four edges positively span R^3 (the polyhedral cone admits every twist)."""
        if not self.feasible:
            return False
        result = linprog(np.zeros(4), A_eq=self.scaled_edges.T, b_eq=np.zeros(3),
                         bounds=[(1, None)] * 4, method="highs")
        return result.status == 0

    def contains(self, twist, rel_tol: float = 1e-7) -> bool:
        """Is `twist` a stable push (exact cone)? The zero twist always is."""
        twist = np.asarray(twist, dtype=float)
        if not np.any(twist):
            return True
        if not self.feasible:
            return False
        return exact_membership(self.scenario, self.pusher, self.pad_xz, twist, rel_tol).inside

    def project(self, twist) -> tuple[np.ndarray, float]:
        """Closest stable push to `twist` (exact cone, scaled coordinates): (projection, distance)."""
        return project_exact(self.scenario, self.pusher, self.pad_xz, twist)

    def project_polyhedral(self, twist) -> tuple[np.ndarray, float]:
        """Closest point of cone{edges} to `twist` in scaled coordinates (NNLS): (projection, distance)."""
        twist = np.asarray(twist, dtype=float)
        if not self.feasible:
            return np.zeros(3), float(np.linalg.norm(twist * self.scale))
        weights, residual = nnls(self.scaled_edges.T, twist * self.scale)
        return weights @ self.edges, float(residual)

    def contains_polyhedral(self, twist, rel_tol: float = 1e-9) -> bool:
        """Membership in the polyhedral cone{edges} (relative to the twist's scaled norm)."""
        twist = np.asarray(twist, dtype=float)
        norm = float(np.linalg.norm(twist * self.scale))
        if norm == 0.0:
            return True
        if not self.feasible:
            return False
        return self.project_polyhedral(twist)[1] <= rel_tol * norm


def motion_cone(scenario: Scenario, pusher: Pusher | int, pad_xz) -> MotionCone:
    """The motion cone of a pusher (object or index into scenario.pushers) at a pad position."""
    if isinstance(pusher, (int, np.integer)):
        pusher = scenario.pushers[int(pusher)]
    solution = edge_solution(scenario, pusher, pad_xz)
    return MotionCone(scenario, pusher, np.asarray(pad_xz, dtype=float)[:2], solution.feasible,
                      solution.twists, scaling(scenario))


def cone_solid_angle(rays: np.ndarray) -> float:
    """Solid angle (sr) of cone{rays} for a pointed convex cone; 0 when the rays are coplanar."""
    unit = rays / np.linalg.norm(rays, axis=1)[:, None]
    axis = unit.sum(axis=0)
    if np.linalg.norm(axis) < 1e-12:
        return 0.0
    axis /= np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    angles = np.arctan2(unit @ e2, unit @ e1)
    ordered = unit[np.argsort(angles)]
    # Spherical convex hull is not needed for 4 rays of a polyhedral cone whose rays
    # all lie on its boundary; fan-triangulate from the first ray (Van Oosterom-Strackee).
    total = 0.0
    a = ordered[0]
    for b, c in zip(ordered[1:-1], ordered[2:]):
        numerator = abs(np.dot(a, np.cross(b, c)))
        denominator = 1 + np.dot(a, b) + np.dot(b, c) + np.dot(c, a)
        total += 2 * np.arctan2(numerator, denominator)
    return float(total)


def _largest_weight_floor(edges: np.ndarray, wrench: np.ndarray) -> float:
    """max t such that wrench = edges^T lambda with lambda >= 0 and lambda >= t (t capped at
    |wrench|_1 + 1); -inf when no lambda >= 0 exists.

    Four edges of rank 3 (a line contact): the representations are lambda_0 + s n, n spanning the
    null space of edges^T, and t(s) = min_k (lambda_0 + s n)_k is concave and piecewise linear in s,
    so its maximum is at the crossing of two of the lines (closed form, about 100 times faster than
    the LP). Otherwise the LP. Tested against the LP."""
    count = len(edges)
    cap = float(np.abs(wrench).sum() + 1.0)
    if count == 4:
        _, singular, vt = np.linalg.svd(edges.T)
        if singular[-1] > 1e-9 * singular[0]:
            particular = np.linalg.lstsq(edges.T, wrench, rcond=None)[0]
            slope = vt[-1] / np.max(np.abs(vt[-1]))
            flat = np.abs(slope) < 1e-12
            rising, falling = slope > 0, slope < 0
            if not falling.any() or not rising.any():
                # t(s) grows without bound along one direction unless a flat line caps it.
                best = float(np.min(particular[flat])) if flat.any() else cap
            else:
                i, j = np.nonzero(rising[:, None] & falling[None, :])
                crossings = (particular[j] - particular[i]) / (slope[i] - slope[j])
                values = np.min(particular[None, :] + crossings[:, None] * slope[None, :], axis=1)
                best = float(np.max(values))
            return min(best, cap) if best >= 0 else -np.inf
    cost = np.zeros(count + 1)
    cost[-1] = -1.0  # maximise t
    equality = np.hstack([edges.T, np.zeros((3, 1))])
    floor_rows = np.hstack([-np.eye(count), np.ones((count, 1))])  # t - lambda_k <= 0
    result = linprog(cost, A_ub=floor_rows, b_ub=np.zeros(count), A_eq=equality, b_eq=wrench,
                     bounds=[(0, None)] * count + [(None, np.abs(wrench).sum() + 1.0)], method="highs")
    return float(-result.fun) if result.status == 0 else -np.inf


def edge_force_fraction(scenario: Scenario, pusher: Pusher | int, pad_xz, twist) -> float:
    """How far inside the pusher's friction cone a stable push is: the largest f such that the pusher
    wrench `twist` needs (mechanics.md 2.6) is sum_k lam_k w_k with every lam_k >= f sum_j lam_j (an LP
    over the representations). 0.25 at the cone's axis, 0 on its boundary (a contact force on the edge
    of its friction cone, or the centre of pressure at an end of the line contact); -inf when the twist
    is not in the exact cone; nan for a zero twist (no push, no pusher force to speak of).
    formulation.Options.force_margin constrains this from below."""
    if isinstance(pusher, (int, np.integer)):
        pusher = scenario.pushers[int(pusher)]
    if not np.any(np.asarray(twist, dtype=float)):
        return float("nan")
    member = exact_membership(scenario, pusher, pad_xz, twist, strict=False)
    wrench = member.pusher_wrench
    if not member.inside or not np.linalg.norm(wrench) > 0:
        return -np.inf
    edges = edge_wrenches(pusher)
    # Variables (lam_1..4, s, t): edges^T lam = s * wrench, sum lam = 1, lam_k >= t; maximise t.
    cost = np.zeros(6)
    cost[-1] = -1.0
    equality = np.zeros((4, 6))
    equality[:3, :4] = edges.T
    equality[:3, 4] = -wrench
    equality[3, :4] = 1.0
    floor_rows = np.hstack([-np.eye(4), np.zeros((4, 1)), np.ones((4, 1))])
    result = linprog(cost, A_ub=floor_rows, b_ub=np.zeros(4), A_eq=equality, b_eq=[0, 0, 0, 1],
                     bounds=[(0, None)] * 5 + [(None, 1.0)], method="highs")
    return float(-result.fun) if result.status == 0 else -np.inf


@dataclass(frozen=True)
class Membership:
    """Result of the exact stable-push check (mechanics.md 2.6)."""

    inside: bool               # xi is in the exact motion cone
    strictly_inside: bool      # every contact force strictly inside its friction cone
    pusher_wrench: np.ndarray  # (3,) N, N m about O: the pusher wrench the motion needs
    edge_weights: np.ndarray   # (4,) N, non-negative weights of the edge wrenches
    residual: float            # relative NNLS residual
    reason: str                # why it fails, '' when inside


def exact_membership(scenario: Scenario, pusher: Pusher | int, pad_xz, twist,
                     rel_tol: float = 1e-7, strict: bool = True) -> Membership:
    """Is `twist` a stable push for this pusher at this pad position? (mechanics.md 2.6)

    Independent of the edge construction: the limit-surface point with normal
    xi is u_hat = A^-1 xi / sqrt(xi^T A^-1 xi); the pusher must supply
    w_p = -(mu_s F_N [u_hat]_O + w_g), which must be a non-negative combination
    of the friction-cone edge wrenches.
    With strict=False the (costlier) strict-interior test is skipped.
    """
    if isinstance(pusher, (int, np.integer)):
        pusher = scenario.pushers[int(pusher)]
    pad_xz = np.asarray(pad_xz, dtype=float)[:2]
    xi = np.asarray(twist, dtype=float)
    a_inv = 1.0 / np.diag(scenario.grasp.limit_surface_matrix)
    if grasp_margin(scenario, pad_xz) <= 0:
        return Membership(False, False, np.zeros(3), np.zeros(4), np.inf,
                          "the grasp does not hold the object against gravity at this pad position")
    norm = np.sqrt(np.sum(a_inv * xi * xi))
    if norm == 0:
        return Membership(True, False, np.zeros(3), np.zeros(4), 0.0, "")
    u_hat = a_inv * xi / norm
    support = scenario.grasp.friction_budget_N * u_hat
    support_about_o = np.array([support[0], support[1], support[2] + cross2(pad_xz, support[:2])])
    pusher_wrench = -(support_about_o + gravity_wrench(scenario))
    edges = edge_wrenches(pusher)
    weights, residual = nnls(edges.T, pusher_wrench)
    relative = residual / max(np.linalg.norm(pusher_wrench), 1e-12)
    inside = relative <= rel_tol
    # Strictly inside W_p: some representation has every edge weight positive
    # (both contact forces strictly inside their friction cones). NNLS returns
    # one representation only, so ask an LP for the largest common weight floor.
    # (strict=False skips that LP and reports strictly_inside=False: for callers that only need `inside`.)
    strictly = bool(inside) and strict and _largest_weight_floor(edges, pusher_wrench) > 1e-9 * np.linalg.norm(pusher_wrench)
    reason = "" if inside else (
        f"the pusher wrench this motion needs is outside the {pusher.name} friction cone "
        f"(relative residual {relative:.2e})")
    return Membership(bool(inside), bool(strictly), pusher_wrench, weights, float(relative), reason)


# --- The exact motion cone --------------------------------------------------------------------
#
# Under gravity the polyhedral cone{edge twists} of [C]/[P] is only an approximation, and a
# poor one for the floor: at the reference parameters its four edges positively span all of
# R^3 at every pad position on the square (the cone admits every motion, including sliding
# the gripper up, which would need the floor to pull). The exact cone is the image of the
# wrench cone W_p under "find the limit-surface point, take its normal": each direction
# lambda of W_p (lambda >= 0, the edge weights) gives one twist direction. These functions
# parametrise it that way; the NLP uses the same force balance as equality constraints.


def support_wrench(scenario: Scenario, pusher: Pusher, pad_xz, edge_weights_N):
    """u: the normalised support wrench (frame O, about the pad) that balances the pusher
    wrench sum_k lambda_k w_k (lambda in N) and gravity. The push is a stable sliding push iff
    u^T A u = 1 (on the limit surface); the twist is then c A u for some speed c >= 0.
    Generic over float, AutoDiffXd and Expression (pad and weights)."""
    edges = edge_wrenches(pusher)
    return support_wrench_of(scenario, pad_xz, sum(edge_weights_N[k] * edges[k] for k in range(len(edges))))


def support_wrench_of(scenario: Scenario, pad_xz, pusher_wrench_N):
    """u of `support_wrench` for a given pusher wrench (3,) about O (N, N m). Generic scalars."""
    budget = scenario.grasp.friction_budget_N
    total = gravity_wrench(scenario) + np.asarray(pusher_wrench_N)
    return -_about_pad(total, np.asarray(pad_xz)) / budget


# Edge pairs: pair forces c = PAIR_MAP @ lam = (lam_1 + lam_2, lam_3 + lam_4, lam_1 - lam_2 + lam_3 - lam_4).
PAIR_MAP = np.array([[1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0], [1.0, -1.0, 1.0, -1.0]])


def edge_pair_generators(pusher: Pusher, tol: float = 1e-12):
    """(3, 3) wrenches G (rows, about O) with sum_k lam_k w_k = (PAIR_MAP @ lam) @ G, or None.

    With the edges of `edge_wrenches`, w_{1,2} = a_1 +- b_1 and w_{3,4} = a_2 +- b_2 where
    a_i = cos(beta) (n, c_i x n) is contact i's normal part and b_i = sin(beta) (t, c_i x t) its
    tangential part. The contacts of a line contact lie on a line along t, so c_1 x t = c_2 x t
    and b_1 = b_2 = b: the pusher wrench is c_1 a_1 + c_2 a_2 + c_3 b, a function of the three pair
    forces alone (the fourth direction of lam, moving tangential force from one end to the
    other, changes nothing). The wrench cone {lam >= 0} is then {c_1, c_2 >= 0, |c_3| <= c_1 + c_2}.
    None when b_1 != b_2 (beyond `tol`, relative), which a line contact never gives.
    """
    W = edge_wrenches(pusher)
    b1, b2 = 0.5 * (W[0] - W[1]), 0.5 * (W[2] - W[3])
    if not np.allclose(b1, b2, rtol=0.0, atol=tol * max(1.0, float(np.abs(W).max()))):
        return None
    return np.array([0.5 * (W[0] + W[1]), 0.5 * (W[2] + W[3]), 0.5 * (b1 + b2)])


def edge_pair_split(pairs, force_margin: float = 0.0) -> np.ndarray:
    """Canonical edge forces lam (..., 4) of pair forces c (..., 3): PAIR_MAP @ lam = c (floats).

    The tangential part c_3 is shared between the contacts in proportion to their slack
    r_i = c_i - 2 f (c_1 + c_2) (f = force_margin): whenever c is in the pair cone with margin,
    c_1, c_2 >= 2 f S and |c_3| <= (1 - 4 f) S with S = c_1 + c_2 (`Options.force_margin`),
    every lam_k >= f sum_j lam_j = f S, so lam meets the 4-edge constraints.
    """
    c = np.asarray(pairs, dtype=float)
    c1, c2, c3 = c[..., 0], c[..., 1], c[..., 2]
    total = c1 + c2
    r1 = np.maximum(c1 - 2 * force_margin * total, 0.0)
    r2 = np.maximum(c2 - 2 * force_margin * total, 0.0)
    slack = r1 + r2
    share = np.divide(r1, slack, out=np.full_like(slack, 0.5), where=slack > 0)
    d1 = c3 * share
    d2 = c3 - d1
    return np.stack([0.5 * (c1 + d1), 0.5 * (c1 - d1), 0.5 * (c2 + d2), 0.5 * (c2 - d2)], axis=-1)


def limit_surface_value(scenario: Scenario, wrench):
    """u^T A u for a normalised support wrench (1 on the limit surface). Generic."""
    return _quadratic_form(np.diag(scenario.grasp.limit_surface_matrix), wrench, wrench)


def exact_cone_twists(scenario: Scenario, pusher: Pusher | int, pad_xz, directions) -> np.ndarray:
    """(K, 3) twists of the exact cone for K wrench-cone directions (K, 4) of non-negative edge
    weights, each normalised to unit norm in scaled coordinates. Floats; the grasp must hold."""
    if isinstance(pusher, (int, np.integer)):
        pusher = scenario.pushers[int(pusher)]
    pad_xz = np.asarray(pad_xz, dtype=float)[:2]
    a_diag = np.diag(scenario.grasp.limit_surface_matrix)
    budget = scenario.grasp.friction_budget_N
    wrenches = np.atleast_2d(directions) @ edge_wrenches(pusher)            # (K, 3) about O
    wrenches[:, 2] -= pad_xz[0] * wrenches[:, 1] - pad_xz[1] * wrenches[:, 0]  # about the pad
    u = -wrenches / budget
    q = gravity_load(scenario, pad_xz)
    alpha = u * u @ a_diag
    beta = u * q[None, :] @ a_diag
    gamma = float(q * q @ a_diag) - 1.0
    a = (-beta + np.sqrt(beta * beta - alpha * gamma)) / alpha
    twists = a_diag * (a[:, None] * u + q[None, :])
    scaled = twists * scaling(scenario)
    return twists / np.linalg.norm(scaled, axis=1)[:, None]


def simplex_lattice(parts: int) -> np.ndarray:
    """(K, 4) weights of four edges on the simplex, each a multiple of 1/parts, in a fixed order."""
    points = [(i, j, k, parts - i - j - k) for i in range(parts + 1) for j in range(parts + 1 - i)
              for k in range(parts + 1 - i - j)]
    return np.array(points, dtype=float) / parts


_LATTICE = simplex_lattice(8)


def project_exact(scenario: Scenario, pusher: Pusher | int, pad_xz, twist,
                  metric=None, lattice=None) -> tuple[np.ndarray, float]:
    """Closest point of the exact motion cone to `twist` in scaled coordinates: (projection, distance).

    The cone is a union of rays c * xi_hat(lambda); the closest point on a ray is
    max(0, xi_hat . xi) xi_hat, so this maximises xi_hat(lambda) . xi over the simplex of
    edge weights (lattice search, then a local refinement). Returns a zero twist when no
    stable push exists or every direction of the cone points away from `twist`.

    With `metric` (per-coordinate weights of the distance, e.g. the goal distance's): the nearest
    point in that metric over the rays of `lattice` (default the 8-part one), each at its best
    non-negative length, without refinement (the executor's corrections).
    """
    from scipy.optimize import minimize

    if isinstance(pusher, (int, np.integer)):
        pusher = scenario.pushers[int(pusher)]
    if metric is not None:
        return _nearest_lattice_ray(scenario, pusher, pad_xz, twist, np.asarray(metric, float),
                                    _LATTICE if lattice is None else lattice)
    scale = scaling(scenario)
    target = np.asarray(twist, dtype=float) * scale
    norm = float(np.linalg.norm(target))
    if grasp_margin(scenario, pad_xz) <= 0 or norm == 0:
        return np.zeros(3), norm
    directions = exact_cone_twists(scenario, pusher, pad_xz, _LATTICE) * scale
    best = int(np.argmax(directions @ target))

    def negative_alignment(logits):
        weights = np.exp(logits - logits.max())
        weights /= weights.sum()
        return -float(exact_cone_twists(scenario, pusher, pad_xz, weights[None, :])[0] * scale @ target)

    start = np.log(np.maximum(_LATTICE[best], 1e-3))
    result = minimize(negative_alignment, start, method="Nelder-Mead",
                      options={"xatol": 1e-6, "fatol": 1e-12 * norm, "maxiter": 400})
    weights = np.exp(result.x - result.x.max())
    weights /= weights.sum()
    candidates = [(_LATTICE[best], -float(directions[best] @ target)), (weights, float(result.fun))]
    weights, value = min(candidates, key=lambda c: c[1])
    alignment = max(0.0, -value)
    direction = exact_cone_twists(scenario, pusher, pad_xz, weights[None, :])[0]
    projection = alignment * direction
    return projection, float(np.linalg.norm(projection * scale - target))


def _nearest_lattice_ray(scenario: Scenario, pusher: Pusher, pad_xz, twist, metric, lattice) -> tuple:
    """project_exact in a given metric over a lattice of edge weights: (projection, distance)."""
    target = np.asarray(twist, float) * metric
    if grasp_margin(scenario, pad_xz) <= 0:
        return np.zeros(3), float(np.linalg.norm(target))
    rays = exact_cone_twists(scenario, pusher, pad_xz, lattice)
    weighted = rays * metric
    lengths = np.maximum(weighted @ target, 0.0) / np.einsum("ij,ij->i", weighted, weighted)
    residual = np.linalg.norm(weighted * lengths[:, None] - target, axis=1)
    best = int(np.argmin(residual))
    return rays[best] * lengths[best], float(residual[best])


def exact_cone_residuals(scenario: Scenario, pusher: Pusher, pad_xz, edge_weights_N, speed, twist) -> list:
    """Residuals that vanish iff `twist` is the stable push with pusher force sum_k lambda_k w_k.

    The exact motion cone as four smooth equalities for a program (generic scalars):
    u = support_wrench(lambda), u^T A u - 1 = 0 (on the limit surface) and
    twist_scaled - speed * (u_f, u_tau / (r e)) = 0, with lambda >= 0 (N) and speed >= 0 (m/s)
    imposed by the caller as bounds. In scaled coordinates (omega times r e) the limit-surface
    normal has unit norm, so `speed` is the norm of the scaled twist.
    """
    u = support_wrench(scenario, pusher, pad_xz, edge_weights_N)
    re = scenario.grasp.torsion_radius_m
    return [limit_surface_value(scenario, u) - 1.0,
            twist[0] - speed * u[0],
            twist[1] - speed * u[1],
            re * twist[2] - speed * u[2] / re]

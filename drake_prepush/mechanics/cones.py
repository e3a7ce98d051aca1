"""The edge solve and the motion cone of one pusher at one pad position (docs/mechanics.md).

`solve_edges` is the closed-form force balance on the limit surface per friction-cone edge (generic
scalars); `MotionCone` holds its four edge twists ([C]/[P]) and answers membership and projection
with the exact cone of `exact_cone`, keeping the polyhedral versions for parity with the paper.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog, nnls

from drake_prepush.mechanics.exact_cone import exact_membership, project_exact
from drake_prepush.mechanics.wrenches import (_about_pad, _is_object, _quadratic_form, edge_wrenches,
                                              gravity_load, pusher_of, scaling)
from drake_prepush.scenario import Pusher, Scenario


@dataclass(frozen=True)
class EdgeSolution:
    """Per-edge solve of the force balance on the limit surface (docs/mechanics.md).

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


@dataclass(frozen=True)
class MotionCone:
    """The motion cone of one pusher at one pad position (floats).

    `edges` are the four edge twists of [C]/[P]. `contains` and `project` use the
    EXACT cone (the force balance on the limit surface, docs/mechanics.md), because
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
    pusher = pusher_of(scenario, pusher)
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

"""The exact motion cone: stable-push membership, projection and the program residuals (docs/mechanics.md).

Under gravity the polyhedral cone{edge twists} of [C]/[P] is only an approximation, and a
poor one for the floor: at the reference parameters its four edges positively span all of
R^3 at every pad position on the square (the cone admits every motion, including sliding
the gripper up, which would need the floor to pull). The exact cone is the image of the
wrench cone W_p under "find the limit-surface point, take its normal": each direction
lambda of W_p (lambda >= 0, the edge weights) gives one twist direction. These functions
parametrise it that way; the NLP uses the same force balance as equality constraints.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from scipy.optimize import linprog, nnls

from drake_prepush.mechanics.wrenches import (cross2, edge_wrenches, gravity_load, gravity_wrench, grasp_margin,
                                              limit_surface_value, pusher_of, scaling, support_wrench)
from drake_prepush.scenario import Pusher, Scenario


def _largest_weight_floor(edges: np.ndarray, wrench: np.ndarray) -> float:
    """max t such that wrench = edges^T lambda with lambda >= 0 and lambda >= t (t capped at
    |wrench|_1 + 1); -inf when no lambda >= 0 exists.

    Closed forms, each about 100 times faster than the LP and tested against it (what depends on the
    edges alone is computed once per pusher, `_edge_basis`):
    * repeated edges (a point contact: both ends of the line at one point, so each edge twice) are
      merged, an edge of multiplicity m carrying the group's weight, at least m t: when the distinct
      edges are independent the representation is unique and t = min_j Lambda_j / m_j;
    * four distinct edges of rank 3 (a line contact): the representations are lambda_0 + s n, n
      spanning the null space of edges^T, and t(s) = min_k (lambda_0 + s n)_k is concave and
      piecewise linear in s, so its maximum is at the crossing of two of the lines.
    Otherwise the LP."""
    cap = float(np.abs(wrench).sum() + 1.0)
    edges = np.ascontiguousarray(edges, dtype=float)
    basis = _edge_basis(edges.tobytes(), edges.shape)
    if basis is None:
        return _weight_floor_lp(edges, wrench, cap)
    particular = basis.pseudo_inverse @ wrench
    if basis.multiplicity is not None:
        return min(_unique_representation_floor(basis, particular, wrench), cap)
    slope = basis.slope
    if basis.crossings is None:
        # t(s) grows without bound along one direction unless a flat line caps it.
        flat = basis.flat
        best = float(np.min(particular[flat])) if flat.any() else cap
    else:
        i, j = basis.crossings
        crossings = (particular[j] - particular[i]) / (slope[i] - slope[j])
        best = float(np.max(np.min(particular[None, :] + crossings[:, None] * slope[None, :], axis=1)))
    return min(best, cap) if best >= 0 else -np.inf


class _EdgeBasis(NamedTuple):
    """What _largest_weight_floor needs of a pusher's edges, whatever the wrench."""

    spanning: np.ndarray            # (k, 3) the distinct edges (k <= 3, independent) or all four (rank 3)
    pseudo_inverse: np.ndarray      # (k, 3): the least-squares (minimum-norm) weights of a wrench
    multiplicity: np.ndarray | None  # (k,) how many edges each distinct one stands for; None: four of rank 3
    slope: np.ndarray | None        # (4,) the null direction n, scaled to max |n_k| = 1 (rank 3)
    flat: np.ndarray | None         # (4,) bool: |n_k| < 1e-12
    crossings: tuple | None         # (i, j) index pairs of rising and falling lines; None if one side is empty


@lru_cache(maxsize=1024)
def _edge_basis(data: bytes, shape: tuple) -> _EdgeBasis | None:
    """The closed forms' basis of these edges (bytes of a float array of `shape`); None: the LP's case."""
    edges = np.frombuffer(data, dtype=float).reshape(shape)
    distinct, multiplicity = _merged_edges(edges)
    if len(distinct) < len(edges):
        _, singular, _ = np.linalg.svd(distinct.T)
        if singular[-1] <= 1e-9 * singular[0]:
            return None
        return _EdgeBasis(distinct, np.linalg.pinv(distinct.T), multiplicity, None, None, None)
    if len(edges) != 4:
        return None
    _, singular, vt = np.linalg.svd(edges.T)
    if not singular[-1] > 1e-9 * singular[0]:
        return None
    slope = vt[-1] / np.max(np.abs(vt[-1]))
    flat = np.abs(slope) < 1e-12
    rising, falling = slope > 0, slope < 0
    crossings = np.nonzero(rising[:, None] & falling[None, :]) if rising.any() and falling.any() else None
    return _EdgeBasis(edges.copy(), np.linalg.pinv(edges.T), None, slope, flat, crossings)


def _merged_edges(edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows of `edges` (equal to 1e-12, relative) and how many times each occurs."""
    scale = max(float(np.abs(edges).max()), 1e-300)
    distinct, multiplicity = [], []
    for row in edges:
        for j, kept in enumerate(distinct):
            if np.all(np.abs(row - kept) <= 1e-12 * scale):
                multiplicity[j] += 1
                break
        else:
            distinct.append(row)
            multiplicity.append(1)
    return np.array(distinct), np.array(multiplicity, dtype=float)


def _unique_representation_floor(basis: _EdgeBasis, weights: np.ndarray, wrench: np.ndarray) -> float:
    """The weight floor over merged, independent edges, whose group weights Lambda solving
    distinct^T Lambda = wrench are unique (`weights`, least squares); -inf when the wrench is not in
    their span (relative residual above 1e-9) or needs a negative weight."""
    size = max(float(np.linalg.norm(wrench)), 1e-300)
    if np.linalg.norm(basis.spanning.T @ weights - wrench) > 1e-9 * size:
        return -np.inf
    # Weights below zero by rounding only (a wrench on the cone's boundary) count as zero.
    floor = float(np.min(weights / basis.multiplicity))
    if floor < -1e-12 * size:
        return -np.inf
    return max(floor, 0.0)


def _weight_floor_lp(edges: np.ndarray, wrench: np.ndarray, cap: float) -> float:
    """_largest_weight_floor as an LP over (lambda, t)."""
    count = len(edges)
    cost = np.zeros(count + 1)
    cost[-1] = -1.0  # maximise t
    equality = np.hstack([edges.T, np.zeros((3, 1))])
    floor_rows = np.hstack([-np.eye(count), np.ones((count, 1))])  # t - lambda_k <= 0
    result = linprog(cost, A_ub=floor_rows, b_ub=np.zeros(count), A_eq=equality, b_eq=wrench,
                     bounds=[(0, None)] * count + [(None, cap)], method="highs")
    return float(-result.fun) if result.status == 0 else -np.inf


def edge_force_fraction(scenario: Scenario, pusher: Pusher | int, pad_xz, twist) -> float:
    """How far inside the pusher's friction cone a stable push is: the largest f such that the pusher
    wrench `twist` needs (docs/mechanics.md) is sum_k lam_k w_k with every lam_k >= f sum_j lam_j (an LP
    over the representations). 0.25 at the cone's axis, 0 on its boundary (a contact force on the edge
    of its friction cone, or the centre of pressure at an end of the line contact); -inf when the twist
    is not in the exact cone; nan for a zero twist (no push, no pusher force to speak of).
    nlp.Options.force_margin constrains this from below."""
    pusher = pusher_of(scenario, pusher)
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
    """Result of the exact stable-push check (docs/mechanics.md)."""

    inside: bool               # xi is in the exact motion cone
    strictly_inside: bool      # every contact force strictly inside its friction cone
    pusher_wrench: np.ndarray  # (3,) N, N m about O: the pusher wrench the motion needs
    edge_weights: np.ndarray   # (4,) N, non-negative weights of the edge wrenches
    residual: float            # relative NNLS residual
    reason: str                # why it fails, '' when inside


def exact_membership(scenario: Scenario, pusher: Pusher | int, pad_xz, twist,
                     rel_tol: float = 1e-7, strict: bool = True) -> Membership:
    """Is `twist` a stable push for this pusher at this pad position? (docs/mechanics.md)

    Independent of the edge construction: the limit-surface point with normal
    xi is u_hat = A^-1 xi / sqrt(xi^T A^-1 xi); the pusher must supply
    w_p = -(mu_s F_N [u_hat]_O + w_g), which must be a non-negative combination
    of the friction-cone edge wrenches.
    With strict=False the (costlier) strict-interior test is skipped.
    """
    pusher = pusher_of(scenario, pusher)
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


def exact_cone_twists(scenario: Scenario, pusher: Pusher | int, pad_xz, directions) -> np.ndarray:
    """(K, 3) twists of the exact cone for K wrench-cone directions (K, 4) of non-negative edge
    weights, each normalised to unit norm in scaled coordinates. Floats; the grasp must hold."""
    pusher = pusher_of(scenario, pusher)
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


class ExactRay(NamedTuple):
    """The best ray of the exact cone for a target (`best_exact_ray`)."""

    index: int              # row of the lattice whose pusher force gives the ray
    twist: np.ndarray       # (3,) the ray's unit twist (unit norm in scaled coordinates, mechanics.scaling)
    length: float           # >= 0, the multiple of `twist` nearest the target in the metric
    residual: float         # distance from length * twist to the target in the metric


def best_exact_ray(scenario: Scenario, pusher: Pusher | int, pad_xz, target, lattice,
                   metric=None) -> ExactRay | None:
    """The ray of the exact motion cone, over a lattice of pusher-force directions, nearest a target.

    The exact cone is a union of rays xi_hat(lambda) (`exact_cone_twists`); this searches the rays of
    the edge weights `lattice` (K, 4). `target` is the wanted twist in the metric's coordinates
    (twist * metric). With `metric` None the metric is the cone's own scaling, where every ray has
    unit norm: the best ray is the one most aligned with the target (the nearest whenever one points
    towards it; the least misaligned otherwise). With a `metric` (3,) the rays are weighted by it and
    the best is the one whose nearest non-negative multiple is nearest the target. None when the
    grasp does not hold at `pad_xz` (no stable push exists).
    """
    if grasp_margin(scenario, pad_xz) <= 0:
        return None
    target = np.asarray(target, dtype=float)
    rays = exact_cone_twists(scenario, pusher, pad_xz, lattice)
    if metric is None:
        directions = rays * scaling(scenario)
        best = int(np.argmax(directions @ target))
        length = max(float(directions[best] @ target), 0.0)
        residual = float(np.linalg.norm(directions[best] * length - target))
        return ExactRay(best, rays[best], length, residual)
    weighted = rays * metric
    lengths = np.maximum(weighted @ target, 0.0) / np.einsum("ij,ij->i", weighted, weighted)
    residuals = np.linalg.norm(weighted * lengths[:, None] - target, axis=1)
    best = int(np.argmin(residuals))
    return ExactRay(best, rays[best], float(lengths[best]), float(residuals[best]))


def project_exact(scenario: Scenario, pusher: Pusher | int, pad_xz, twist) -> tuple[np.ndarray, float]:
    """Closest point of the exact motion cone to `twist` in scaled coordinates: (projection, distance).

    The cone is a union of rays c * xi_hat(lambda); the closest point on a ray is
    max(0, xi_hat . xi) xi_hat, so this maximises xi_hat(lambda) . xi over the simplex of
    edge weights (`best_exact_ray` on a lattice, then a local refinement). Returns a zero twist
    when no stable push exists or every direction of the cone points away from `twist`.
    """
    from scipy.optimize import minimize

    pusher = pusher_of(scenario, pusher)
    scale = scaling(scenario)
    target = np.asarray(twist, dtype=float) * scale
    norm = float(np.linalg.norm(target))
    if grasp_margin(scenario, pad_xz) <= 0 or norm == 0:
        return np.zeros(3), norm
    ray = best_exact_ray(scenario, pusher, pad_xz, target, _LATTICE)
    best = ray.index

    def negative_alignment(logits):
        weights = np.exp(logits - logits.max())
        weights /= weights.sum()
        return -float(exact_cone_twists(scenario, pusher, pad_xz, weights[None, :])[0] * scale @ target)

    start = np.log(np.maximum(_LATTICE[best], 1e-3))
    result = minimize(negative_alignment, start, method="Nelder-Mead",
                      options={"xatol": 1e-6, "fatol": 1e-12 * norm, "maxiter": 400})
    weights = np.exp(result.x - result.x.max())
    weights /= weights.sum()
    candidates = [(_LATTICE[best], -float(ray.twist * scale @ target)), (weights, float(result.fun))]
    weights, value = min(candidates, key=lambda c: c[1])
    alignment = max(0.0, -value)
    direction = exact_cone_twists(scenario, pusher, pad_xz, weights[None, :])[0]
    projection = alignment * direction
    return projection, float(np.linalg.norm(projection * scale - target))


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

"""Wrenches on the held object and the grasp's limit surface (docs/mechanics.md).

The pusher's friction-cone edge wrenches, gravity, the normalised support wrench the grasp must
supply, the limit surface u^T A u = 1 and the grasp margin. Wrenches are (f_x, f_z, tau) in frame
O; functions taking a pad position are generic over float, AutoDiffXd and symbolic.Expression.
"""

from __future__ import annotations

import numpy as np

from drake_prepush.scenario import Pusher, Scenario


def pusher_of(scenario: Scenario, pusher: Pusher | int) -> Pusher:
    """The pusher itself, or scenario.pushers[pusher] for an index."""
    if isinstance(pusher, (int, np.integer)):
        return scenario.pushers[int(pusher)]
    return pusher


def cross2(a, b):
    """Planar cross product a x b = a_x b_z - a_z b_x (moment of force b applied at a)."""
    return a[0] * b[1] - a[1] * b[0]


def edge_wrenches(pusher: Pusher) -> np.ndarray:
    """(4, 3) unit pusher wrenches on the object, about O: the edges of the generalized friction cone.

    Order (docs/mechanics.md): contact 1 with e = cos(b) n + sin(b) t, contact 1
    with -, contact 2 with +, contact 2 with -, where b = atan(mu_p). Computed once per (frozen) pusher
    and returned read-only: every cone test and program asks for them.
    """
    cached = pusher.__dict__.get("_edge_wrenches")
    if cached is not None:
        return cached
    beta = np.arctan(pusher.friction)
    rows = []
    for contact in pusher.contacts:
        for sign in (1.0, -1.0):
            force = np.cos(beta) * pusher.normal + sign * np.sin(beta) * pusher.tangent
            rows.append([force[0], force[1], cross2(contact, force)])
    edges = np.array(rows)
    edges.setflags(write=False)
    pusher.__dict__["_edge_wrenches"] = edges   # as functools.cached_property stores (a frozen dataclass)
    return edges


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

    This is -gamma of docs/mechanics.md; the grasp holds iff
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


def scaling(scenario: Scenario) -> np.ndarray:
    """(3,) multipliers (1, 1, r e) that turn a state rate into three velocities (m/s).

    In these coordinates the edge twists have unit norm, and distances between
    twists weigh rotation and translation alike (docs/mechanics.md).
    """
    return np.array([1.0, 1.0, scenario.grasp.torsion_radius_m])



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

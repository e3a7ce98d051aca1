"""The exact motion cones of every pusher at one node of the RRT-MC tree, and the pusher choice.

States are (x m, z m, theta rad); twists are state rates (m/s, m/s, rad/s).
"""

from __future__ import annotations

import math

import numpy as np

from drake_prepush import mechanics, plan
from drake_prepush.scenario import Scenario

# Relative residual below which a twist is in a pusher's exact cone: the stricter of the
# two tolerances check_plan applies, so every edge the tree keeps passes the check.
MEMBERSHIP_REL_TOL = min(plan.CONE_REL_TOL, plan.EXACT_REL_TOL)


# Edge pairs (i, j) of a pusher's wrench cone W_p = cone{4 edge wrenches}. Its faces are
# spanned by pairs of edges, so every face lies on one of these six segments.
EDGE_PAIRS = tuple((i, j) for i in range(4) for j in range(i + 1, 4))
# Points per segment of the projection's grid search. Each refinement shrinks the
# bracket by (GRID_POINTS - 1) / 2 = 32: the coarse grid and two refinements resolve
# the edge-pair parameter t to 1 / 65536.
GRID_POINTS = 65
REFINE_LEVELS = 2


def _segment_weights(pair: int, t) -> np.ndarray:
    """(K, 4) edge weights (1 - t) e_i + t e_j on the segment of EDGE_PAIRS[pair]."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    weights = np.zeros((len(t), 4))
    i, j = EDGE_PAIRS[pair]
    weights[:, i], weights[:, j] = 1.0 - t, t
    return weights


_GRID = np.linspace(0.0, 1.0, GRID_POINTS)
_COARSE_WEIGHTS = np.concatenate([_segment_weights(pair, _GRID) for pair in range(len(EDGE_PAIRS))])


class NodeCones:
    """The exact motion cones of every pusher at one node's pad position (docs/mechanics.md).

    The polyhedral cone{edge twists} is no use here: under gravity the floor's four
    edges positively span all of R^3 on the square, so it would admit every twist.
    Membership is the exact force-balance check `mechanics.exact_membership`, at the
    tolerance `check_plan` applies.

    Projection. Each direction of the wrench cone W_p gives one ray of the exact
    motion cone (`mechanics.exact_cone_twists`), and the map is a homeomorphism of
    direction sets (a radial map onto the limit surface from the gravity load, then
    its normal), so the boundary of the motion cone is the image of W_p's faces.
    The closest point of a ray c r (c >= 0, |r| = 1) to x is max(0, r.x) r, and
    r.x has no local maximum on the sphere other than at x itself, so for an x
    outside the cone the best ray lies on the boundary: a 1-D search over the six
    edge pairs (a grid, then REFINE_LEVELS finer grids around the best point). The
    result is exactly a stable push; in a spot check its distance was within 0.15 %
    of the twist's norm of `mechanics.project_exact`'s, at 1/50 of the time. The
    coarse grid's rays are computed once per node and pusher, when first needed.
    """

    def __init__(self, scenario: Scenario, pad_xz):
        self.scenario = scenario
        self.pad_xz = np.asarray(pad_xz, dtype=float)[:2]
        self.scale = mechanics.scaling(scenario)
        self.feasible = bool(mechanics.grasp_margin(scenario, self.pad_xz) > 0)
        self._rays: dict[int, np.ndarray] = {}

    @property
    def pusher_count(self) -> int:
        return len(self.scenario.pushers)

    def contains(self, pusher: int, twist) -> bool:
        if not self.feasible:
            return False
        return mechanics.exact_membership(self.scenario, pusher, self.pad_xz, twist,
                                          rel_tol=MEMBERSHIP_REL_TOL, strict=False).inside

    def _unit_rays(self, pusher: int, weights) -> np.ndarray:
        return mechanics.exact_cone_twists(self.scenario, pusher, self.pad_xz, weights) * self.scale

    def project(self, pusher: int, twist) -> tuple[np.ndarray, float]:
        """(projection as a state rate, distance in scaled coordinates): the twist itself when
        the cone contains it, a zero projection when every ray points away from it."""
        twist = np.asarray(twist, dtype=float)
        if self.contains(pusher, twist):
            return twist, 0.0
        return self.project_outside(pusher, twist)

    def project_outside(self, pusher: int, twist) -> tuple[np.ndarray, float]:
        """`project` for a twist known to be outside the cone (the boundary search only)."""
        target = np.asarray(twist, dtype=float) * self.scale
        if not self.feasible:
            return np.zeros(3), float(np.linalg.norm(target))
        rays = self._rays.get(pusher)
        if rays is None:
            rays = self._rays[pusher] = self._unit_rays(pusher, _COARSE_WEIGHTS)
        alignment = rays @ target
        best = int(np.argmax(alignment))
        best_alignment, best_ray = float(alignment[best]), rays[best]
        pair, t = best // GRID_POINTS, _GRID[best % GRID_POINTS]
        half_width = 1.0 / (GRID_POINTS - 1)
        for _ in range(REFINE_LEVELS):
            ts = np.linspace(max(0.0, t - half_width), min(1.0, t + half_width), GRID_POINTS)
            fine = self._unit_rays(pusher, _segment_weights(pair, ts))
            fine_alignment = fine @ target
            k = int(np.argmax(fine_alignment))
            if fine_alignment[k] > best_alignment:
                best_alignment, best_ray, t = float(fine_alignment[k]), fine[k], ts[k]
            half_width *= 2.0 / (GRID_POINTS - 1)
        projection = max(0.0, best_alignment) * best_ray
        return projection / self.scale, float(np.linalg.norm(projection - target))


def choose_pusher(cones: NodeCones, twist) -> tuple[int, np.ndarray, bool, float]:
    """The pusher that executes `twist`: (pusher index, executed twist, projected?, distance).

    If some pusher's exact cone contains the twist, the first such pusher executes
    it unchanged (distance 0). Otherwise every pusher's cone projects it (scaled
    coordinates, omega times r e) and the closest projection is executed, the
    lowest index on ties. Either way the index returned is the cone that contains
    what is executed: the fix of E10, where the reference recorded pusher 0 for
    every contained twist. Returns index -1 when no cone is feasible.
    """
    twist = np.asarray(twist, dtype=float)
    if not cones.feasible:
        return -1, np.zeros(3), True, math.inf
    for index in range(cones.pusher_count):
        if cones.contains(index, twist):
            return index, twist, False, 0.0
    best_index, best_projection, best_distance = -1, np.zeros(3), math.inf
    for index in range(cones.pusher_count):
        projection, distance = cones.project_outside(index, twist)
        if distance < best_distance:
            best_index, best_projection, best_distance = index, projection, distance
    return best_index, best_projection, True, best_distance

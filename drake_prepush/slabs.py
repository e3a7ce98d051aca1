"""Vertical slabs of a vertically convex polygon (every vertical line meets it in one interval).

The slabs are the one-dimensional switching structure of the paper's sigmoid blend (Eq. 11-12,
`geometry.Region.smooth_constraints`), and their runs the convex cover of such regions with few
slabs (the T and L): the pieces `convex.convex_cover` finds too, kept as they were computed
so those objects' plans do not change with the cover's rounding.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_prepush import polygons
from drake_prepush.polygons import remove_collinear

SLAB_RUN_LIMIT = 2     # slabs up to which the cover is the runs of slabs (the T and L; LPs, quadratic in slabs)


@dataclass(frozen=True)
class Slab:
    """A vertical slab x in [x0, x1] with lo(x) <= z <= hi(x), lo and hi affine in x."""

    x0: float
    x1: float
    lo: tuple  # (value at x0, value at x1)
    hi: tuple

    def lo_at(self, x):
        return self.lo[0] + (self.lo[1] - self.lo[0]) * (x - self.x0) / (self.x1 - self.x0)

    def hi_at(self, x):
        return self.hi[0] + (self.hi[1] - self.hi[0]) * (x - self.x0) / (self.x1 - self.x0)

    def polygon(self) -> np.ndarray:
        """The slab's CCW corners; a side where lo meets hi (the slab ends in a tip) is one corner, not two."""
        corners = [[self.x0, self.lo[0]], [self.x1, self.lo[1]], [self.x1, self.hi[1]], [self.x0, self.hi[0]]]
        tol = polygons.RELATIVE_TOL * max(self.x1 - self.x0, self.hi[0] - self.lo[0], self.hi[1] - self.lo[1])
        if self.hi[1] - self.lo[1] <= tol:
            del corners[2]
        if self.hi[0] - self.lo[0] <= tol:
            del corners[-1]
        return remove_collinear(np.array(corners))


def _cross_section(vertices, x) -> list[float]:
    """The z of every edge that the vertical line at x crosses strictly, sorted."""
    a = np.asarray(vertices, dtype=float)
    b = np.roll(a, -1, axis=0)
    crossed = (a[:, 0] - x) * (b[:, 0] - x) < 0
    a, b = a[crossed], b[crossed]
    return sorted((a[:, 1] + (x - a[:, 0]) * (b[:, 1] - a[:, 1]) / (b[:, 0] - a[:, 0])).tolist())


def is_vertically_convex(vertices) -> bool:
    """Does every vertical line meet the CCW polygon in one interval (is it x-monotone)? Then the
    signs of the edges' dx (vertical edges skipped) change exactly twice around the boundary."""
    v = np.asarray(vertices, dtype=float)
    dx = (np.roll(v, -1, axis=0) - v)[:, 0]
    signs = np.sign(dx[np.abs(dx) > polygons.RELATIVE_TOL * polygons.size_of(v)])
    return bool(np.count_nonzero(signs != np.roll(signs, 1)) <= 2)


def slab_decomposition(vertices) -> list[Slab]:
    """Vertical slabs of a vertically convex polygon, merged while their union stays convex."""
    v = remove_collinear(vertices)
    if not is_vertically_convex(v):
        raise ValueError("a vertically convex polygon (a vertical line crosses it more than once)")
    xs = np.unique(np.round(v[:, 0], 12))
    slabs = []
    for x0, x1 in zip(xs[:-1], xs[1:]):
        width = x1 - x0
        lo_hi = [_cross_section(v, x0 + s * width) for s in (0.25, 0.75)]
        if any(len(h) != 2 for h in lo_hi):
            raise ValueError("a vertically convex polygon (a vertical line crosses it more than once)")
        (lo_a, hi_a), (lo_b, hi_b) = lo_hi
        # Extrapolate the affine bounds from the two interior samples to the slab ends.
        lo = (1.5 * lo_a - 0.5 * lo_b, 1.5 * lo_b - 0.5 * lo_a)
        hi = (1.5 * hi_a - 0.5 * hi_b, 1.5 * hi_b - 0.5 * hi_a)
        slabs.append(Slab(float(x0), float(x1), lo, hi))
    merged = [slabs[0]]
    for slab in slabs[1:]:
        last = merged[-1]
        candidate = Slab(last.x0, slab.x1, (last.lo[0], slab.lo[1]), (last.hi[0], slab.hi[1]))
        same_lo = abs(candidate.lo_at(last.x1) - last.lo[1]) < 1e-12 and abs(slab.lo[0] - last.lo[1]) < 1e-12
        same_hi = abs(candidate.hi_at(last.x1) - last.hi[1]) < 1e-12 and abs(slab.hi[0] - last.hi[1]) < 1e-12
        if same_lo and same_hi:
            merged[-1] = candidate
        else:
            merged.append(slab)
    return merged


def _sigmoid(y):
    return 1.0 / (1.0 + np.exp(-y))


def sigmoid_bounds(slabs: list, x, z, alpha: float, sharpness: float = 6.0) -> list:
    """Expressions g_i(x, z) >= 0 that imply being in the slabs' region: the bounds switch
    between slabs with sigmoids of slope alpha (1/m), made conservative
    (geometry.Region.smooth_constraints). Generic over float, AutoDiffXd and Expression."""
    x_min, x_max = slabs[0].x0, slabs[-1].x1
    hi = slabs[0].hi_at(x)
    lo = slabs[0].lo_at(x)
    offset = float(_sigmoid(-sharpness))
    early = lambda xh: _sigmoid(alpha * (x - xh) + sharpness) + offset  # >= step(x - xh)
    late = lambda xh: _sigmoid(alpha * (x - xh) - sharpness) - offset   # <= step(x - xh)
    for left, right in zip(slabs[:-1], slabs[1:]):
        xh = left.x1
        hi_jump = right.hi[0] - left.hi[1]
        lo_jump = right.lo[0] - left.lo[1]
        hi = hi + (right.hi_at(x) - left.hi_at(x)) * (early(xh) if hi_jump < 0 else late(xh))
        lo = lo + (right.lo_at(x) - left.lo_at(x)) * (early(xh) if lo_jump > 0 else late(xh))
    return [x - x_min, x_max - x, hi - z, z - lo]


def piecewise_bounds(slabs: list, x: float) -> tuple[float, float]:
    """Exact (lo, hi) of z at abscissa x (m) in the slabs' region; (nan, nan) outside its x range."""
    for slab in slabs:
        if slab.x0 - 1e-12 <= x <= slab.x1 + 1e-12:
            lo, hi = slab.lo_at(x), slab.hi_at(x)
            # At a junction the exact region is the union of the two slabs' cross-sections.
            for other in slabs:
                if other is not slab and other.x0 - 1e-12 <= x <= other.x1 + 1e-12:
                    lo, hi = min(lo, other.lo_at(x)), max(hi, other.hi_at(x))
            return lo, hi
    return float("nan"), float("nan")


def _irredundant(A: np.ndarray, b: np.ndarray, tol: float = 1e-9):
    """Drops rows implied by the others; (None, None) if {A p <= b} has no interior."""
    from scipy.optimize import linprog

    # Chebyshev radius: max t s.t. A p + t <= b (rows have unit norm).
    res = linprog(np.array([0.0, 0.0, -1.0]), A_ub=np.hstack([A, np.ones((len(b), 1))]), b_ub=b,
                  bounds=[(None, None), (None, None), (0, None)], method="highs")
    if res.status != 0 or -res.fun <= tol:
        return None, None
    keep = list(range(len(b)))
    for i in range(len(b)):
        others = [j for j in keep if j != i]
        res = linprog(-A[i], A_ub=A[others], b_ub=b[others], bounds=[(None, None)] * 2, method="highs")
        if res.status == 0 and -res.fun <= b[i] + tol:
            keep = others
    return A[keep], b[keep]


def _inside(piece, other, tol: float = 1e-9) -> bool:
    """Is the convex piece {A p <= b} inside the convex piece `other`?"""
    from scipy.optimize import linprog

    A, b = piece
    for a_row, b_value in zip(*other):
        res = linprog(-a_row, A_ub=A, b_ub=b, bounds=[(None, None)] * 2, method="highs")
        if res.status != 0 or -res.fun > b_value + tol:
            return False
    return True


def slab_run_cover(slabs: list) -> list[tuple[np.ndarray, np.ndarray]]:
    """Overlapping convex pieces (A_l, b_l), unit outward rows, whose union is the slabs' region.

    Every run of consecutive slabs l..r gives the piece x0_l <= x <= x1_r with every slab's
    affine bounds lo_j(x) <= z <= hi_j(x), j = l..r, extended over the run: convex, and inside
    the union because at each x it meets the bounds of the slab that holds x. Runs with no
    interior and pieces inside another piece are dropped.
    """
    pieces = []
    for first in range(len(slabs)):
        for last in range(first, len(slabs)):
            rows = [([-1.0, 0.0], -slabs[first].x0), ([1.0, 0.0], slabs[last].x1)]
            for slab in slabs[first:last + 1]:
                for bound, sign in ((slab.lo, 1.0), (slab.hi, -1.0)):
                    slope = (bound[1] - bound[0]) / (slab.x1 - slab.x0)
                    # sign = +1: z >= lo(x) <=> slope x - z <= slope x0 - lo0; -1: z <= hi(x).
                    rows.append(([sign * slope, -sign], sign * (slope * slab.x0 - bound[0])))
            A = np.array([r[0] for r in rows])
            b = np.array([r[1] for r in rows])
            norms = np.hypot(A[:, 0], A[:, 1])
            A, b = _irredundant(A / norms[:, None], b / norms)
            if A is not None:
                pieces.append((A, b))
    kept = [piece for i, piece in enumerate(pieces)
            if not any(j != i and _inside(piece, other) and not (_inside(other, piece) and j > i)
                       for j, other in enumerate(pieces))]
    return kept

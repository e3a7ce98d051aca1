"""Planar geometry of the pushed object, in its frame O (x horizontal, z up), metres.

Polygons are (V, 2) arrays of counter-clockwise vertices. Non-convex objects are
split into vertical slabs (trapezoids), which gives both the convex pieces of
the exact containment constraint (Eq. 7-8) and the one-dimensional switching
structure of the sigmoid blend (Eq. 11-12). That needs the polygon to be
*vertically convex* (every vertical line meets it in one interval), which holds
for the square, T and L of the paper and is checked.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

_TOL = 1e-12


def polygon_area(vertices) -> float:
    """Signed area (m^2): positive for counter-clockwise vertices."""
    v = np.asarray(vertices, dtype=float)
    x, z = v[:, 0], v[:, 1]
    return 0.5 * float(np.sum(x * np.roll(z, -1) - np.roll(x, -1) * z))


def polygon_centroid(vertices) -> np.ndarray:
    """Centre of mass (m) of a uniform-density polygon."""
    v = np.asarray(vertices, dtype=float)
    x, z = v[:, 0], v[:, 1]
    cross = x * np.roll(z, -1) - np.roll(x, -1) * z
    area = 0.5 * np.sum(cross)
    cx = np.sum((x + np.roll(x, -1)) * cross) / (6 * area)
    cz = np.sum((z + np.roll(z, -1)) * cross) / (6 * area)
    return np.array([cx, cz])


def _segments_intersect(p1, p2, q1, q2) -> bool:
    def orient(a, b, c):
        return np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    def on_segment(a, b, c):
        return (min(a[0], b[0]) - _TOL <= c[0] <= max(a[0], b[0]) + _TOL
                and min(a[1], b[1]) - _TOL <= c[1] <= max(a[1], b[1]) + _TOL)

    o1, o2, o3, o4 = orient(p1, p2, q1), orient(p1, p2, q2), orient(q1, q2, p1), orient(q1, q2, p2)
    if o1 != o2 and o3 != o4 and 0 not in (o1, o2, o3, o4):
        return True
    return ((o1 == 0 and on_segment(p1, p2, q1)) or (o2 == 0 and on_segment(p1, p2, q2))
            or (o3 == 0 and on_segment(q1, q2, p1)) or (o4 == 0 and on_segment(q1, q2, p2)))


def polygon_problem(vertices) -> str | None:
    """None for a valid polygon; otherwise what is wrong, phrased as what was expected."""
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
        return "at least 3 [x, z] vertices"
    edges = np.roll(v, -1, axis=0) - v
    if np.any(np.hypot(edges[:, 0], edges[:, 1]) < 1e-9):
        return "distinct consecutive vertices (an edge has zero length)"
    n = len(v)
    for i in range(n):
        for j in range(i + 1, n):
            if j == i + 1 or (i == 0 and j == n - 1):
                continue
            if _segments_intersect(v[i], v[(i + 1) % n], v[j], v[(j + 1) % n]):
                return "a simple polygon (its edges cross or touch)"
    area = polygon_area(v)
    if abs(area) < 1e-12:
        return "a polygon with non-zero area"
    if area < 0:
        return "counter-clockwise vertices (these are clockwise)"
    return None


def is_convex(vertices) -> bool:
    v = np.asarray(vertices, dtype=float)
    a, b = np.roll(v, -1, axis=0) - v, np.roll(v, -2, axis=0) - np.roll(v, -1, axis=0)
    return bool(np.all(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0] >= -1e-12))


def remove_collinear(vertices) -> np.ndarray:
    v = np.asarray(vertices, dtype=float)
    keep = []
    n = len(v)
    for i in range(n):
        a, b, c = v[i - 1], v[i], v[(i + 1) % n]
        cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
        if abs(cross) > 1e-14:
            keep.append(b)
    return np.array(keep)


def halfplanes(convex_vertices) -> tuple[np.ndarray, np.ndarray]:
    """(A, b) with A p <= b exactly inside the convex CCW polygon; rows are unit outward normals."""
    v = remove_collinear(convex_vertices)
    edges = np.roll(v, -1, axis=0) - v
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.hypot(normals[:, 0], normals[:, 1])[:, None]
    return normals, np.einsum("ij,ij->i", normals, v)


def distance_to_boundary(vertices, points) -> np.ndarray:
    """Unsigned distance (m) from each point to the polygon's boundary."""
    v = np.asarray(vertices, dtype=float)
    p = np.atleast_2d(np.asarray(points, dtype=float))
    a, b = v, np.roll(v, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("pj,ej->pe", p, ab) - np.einsum("ej,ej->e", a, ab)[None, :], 0, None)
    t = np.minimum(t / np.einsum("ej,ej->e", ab, ab)[None, :], 1.0)
    closest = a[None, :, :] + t[:, :, None] * ab[None, :, :]
    return np.min(np.linalg.norm(p[:, None, :] - closest, axis=2), axis=1)


def contains(vertices, points, tol: float = 1e-12) -> np.ndarray:
    """Exact point-in-polygon test (boundary counts as inside within `tol` m)."""
    v = np.asarray(vertices, dtype=float)
    p = np.atleast_2d(np.asarray(points, dtype=float))
    x, z = p[:, 0:1], p[:, 1:2]
    x1, z1 = v[:, 0][None, :], v[:, 1][None, :]
    x2, z2 = np.roll(v[:, 0], -1)[None, :], np.roll(v[:, 1], -1)[None, :]
    crosses = (z1 > z) != (z2 > z)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = x1 + (z - z1) * (x2 - x1) / (z2 - z1)
    inside = np.sum(crosses & (x < x_at), axis=1) % 2 == 1
    return inside | (distance_to_boundary(v, p) <= tol)


def segment_inside(vertices, a, b, tol: float = 1e-9) -> bool:
    """Does the straight segment from a to b (m) lie in the closed polygon?

    Both ends must be inside, no polygon edge may cross the segment's interior
    properly, and the midpoints between consecutive boundary touches must be
    inside (which catches a segment that runs outside along a reflex vertex).
    """
    v = np.asarray(vertices, dtype=float)
    a, b = np.asarray(a, dtype=float)[:2], np.asarray(b, dtype=float)[:2]
    if not np.all(contains(v, np.array([a, b]), tol)):
        return False
    d = b - a
    length2 = float(d @ d)
    if length2 == 0:
        return True
    cuts = [0.0, 1.0]
    for p, q in zip(v, np.roll(v, -1, axis=0)):
        e = q - p
        denominator = d[0] * e[1] - d[1] * e[0]
        if abs(denominator) > 1e-15:
            w = p - a
            t = (w[0] * e[1] - w[1] * e[0]) / denominator
            u = (w[0] * d[1] - w[1] * d[0]) / denominator
            if -1e-12 <= u <= 1 + 1e-12 and 0 < t < 1:
                cuts.append(float(t))
        for vertex in (p, q):  # edges parallel to the segment touch it at their vertices
            t = float((vertex - a) @ d / length2)
            if 0 < t < 1:
                cuts.append(t)
    cuts = np.unique(np.clip(cuts, 0, 1))
    middles = a + np.outer(0.5 * (cuts[:-1] + cuts[1:]), d)
    return bool(np.all(contains(v, middles, tol)))


def support_segment(vertices, direction) -> np.ndarray:
    """The two ends of the polygon's extreme boundary in `direction` (m, frame O).

    For a pusher with inward normal n this is called with direction -n. The ends
    are ordered by decreasing t . p with t = (-n_z, n_x) (mechanics.md 2.9: for
    the floor, contact 1 is the left corner). A single extreme vertex gives a
    point contact: both ends coincide.
    """
    v = np.asarray(vertices, dtype=float)
    d = np.asarray(direction, dtype=float)
    d = d / np.hypot(*d)
    reach = v @ d
    extreme = v[reach >= reach.max() - 1e-9]
    n = -d
    t = np.array([-n[1], n[0]])
    order = np.argsort(-(extreme @ t))
    return np.array([extreme[order[0]], extreme[order[-1]]])


def inset_polygon(vertices, margin: float) -> np.ndarray:
    """Mitered inward offset by `margin` m.

    Exact at convex corners and conservative (a subset of the true erosion) at
    reflex corners, where the true erosion boundary is an arc. Raises ValueError
    when the margin is too large for the shape.
    """
    v = remove_collinear(vertices)
    if margin == 0:
        return v
    n = len(v)
    edges = np.roll(v, -1, axis=0) - v
    normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1)  # inward (left) normals
    normals /= np.hypot(normals[:, 0], normals[:, 1])[:, None]
    offsets = np.einsum("ij,ij->i", normals, v) + margin
    out = np.empty_like(v)
    for i in range(n):
        j = i - 1
        matrix = np.array([normals[j], normals[i]])
        out[i] = np.linalg.solve(matrix, [offsets[j], offsets[i]])
    new_edges = np.roll(out, -1, axis=0) - out
    flipped = np.einsum("ij,ij->i", new_edges, edges) <= 1e-12
    problem = polygon_problem(out)
    if np.any(flipped) or problem:
        raise ValueError(f"a pad small enough to fit on the object (inset by {margin} m leaves no valid region)")
    samples = np.concatenate([out + s * new_edges for s in np.linspace(0, 1, 5)[:-1]])
    if np.any(distance_to_boundary(v, samples) < margin - 1e-9) or not np.all(contains(v, samples)):
        raise ValueError(f"a pad small enough to fit on the object (inset by {margin} m leaves no valid region)")
    return out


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
        return remove_collinear(np.array([
            [self.x0, self.lo[0]], [self.x1, self.lo[1]], [self.x1, self.hi[1]], [self.x0, self.hi[0]]]))


def _cross_section(vertices, x) -> list[float]:
    v = np.asarray(vertices, dtype=float)
    hits = []
    for a, b in zip(v, np.roll(v, -1, axis=0)):
        if (a[0] - x) * (b[0] - x) < 0:
            hits.append(a[1] + (x - a[0]) * (b[1] - a[1]) / (b[0] - a[0]))
    return sorted(hits)


def slab_decomposition(vertices) -> list[Slab]:
    """Vertical slabs of a vertically convex polygon, merged while their union stays convex."""
    v = remove_collinear(vertices)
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


def convex_decomposition(vertices) -> list[np.ndarray]:
    """Convex pieces (CCW polygons) whose union is the polygon: its merged vertical slabs."""
    if is_convex(vertices):
        return [remove_collinear(vertices)]
    return [slab.polygon() for slab in slab_decomposition(vertices)]


def _sigmoid(y):
    return 1.0 / (1.0 + np.exp(-y))


def _sqrt(value):
    if isinstance(value, (float, int, np.floating, np.ndarray)):
        return np.sqrt(value)
    from pydrake import symbolic
    if isinstance(value, (symbolic.Expression, symbolic.Variable)):
        return symbolic.sqrt(value)
    return value.sqrt()   # AutoDiffXd


def smooth_min(a, b, smoothing: float):
    """(a + b - sqrt((a - b)^2 + s^2)) / 2: smooth, in [min(a, b) - s/2, min(a, b)]."""
    return 0.5 * (a + b - _sqrt((a - b) * (a - b) + smoothing * smoothing))


def smooth_max(a, b, smoothing: float):
    """(a + b + sqrt((a - b)^2 + s^2)) / 2 - s/2: smooth, in [max(a, b) - s/2, max(a, b)]."""
    return 0.5 * (a + b + _sqrt((a - b) * (a - b) + smoothing * smoothing)) - 0.5 * smoothing


COVER_PAD = 1.0   # m: padding leaf of the cover tree, deeper than any slack of an object's pad region


def _power_of_two(n: int) -> int:
    return 1 << max(0, int(n - 1).bit_length())


def _tree_levels(value: np.ndarray, grad: np.ndarray, smoothing: float, sign: float):
    """Balanced pairwise smooth min (sign -1) or max (+1) over the last axis of value (..., K),
    K a power of two, with gradients grad (..., K, D); the same pairing as `_tree`."""
    while value.shape[-1] > 1:
        a, b = value[..., 0::2], value[..., 1::2]
        r = np.sqrt((a - b) ** 2 + smoothing * smoothing)
        t = ((a - b) / r)[..., None]
        grad = 0.5 * (1 + sign * t) * grad[..., 0::2, :] + 0.5 * (1 - sign * t) * grad[..., 1::2, :]
        value = 0.5 * (a + b + sign * r) - (0.5 * smoothing if sign > 0 else 0.0)
    return value[..., 0], grad[..., 0, :]


def _tree(values: list, combine):
    """Pairwise reduction (depth log2 n, so the smoothing losses add up over log2 n levels only)."""
    values = list(values)
    while len(values) > 1:
        values = [combine(values[i], values[i + 1]) if i + 1 < len(values) else values[i]
                  for i in range(0, len(values), 2)]
    return values[0]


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


@dataclass(frozen=True)
class Region:
    """Where the pad centre may be: a polygon with its slabs and convex pieces (m, frame O)."""

    polygon: np.ndarray
    margin_m: float

    @classmethod
    def inset(cls, vertices, margin_m: float) -> "Region":
        return cls(polygon=inset_polygon(vertices, margin_m), margin_m=float(margin_m))

    @cached_property
    def is_convex(self) -> bool:
        return is_convex(self.polygon)

    @cached_property
    def slabs(self) -> list[Slab]:
        return slab_decomposition(self.polygon)

    @cached_property
    def pieces(self) -> list[np.ndarray]:
        return convex_decomposition(self.polygon)

    @cached_property
    def piece_halfplanes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(A_l, b_l) per convex piece: the pad is in piece l iff A_l p <= b_l (Eq. 7-8)."""
        return [halfplanes(piece) for piece in self.pieces]

    @cached_property
    def bounds(self) -> np.ndarray:
        """(x_min, z_min, x_max, z_max) in m."""
        return np.concatenate([self.polygon.min(axis=0), self.polygon.max(axis=0)])

    def contains(self, points, tol: float = 1e-12) -> np.ndarray:
        return contains(self.polygon, points, tol)

    @cached_property
    def cover(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Overlapping convex pieces whose union is the region: (A_l, b_l), unit outward rows.

        A convex region is its own cover. Otherwise every run of consecutive slabs
        l..r gives the piece x0_l <= x <= x1_r with every slab's affine bounds
        lo_j(x) <= z <= hi_j(x), j = l..r, extended over the run: convex, and inside
        the union because at each x it meets the bounds of the slab that holds x.
        Runs with no interior and pieces inside another piece are dropped. Unlike
        the slabs, the pieces overlap across a junction (the T's stem runs on into
        the bar), so a straight segment that crosses a junction inside the region
        usually lies in one piece: `cover_value` uses that for whole segments.
        """
        if self.is_convex:
            return [halfplanes(self.polygon)]
        slabs = self.slabs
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

    def cover_value(self, ends, smoothing: float, relief=None) -> Any:
        """A smooth lower bound on how deep the straight segment through `ends` lies in one piece.

        ends: points (x, z) (float, AutoDiffXd or symbolic.Expression); the value is
        smax_l smin_{e, i} (b_li - A_li . e) (+ relief_l), with the pairwise smooth
        min and max of `smooth_min`/`smooth_max` (each at most smoothing / 2 below the
        exact one) over a balanced tree: the leaves of every piece are padded to the
        same power of two with COVER_PAD (m, deeper than any slack) and the pieces with
        -COVER_PAD. Value >= 0 implies every end, and so the whole convex hull of the
        ends, lies in one piece of the cover and hence in the region. relief: (L,)
        added per piece (0, or a large negative number to exclude a piece).
        `cover_value_and_gradient` is the same function, batched, with its gradient.
        """
        values = []
        leaves = _power_of_two(max(len(ends) * len(b) for _, b in self.cover))   # the same for every piece
        for l, (A, b) in enumerate(self.cover):
            slacks = [b[i] - (A[i, 0] * e[0] + A[i, 1] * e[1]) for e in ends for i in range(len(b))]
            slacks += [COVER_PAD] * (leaves - len(slacks))
            value = _tree(slacks, lambda u, v: smooth_min(u, v, smoothing))
            values.append(value if relief is None else value + relief[l])
        values += [-COVER_PAD] * (_power_of_two(len(values)) - len(values))
        return _tree(values, lambda u, v: smooth_max(u, v, smoothing))

    def cover_value_and_gradient(self, ends, smoothing: float, relief=None):
        """`cover_value` for float ends with its exact gradient, batched over segments.

        ends: (E, 2) or (B, E, 2); relief: None, (L,) or (B, L). Returns (value,
        d value / d ends, d value / d relief) shaped (B,), (B, E, 2), (B, L) (no
        leading B for unbatched input). The same balanced tree as cover_value, one
        vectorised step per level, carried forward with gradients in numpy: the
        optimiser calls it at every function evaluation, and a symbolic expression
        of the nested tree repeats each leaf 2^depth times.
        """
        ends = np.asarray(ends, dtype=float)
        single = ends.ndim == 2
        ends = ends[None] if single else ends
        B, E, _ = ends.shape
        tables = self._cover_tables(E)
        normals, offsets, mask = tables                       # (L, K, E, 2), (L, K), (L, K)
        L, K = offsets.shape
        D = 2 * E + L                                         # gradient layout: ends (row-major), relief
        value = offsets[None] - np.einsum("lked,bed->blk", normals, ends)       # (B, L, K)
        value = np.where(mask[None], value, COVER_PAD)
        grad = np.zeros((1, L, K, D))
        grad[0, :, :, :2 * E] = -normals.reshape(L, K, 2 * E)
        grad = np.broadcast_to(grad, (B, L, K, D))
        value, grad = _tree_levels(value, grad, smoothing, -1.0)              # (B, L), (B, L, D)
        if relief is not None:
            value = value + np.broadcast_to(np.asarray(relief, dtype=float), (B, len(self.cover)))
            grad = grad.copy()
            grad[:, np.arange(len(self.cover)), 2 * E + np.arange(len(self.cover))] += 1.0
        pieces = _power_of_two(len(self.cover))
        if pieces > len(self.cover):
            pad = pieces - len(self.cover)
            value = np.concatenate([value, np.full((B, pad), -COVER_PAD)], axis=1)
            grad = np.concatenate([grad, np.zeros((B, pad, D))], axis=1)
        value, grad = _tree_levels(value, grad, smoothing, 1.0)                # (B,), (B, D)
        d_ends, d_relief = grad[:, :2 * E].reshape(B, E, 2), grad[:, 2 * E:2 * E + len(self.cover)]
        if single:
            return float(value[0]), d_ends[0], d_relief[0]
        return value, d_ends, d_relief

    def _cover_tables(self, E: int):
        """Leaf tables of the cover tree for E ends: normals (L, K, E, 2) (zero but at the leaf's end),
        offsets (L, K) and a mask of real (not padded) leaves, in cover_value's leaf order."""
        cache = self.__dict__.setdefault("_cover_table_cache", {})
        if E not in cache:
            L = len(self.cover)
            K = _power_of_two(max(E * len(b) for _, b in self.cover))
            normals, offsets, mask = np.zeros((L, K, E, 2)), np.zeros((L, K)), np.zeros((L, K), bool)
            for l, (A, b) in enumerate(self.cover):
                I = len(b)
                for e in range(E):
                    normals[l, e * I:(e + 1) * I, e] = A
                    offsets[l, e * I:(e + 1) * I] = b
                    mask[l, e * I:(e + 1) * I] = True
            cache[E] = (normals, offsets, mask)
        return cache[E]

    def cover_membership(self, point, tol: float = 1e-9) -> np.ndarray:
        """(L,) bool: which pieces of the cover hold the point (within tol m)."""
        point = np.asarray(point, dtype=float)[:2]
        return np.array([bool(np.all(A @ point <= b + tol)) for A, b in self.cover])

    def sample(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """`count` points drawn uniformly from the region (rejection sampling, seeded by `rng`)."""
        x0, z0, x1, z1 = self.bounds
        found = np.empty((0, 2))
        while len(found) < count:
            candidates = rng.uniform([x0, z0], [x1, z1], size=(4 * count + 16, 2))
            found = np.concatenate([found, candidates[self.contains(candidates)]])
        return found[:count]

    def smooth_constraints(self, x, z, alpha: float, sharpness: float = 6.0) -> list:
        """Expressions g_i(x, z) >= 0 that imply containment (Eq. 11-12, made conservative).

        Generic over float, AutoDiffXd and symbolic.Expression. For a convex region
        these are its exact half-planes. Otherwise the bounds lo(x) <= z <= hi(x)
        switch between slabs with sigmoids of slope `alpha` (1/m). The paper's
        blend lets the pad leave the object near a junction (mechanics.md 3.4);
        here each switch towards a tighter bound happens `sharpness / alpha`
        early and each switch towards a looser bound as late, with an offset of
        sigmoid(-sharpness), so the smoothed bound is never looser than the
        exact one. The price is a tightening of at most |jump| * sigmoid(-sharpness)
        away from junctions (0.25 % of the jump for the default sharpness 6).
        """
        if self.is_convex:
            A, b = halfplanes(self.polygon)
            return [b[i] - (A[i, 0] * x + A[i, 1] * z) for i in range(len(b))]
        slabs = self.slabs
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

    def piecewise_bounds(self, x: float) -> tuple[float, float]:
        """Exact (lo, hi) of z at abscissa x (m); (nan, nan) outside the region's x range."""
        for slab in self.slabs:
            if slab.x0 - 1e-12 <= x <= slab.x1 + 1e-12:
                lo, hi = slab.lo_at(x), slab.hi_at(x)
                # At a junction the exact region is the union of the two slabs' cross-sections.
                for other in self.slabs:
                    if other is not slab and other.x0 - 1e-12 <= x <= other.x1 + 1e-12:
                        lo, hi = min(lo, other.lo_at(x)), max(hi, other.hi_at(x))
                return lo, hi
        return float("nan"), float("nan")


def sample_poses(region: Region, rng: np.random.Generator, count: int, theta_limit: float) -> np.ndarray:
    """(count, 3) poses (x, z, theta): pad centres uniform in the region, theta uniform in +/-limit."""
    xz = region.sample(rng, count)
    theta = rng.uniform(-theta_limit, theta_limit, size=(count, 1))
    return np.hstack([xz, theta])

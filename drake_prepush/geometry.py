"""Planar geometry of the pushed object, in its frame O (x horizontal, z up), metres.

Polygons are (V, 2) arrays of counter-clockwise vertices; any simple polygon is accepted
(`polygons.simple_polygon` validates and normalises it, through shapely). The pad region
is the object inset by the pad radius (`Region`). Its overlapping convex cover
(`Region.cover`, `convex.convex_cover`) holds the exact containment constraint of
every segment (Eq. 7-8). Vertically convex regions (every vertical line meets them in
one interval: the square, T and L of the paper) also split into vertical slabs, the
one-dimensional switching structure of the paper's sigmoid blend (Eq. 11-12).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import Any

import numpy as np
import shapely
import shapely.prepared
from shapely.geometry import Polygon

from drake_prepush import polygons, smooth
from drake_prepush.convex import convex_cover, convex_decomposition, is_convex
from drake_prepush.errors import InputError
from drake_prepush.polygons import remove_collinear
from drake_prepush.slabs import (SLAB_RUN_LIMIT, Slab, is_vertically_convex, piecewise_bounds, sigmoid_bounds,
                                 slab_decomposition, slab_run_cover)

log = logging.getLogger(__name__)


# m: how far inwards the planners may move a convex region's boundary to drop vertices
# (`Region.planning_halfplanes`): a goal on the region's boundary then lies at most this far outside the
# planners' polygon, under half the goal threshold epsilon (1e-4).
PLANNING_DEVIATION_M = 5e-5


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


def polygon_problem(vertices) -> str | None:
    """None for a usable simple polygon (clockwise input, near-duplicate and collinear vertices are
    normalised by `polygons.simple_polygon`); otherwise what was expected."""
    return polygons.polygon_problem(vertices)


def halfplanes(convex_vertices) -> tuple[np.ndarray, np.ndarray]:
    """(A, b) with A p <= b exactly inside the convex CCW polygon; rows are unit outward normals."""
    v = remove_collinear(convex_vertices)
    edges = np.roll(v, -1, axis=0) - v
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.hypot(normals[:, 0], normals[:, 1])[:, None]
    return normals, np.einsum("ij,ij->i", normals, v)


def halfplane_polygon(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The CCW vertices (m) of the bounded convex polygon {p : A p <= b}."""
    from scipy.spatial import HalfspaceIntersection

    from scipy.optimize import linprog
    centre = linprog(np.array([0.0, 0.0, -1.0]), A_ub=np.hstack([A, np.ones((len(b), 1))]), b_ub=b,
                     bounds=[(None, None), (None, None), (0, None)], method="highs").x[:2]
    corners = HalfspaceIntersection(np.hstack([A, -b[:, None]]), centre).intersections
    return polygons.ccw_vertices(Polygon(corners).convex_hull)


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


@lru_cache(maxsize=64)
def _covering(data: bytes, count: int, tol: float):
    """The polygon grown by tol (m), prepared for repeated covers() tests."""
    shape = shapely.buffer(Polygon(np.frombuffer(data, dtype=float).reshape(count, 2)), tol, join_style="mitre")
    shapely.prepare(shape)
    return shape


def segments_inside(vertices, starts, ends, tol: float | None = None) -> np.ndarray:
    """(S,) bool: does each straight segment starts[s] -> ends[s] (m) lie in the closed polygon?

    Exact (shapely covers() of the segment) against the polygon grown by `tol` m, by default
    `polygons.RELATIVE_TOL` times its size, so a segment along the boundary counts as inside.
    """
    v = np.ascontiguousarray(np.asarray(vertices, dtype=float))
    tol = polygons.RELATIVE_TOL * polygons.size_of(v) if tol is None else float(tol)
    starts = np.atleast_2d(np.asarray(starts, dtype=float))[:, :2]
    ends = np.atleast_2d(np.asarray(ends, dtype=float))[:, :2]
    lines = shapely.linestrings(np.stack([starts, ends], axis=1))
    return shapely.covers(_covering(v.tobytes(), len(v), tol), lines)


def segment_inside(vertices, a, b, tol: float | None = None) -> bool:
    """Does the straight segment from a to b (m) lie in the closed polygon (`segments_inside`)?"""
    return bool(segments_inside(vertices, a, b, tol)[0])


def support_segment(vertices, direction) -> np.ndarray:
    """The two ends of the polygon's extreme boundary in `direction` (m, frame O).

    For a pusher with inward normal n this is called with direction -n. The ends
    are ordered by decreasing t . p with t = (-n_z, n_x) (docs/mechanics.md: for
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


COARSEN_REFLEX = 40  # a pad region with more inner corners has its concave runs coarsened (bench shapes: <= 20)
COARSE_DEVIATION_M = 2.5e-4  # m: by at most this (`polygons.coarsen_concave_runs`; a 422-vertex C-shaped ring's
                             # 701 cover pieces become 37: 3 of 3 pairs reached, where 3 of 3 missed)
MANY_PIECES = 50  # a cover with more pieces is logged as a warning (measured: a C-shaped ring of 422 vertices,
                  # 701 pieces before its coarsening, missed every pair within 60 s; a 400-vertex bean, 55 pieces,
                  # half of them)


@lru_cache(maxsize=64)
def _inset_region(data: bytes, count: int, margin_m: float) -> "Region":
    vertices = np.frombuffer(data, dtype=float).reshape(count, 2)
    parts = [_coarsened(part) for part in polygons.inset_parts(vertices, margin_m)]
    if len(parts) > 1:
        log.warning("the pad region (the object inset by the pad radius, %g m) has %d parts: a neck of the object "
                    "is narrower than the pad's diameter; the pad cannot pass from one part to another, so a "
                    "start and a goal in different parts are unreachable", margin_m, len(parts))
    for part in parts:
        part.setflags(write=False)
    return Region(polygon=parts[0], margin_m=margin_m, others=tuple(parts[1:]))


def _coarsened(polygon: np.ndarray) -> np.ndarray:
    """A part of the pad region with its runs of inner corners coarsened when it has more than COARSEN_REFLEX."""
    reflex = len(polygons.reflex_vertices(polygon))
    if reflex > COARSEN_REFLEX:
        coarse = polygons.coarsen_concave_runs(polygon, COARSE_DEVIATION_M)
        kept = len(polygons.reflex_vertices(coarse))
        if kept < reflex:
            log.warning("the pad region's %d inner corners (a finely sampled concave curve) were coarsened to %d, "
                        "the region moved at most %g mm inwards there, so that its convex cover has fewer pieces",
                        reflex, kept, 1e3 * COARSE_DEVIATION_M)
            return coarse
    return polygon


def _cover_rows(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """halfplanes() of a cover piece in a fixed order: x >= x_min, x <= x_max, then the other
    rows by the left end of their edge, lower bounds before upper ones (the order of the former
    slab-run cover, which the bundled plans were made with)."""
    A, b = halfplanes(vertices)
    v = remove_collinear(vertices)
    left_x = np.minimum(v[:, 0], np.roll(v, -1, axis=0)[:, 0])
    vertical = np.abs(A[:, 1]) < 1e-12
    key = np.where(vertical, np.where(A[:, 0] < 0, 0, 1), 2)
    order = np.lexsort((A[:, 1] > 0, np.where(vertical, 0.0, left_x), key))
    return A[order], b[order]


@dataclass(frozen=True)
class Region:
    """Where the pad centre may be: a simple polygon with its convex pieces and cover (m, frame O).

    Where a neck of the object narrower than the pad splits the inset, the region has several parts:
    `polygon` the largest and `others` the rest (`parts`: all of them); its pieces and cover are those of
    every part, and a segment is inside when it is inside one part."""

    polygon: np.ndarray
    margin_m: float
    others: tuple = ()   # the other parts of a split region (simple CCW polygons), largest first

    @property
    def parts(self) -> tuple:
        return (self.polygon,) + self.others

    @classmethod
    def inset(cls, vertices, margin_m: float) -> "Region":
        """The polygon inset by margin_m (m); memoised, so every copy of a scenario shares one Region."""
        v = np.ascontiguousarray(np.asarray(vertices, dtype=float))
        return _inset_region(v.tobytes(), len(v), float(margin_m))

    @cached_property
    def shape(self) -> Polygon:
        """The region as a prepared shapely polygon (a MultiPolygon of its parts when it has several)."""
        shape = shapely.MultiPolygon([Polygon(p) for p in self.parts]) if self.others else Polygon(self.polygon)
        shapely.prepare(shape)
        return shape

    @cached_property
    def tolerance_m(self) -> float:
        """m: polygons.RELATIVE_TOL times the region's size."""
        return polygons.RELATIVE_TOL * polygons.size_of(np.vstack(self.parts))

    @cached_property
    def is_convex(self) -> bool:
        return not self.others and is_convex(self.polygon)

    @cached_property
    def planning_halfplanes(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, b) of a convex region as the planners constrain it: the half-planes of its inner
        simplification by PLANNING_DEVIATION_M (`polygons.inner_simplification`), inside the region, so
        a plan that satisfies them is checked against the region itself. A circle's inset 200-gon would
        put 200 rows per state into every program; it keeps about 70."""
        return halfplanes(polygons.inner_simplification(self.polygon, PLANNING_DEVIATION_M))

    @cached_property
    def is_vertically_convex(self) -> bool:
        return not self.others and is_vertically_convex(self.polygon)

    @cached_property
    def slabs(self) -> list[Slab]:
        """Vertical slabs (vertically convex regions only: the paper's sigmoid blend, Eq. 11-12)."""
        if not self.is_vertically_convex:
            raise InputError(
                "region: this object's pad region is not vertically convex (a vertical line crosses it "
                "more than once), so it has no vertical slabs: --region sigmoid (the paper's blend, "
                "Eq. 11-12) needs them; use --region cover")
        return slab_decomposition(self.polygon)

    @cached_property
    def pieces(self) -> list[np.ndarray]:
        """Disjoint convex pieces whose union is the region (`convex_decomposition`)."""
        return [piece for part in self.parts for piece in convex_decomposition(part)]

    @cached_property
    def piece_halfplanes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(A_l, b_l) per disjoint convex piece: the pad is in piece l iff A_l p <= b_l."""
        return [halfplanes(piece) for piece in self.pieces]

    @cached_property
    def bounds(self) -> np.ndarray:
        """(x_min, z_min, x_max, z_max) in m."""
        points = np.vstack(self.parts)
        return np.concatenate([points.min(axis=0), points.max(axis=0)])

    def miss(self, xz) -> str:
        """Where a point off the region is: its distance outside and the region's nearest point.

        The region's real outline is used, not its bounding box (which, on a T or an L, holds points
        that are off the object).
        """
        point = np.asarray(xz, dtype=float)[:2]
        a = np.vstack(self.parts)
        b = np.vstack([np.roll(part, -1, axis=0) for part in self.parts])
        t = np.clip(np.einsum("ej,ej->e", point - a, b - a) / np.einsum("ej,ej->e", b - a, b - a), 0.0, 1.0)
        closest = a + t[:, None] * (b - a)
        gaps = np.linalg.norm(closest - point, axis=1)
        nearest = closest[int(np.argmin(gaps))]
        return (f"it is {gaps.min() * 1e3:.3g} mm outside the pad region; the nearest point of the region is "
                f"({nearest[0]:.4g}, {nearest[1]:.4g}) m")

    def contains(self, points, tol: float = 1e-12) -> np.ndarray:
        """(P,) bool: is each point (m) in the closed region, within tol m?"""
        p = np.atleast_2d(np.asarray(points, dtype=float))[:, :2]
        return shapely.dwithin(self.shape, shapely.points(p), tol)

    def segments_inside(self, starts, ends) -> np.ndarray:
        """(S,) bool: is each straight segment starts[s] -> ends[s] in the region (exact, see
        geometry.segments_inside, within tolerance_m)?"""
        inside = segments_inside(self.polygon, starts, ends, self.tolerance_m)
        for part in self.others:   # a segment cannot join two parts: inside one of them or not at all
            inside |= segments_inside(part, starts, ends, self.tolerance_m)
        return inside

    def segment_inside(self, a, b) -> bool:
        return bool(self.segments_inside(a, b)[0])

    @cached_property
    def cover_polygons(self) -> list[np.ndarray]:
        """The cover's pieces as CCW (K, 2) vertex arrays (m), in the order of `cover`."""
        if self.is_convex:
            return [self.polygon.copy()]
        if self._slab_runs is not None:
            return [halfplane_polygon(A, b) for A, b in self._slab_runs]
        pieces = [piece for part in self.parts
                  for piece in ([part.copy()] if is_convex(part) else convex_cover(part))]
        if len(pieces) > MANY_PIECES:
            reflex = sum(len(polygons.reflex_vertices(part)) for part in self.parts)
            log.warning("the pad region's convex cover has %d pieces (the region has %d inner corners): every "
                        "solve evaluates them all, so plans get slow and may miss; an outline sampled more "
                        "coarsely along its concave curves (a few mm per edge) has fewer", len(pieces), reflex)
        return pieces

    @cached_property
    def cover(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Overlapping convex pieces whose union is the region: (A_l, b_l), unit outward rows.

        A convex region is its own cover. Otherwise the pieces of `convex.convex_cover`: the
        polygon cut at its reflex vertices into convex cells, each grown into the largest convex
        union of neighbours that stays in the region (for the T and L: the bar, and the stem
        run on into the bar; those two keep their runs of slabs, `_slab_runs`, to the last bit).
        Unlike the disjoint `pieces`, they
        overlap across a junction, so a straight segment that crosses a junction inside the
        region usually lies in one piece: `cover_value` uses that for whole segments.
        """
        if self.is_convex:
            return [halfplanes(self.polygon)]
        if self._slab_runs is not None:
            return self._slab_runs
        return [_cover_rows(piece) for piece in self.cover_polygons]

    @cached_property
    def planning_cover(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """`cover` as the planners' constraints hold it: each piece without the vertices that
        Douglas-Peucker drops at PLANNING_DEVIATION_M from its runs of edges on the region's boundary
        (`polygons.simplify_boundary_runs`), so every piece lies inside its `cover` piece and keeps its
        overlaps. A finely sampled curve puts fewer rows into the cover constraint (a 400-vertex bean's
        562 become 278); straight boundaries lose nothing."""
        if self.is_convex:
            return [self.planning_halfplanes]
        if self._slab_runs is not None:
            return self._slab_runs
        outline = (shapely.MultiLineString([Polygon(part).exterior for part in self.parts]) if self.others
                   else Polygon(self.polygon).exterior)
        near_boundary = shapely.prepared.prep(outline.buffer(self.tolerance_m))
        return [_cover_rows(polygons.simplify_boundary_runs(piece, near_boundary, PLANNING_DEVIATION_M))
                for piece in self.cover_polygons]

    @cached_property
    def _slab_runs(self):
        """The runs-of-slabs cover of a vertically convex region of few slabs (the T and L): the
        same pieces as `convex.convex_cover`, kept to the last bit so their plans stay as they
        were (the NLP's path is that sensitive); None for other regions."""
        if not self.is_vertically_convex or len(self.slabs) > SLAB_RUN_LIMIT:
            return None
        return slab_run_cover(self.slabs)

    @cached_property
    def junctions(self) -> list[np.ndarray]:
        """(2,) m: the centroid of every overlap of two cover pieces (where a path changes piece)."""
        shapes = [Polygon(p) for p in self.cover_polygons]
        points = []
        for i in range(len(shapes)):
            for j in range(i + 1, len(shapes)):
                overlap = shapes[i].intersection(shapes[j])
                if overlap.area > self.tolerance_m ** 2:
                    points.append(np.array(overlap.centroid.coords[0]))
        return points

    def cover_value(self, ends, smoothing: float, relief=None) -> Any:
        """A smooth lower bound on how deep the straight segment through `ends` lies in one piece of
        `planning_cover` (`smooth.cover_value`, which explains it): >= 0 implies the whole segment is in the
        region. Generic over float, AutoDiffXd and symbolic.Expression; relief: (L,) added per piece."""
        return smooth.cover_value(self.planning_cover, ends, smoothing, relief)

    def cover_value_and_gradient(self, ends, smoothing: float, relief=None):
        """`cover_value` for float ends, batched, with its exact gradient (`smooth.cover_value_and_gradient`);
        the cover's leaf tables are made once per number of ends."""
        ends = np.asarray(ends, dtype=float)
        cache = self.__dict__.setdefault("_cover_table_cache", {})
        count = ends.shape[-2]
        if count not in cache:
            cache[count] = smooth.cover_tables(self.planning_cover, count)
        return smooth.cover_value_and_gradient(cache[count], ends, smoothing, relief)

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
        these are the half-planes of its inner simplification (`planning_halfplanes`).
        Otherwise the bounds lo(x) <= z <= hi(x) switch between slabs with sigmoids of
        slope `alpha` (1/m). The paper's blend lets the pad leave the object near a junction
        (docs/mechanics.md);
        here each switch towards a tighter bound happens `sharpness / alpha`
        early and each switch towards a looser bound as late, with an offset of
        sigmoid(-sharpness), so the smoothed bound is never looser than the
        exact one. The price is a tightening of at most |jump| * sigmoid(-sharpness)
        away from junctions (0.25 % of the jump for the default sharpness 6).
        """
        if self.is_convex:
            A, b = self.planning_halfplanes
            return [b[i] - (A[i, 0] * x + A[i, 1] * z) for i in range(len(b))]
        return sigmoid_bounds(self.slabs, x, z, alpha, sharpness)

    def piecewise_bounds(self, x: float) -> tuple[float, float]:
        """Exact (lo, hi) of z at abscissa x (m); (nan, nan) outside the region's x range."""
        return piecewise_bounds(self.slabs, x)


def sample_poses(region: Region, rng: np.random.Generator, count: int, theta_limit: float) -> np.ndarray:
    """(count, 3) poses (x, z, theta): pad centres uniform in the region, theta uniform in +/-limit."""
    xz = region.sample(rng, count)
    theta = rng.uniform(-theta_limit, theta_limit, size=(count, 1))
    return np.hstack([xz, theta])

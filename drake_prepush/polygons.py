"""Simple polygons through shapely 2: validation and normalisation, the pad's inset, simplification.

Every polygon the package plans on passes `simple_polygon` once (memoised, so a scenario
pays for it once, never per candidate plan): counter-clockwise, no near-duplicate or
collinear vertices, simple (its edges neither cross nor touch) and of non-zero area, with
tolerances relative to its size. `inset_polygon` / `inset_parts` make the pad region; the
simplifications keep the planners' constraints small. Convex pieces are `convex`'s.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon


RELATIVE_TOL = 1e-9      # of the polygon's size: near-duplicate vertices, collinearity, containment
COLLINEAR_TOL = 1e-12    # of the polygon's size squared: the cross product below which a vertex is dropped


class PolygonError(ValueError):
    """The vertices do not describe a usable simple polygon; the message says what was expected."""


class SimplePolygon(NamedTuple):
    vertices: np.ndarray    # (V, 2) counter-clockwise, no near-duplicate or collinear vertices
    notes: tuple            # what normalisation changed, one phrase each (empty when nothing)


def size_of(vertices) -> float:
    """The polygon's size (m): the larger side of its bounding box; tolerances scale with it."""
    v = np.asarray(vertices, dtype=float)
    return float(np.max(np.ptp(v, axis=0)))


def _drop_near_duplicates(v: np.ndarray, tol: float) -> np.ndarray:
    step = np.hypot(*(v - np.roll(v, 1, axis=0)).T)
    keep = step > tol
    return v[keep] if keep.any() else v[:1]


def _drop_collinear(v: np.ndarray, tol: float) -> np.ndarray:
    """Drops vertices within tol (m) of the line through their neighbours, where the boundary runs
    straight on (a spike that turns back is left for the simplicity test to refuse)."""
    while len(v) >= 3:
        before, after = v - np.roll(v, 1, axis=0), np.roll(v, -1, axis=0) - v
        chord = np.hypot(*(before + after).T)
        cross = before[:, 0] * after[:, 1] - before[:, 1] * after[:, 0]
        straight = (np.abs(cross) <= tol * np.maximum(chord, tol)) & (np.einsum("ij,ij->i", before, after) > 0)
        if not straight.any():
            break
        # Drop every other flagged vertex per pass, so two neighbours are never dropped at once (the
        # first and the last vertex are neighbours too).
        index = np.flatnonzero(straight)
        drop = index[np.concatenate([[True], np.diff(index) > 1])]
        if len(drop) > 1 and drop[0] == 0 and drop[-1] == len(v) - 1:
            drop = drop[:-1]
        v = np.delete(v, drop, axis=0)
    return v


@lru_cache(maxsize=256)
def _normalise(data: bytes, count: int) -> SimplePolygon:
    v = np.frombuffer(data, dtype=float).reshape(count, 2).copy()
    if count < 3:
        raise PolygonError("at least 3 [x, z] vertices")
    if not np.all(np.isfinite(v)):
        raise PolygonError("finite [x, z] vertices")
    size = size_of(v)
    if size <= 0:
        raise PolygonError("a polygon with non-zero area (all vertices coincide)")
    tol, notes = RELATIVE_TOL * size, []
    w = _drop_near_duplicates(v, tol)
    if len(w) < len(v):
        notes.append(f"removed {len(v) - len(w)} near-duplicate vertices (within {tol:.2g} m of the previous one)")
    u = _drop_collinear(w, tol)
    if len(u) < len(w):
        notes.append(f"removed {len(w) - len(u)} collinear vertices")
    if len(u) < 3:
        raise PolygonError("a polygon with non-zero area (the vertices are collinear)")
    shape = Polygon(u)
    if not shape.is_valid:
        reason = shapely.is_valid_reason(shape)
        raise PolygonError(f"a simple polygon (its edges cross or touch: {reason})")
    if shape.area <= RELATIVE_TOL * size * size:
        raise PolygonError("a polygon with non-zero area")
    if not shape.exterior.is_ccw:
        u = u[::-1].copy()
        notes.append("reversed the clockwise vertices to counter-clockwise")
    u.setflags(write=False)
    return SimplePolygon(u, tuple(notes))


def simple_polygon(vertices) -> SimplePolygon:
    """The normalised polygon (memoised on the vertices) or PolygonError saying what was expected."""
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2:
        raise PolygonError("a list of at least 3 [x, z] vertices")
    return _normalise(np.ascontiguousarray(v).tobytes(), len(v))


def polygon_problem(vertices) -> str | None:
    """None for a usable polygon (after normalisation); otherwise what was expected."""
    try:
        simple_polygon(vertices)
    except PolygonError as error:
        return str(error)
    return None


def ccw_vertices(shape) -> np.ndarray:
    """(V, 2) counter-clockwise vertices of a shapely polygon, without the closing point or
    collinear points (of the size-relative tolerance)."""
    ring = np.asarray(shape.exterior.coords)[:-1]
    if not shape.exterior.is_ccw:
        ring = ring[::-1]
    tol = RELATIVE_TOL * size_of(ring)
    return _drop_collinear(_drop_near_duplicates(ring, tol), tol)


def remove_collinear(vertices) -> np.ndarray:
    """The vertices without those where the boundary runs straight on: |cross| of the two edges at most
    COLLINEAR_TOL times the polygon's size squared (1e-14 m^2 on a 0.1 m object; scale invariant, so a
    polygon of 10 um keeps its corners)."""
    v = np.asarray(vertices, dtype=float)
    keep = []
    n = len(v)
    tol = COLLINEAR_TOL * size_of(v) ** 2 if n else 0.0
    for i in range(n):
        a, b, c = v[i - 1], v[i], v[(i + 1) % n]
        cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
        if abs(cross) > tol:
            keep.append(b)
    return np.array(keep)


def _mitred_inset(v: np.ndarray, margin: float) -> np.ndarray:
    """Each edge moved inwards by margin, consecutive offset lines intersected (exact mitres)."""
    edges = np.roll(v, -1, axis=0) - v
    normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1)  # inward (left) normals
    normals /= np.hypot(normals[:, 0], normals[:, 1])[:, None]
    offsets = np.einsum("ij,ij->i", normals, v) + margin
    matrices = np.stack([np.roll(normals, 1, axis=0), normals], axis=1)
    return np.linalg.solve(matrices, np.stack([np.roll(offsets, 1), offsets], axis=1)[..., None])[..., 0]


def _keeps_distance(shape: Polygon, inner: Polygon, margin: float, tol: float) -> bool:
    """Is `inner` a simple polygon inside `shape`, at least margin - tol from its boundary?"""
    return (inner.is_valid and shape.covers(inner)
            and shapely.distance(shape.exterior, inner) >= margin - tol)


BUFFER_SLACK = (0.0, 1e-6, 1e-4)   # relative extra inset tried in turn until every point keeps the margin
MITRE_LIMIT = 1.5   # a reflex corner whose exact mitre lies farther than this many margins from it is squared off


class SplitError(ValueError):
    """The inset is several polygons (a neck of the object narrower than the pad splits it): `parts`
    holds them, each a simple CCW (V, 2) array, the largest first (`inset_parts` returns them)."""

    def __init__(self, message: str, parts: list):
        super().__init__(message)
        self.parts = parts


def _parts(inner, tol: float) -> list:
    return [part for part in getattr(inner, "geoms", [inner])
            if part.geom_type == "Polygon" and not part.is_empty and part.area > tol * tol]


def _no_room(inner, margin: float, tol: float) -> ValueError:
    """Why the object inset by `margin` is no single pad region: nothing left, or parts a neck splits apart
    (a SplitError holding them)."""
    parts = _parts(inner, tol)
    why = (f"splits it into {len(parts)} parts: a neck of the object is narrower than the pad's diameter, "
           f"{2 * margin:g} m" if len(parts) > 1 else
           f"leaves no room: the object is nowhere as wide as the pad's diameter, {2 * margin:g} m")
    message = f"a pad small enough to fit on the object (inset by {margin} m {why})"
    if len(parts) > 1:
        parts = sorted(parts, key=lambda part: -part.area)
        return SplitError(message, [simple_polygon(ccw_vertices(part)).vertices.copy() for part in parts])
    return ValueError(message)


def inset_parts(vertices, margin: float) -> list[np.ndarray]:
    """`inset_polygon`'s pad region as a list: the one polygon, or the parts a neck of the object narrower
    than 2 margins splits it into (largest first). Raises ValueError when nothing is left."""
    try:
        return [inset_polygon(vertices, margin)]
    except SplitError as split:
        return split.parts


def inset_polygon(vertices, margin: float) -> np.ndarray:
    """Mitred inward offset by `margin` m of a simple polygon (CCW vertices, normalised).

    Exact at convex corners and conservative (a subset of the true erosion) at reflex
    corners, where the true erosion boundary is an arc. When every edge survives the offset
    and every reflex corner's mitre lies within MITRE_LIMIT margins of it (a right angle: 1.41,
    every bundled object), these are the offset edges' intersections (exact mitres, as computed);
    otherwise shapely's buffer(-margin) with mitre joins squared off one margin from the corner,
    tangent to the arc: a sharp notch's mitre would cut off a wedge where the pad fits (at a
    60-degree notch, everything nearer its tip than two margins). Where that offset of a curved
    outline falls a few nanometres short of the margin, it is made again up to 1e-4 margins deeper
    (BUFFER_SLACK). Raises ValueError when the result is not one simple polygon (the pad does not fit;
    a SplitError with the parts when a neck splits it).
    """
    v = simple_polygon(vertices).vertices
    if margin == 0:
        return v.copy()
    shape, tol = Polygon(v), RELATIVE_TOL * size_of(v)
    mitred = _mitred_inset(v, margin)
    flipped = np.einsum("ij,ij->i", np.roll(mitred, -1, axis=0) - mitred, np.roll(v, -1, axis=0) - v) <= 0
    reflex = reflex_vertices(v)
    sharp = np.any(np.hypot(*(mitred[reflex] - v[reflex]).T) > MITRE_LIMIT * margin)
    if (not flipped.any() and not sharp and Polygon(mitred).exterior.is_ccw
            and _keeps_distance(shape, Polygon(mitred), margin, tol)):
        return remove_collinear(mitred)
    fail = ValueError(f"a pad small enough to fit on the object (inset by {margin} m leaves no single "
                      "connected pad region)")
    for slack in BUFFER_SLACK:   # shapely's offset of a curved outline can fall short by nanometres
        inner = shapely.buffer(shape, -margin * (1 + slack), join_style="mitre", mitre_limit=1.0)
        if inner.geom_type != "Polygon" or inner.area <= tol * tol:
            if len(_parts(inner, tol)) > 1 and not _keeps_distance(shape, inner, margin, tol):
                continue   # parts that fall nanometres short: deeper
            raise _no_room(inner, margin, tol)
        if _keeps_distance(shape, inner, margin, tol):
            break
    else:
        raise fail
    try:
        return simple_polygon(ccw_vertices(inner)).vertices.copy()
    except PolygonError:
        raise fail from None


def inner_simplification(convex_vertices, deviation_m: float) -> np.ndarray:
    """A convex polygon inside the convex CCW one given, with a subset of its vertices: those that
    Douglas-Peucker (shapely's `simplify`) keeps at `deviation_m`, so no boundary point moves inwards by more
    than that. Any subset of a convex polygon's vertices spans a convex polygon inside it; a 200-gon circle
    of 5 cm keeps 72 of its vertices at 0.05 mm and 64 at 0.1 mm. The vertices as given when fewer than 3
    would remain."""
    v = np.asarray(convex_vertices, dtype=float)
    kept = shapely.simplify(Polygon(v), deviation_m, preserve_topology=False)
    if not isinstance(kept, Polygon) or kept.is_empty or len(kept.exterior.coords) < 4:
        return v
    return ccw_vertices(kept)


def simplify_boundary_runs(convex_vertices, near_boundary, deviation_m: float) -> np.ndarray:
    """A convex piece of a region with the vertices dropped that Douglas-Peucker removes at `deviation_m`
    from each run of its edges that lies on the region's boundary (an edge `near_boundary` covers: a
    prepared shapely geometry, the region's exterior ring grown by a tolerance, made once per region).
    The piece's other edges and their ends are kept, so the piece only gives up slivers along the
    region's boundary: it stays inside the piece and keeps its overlaps with its neighbours. A piece
    wholly on the boundary (a convex region) is `inner_simplification`'s case."""
    v = np.asarray(convex_vertices, dtype=float)
    n = len(v)
    on = np.array([near_boundary.covers(LineString([v[i], v[(i + 1) % n]])) for i in range(n)])   # v_i -> v_i+1
    if on.all():
        return inner_simplification(v, deviation_m)
    keep = np.ones(n, dtype=bool)
    first = int(np.flatnonzero(~on)[0]) + 1            # a run of boundary edges starts after an off edge
    run: list[int] = []
    for step in range(n + 1):
        i = (first + step) % n
        if step < n and on[i]:
            run.append(i)
            continue
        if len(run) >= 2:                              # vertices strictly inside the run may go
            chain = [run[0]] + [(j + 1) % n for j in run]
            kept = shapely.simplify(LineString(v[chain]), deviation_m, preserve_topology=False)
            kept_points = {tuple(point) for point in np.asarray(kept.coords)}
            for j in chain[1:-1]:
                keep[j] = tuple(v[j]) in kept_points
        run = []
    return v[keep] if keep.sum() >= 3 else v


def reflex_vertices(v: np.ndarray) -> np.ndarray:
    """Indices of the reflex vertices (interior angle > 180 degrees) of a CCW polygon."""
    before, after = v - np.roll(v, 1, axis=0), np.roll(v, -1, axis=0) - v
    return np.flatnonzero(before[:, 0] * after[:, 1] - before[:, 1] * after[:, 0] < 0)


def _meet_point(chain: np.ndarray, a: int, b: int):
    """Where edge a's line (chain[a] to chain[a + 1]) ahead of its end meets edge b's line before its
    start; None when the lines are (nearly) parallel or meet behind either."""
    d, e, r = chain[a + 1] - chain[a], chain[b + 1] - chain[b], chain[b] - chain[a + 1]
    det = d[0] * e[1] - d[1] * e[0]
    if abs(det) < 1e-12 * np.hypot(*d) * np.hypot(*e):
        return None
    s, t = (r[0] * e[1] - r[1] * e[0]) / det, (d[0] * r[1] - d[1] * r[0]) / det
    return chain[a + 1] + s * d if s >= 0 and t >= 0 else None


def _chain_distance(point, chain: np.ndarray) -> float:
    """Distance from a point to the polyline through `chain`'s rows."""
    a, b = chain[:-1], chain[1:]
    ab = b - a
    u = np.clip(np.einsum("ij,ij->i", point - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
    return float(np.min(np.hypot(*(a + u[:, None] * ab - point).T)))


def coarsen_concave_runs(vertices, deviation_m: float) -> np.ndarray:
    """A simple CCW polygon inside the one given, with fewer reflex vertices: each run of consecutive reflex
    vertices (a finely sampled concave curve) is replaced by the meeting points of a subset of its edges'
    lines, taken greedily as long as each meeting point lies within `deviation_m` of the run and ahead on
    both lines. Such a point lies on the polygon's side of the run, so the polygon only loses slivers at most
    `deviation_m` deep along its concave curves; convex vertices are kept. The vertices as given when the
    result would not be a simple polygon inside them."""
    v = simple_polygon(vertices).vertices
    n, reflex = len(v), np.zeros(len(v), bool)
    reflex[reflex_vertices(v)] = True
    if reflex.all() or not reflex.any():
        return v.copy()
    start = int(np.flatnonzero(~reflex)[0])
    order = np.roll(np.arange(n), -start)          # begins at a convex vertex, so no run wraps around
    out, k = [], 0
    while k < n:
        if not reflex[order[k]]:
            out.append(v[order[k]])
            k += 1
            continue
        end = k
        while end + 1 < n and reflex[order[end + 1]]:
            end += 1
        # The run's vertices order[k..end]; edge m runs from chain[m] to chain[m + 1].
        chain = v[order[np.arange(k - 1, end + 2) % n]]
        a = 0
        while a < len(chain) - 2:
            best, kept = a + 1, chain[a + 1]
            for b in range(a + 2, len(chain) - 1):
                point = _meet_point(chain, a, b)
                if point is None or _chain_distance(point, chain[a + 1:b + 1]) > deviation_m:
                    break
                best, kept = b, point
            out.append(kept)
            a = best
        k = end + 1
    coarse = np.array(out)
    shape, tol = Polygon(v), RELATIVE_TOL * size_of(v)
    candidate = Polygon(coarse)
    if len(coarse) < 3 or not candidate.is_valid or not shape.buffer(tol).covers(candidate):
        return v.copy()
    return simple_polygon(coarse).vertices.copy()

"""Convex pieces of any simple polygon (shapely 2): `convex_cover` gives overlapping ones (the planners'
region constraint, `geometry.Region.cover`: cells cut at the reflex vertices grown into maximal convex
pieces), and `convex_partition` a few disjoint ones (Hertel-Mehlhorn on a constrained triangulation);
`convex_decomposition` the disjoint pieces a scenario keeps (merged vertical slabs where it can).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon

from drake_prepush import polygons
from drake_prepush.polygons import RELATIVE_TOL, ccw_vertices, reflex_vertices, remove_collinear, size_of
from drake_prepush.slabs import is_vertically_convex, slab_decomposition

MAX_RAY_REFLEX = 12      # reflex vertices up to which the cover starts from the ray arrangement's cells
MAX_RAY_CELLS = 80       # ... if it has at most this many cells; otherwise from Hertel-Mehlhorn pieces
MAX_BRANCHING_CELLS = 40  # cells up to which every first neighbour of a seed is tried as a growth branch


def is_convex(vertices) -> bool:
    v = np.asarray(vertices, dtype=float)
    a, b = np.roll(v, -1, axis=0) - v, np.roll(v, -2, axis=0) - np.roll(v, -1, axis=0)
    return bool(np.all(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0] >= -1e-12))


def convex_decomposition(vertices) -> list[np.ndarray]:
    """Disjoint convex pieces (CCW polygons) whose union is the polygon: its merged vertical slabs
    when it is vertically convex, else Hertel-Mehlhorn pieces (`convex.convex_partition`)."""
    if is_convex(vertices):
        return [remove_collinear(vertices)]
    if is_vertically_convex(vertices):
        pieces = [slab.polygon() for slab in slab_decomposition(vertices)]
    else:
        pieces = convex_partition(polygons.simple_polygon(vertices).vertices)
    # Normalised as a scenario file's pieces are (no collinear vertices), so that a plan's copy of the
    # scenario loads back as it was; a piece without area (a slab of zero width: two vertices) is left out.
    normalised = []
    for piece in pieces:
        try:
            normalised.append(np.array(polygons.simple_polygon(piece).vertices))
        except polygons.PolygonError:
            continue
    return normalised


def _ray_cells(shape: Polygon, v: np.ndarray, reflex: np.ndarray, tol: float) -> list:
    """Cells of the polygon cut by both edge extensions at every reflex vertex, each run to the
    first boundary point it meets. Every reflex angle is split, so every cell is convex."""
    reach = 4.0 * size_of(v)
    cuts = []
    for k in reflex:
        for neighbour in (v[k - 1], v[(k + 1) % len(v)]):
            d = v[k] - neighbour
            d = d / np.hypot(*d)
            hits = shapely.get_coordinates(shape.exterior.intersection(LineString([v[k], v[k] + reach * d])))
            t = (hits - v[k]) @ d
            t = t[t > tol]
            if len(t):   # overshoot by tol so the cut crosses the boundary and is noded with it
                cuts.append(LineString([v[k], v[k] + (float(t.min()) + 10 * tol) * d]))
    noded = shapely.union_all([shape.exterior, *cuts])
    cells = [c for c in shapely.get_parts(shapely.polygonize(shapely.get_parts(noded)))
             if c.area > tol * tol]
    if any(len(reflex_vertices(ccw_vertices(c))) for c in cells):
        return []    # rounding left a cut unnoded: the caller falls back to Hertel-Mehlhorn
    return cells


def convex_partition(vertices) -> list[np.ndarray]:
    """Disjoint convex pieces (CCW (K, 2) arrays) whose union is the CCW polygon: a constrained
    Delaunay triangulation (shapely) with diagonals removed while both pieces stay convex
    (Hertel-Mehlhorn: at most four times the fewest convex pieces)."""
    v = np.asarray(vertices, dtype=float)
    if len(reflex_vertices(v)) == 0:
        return [v.copy()]
    index = {tuple(p): i for i, p in enumerate(v)}
    pieces = []
    for triangle in shapely.get_parts(shapely.constrained_delaunay_triangles(Polygon(v))):
        ring = [index[tuple(p)] for p in np.asarray(triangle.exterior.coords)[:-1]]
        pieces.append(ring if _ccw_area(v[ring]) > 0 else ring[::-1])
    owner = {}
    for p, ring in enumerate(pieces):
        for a, b in zip(ring, ring[1:] + ring[:1]):
            owner[(a, b)] = p
    alive = set(range(len(pieces)))
    for a, b in sorted(owner):
        p, q = owner[(a, b)], owner.get((b, a))
        if q is None or p == q or p not in alive or q not in alive:
            continue
        first, second = pieces[p], pieces[q]
        i, j = first.index(b), second.index(a)
        merged = first[i:] + first[:i] + (second[j:] + second[:j])[1:-1]  # b .. a, then a's successor .. b's predecessor in the other
        if len(reflex_vertices(v[merged])) == 0:
            pieces[p] = merged
            alive.discard(q)
            for c, d in zip(merged, merged[1:] + merged[:1]):
                owner[(c, d)] = p
    return [v[pieces[p]] for p in sorted(alive)]


def _ccw_area(v: np.ndarray) -> float:
    return 0.5 * float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))


def _grow(seed: int, first, cells, tree, inside, tol: float, seen: set):
    """A convex piece grown from cells[seed] (by `first` first, if given): the convex hull of it and
    a touching cell replaces it while that hull stays in the region, until no cell can be added.
    None when the growth reaches a set of cells another growth has reached (`seen`) or `first`
    cannot be added."""
    piece, members = cells[seed], {seed}
    order = [] if first is None else [first]
    while True:
        near = order or sorted(int(j) for j in tree.query(piece, predicate="intersects") if int(j) not in members)
        if not near:
            return piece
        points = shapely.get_coordinates(piece)
        groups = [np.vstack([points, shapely.get_coordinates(cells[j])]) for j in near]
        owner = np.repeat(np.arange(len(groups)), [len(g) for g in groups])
        hulls = shapely.convex_hull(shapely.multipoints(np.vstack(groups), indices=owner))
        fits = shapely.covers(inside, hulls)
        if not fits.any():
            return None if order else piece
        piece = hulls[int(np.argmax(fits))]
        wider = shapely.buffer(piece, tol, join_style="mitre")
        touching = tree.query(piece, predicate="intersects")
        members |= {int(k) for k, covered in zip(touching, shapely.covers(wider, cells[touching])) if covered}
        key = frozenset(members)
        if key in seen:
            return None
        seen.add(key)
        order = []


def convex_cover(vertices) -> list[np.ndarray]:
    """Overlapping convex pieces (CCW (K, 2) arrays) whose union is the CCW polygon, so that a
    straight push across a junction fits in one piece where one can hold it.

    Starts from fine convex cells (both edge extensions at each reflex vertex; Hertel-Mehlhorn
    pieces when that makes too many), grows each cell greedily into the convex hull of itself and
    its neighbours while the hull stays in the polygon (from every first neighbour too, while the
    cells are few), and keeps the pieces no other piece contains. Ordered by (x_min, x_max, z_min).
    """
    v = np.asarray(vertices, dtype=float)
    return [p.copy() for p in _cover(np.ascontiguousarray(v).tobytes(), len(v))]


@lru_cache(maxsize=64)
def _cover(data: bytes, count: int) -> tuple:
    v = np.frombuffer(data, dtype=float).reshape(count, 2)
    shape = Polygon(v)
    tol = RELATIVE_TOL * size_of(v)
    reflex = reflex_vertices(v)
    if len(reflex) == 0:
        return (v.copy(),)
    cells = _ray_cells(shape, v, reflex, tol) if len(reflex) <= MAX_RAY_REFLEX else []
    if not cells or len(cells) > MAX_RAY_CELLS:
        cells = [Polygon(p) for p in convex_partition(v)]
    cells = np.array(cells, dtype=object)
    tree = shapely.STRtree(cells)
    inside = shapely.buffer(shape, tol, join_style="mitre")
    shapely.prepare(inside)
    grown, seen = [], set()
    for seed in range(len(cells)):
        firsts = [None]
        if len(cells) <= MAX_BRANCHING_CELLS:
            firsts += [int(j) for j in tree.query(cells[seed], predicate="intersects") if int(j) != seed]
        grown += [p for p in (_grow(seed, first, cells, tree, inside, tol, seen) for first in firsts) if p is not None]
    pieces, wider = [], []
    for piece in sorted(grown, key=lambda p: -p.area):
        if not any(other.covers(piece) for other in wider):
            pieces.append(piece)
            wider.append(shapely.buffer(piece, tol, join_style="mitre"))
            shapely.prepare(wider[-1])
    pieces += _bridges(pieces, inside, tol)
    arrays = [ccw_vertices(p) for p in pieces]
    arrays.sort(key=lambda p: (round(p[:, 0].min() / tol), round(p[:, 0].max() / tol), p[:, 1].min()))
    return tuple(arrays)


def _bridges(pieces: list, inside, tol: float) -> list:
    """Convex pieces that join groups of pieces which only touch: for two pieces in different groups of
    overlapping pieces that share a stretch of boundary, a rectangle across the middle 80 % of it, as
    wide as the polygon allows (bisection), overlapping both. A path can then cross from one to the
    other inside one piece, and the route graph (nlp.route) joins them. Covers whose pieces already
    overlap into one group get none."""
    group = list(range(len(pieces)))

    def find(i: int) -> int:
        while group[i] != i:
            group[i] = group[group[i]]
            i = group[i]
        return i

    pairs = [(i, j) for i in range(len(pieces)) for j in range(i + 1, len(pieces))]
    for i, j in pairs:
        if pieces[i].intersection(pieces[j]).area > tol * tol:
            group[find(i)] = find(j)
    bridges = []
    for i, j in pairs:
        if find(i) == find(j):
            continue
        shared = [g for g in shapely.get_parts(pieces[i].intersection(pieces[j])) if g.geom_type == "LineString"]
        if not shared:
            continue
        ends = np.asarray(max(shared, key=lambda g: g.length).coords)
        a, b = ends[0], ends[-1]
        length = float(np.linalg.norm(b - a))
        if length <= 100 * tol:
            continue
        along, middle = (b - a) / length, 0.5 * (a + b)
        across = np.array([-along[1], along[0]])

        def box(half: float) -> Polygon:   # the middle 80 % of the shared edge, +-half across it
            return Polygon([middle + s * 0.4 * length * along + t * half * across
                            for s, t in ((-1, -1), (1, -1), (1, 1), (-1, 1))])

        low, high = 0.0, length
        for _ in range(40):
            half = 0.5 * (low + high)
            low, high = (half, high) if shapely.covers(inside, box(half)) else (low, half)
        if low > 100 * tol:
            bridges.append(box(low))
            group[find(i)] = find(j)
    return bridges

"""The pad region's cover as a graph, and the shortest route of pieces through it (`nlp.route` plans along it).

Nodes are the cover's pieces; two pieces are joined where they overlap and the grasp holds there
(`cover_graph`). `find_route` runs Dijkstra (scipy's csgraph) from the start to the goal through one point of
each overlap and returns the pieces, the overlaps and a waypoint in each (theta interpolated by the distance
travelled); `waypoint_choices` gives other points of an overlap for a leg that misses its waypoint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
import shapely.ops
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from drake_prepush import mechanics
from drake_prepush.plan.problem import in_holding_strip
from drake_prepush.scenario import Scenario

WAYPOINT_CHOICES = 3       # points of an overlap tried for an intermediate leg
GRASP_SHRINK = 0.9         # waypoints stay within this fraction of the grasp's holding half-width if they can


@dataclass(frozen=True)
class Route:
    """A route through the cover: pieces[k] holds the path from waypoint k-1 to waypoint k."""

    pieces: tuple[int, ...]
    overlaps: tuple            # shapely polygons: overlap k joins pieces[k] and pieces[k + 1]
    waypoints: np.ndarray      # (K, 3) one pose per overlap, K = len(pieces) - 1
    length_m: float


def _holding(scenario: Scenario, shape):
    """The part of `shape` where the grasp holds (a strip around the centre of mass): within GRASP_SHRINK of
    the holding half-width where that leaves some of `shape`, else within the half-width itself."""
    for shrink in (GRASP_SHRINK, 1.0):
        part = in_holding_strip(scenario, shape, shrink)
        if part.area > scenario.pad_region.tolerance_m ** 2:
            break
    return part


def _holds(scenario: Scenario, point) -> bool:
    return bool(mechanics.grasp_margin(scenario, np.asarray(point, dtype=float)[:2]) > 0)


def cover_graph(scenario: Scenario) -> dict:
    """{(i, j): overlap polygon} for i < j, the pieces of the pad region's cover that overlap where the
    grasp holds (an area above the region's tolerance squared)."""
    region = scenario.pad_region
    shapes = [shapely.Polygon(p) for p in region.cover_polygons]
    edges = {}
    for i in range(len(shapes)):
        for j in range(i + 1, len(shapes)):
            overlap = _holding(scenario, shapes[i].intersection(shapes[j]))
            if overlap.area > region.tolerance_m ** 2:
                edges[(i, j)] = overlap
    return edges


def _inner_point(scenario: Scenario, shape) -> np.ndarray:
    """A point of `shape` where the grasp holds: its centroid if inside, else its representative point."""
    for point in (shape.centroid, shape.representative_point()):
        xz = np.array(point.coords[0])
        if shape.contains(point) and _holds(scenario, xz):
            return xz
    return np.array(shape.representative_point().coords[0])


def find_route(scenario: Scenario, start, goal) -> Route | None:
    """The shortest route of cover pieces from the start to the goal, or None when no route joins them.

    Nodes: the start, the goal and one point per overlap; the start and the goal join the overlaps of
    the pieces that hold them, two overlaps join when they share a piece; the weight of an edge is the
    straight distance between its points (inside one convex piece, so a straight path exists)."""
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    region = scenario.pad_region
    edges = cover_graph(scenario)
    keys = list(edges)
    points = [start[:2], goal[:2]] + [_inner_point(scenario, edges[k]) for k in keys]
    holds = [set(np.flatnonzero(region.cover_membership(start))), set(np.flatnonzero(region.cover_membership(goal)))]
    holds += [set(k) for k in keys]
    count = len(points)
    weights = np.zeros((count, count))
    via = {}
    for a in range(count):
        for b in range(a + 1, count):
            shared = holds[a] & holds[b]
            if shared:
                weights[a, b] = weights[b, a] = max(float(np.linalg.norm(points[a] - points[b])), 1e-12)
                via[(a, b)] = via[(b, a)] = min(shared)
    distances, predecessors = dijkstra(csr_matrix(weights), indices=0, return_predecessors=True)
    if not np.isfinite(distances[1]):
        return None
    nodes = [1]
    while nodes[-1] != 0:
        nodes.append(int(predecessors[nodes[-1]]))
    nodes.reverse()
    pieces = tuple(int(via[(a, b)]) for a, b in zip(nodes[:-1], nodes[1:]))
    overlaps = tuple(edges[keys[n - 2]] for n in nodes[1:-1])
    travelled = np.cumsum([weights[a, b] for a, b in zip(nodes[:-1], nodes[1:])])
    fraction = travelled / travelled[-1] if travelled[-1] > 0 else np.ones_like(travelled)
    waypoints = np.array([[*points[n], start[2] + (goal[2] - start[2]) * f]
                          for n, f in zip(nodes[1:-1], fraction[:-1])]).reshape(-1, 3)
    return Route(pieces, overlaps, waypoints, float(travelled[-1]))


def waypoint_choices(scenario: Scenario, overlap, waypoint, state, target, seed: int) -> list:
    """Up to WAYPOINT_CHOICES poses in one overlap, the route's own first: then the overlap's point
    nearest the straight path from the current state to the next target (moved a quarter of the way
    into the overlap), then seeded random points; each where the grasp holds."""
    choices = [np.asarray(waypoint, dtype=float)]
    inner = overlap.buffer(-0.25 * inradius(overlap))
    if inner.is_empty:
        inner = overlap
    line = shapely.LineString([state[:2], target[:2]])
    nearest = np.array(shapely.ops.nearest_points(inner, line)[0].coords[0])
    candidates = [nearest]
    rng = np.random.default_rng(seed)
    x0, z0, x1, z1 = inner.bounds
    for xz in rng.uniform([x0, z0], [x1, z1], size=(64, 2)):
        if inner.contains(shapely.Point(xz)):
            candidates.append(xz)
    for xz in candidates:
        if len(choices) >= WAYPOINT_CHOICES:
            break
        if _holds(scenario, xz) and min(np.linalg.norm(c[:2] - xz) for c in choices) > 1e-6:
            choices.append(np.array([*xz, waypoint[2]]))
    return choices


def inradius(shape) -> float:
    """A size of a convex polygon: the distance from its centroid to its boundary."""
    return float(shape.exterior.distance(shape.centroid))


def shares_piece(scenario: Scenario, start, goal) -> bool:
    """Whether one piece of the pad region's cover holds both the start and the goal."""
    region = scenario.pad_region
    return bool(np.any(region.cover_membership(start) & region.cover_membership(goal)))

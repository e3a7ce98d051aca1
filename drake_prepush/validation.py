"""Semantic checks of a scenario that need more than a field's type: does `object.pieces` cover
the object? Tolerances scale with the object's size, so a 1 mm part and a 1 m plate are judged
alike (an absolute 1e-9 m^2 would accept any piece of a tiny object and refuse rounding on a big one).
"""

from __future__ import annotations

import numpy as np
import shapely

from drake_prepush.errors import ScenarioError
from drake_prepush.files import quote

# Relative to the object's area: pieces typed with the object's own decimals match to rounding
# noise (~1e-16); 1e-6 also accepts pieces rounded to six significant digits.
PIECES_REL_TOL = 1e-6


def check_pieces_cover(source: str, vertices, pieces, raw_pieces=None) -> None:
    """ScenarioError unless the pieces lie inside the object, have disjoint interiors and together
    cover it, each to PIECES_REL_TOL of the object's area."""
    shape = shapely.Polygon(np.asarray(vertices, dtype=float))
    polygons = [shapely.Polygon(np.asarray(piece, dtype=float)) for piece in pieces]
    area = shape.area
    tol = PIECES_REL_TOL * area
    raw = raw_pieces if raw_pieces is not None else [np.asarray(p).tolist() for p in pieces]
    for index, polygon in enumerate(polygons):
        outside = polygon.difference(shape).area
        if outside > tol:
            raise ScenarioError(
                f"{source}: field 'object.pieces[{index}]' = {quote(raw[index])}: expected a piece inside the "
                f"object polygon ({outside:.3g} m^2, {100 * outside / area:.3g}% of the object's area, lies outside)")
    for i in range(len(polygons)):
        for j in range(i + 1, len(polygons)):
            overlap = polygons[i].intersection(polygons[j]).area
            if overlap > tol:
                raise ScenarioError(
                    f"{source}: field 'object.pieces' = {quote(raw)}: expected pieces with disjoint interiors "
                    f"(pieces[{i}] and pieces[{j}] overlap by {overlap:.3g} m^2, "
                    f"{100 * overlap / area:.3g}% of the object's area)")
    missing = shape.difference(shapely.union_all(polygons)).area
    if missing > tol:
        raise ScenarioError(
            f"{source}: field 'object.pieces' = {quote(raw)}: expected pieces that cover the object "
            f"({missing:.3g} m^2, {100 * missing / area:.3g}% of its area, is in no piece)")

"""Checking scenario fields: `FieldReader` reads typed fields out of a YAML mapping (numbers in range,
vectors, names), naming the file, the field, the value and what was expected on error; then the
semantic checks that need more than a field's type: does `object.pieces` cover the object?
Tolerances scale with the object's size, so a 1 mm part and a 1 m plate are judged alike (an
absolute 1e-9 m^2 would accept any piece of a tiny object and refuse rounding on a big one).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import shapely

from drake_prepush.errors import ScenarioError
from drake_prepush.files import quote

# Every scalar quantity (masses, lengths, frictions, weights, ...) that is not 0 has a magnitude in
# this range, and every coordinate is within MAX_COORDINATE: products and inverses in the mechanics
# (the limit surface's (r e)^-2, squared wrenches) then stay far from float overflow and underflow.
MAGNITUDE = (1e-12, 1e12)
MAX_COORDINATE = 1e3


def field_error(source: str, field_path: str, value: Any, expected: str) -> ScenarioError:
    return ScenarioError(f"{source}: field '{field_path}' = {quote(value)}: expected {expected}")


class FieldReader:
    """Reads typed fields out of a YAML mapping, naming the file and field on error."""

    def __init__(self, source: str, data: Any, path: str = ""):
        if not isinstance(data, dict):
            raise field_error(source, path or "<top level>", data, "a mapping")
        self.source, self.data, self.path = source, data, path

    def _name(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def has(self, key: str) -> bool:
        return key in self.data and self.data[key] is not None

    def raw(self, key: str, default: Any = dataclasses.MISSING) -> Any:
        if key not in self.data or self.data[key] is None:
            if default is dataclasses.MISSING:
                raise ScenarioError(f"{self.source}: field '{self._name(key)}' is missing")
            return default
        return self.data[key]

    def child(self, key: str) -> "FieldReader":
        return FieldReader(self.source, self.raw(key), self._name(key))

    def number(self, key: str, default: Any = dataclasses.MISSING, *, positive=False,
               nonnegative=False, unit: str = "", lo=None, hi=None) -> float:
        value = self.raw(key, default)
        name = self._name(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise field_error(self.source, name, value, f"a finite number{' in ' + unit if unit else ''}")
        if positive and value <= 0:
            raise field_error(self.source, name, value, f"a positive number{' in ' + unit if unit else ''}")
        if nonnegative and value < 0:
            raise field_error(self.source, name, value, f"a non-negative number{' in ' + unit if unit else ''}")
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise field_error(self.source, name, value, f"a number in [{lo}, {hi}]{' ' + unit if unit else ''}")
        if value != 0 and not MAGNITUDE[0] <= abs(value) <= MAGNITUDE[1]:
            raise field_error(self.source, name, value, f"a number of magnitude in [{MAGNITUDE[0]:g}, "
                        f"{MAGNITUDE[1]:g}]{' ' + unit if unit else ''} (or 0 where allowed)")
        return float(value)

    def integer(self, key: str, default: Any = dataclasses.MISSING, *, minimum: int = 1,
                maximum: int | None = None) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum or (
                maximum is not None and value > maximum):
            expected = f"an integer >= {minimum}" if maximum is None else f"an integer in [{minimum}, {maximum}]"
            raise field_error(self.source, self._name(key), value, expected)
        return int(value)

    def vector(self, key: str, length: int, default: Any = dataclasses.MISSING, unit: str = "") -> np.ndarray:
        value = self.raw(key, default)
        return as_vector(self.source, self._name(key), value, length, unit)

    def text(self, key: str, default: Any = dataclasses.MISSING) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str) or not value:
            raise field_error(self.source, self._name(key), value, "a non-empty string")
        return value


def as_vector(source: str, name: str, value: Any, length: int, unit: str = "") -> np.ndarray:
    ok = isinstance(value, (list, tuple)) and len(value) == length and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    if not ok:
        raise field_error(source, name, value, f"a list of {length} finite numbers{' in ' + unit if unit else ''}")
    if any(abs(v) > MAX_COORDINATE for v in value):
        raise field_error(source, name, value, f"numbers within +/-{MAX_COORDINATE:g}{' ' + unit if unit else ''}")
    return np.array(value, dtype=float)


def as_polygon(source: str, name: str, value: Any) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or len(value) < 3:
        raise field_error(source, name, value, "a list of at least 3 [x, z] vertices in m")
    points = np.array([as_vector(source, f"{name}[{i}]", v, 2, "m") for i, v in enumerate(value)])
    return points


# Relative to the object's area: pieces typed with the object's own decimals match to rounding
# noise (~1e-16); 1e-6 also accepts pieces rounded to six significant digits.
PIECES_REL_TOL = 1e-6
# Pieces and a centre of mass copied from another file go stale when the vertices change.
LEAVE_OUT = "; or leave object.{field} out to have {it} computed from the vertices"
_STALE_PIECES = LEAVE_OUT.format(field="pieces", it="them")


def check_pieces_cover(source: str, vertices, pieces, raw_pieces=None) -> None:
    """ScenarioError unless the pieces lie inside the object, have disjoint interiors and together
    cover it, each to PIECES_REL_TOL of the object's area."""
    shape = shapely.Polygon(np.asarray(vertices, dtype=float))
    polygons = [shapely.Polygon(np.asarray(piece, dtype=float)) for piece in pieces]
    area = shape.area
    tol = PIECES_REL_TOL * area
    raw = raw_pieces if raw_pieces is not None else [np.asarray(p).tolist() for p in pieces]
    # Set operations between polygons that share a vertex to within rounding can fail in GEOS (a piece
    # that ends in the object's tip measured wholly outside it): each side is grown or shrunk by a
    # length of 1e-9 of the object's size first, which changes no area by more than the tolerance.
    x0, z0, x1, z1 = shape.bounds
    eps = 1e-9 * max(x1 - x0, z1 - z0)
    grown = shape.buffer(eps, join_style="mitre")
    for index, polygon in enumerate(polygons):
        outside = polygon.difference(grown).area
        if outside > tol:
            raise ScenarioError(
                f"{source}: field 'object.pieces[{index}]' = {quote(raw[index])}: expected a piece inside the "
                f"object polygon ({outside:.3g} m^2, {100 * outside / area:.3g}% of the object's area, lies outside)"
                + _STALE_PIECES)
    # Only pairs whose shrunk pieces touch can overlap: an STRtree finds them (the 1868 slabs of a
    # 2000-vertex outline would otherwise make 1.7 million intersections).
    shrunk = shapely.buffer(np.array(polygons, dtype=object), -eps, join_style="mitre")
    left, right = shapely.STRtree(shrunk).query(shrunk, predicate="intersects")
    pairs = sorted((int(i), int(j)) for i, j in zip(left, right) if i < j)
    for i, j in pairs:
        overlap = shapely.intersection(shrunk[i], shrunk[j]).area
        if overlap > tol:
            raise ScenarioError(
                f"{source}: field 'object.pieces' = {quote(raw)}: expected pieces with disjoint interiors "
                f"(pieces[{i}] and pieces[{j}] overlap by {overlap:.3g} m^2, "
                f"{100 * overlap / area:.3g}% of the object's area)" + _STALE_PIECES)
    missing = shape.difference(shapely.union_all(polygons).buffer(eps, join_style="mitre")).area
    if missing > tol:
        raise ScenarioError(
            f"{source}: field 'object.pieces' = {quote(raw)}: expected pieces that cover the object "
            f"({missing:.3g} m^2, {100 * missing / area:.3g}% of its area, is in no piece)" + _STALE_PIECES)

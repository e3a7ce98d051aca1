"""Smooth min and max and their balanced pairwise trees: the building blocks of the cover constraint
(`geometry.Region.cover_value`). Generic over float, AutoDiffXd and symbolic.Expression, except the
vectorised `tree_levels` / `tree_adjoint` (numpy arrays, with the gradient in reverse mode)."""

from __future__ import annotations

import numpy as np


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


def power_of_two(n: int) -> int:
    return 1 << max(0, int(n - 1).bit_length())


def tree_levels(value: np.ndarray, smoothing: float, sign: float):
    """Balanced pairwise smooth min (sign -1) or max (+1) over the last axis of value (..., K), K a power
    of two, the same pairing as `tree`: (root value (...), the per-level switches t = (a - b) / r that
    `tree_adjoint` needs). Each level is 0.5 (a + b + sign r) - shift, r = sqrt((a - b)^2 + s^2), written
    in place (the optimiser calls this at every function evaluation; the same floating-point operations)."""
    switches, s2 = [], smoothing * smoothing
    shift = 0.5 * smoothing if sign > 0 else 0.0
    while value.shape[-1] > 1:
        a, b = value[..., 0::2], value[..., 1::2]
        d = a - b
        r = d * d
        r += s2
        np.sqrt(r, out=r)
        switches.append(d / r)
        value = a + b
        if sign > 0:
            value += r
        else:
            value -= r
        value *= 0.5
        if shift:
            value -= shift
    return value[..., 0], switches


def tree_adjoint(adjoint: np.ndarray, switches: list, sign: float) -> np.ndarray:
    """Reverse mode through `tree_levels`: d root / d leaves (..., K) from d root (..., 1):
    d parent / d a = (1 + sign t) / 2 and d parent / d b = (1 - sign t) / 2."""
    first, second = (np.add, np.subtract) if sign > 0 else (np.subtract, np.add)
    for t in reversed(switches):
        half = 0.5 * adjoint
        tilt = half * t
        children = np.empty(t.shape[:-1] + (2 * t.shape[-1],))
        first(half, tilt, out=children[..., 0::2])
        second(half, tilt, out=children[..., 1::2])
        adjoint = children
    return adjoint


def tree(values: list, combine):
    """Pairwise reduction (depth log2 n, so the smoothing losses add up over log2 n levels only)."""
    values = list(values)
    while len(values) > 1:
        values = [combine(values[i], values[i + 1]) if i + 1 < len(values) else values[i]
                  for i in range(0, len(values), 2)]
    return values[0]

"""Smooth min and max, their balanced pairwise trees, and the cover constraint built from them
(`cover_value`, `geometry.Region.cover_value`). Generic over float, AutoDiffXd and symbolic.Expression,
except the vectorised `tree_levels` / `tree_adjoint` / `cover_value_and_gradient` (numpy arrays, with the
gradient in reverse mode)."""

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


COVER_PAD = 1.0   # m: padding leaf of the cover tree, deeper than any slack of an object's pad region


def cover_value(planning_cover, ends, smoothing: float, relief=None):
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
    # The same number of leaves for every piece.
    leaves = power_of_two(max(len(ends) * len(b) for _, b in planning_cover))
    for l, (A, b) in enumerate(planning_cover):
        slacks = [b[i] - (A[i, 0] * e[0] + A[i, 1] * e[1]) for e in ends for i in range(len(b))]
        slacks += [COVER_PAD] * (leaves - len(slacks))
        value = tree(slacks, lambda u, v: smooth_min(u, v, smoothing))
        values.append(value if relief is None else value + relief[l])
    values += [-COVER_PAD] * (power_of_two(len(values)) - len(values))
    return tree(values, lambda u, v: smooth_max(u, v, smoothing))


def cover_value_and_gradient(tables, ends, smoothing: float, relief=None):
    """`cover_value` for float ends with its exact gradient, batched over segments; `tables` are
    `cover_tables(planning_cover, E)`.

    ends: (E, 2) or (B, E, 2); relief: None, (L,) or (B, L). Returns (value,
    d value / d ends, d value / d relief) shaped (B,), (B, E, 2), (B, L) (no
    leading B for unbatched input). The same balanced tree as cover_value, one
    vectorised step per level, its gradient in reverse mode (`tree_adjoint`): the
    optimiser calls it at every function evaluation, and a symbolic expression
    of the nested tree repeats each leaf 2^depth times.
    """
    ends = np.asarray(ends, dtype=float)
    single = ends.ndim == 2
    ends = ends[None] if single else ends
    B, E, _ = ends.shape
    flat, offsets = tables                  # (L K, 2E), (L, K): `cover_tables(planning_cover, E)`
    L, K = offsets.shape
    value = offsets[None] - (ends.reshape(B, 2 * E) @ flat.T).reshape(B, L, K)
    value, min_switches = tree_levels(value, smoothing, -1.0)            # (B, L)
    if relief is not None:
        value = value + np.asarray(relief, dtype=float)      # (L,) or (B, L), broadcast
    pieces = power_of_two(L)
    if pieces > L:
        value = np.concatenate([value, np.full((B, pieces - L), -COVER_PAD)], axis=1)
    value, max_switches = tree_levels(value, smoothing, 1.0)             # (B,)
    d_relief = tree_adjoint(np.ones((B, 1)), max_switches, 1.0)[:, :L]   # d value / d piece value
    d_leaves = tree_adjoint(d_relief[..., None], min_switches, -1.0)     # (B, L, K)
    d_ends = -(d_leaves.reshape(B, L * K) @ flat).reshape(B, E, 2)
    if single:
        return float(value[0]), d_ends[0], d_relief[0]
    return value, d_ends, d_relief


def cover_tables(planning_cover, E: int):
    """Leaf tables of the cover tree for E ends, in cover_value's leaf order: normals (L K, 2E) (each
    leaf's row zero but at its end's two columns) and offsets (L, K) (COVER_PAD at padded leaves)."""
    L = len(planning_cover)
    K = power_of_two(max(E * len(b) for _, b in planning_cover))
    normals, offsets = np.zeros((L, K, E, 2)), np.full((L, K), COVER_PAD)
    for l, (A, b) in enumerate(planning_cover):
        I = len(b)
        for e in range(E):
            normals[l, e * I:(e + 1) * I, e] = A
            offsets[l, e * I:(e + 1) * I] = b
    return normals.reshape(L * K, 2 * E), offsets

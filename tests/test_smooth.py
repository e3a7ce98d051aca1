"""Smooth min and max and their balanced trees (drake_prepush.smooth), the cover constraint's parts."""

from __future__ import annotations

import numpy as np
import pytest

from drake_prepush.smooth import power_of_two, smooth_max, smooth_min, tree, tree_adjoint, tree_levels


def test_smooth_min_and_max_are_conservative_within_half_the_smoothing():
    rng = np.random.default_rng(3)
    a, b = rng.uniform(-0.01, 0.01, size=(2, 5000))
    s = 1e-3
    low, high = smooth_min(a, b, s), smooth_max(a, b, s)
    assert np.all(low <= np.minimum(a, b) + 1e-15) and np.all(low >= np.minimum(a, b) - s / 2 - 1e-15)
    assert np.all(high <= np.maximum(a, b) + 1e-15) and np.all(high >= np.maximum(a, b) - s / 2 - 1e-15)
    # Far from a tie they are exact to second order in s.
    assert smooth_min(0.0, 1.0, s) == pytest.approx(0.0, abs=s * s)
    assert smooth_max(0.0, 1.0, s) == pytest.approx(1.0, abs=s)


@pytest.mark.parametrize("sign", [-1.0, 1.0])
def test_vectorised_tree_levels_equal_the_generic_tree_and_their_adjoint_is_the_gradient(sign):
    rng = np.random.default_rng(8)
    s = 1e-3
    leaves = rng.uniform(-0.01, 0.01, size=(5, 16))                     # 5 independent trees of 16 leaves
    root, switches = tree_levels(leaves, s, sign)
    combine = smooth_min if sign < 0 else smooth_max
    np.testing.assert_allclose(root, [tree(list(row), lambda u, v: combine(u, v, s)) for row in leaves],
                               rtol=0, atol=1e-15)
    gradient = tree_adjoint(np.ones((5, 1)), switches, sign)
    step = 1e-8
    for k in range(16):
        up, down = leaves.copy(), leaves.copy()
        up[:, k] += step
        down[:, k] -= step
        central = (tree_levels(up, s, sign)[0] - tree_levels(down, s, sign)[0]) / (2 * step)
        np.testing.assert_allclose(gradient[:, k], central, atol=1e-6)
    assert np.allclose(gradient.sum(axis=1), 1.0)                       # shifting every leaf shifts the root
    assert [power_of_two(n) for n in (1, 2, 3, 16, 17)] == [1, 2, 4, 16, 32]

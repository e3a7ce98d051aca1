"""The Python evaluators and their Jacobians: polyhedral edges against mechanics, the cover against Region."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from drake_prepush import mechanics, nlp
from drake_prepush.nlp import evaluators


@pytest.mark.parametrize("pad", [(0.0, 0.0), (0.02, -0.01), (-0.035, 0.03)])
def test_vectorised_edges_match_mechanics_and_its_autodiff_gradient(square, pad):
    model = evaluators.EdgeModel.build(square, range(len(square.pushers)))
    edges, jacobian, margin = evaluators.edge_twists_and_jacobian(model, pad)
    scale = mechanics.scaling(square)
    pad_ad = InitializeAutoDiff(np.array(pad))
    assert margin == pytest.approx(float(mechanics.grasp_margin(square, np.array(pad))))
    for m, pusher in enumerate(square.pushers):
        np.testing.assert_allclose(edges[m], mechanics.edge_twists(square, pusher, np.array(pad)) * scale,
                                   atol=1e-12)
        twists_ad = mechanics.edge_twists(square, pusher, pad_ad.reshape(-1))
        for e in range(4):
            gradient = ExtractGradient(twists_ad[e]) * scale[:, None]
            np.testing.assert_allclose(jacobian[m, e], gradient, atol=1e-9, rtol=1e-9)


def test_cover_evaluator_matches_the_symbolic_cover_and_its_gradient(t_shape):
    """The vectorised cover constraint (transcription) is Region.cover_value of the same ends."""
    N = 3
    region = t_shape.pad_region
    evaluator = evaluators.CoverResidual(region, N, 1e-5)
    rng = np.random.default_rng(7)
    for _ in range(5):
        xz = region.sample(rng, N) + rng.normal(scale=0.002, size=(N, 2))
        relief = rng.choice([0.0, nlp.COVER_EXCLUDED], size=len(region.cover))
        x = np.concatenate([xz.reshape(-1), relief])
        value, jac = evaluator.values_and_jacobian(x)
        expected = [region.cover_value([xz[0], xz[0]], 1e-5, relief)] + [
            region.cover_value([xz[n - 1], xz[n]], 1e-5) for n in range(1, N)]
        np.testing.assert_allclose(value, expected, rtol=1e-12, atol=1e-15)
        auto = evaluator(InitializeAutoDiff(x))
        np.testing.assert_allclose(ExtractGradient(auto), jac, rtol=1e-12, atol=1e-15)
        h = 1e-8
        for j in range(2 * N):   # against central differences of the symbolic-equivalent function
            step = np.zeros_like(x)
            step[j] = h
            numeric = (evaluator.values_and_jacobian(x + step)[0] - evaluator.values_and_jacobian(x - step)[0]) / (2 * h)
            np.testing.assert_allclose(jac[:, j], numeric, atol=1e-5)

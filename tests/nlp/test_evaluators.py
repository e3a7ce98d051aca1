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


@pytest.mark.parametrize("variables", ["xi-p", "xi-p-T"])
def test_single_shooting_cover_is_the_symbolic_cover_of_the_rolled_out_states(t_shape, variables):
    """Without states as variables the cover constraint is one evaluator chained through each state's map;
    its values are Region.cover_value of the program's own rolled-out (symbolic) states, and its Jacobian
    agrees with central differences."""
    from pydrake import symbolic as sym
    from drake_prepush.nlp.program import build_program

    N = 3
    program = build_program(t_shape, options=nlp.Options(variables=variables, num_steps=N))
    (binding,) = [b for b in program.prog.GetAllConstraints() if "cover" in b.evaluator().get_description()]
    everything = program.prog.decision_variables()
    where = {v.get_id(): k for k, v in enumerate(everything)}
    inputs = np.array([where[v.get_id()] for v in binding.variables()])
    smoothing = program.options.tolerances.cover_smoothing_m
    rng = np.random.default_rng(3)
    for _ in range(3):
        x = rng.normal(scale=0.01, size=len(everything))
        x[[where[v.get_id()] for v in binding.variables()[-len(t_shape.pad_region.cover):]]] = \
            rng.choice([0.0, nlp.COVER_EXCLUDED], size=len(t_shape.pad_region.cover))
        env = {v: x[k] for k, v in enumerate(everything)}
        states = np.array([[e.Evaluate(env) if isinstance(e, sym.Expression) else
                            x[where[e.get_id()]] if isinstance(e, sym.Variable) else float(e) for e in row[:2]]
                           for row in program.P])
        relief = x[inputs[-len(t_shape.pad_region.cover):]]
        expected = [t_shape.pad_region.cover_value([states[1], states[1]], smoothing, relief)] + [
            t_shape.pad_region.cover_value([states[n], states[n + 1]], smoothing) for n in range(1, N)]
        value = binding.evaluator().Eval(x[inputs])
        np.testing.assert_allclose(value, expected, rtol=1e-12, atol=1e-15)
        jac = ExtractGradient(binding.evaluator().Eval(InitializeAutoDiff(x[inputs])))
        h = 1e-7
        for j in range(len(inputs) - len(t_shape.pad_region.cover)):
            step = np.zeros(len(inputs))
            step[j] = h
            numeric = (binding.evaluator().Eval(x[inputs] + step) - binding.evaluator().Eval(x[inputs] - step)) / (2 * h)
            np.testing.assert_allclose(jac[:, j], numeric, atol=1e-5)

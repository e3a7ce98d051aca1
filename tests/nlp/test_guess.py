"""Initial guesses: stable pushes of the exact cone, the margin, the restarts' waypoints, stage 2's start."""

from __future__ import annotations

import numpy as np
import pytest

from drake_prepush import mechanics, nlp
from drake_prepush.nlp import guess
from drake_prepush.scenario import load_scenario

from tests.nlp.conftest import MARGIN, SQUARE_START


@pytest.mark.parametrize("pusher", range(4))
def test_initial_guess_points_are_stable_pushes(square, pusher):
    # exact_cone_point scales the edge forces so the support wrench is on the limit surface.
    pad = np.array([0.012, -0.02])
    lam, twist_scaled = nlp.exact_cone_point(square, pusher, pad, [0.01, -0.02, 0.005], speed_limit=0.06)
    u = mechanics.support_wrench(square, square.pushers[pusher], pad, square.grasp.friction_budget_N * lam)
    assert mechanics.limit_surface_value(square, u) == pytest.approx(1.0, abs=1e-9)
    assert np.all(lam >= 0)
    twist = twist_scaled / mechanics.scaling(square)
    assert mechanics.exact_membership(square, pusher, pad, twist).inside


@pytest.mark.parametrize("margin", [0.0, 0.05, 0.2])
def test_exact_cone_point_honours_the_margin(square, margin):
    rng = np.random.default_rng(2)
    pad = np.array([0.01, -0.015])
    for pusher in range(len(square.pushers)):
        for target in rng.normal(size=(5, 3)):
            lam, xi = nlp.exact_cone_point(square, pusher, pad, 0.01 * target, 0.06, margin)
            assert np.all(lam >= margin * lam.sum() - 1e-12)
            if margin == 0.0:
                continue
            # The guessed (scaled) twist is the stable push of that force, so strictly inside the cone.
            twist = xi / mechanics.scaling(square)
            assert mechanics.edge_force_fraction(square, pusher, pad, twist) >= margin - 1e-7
    assert np.all(guess.margin_directions(margin) >= margin - 1e-15)
    np.testing.assert_allclose(guess.margin_directions(margin).sum(axis=1), 1.0)


def test_initial_guess_satisfies_the_margin_constraints(square):
    program, _ = nlp.cached_program(square, nlp.Options(variables="xi-p-P", num_steps=3, force_margin=MARGIN))
    program.set_problem(SQUARE_START, square.problem.goal)
    guess = nlp.initial_guess(program, SQUARE_START, square.problem.goal)
    prog = program.prog
    # The relaxed program holds pair forces c (nlp.Options.edge_pairs): one block of rows per pusher.
    assert program.pairs is not None
    rows = [b for b in prog.linear_constraints() if all(v.get_name().startswith("c(") for v in b.variables())]
    assert len(rows) == 3 * len(square.pushers)
    for binding in rows:
        assert prog.CheckSatisfied(binding, guess, 1e-12)


def test_restart_waypoints_visit_the_pieces_of_a_non_convex_object():
    t_shape = load_scenario("t_shape")
    start, goal = np.array([0.03, 0.0, 0.0]), np.array([-0.035, 0.03, 0.1])
    points = nlp.restart_waypoints(t_shape, start, goal, 3, np.random.default_rng(0))
    centres = [piece.mean(axis=0) for piece in t_shape.pad_region.pieces]
    assert len(points) == 3
    assert any(np.allclose(points[0][:2], c) for c in centres)
    assert all(t_shape.pad_region.contains(p[None, :2])[0] for p in points)
    assert all(p[2] == pytest.approx(0.05) for p in points)
    again = nlp.restart_waypoints(t_shape, start, goal, 3, np.random.default_rng(0))
    assert all(np.array_equal(a, b) for a, b in zip(points, again))


def test_stage_two_does_not_stall_at_uniform_probabilities():
    """Uniform p is stationary for the entropy term; these L starts used to end there (max p 0.25)."""
    scenario = load_scenario("l_shape")
    for start in ([-0.0327, 0.0064, 0.4078], [-0.0337, 0.0122, -0.4705]):
        plan, info = nlp.plan_nlp(scenario, start=start)
        assert np.median(info["max_p"]) >= 0.99, info["probabilities"]
        assert plan["reached"]


@pytest.mark.parametrize("pusher", range(4))
def test_guess_ray_is_the_lattice_ray_best_aligned_and_the_nearest_in_the_cone_metric(square, pusher):
    # mechanics.best_exact_ray, as exact_cone_point uses it (metric None: the cone's scaling, unit rays):
    # no lattice ray is better aligned, and whenever one points towards the target the same ray is the
    # nearest by the metric rule (metric = the scaling).
    pad, scale = np.array([0.012, -0.02]), mechanics.scaling(square)
    lattice = guess.margin_directions(0.0)
    rays = mechanics.exact_cone_twists(square, pusher, pad, lattice) * scale
    for target in np.random.default_rng(4).normal(size=(10, 3)) * 0.01:
        aligned = mechanics.best_exact_ray(square, pusher, pad, target, lattice)
        assert np.max(rays @ target) <= float(aligned.twist * scale @ target) + 1e-15
        nearest = mechanics.best_exact_ray(square, pusher, pad, target, lattice, metric=scale)
        if np.max(rays @ target) > 0:
            assert nearest.residual == pytest.approx(aligned.residual, abs=1e-12)
        else:
            assert nearest.length == 0.0 and nearest.residual == pytest.approx(np.linalg.norm(target))
    tip = np.array([0.037, 0.005])   # the T's stem tip: the grasp cannot hold the object there
    assert mechanics.best_exact_ray(load_scenario("t_shape"), pusher, tip, np.ones(3), lattice) is None

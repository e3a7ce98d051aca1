"""Motion-cone mechanics, checked by properties (docs/mechanics.md).

The membership oracle (`exact_membership`) is built from the force balance
alone, independently of the per-edge closed form, so the two check each other.
"""

from __future__ import annotations

import dataclasses
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from drake_prepush import mechanics
from drake_prepush.mechanics.exact_cone import _largest_weight_floor
from drake_prepush.mechanics import (cross2, edge_solution, edge_wrenches, exact_membership,
                                     grasp_holding_half_width, grasp_margin, motion_cone)
from tests.conftest import vary
from drake_prepush.scenario import load_scenario

MIRROR = np.diag([-1.0, 1.0, -1.0])

# docs/mechanics.md (square, [R]'s optimizer parameters, pad at the centre).
FLOOR_FORCES = [3.405, 25.651, 25.651, 3.405]
FLOOR_TWISTS = [(0.05317, 0.05616, 166.17), (-0.40060, -0.37813, 139.10),
                (0.40060, -0.37813, -139.10), (-0.05317, 0.05616, -166.17)]
FLOOR_TWISTS_NO_GRAVITY = [(0.05314, -0.06643, 166.06), (-0.38062, -0.47577, 132.16),
                           (0.38062, -0.47577, -132.16), (-0.05314, -0.06643, -166.06)]
RIGHT_FORCES = [3.355, 25.352, 23.077, 3.399]
RIGHT_TWISTS = [(0.06549, 0.17502, 163.73), (0.49491, -0.27330, 137.47),
                (0.45050, 0.48302, -125.14), (0.06636, 0.06954, -165.89)]


def assert_twists_close(actual, expected):
    actual, expected = np.asarray(actual), np.asarray(expected)
    # 1e-4 relative to each component's scale: m/s for v, and omega to 0.01 rad/s (printed digits).
    np.testing.assert_allclose(actual[:, :2], expected[:, :2], atol=1e-4)
    np.testing.assert_allclose(actual[:, 2], expected[:, 2], atol=1e-2)


def test_reference_numbers_floor(square):
    solution = edge_solution(square, square.pushers[square.pusher_index("floor")], [0.0, 0.0])
    assert solution.feasible
    np.testing.assert_allclose(solution.pusher_force_N, FLOOR_FORCES, atol=1e-3)
    assert_twists_close(solution.twists, FLOOR_TWISTS)


def test_reference_numbers_right_wall(square):
    solution = edge_solution(square, square.pushers[square.pusher_index("right_wall")], [0.0, 0.0])
    np.testing.assert_allclose(solution.pusher_force_N, RIGHT_FORCES, atol=1e-3)
    assert_twists_close(solution.twists, RIGHT_TWISTS)


def test_reference_numbers_without_gravity(square):
    weightless = vary(square, gravity_mps2=0.0)
    solution = edge_solution(weightless, weightless.pushers[0], [0.0, 0.0])
    np.testing.assert_allclose(solution.pusher_force_N, [3.403, 24.371, 24.371, 3.403], atol=1e-3)
    assert_twists_close(solution.twists, FLOOR_TWISTS_NO_GRAVITY)
    assert np.all(solution.twists[:, 1] < 0), "without gravity the floor pushes the object up the grasp"


PADS = [(0.0, 0.0), (0.03, -0.02), (-0.035, 0.04), (0.04, 0.04)]


@pytest.mark.parametrize("pad", PADS)
def test_edge_solve_balances_forces_on_the_limit_surface(square, pad):
    """Item 1: a* > 0, force balance about O, and the support wrench on the limit surface."""
    budget = square.grasp.friction_budget_N
    a_diag = np.diag(square.grasp.limit_surface_matrix)
    for pusher in square.pushers:
        solution = edge_solution(square, pusher, pad)
        assert solution.feasible
        assert np.all(solution.pusher_force_N > 0)
        for a, wrench, u_hat in zip(solution.pusher_force_N, edge_wrenches(pusher), solution.support_wrench):
            support_force = budget * u_hat[:2]
            support_moment_about_o = budget * u_hat[2] + cross2(pad, support_force)
            total = a * wrench + mechanics.gravity_wrench(square) + np.r_[support_force, support_moment_about_o]
            assert np.max(np.abs(total)) < 1e-9
            assert abs(np.sum(a_diag * u_hat * u_hat) - 1.0) < 1e-9


@pytest.mark.parametrize("pad", PADS)
def test_edges_lie_on_the_cone_boundary(square, pad):
    """Item 2: each edge twist needs exactly one edge wrench of W_p (the other contact is unloaded)."""
    for index, pusher in enumerate(square.pushers):
        cone = motion_cone(square, index, pad)
        for k, twist in enumerate(cone.edges):
            membership = exact_membership(square, index, pad, twist)
            assert membership.inside, membership.reason
            assert not membership.strictly_inside
            weights = membership.edge_weights / membership.edge_weights.max()
            assert np.argmax(weights) == k
            assert np.sum(weights > 1e-6) == 1


def random_interior_fraction(scenario, pad, rng, samples=400):
    cone_hits = total = 0
    for index in range(len(scenario.pushers)):
        cone = motion_cone(scenario, index, pad)
        for _ in range(samples // len(scenario.pushers)):
            twist = rng.uniform(0.05, 1.0, size=4) @ cone.edges
            cone_hits += exact_membership(scenario, index, pad, twist).inside
            total += 1
    return cone_hits / total


def test_interior_is_sticking_without_gravity(square):
    """Item 3 (g = 0): every strictly positive combination is a stable push, strictly inside W_p."""
    weightless = vary(square, gravity_mps2=0.0)
    rng = np.random.default_rng(0)
    for pad in PADS:
        for index in range(4):
            cone = motion_cone(weightless, index, pad)
            for _ in range(25):
                twist = rng.uniform(0.05, 1.0, size=4) @ cone.edges
                membership = exact_membership(weightless, index, pad, twist)
                assert membership.inside and membership.strictly_inside


def test_interior_with_gravity_is_approximate_and_exact_in_the_limits(square):
    """Item 3 with gravity: most interior combinations pass; the failures vanish as g -> 0 or F_N -> inf."""
    pad = (0.02, -0.01)
    with_gravity = random_interior_fraction(square, pad, np.random.default_rng(1))
    assert 0.6 <= with_gravity < 1.0
    light = random_interior_fraction(vary(square, gravity_mps2=0.01), pad, np.random.default_rng(1))
    strong = random_interior_fraction(vary(square, **{"grasp.friction_budget_N": 4e5}), pad,
                                      np.random.default_rng(1))
    assert light > with_gravity and strong > with_gravity
    assert light >= 0.99 and strong >= 0.99


def test_cone_is_scale_invariant(square):
    """Item 4: xi in the cone implies b xi in the cone (a cone, not [R]'s bounded hull)."""
    rng = np.random.default_rng(2)
    for index in range(4):
        cone = motion_cone(square, index, (0.01, 0.02))
        twist = rng.uniform(0.1, 1, 4) @ cone.edges
        # Under gravity the cone need not be pointed (the floor cone holds both sliding up
        # and down), so probe the complement with the axis directions instead of -twist.
        outside = [d for d in np.vstack([np.eye(3), -np.eye(3)]) / cone.scale if not cone.contains(d)]
        assert outside, "a motion cone is never the whole twist space"
        for b in (1e-3, 1.0, 1e3):
            assert cone.contains_polyhedral(b * twist)
            assert cone.contains(b * cone.edges[0]) and cone.contains(b * cone.edges[2])
            assert not cone.contains(b * outside[0])


def test_friction_nesting(square):
    """Item 5: the edges of MC(mu_1) lie in the exact MC(mu_2) for mu_1 < mu_2."""
    for mu_1, mu_2 in ((0.2, 0.5), (0.5, 0.8), (0.8, 1.5)):
        low = vary(square, **{f"pushers.{i}.friction": mu_1 for i in range(4)})
        high = vary(square, **{f"pushers.{i}.friction": mu_2 for i in range(4)})
        for pad in PADS:
            for index in range(4):
                for twist in motion_cone(low, index, pad).edges:
                    assert exact_membership(high, index, pad, twist).inside


def test_cone_degenerates_as_friction_vanishes(square):
    """Item 5: as mu_p -> 0 the cone flattens; its solid angle falls roughly linearly in mu_p."""
    angles = []
    for mu in (0.01, 0.005, 0.0025):
        scenario = vary(square, **{"pushers.0.friction": mu})
        angles.append(motion_cone(scenario, 0, (0.01, 0.0)).solid_angle_sr())
    ratios = np.array(angles[:-1]) / np.array(angles[1:])
    np.testing.assert_allclose(ratios, 2.0, rtol=0.1)
    flat = motion_cone(vary(square, **{"pushers.0.friction": 1e-12}), 0, (0.01, 0.0))
    assert flat.degenerate and flat.solid_angle_sr() < 1e-9
    assert not motion_cone(square, 0, (0.01, 0.0)).degenerate
    assert motion_cone(square, 0, (0.01, 0.0)).solid_angle_sr() == pytest.approx(4 * np.pi)


def same_cone(edges_a, edges_b, scale):
    """Two 4-ray cones are equal when each ray of one is a ray of the other (any order)."""
    unit_a = edges_a * scale / np.linalg.norm(edges_a * scale, axis=1)[:, None]
    unit_b = edges_b * scale / np.linalg.norm(edges_b * scale, axis=1)[:, None]
    return all(np.min(np.linalg.norm(unit_b - ray, axis=1)) < 1e-6 for ray in unit_a)


@given(st.floats(-0.04, 0.04), st.floats(-0.04, 0.04))
@settings(max_examples=40, deadline=None)
def test_mirror_symmetry(x, z):
    """Item 6: MC(s_x, s_z) = M MC(-s_x, s_z) (floor) and MC_left(s) = M MC_right(M s)."""
    from drake_prepush.scenario import load_scenario
    square = load_scenario("square")
    scale = mechanics.scaling(square)
    floor, left, right = (square.pusher_index(n) for n in ("floor", "left_wall", "right_wall"))
    here, mirrored = motion_cone(square, floor, (x, z)), motion_cone(square, floor, (-x, z))
    assert same_cone(here.edges, mirrored.edges @ MIRROR, scale)
    assert same_cone(motion_cone(square, left, (x, z)).edges,
                     motion_cone(square, right, (-x, z)).edges @ MIRROR, scale)


def test_cone_does_not_depend_on_the_relative_angle(square):
    """Item 7: an independent solve in the pad frame S with the full adjoint G(P) gives the same,
    theta-independent, state rates (this catches E1-E3 of the reference code)."""
    budget = square.grasp.friction_budget_N
    a_diag = np.diag(square.grasp.limit_surface_matrix)
    gravity = mechanics.gravity_wrench(square)
    pad = np.array([0.02, -0.03])
    expected = motion_cone(square, 0, pad).edges
    for theta in (-0.4, 0.0, 0.3, 1.2):
        c, s = np.cos(theta), np.sin(theta)
        adjoint = np.array([[c, -s, 0], [s, c, 0],
                            [pad[0] * s - pad[1] * c, pad[0] * c + pad[1] * s, 1.0]])  # G(P), docs/mechanics.md
        twists = []
        for wrench in edge_wrenches(square.pushers[0]):
            # Solve a* w_e + budget G w_hat + w_g = 0 on the limit surface for the positive root.
            u = -np.linalg.solve(adjoint, wrench) / budget
            q = -np.linalg.solve(adjoint, gravity) / budget
            alpha, beta, gamma = np.sum(a_diag * u * u), np.sum(a_diag * u * q), np.sum(a_diag * q * q) - 1
            a = (-beta + np.sqrt(beta * beta - alpha * gamma)) / alpha
            normal_in_s = a_diag * (a * u + q)  # (v_S, omega): the twist in the pad frame
            twists.append(np.r_[np.array([[c, -s], [s, c]]) @ normal_in_s[:2], normal_in_s[2]])
        np.testing.assert_allclose(twists, expected, rtol=1e-9, atol=1e-9)


def test_force_along_the_pad_offset_has_no_moment():
    """Item 8: a force parallel to s applied at s has zero moment about O; a perpendicular one does."""
    s = np.array([0.03, -0.04])
    assert cross2(s, 2.5 * s) == 0.0
    assert cross2(s, np.array([0.04, 0.03])) == pytest.approx(0.03 * 0.03 + 0.04 * 0.04)


def test_without_gravity_the_cone_ignores_mass_and_grasp_and_is_polyhedral(square):
    """Item 9: g = 0 makes the cone independent of m and mu_s F_N (and exactly polyhedral, above)."""
    base = vary(square, gravity_mps2=0.0)
    other = vary(square, gravity_mps2=0.0, **{"object.mass_kg": 3.0, "grasp.friction_budget_N": 7.0})
    scale = mechanics.scaling(square)
    for pad in PADS:
        for index in range(4):
            assert same_cone(motion_cone(base, index, pad).edges, motion_cone(other, index, pad).edges, scale)


def test_rotating_the_pusher_rotates_the_cone_only_without_gravity(square):
    """Item 9: at s = 0 on the square, floor -> right wall is a 90 degree rotation of (v_x, v_z)
    when g = 0, and must not be one with gravity (the reference code's E8)."""
    rotate = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])  # +90 degrees in (v_x, v_z), omega kept
    floor, right = square.pusher_index("floor"), square.pusher_index("right_wall")
    scale = mechanics.scaling(square)
    weightless = vary(square, gravity_mps2=0.0)
    assert same_cone(motion_cone(weightless, floor, (0, 0)).edges @ rotate.T,
                     motion_cone(weightless, right, (0, 0)).edges, scale)
    assert not same_cone(motion_cone(square, floor, (0, 0)).edges @ rotate.T,
                         motion_cone(square, right, (0, 0)).edges, scale)
    assert np.all(motion_cone(square, right, (0, 0)).edges[:, 0] > 0)


def test_gravity_opposes_the_floor_push(square):
    """Item 10: sliding the gripper straight down needs mu_s F_N + m g from the floor, not minus."""
    membership = exact_membership(square, square.pusher_index("floor"), (0, 0), (0.0, -1.0, 0.0))
    assert membership.inside
    expected = square.grasp.friction_budget_N + square.object.mass_kg * square.gravity_mps2
    assert membership.pusher_wrench[1] == pytest.approx(expected, abs=1e-9)
    assert expected == pytest.approx(44.905)


def test_grasp_holding_boundary(t_shape):
    """Item 11: beyond |s_x - c_x| = r e sqrt((mu_s F_N / m g)^2 - 1) no cone exists, and no NaN."""
    half_width = grasp_holding_half_width(t_shape)
    assert half_width == pytest.approx(0.0486, abs=1e-4)
    com_x = t_shape.object.center_of_mass[0]
    inside, outside = (com_x + half_width - 1e-4, 0.0), (com_x + half_width + 1e-4, 0.0)
    assert grasp_margin(t_shape, inside) > 0 > grasp_margin(t_shape, outside)
    for index in range(4):
        good, bad = motion_cone(t_shape, index, inside), motion_cone(t_shape, index, outside)
        assert good.feasible and np.all(np.isfinite(good.edges))
        assert not bad.feasible and np.all(np.isfinite(bad.edges))
        assert not bad.contains((0.01, 0.0, 1.0)), "an infeasible cone must not admit motions"
        assert bad.contains((0.0, 0.0, 0.0))
        assert not exact_membership(t_shape, index, outside, (0.0, -1.0, 0.0)).inside


def test_strong_grasp_gives_the_weightless_cone(square):
    """Item 12: F_N -> inf with m fixed converges to the g = 0 cone."""
    weightless = vary(square, gravity_mps2=0.0)
    strong = vary(square, **{"grasp.friction_budget_N": 4e6})
    scale = mechanics.scaling(square)
    for pad in PADS:
        for index in range(4):
            a = motion_cone(strong, index, pad).edges * scale
            b = motion_cone(weightless, index, pad).edges * scale
            np.testing.assert_allclose(a / np.linalg.norm(a, axis=1)[:, None],
                                       b / np.linalg.norm(b, axis=1)[:, None], atol=1e-5)


def test_generic_scalars_agree(square):
    """The same code runs on floats, AutoDiffXd (with correct derivatives) and symbolic Expressions."""
    from pydrake.autodiffutils import AutoDiffXd
    from pydrake.symbolic import Variable

    pad = np.array([0.013, -0.021])
    floats = mechanics.edge_twists(square, square.pushers[2], pad)
    ad_pad = np.array([AutoDiffXd(pad[0], [1.0, 0.0]), AutoDiffXd(pad[1], [0.0, 1.0])], dtype=object)
    autodiff = mechanics.edge_twists(square, square.pushers[2], ad_pad)
    np.testing.assert_allclose(np.vectorize(lambda v: v.value())(autodiff), floats, rtol=1e-12)
    step = 1e-7
    for axis in range(2):
        shifted = pad.copy()
        shifted[axis] += step
        numeric = (mechanics.edge_twists(square, square.pushers[2], shifted) - floats) / step
        analytic = np.vectorize(lambda v: v.derivatives()[axis])(autodiff)
        np.testing.assert_allclose(analytic, numeric, rtol=1e-4, atol=1e-3)
    x, z = Variable("x"), Variable("z")
    symbolic = mechanics.edge_twists(square, square.pushers[2], np.array([x, z], dtype=object))
    env = {x: pad[0], z: pad[1]}
    np.testing.assert_allclose(np.vectorize(lambda e: e.Evaluate(env))(symbolic), floats, rtol=1e-12)
    margin = mechanics.grasp_margin(square, np.array([x, z], dtype=object)).Evaluate(env)
    assert margin == pytest.approx(mechanics.grasp_margin(square, pad))


def test_polyhedral_projection(square):
    cone = motion_cone(square, 2, (0.0, 0.0))
    inside = cone.edges[0] + 2 * cone.edges[3]
    projection, distance = cone.project_polyhedral(inside)
    assert distance < 1e-12 and np.allclose(projection, inside)
    projection, distance = cone.project_polyhedral(-inside)
    assert distance > 0 and cone.contains_polyhedral(projection)


def test_polyhedral_floor_cone_admits_everything_but_the_exact_one_does_not(square):
    """Under gravity the floor's four edges positively span R^3 (the polyhedral cone is vacuous);
    the exact cone still forbids sliding the gripper up, which would need the floor to pull."""
    floor = motion_cone(square, square.pusher_index("floor"), (0.0, 0.0))
    assert floor.polyhedral_is_everything
    assert floor.contains_polyhedral((0.0, 1.0, 0.0)) and not floor.contains((0.0, 1.0, 0.0))
    assert not motion_cone(vary(square, gravity_mps2=0.0), 0, (0.0, 0.0)).polyhedral_is_everything


@pytest.mark.parametrize("twist", [(0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.05, 0.05, 166.0), (0.0, -1.0, 0.0)])
def test_exact_projection_is_a_stable_push_no_farther_than_any_edge(square, twist):
    pad = (0.01, 0.0)
    for index in range(4):
        cone = motion_cone(square, index, pad)
        projection, distance = cone.project(twist)
        if np.any(projection):
            assert cone.contains(projection)
        scaled = np.asarray(twist) * cone.scale
        for edge in cone.scaled_edges:
            unit = edge / np.linalg.norm(edge)
            edge_distance = np.linalg.norm(max(0.0, unit @ scaled) * unit - scaled)
            assert distance <= edge_distance + 1e-9
        if cone.contains(twist):
            assert distance < 1e-6


def test_exact_cone_parametrisation_matches_edges_and_membership(square):
    """exact_cone_twists at the unit edge weights are the (normalised) edge twists, and every
    direction of the wrench cone maps to a stable push; the force-balance form agrees."""
    pad = (-0.02, 0.03)
    rng = np.random.default_rng(5)
    for index, pusher in enumerate(square.pushers):
        cone = motion_cone(square, index, pad)
        unit = cone.edges / np.linalg.norm(cone.scaled_edges, axis=1)[:, None]
        np.testing.assert_allclose(mechanics.exact_cone_twists(square, index, pad, np.eye(4)), unit, atol=1e-12)
        weights = rng.uniform(0, 1, size=(20, 4))
        for w, twist in zip(weights, mechanics.exact_cone_twists(square, index, pad, weights)):
            assert cone.contains(twist)
            # The force-balance form: the support wrench for pusher force a* w lies on the limit surface.
            membership = exact_membership(square, index, pad, twist)
            u = mechanics.support_wrench(square, pusher, pad, membership.edge_weights)
            assert mechanics.limit_surface_value(square, u) == pytest.approx(1.0, abs=1e-9)
            direction = np.diag(square.grasp.limit_surface_matrix) * u
            np.testing.assert_allclose(direction / np.linalg.norm(direction * cone.scale), twist, atol=1e-8)


def test_exact_cone_residuals_vanish_exactly_on_stable_pushes(square):
    pad = np.array([0.015, -0.01])
    for index, pusher in enumerate(square.pushers):
        cone = motion_cone(square, index, pad)
        twist = 0.3 * cone.edges[0] + 0.7 * cone.edges[2]
        twist, _ = cone.project(twist)  # a stable push
        membership = exact_membership(square, index, pad, twist)
        speed = np.linalg.norm(twist * cone.scale)
        residuals = mechanics.exact_cone_residuals(square, pusher, pad, membership.edge_weights, speed, twist)
        assert np.max(np.abs(residuals)) < 1e-6
        wrong = mechanics.exact_cone_residuals(square, pusher, pad, membership.edge_weights, speed, -twist)
        assert np.max(np.abs(wrong)) > 1e-3


def test_edge_force_fraction_measures_the_distance_from_the_cone_boundary(square):
    """0 on an edge (a contact force on its friction cone's edge, or all force at one contact end),
    0.25 for the uniform pusher force, at least the smallest share of any force that gives the push;
    scale invariant; nan for no push, -inf outside the exact cone (formulation.Options.force_margin)."""
    pad = (0.012, -0.02)
    rng = np.random.default_rng(11)
    for index in range(len(square.pushers)):
        edges = mechanics.exact_cone_twists(square, index, pad, np.eye(4))
        for twist in edges:
            assert mechanics.edge_force_fraction(square, index, pad, twist) == pytest.approx(0.0, abs=1e-7)
        uniform = mechanics.exact_cone_twists(square, index, pad, np.full((1, 4), 0.25))[0]
        assert mechanics.edge_force_fraction(square, index, pad, uniform) == pytest.approx(0.25, abs=1e-7)
        weights = rng.uniform(0, 1, size=(10, 4))
        weights /= weights.sum(axis=1, keepdims=True)
        for w, twist in zip(weights, mechanics.exact_cone_twists(square, index, pad, weights)):
            fraction = mechanics.edge_force_fraction(square, index, pad, twist)
            assert w.min() - 1e-7 <= fraction <= 0.25 + 1e-9
            assert mechanics.edge_force_fraction(square, index, pad, 3.0 * twist) == pytest.approx(fraction, abs=1e-7)
        assert np.isnan(mechanics.edge_force_fraction(square, index, pad, np.zeros(3)))
        assert mechanics.edge_force_fraction(square, index, pad, -uniform) == -np.inf


def _weight_floor_by_lp(edges, wrench):
    """The LP the closed form replaces: max t with edges^T lam = wrench, lam >= 0, lam >= t."""
    from scipy.optimize import linprog

    count = len(edges)
    cost = np.zeros(count + 1)
    cost[-1] = -1.0
    result = linprog(cost, A_ub=np.hstack([-np.eye(count), np.ones((count, 1))]), b_ub=np.zeros(count),
                     A_eq=np.hstack([edges.T, np.zeros((3, 1))]), b_eq=wrench,
                     bounds=[(0, None)] * count + [(None, np.abs(wrench).sum() + 1.0)], method="highs")
    return float(-result.fun) if result.status == 0 else -np.inf


def _contact_variants(pusher):
    """The pusher as given (a line contact), touching at one end only (a point contact: each edge
    twice) and frictionless (each contact's two edges equal)."""
    point = dataclasses.replace(pusher, contacts=np.array([pusher.contacts[0], pusher.contacts[0]]))
    return [pusher, point, dataclasses.replace(pusher, friction=0.0),
            dataclasses.replace(point, friction=0.0)]


@pytest.mark.parametrize("name", ["square", "t_shape", "l_shape"])
def test_largest_weight_floor_closed_form_equals_the_lp(name):
    # Wrenches from edge weights of both signs: inside the cone (a floor > 0), on its boundary and
    # outside (-inf), for every pusher, as a line contact, a point contact and without friction.
    scenario = load_scenario(name)
    rng = np.random.default_rng(7)
    seen_inside = seen_outside = 0
    for pusher in (variant for p in scenario.pushers for variant in _contact_variants(p)):
        edges = edge_wrenches(pusher)
        for _ in range(25):
            weights = rng.uniform(-0.5, 1.5, 4)
            if rng.random() < 0.2:
                weights[rng.integers(4)] = 0.0
            wrench = edges.T @ weights * rng.uniform(0.1, 30.0)
            expected = _weight_floor_by_lp(edges, wrench)
            got = _largest_weight_floor(edges, wrench)
            if np.isinf(expected):
                assert got == -np.inf
                seen_outside += 1
            else:
                assert got == pytest.approx(expected, rel=1e-9, abs=1e-9)
                seen_inside += expected > 1e-9
    assert seen_inside > 150 and seen_outside > 50


def test_edge_wrenches_are_computed_once_per_pusher_and_read_only(square):
    pusher = square.pushers[0]
    edges = edge_wrenches(pusher)
    assert edge_wrenches(pusher) is edges and not edges.flags.writeable
    with pytest.raises(ValueError):
        edges[0, 0] = 1.0
    # Each edge is a unit force on the friction cone's boundary, with its moment about O.
    beta = np.arctan(pusher.friction)
    np.testing.assert_allclose(np.linalg.norm(edges[:, :2], axis=1), 1.0)
    np.testing.assert_allclose(edges[:, :2] @ pusher.normal, np.cos(beta))
    # A pusher with another friction is another pusher: its own edges, not the cached ones.
    steeper = dataclasses.replace(pusher, friction=2 * pusher.friction)
    assert not np.allclose(edge_wrenches(steeper), edges)
    np.testing.assert_allclose(edge_wrenches(steeper)[:, :2] @ pusher.normal, np.cos(np.arctan(2 * pusher.friction)))

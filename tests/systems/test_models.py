"""Object and fixture models generated from scenarios."""

import numpy as np
import pytest

from drake_prepush.scenario import load_scenario
from drake_prepush.systems import models
from drake_prepush.systems.station import in_plane_angle, pad_rotation, partner_friction

SIM_SCENARIOS = ["sim_square", "sim_t_shape", "sim_l_shape", "sim_c_shape"]


@pytest.mark.parametrize("name", SIM_SCENARIOS)
def test_object_inertia_has_scenario_mass_and_com(name):
    scenario = load_scenario(name)
    inertia = models.object_spatial_inertia(scenario)
    assert inertia.get_mass() == pytest.approx(scenario.object.mass_kg)
    com = inertia.get_com()
    np.testing.assert_allclose([com[0], com[2]], scenario.object.center_of_mass, atol=1e-12)
    assert com[1] == 0.0
    assert inertia.IsPhysicallyValid()


def test_a_piece_that_is_no_rectangle_becomes_a_convex_prism_in_the_station():
    from pydrake.geometry import Convex

    from drake_prepush.systems.station import build_station
    scenario = load_scenario("sim_c_shape")
    shapes = models.object_shapes(scenario)
    assert any(isinstance(shape, Convex) for _, shape in shapes)
    station = build_station(scenario)
    assert station.plant.num_collision_geometries() >= len(shapes)


def test_square_inertia_is_the_box_formula():
    scenario = load_scenario("sim_square")
    m, w, t = scenario.object.mass_kg, 0.1, scenario.object.thickness_m
    moments = models.object_spatial_inertia(scenario).CalcRotationalInertia().get_moments()
    np.testing.assert_allclose(moments, [m * (t * t + w * w) / 12, m * (w * w + w * w) / 12,
                                         m * (w * w + t * t) / 12], rtol=1e-9)


@pytest.mark.parametrize("name", SIM_SCENARIOS)
def test_object_shapes_cover_the_polygon_area(name):
    scenario = load_scenario(name)
    shapes = models.object_shapes(scenario)
    assert len(shapes) == len(scenario.object.pieces)
    area = sum(s.width() * s.height() for _, s in shapes if hasattr(s, "width"))
    if all(hasattr(s, "width") for _, s in shapes):
        assert area == pytest.approx(scenario.object.area_m2)


@pytest.mark.parametrize("name", SIM_SCENARIOS)
def test_fixture_face_lies_on_support_line_at_the_gap(name):
    scenario = load_scenario(name)
    layout = models.Layout()
    for pusher in scenario.pushers:
        X_OF, box = models.fixture_slab(scenario, pusher, layout)
        normal3 = np.array([pusher.normal[0], 0.0, pusher.normal[1]])
        face_centre = X_OF.translation() + normal3 * box.height() / 2   # F_z is the inward normal
        contact = np.array([pusher.contacts[0][0], 0.0, pusher.contacts[0][1]])
        # The face is `gap_m` outside the object's support line, along the normal.
        assert normal3 @ (contact - face_centre) == pytest.approx(layout.gap_m)
        np.testing.assert_allclose(X_OF.rotation().matrix()[:, 2], normal3, atol=1e-12)
        # Every object vertex is on the inner side of the face.
        for vertex in scenario.object.vertices:
            assert normal3 @ (np.array([vertex[0], 0, vertex[1]]) - face_centre) >= layout.gap_m - 1e-12


def test_angle_convention_is_ccw_as_minus_y_rotation():
    # docs/mechanics.md: a CCW angle theta in the x-z picture is MakeYRotation(-theta).
    rotation = pad_rotation(0.3)
    x_axis = rotation.matrix()[:, 0]      # S_x = hand x
    np.testing.assert_allclose(x_axis, [np.cos(0.3), 0, np.sin(0.3)], atol=1e-12)
    for angle in (-1.0, -0.2, 0.0, 0.4, 2.0):
        assert in_plane_angle(pad_rotation(angle)) == pytest.approx(angle)


@pytest.mark.parametrize("pair", [0.3, 0.8, 1.0, 1.5])
def test_partner_friction_gives_the_pair_coefficient(pair):
    own = 10.0
    partner = partner_friction(pair, own)
    assert 2 * own * partner / (own + partner) == pytest.approx(pair)


def test_corrections_stay_in_the_motion_cone(square):
    """The executor's corrections lie in the pusher's motion cone: the exact one (docs/mechanics.md),
    or with cone="either" at least the paper's polyhedral cone{edges}."""
    from drake_prepush import mechanics
    from drake_prepush.systems.correction import in_cone

    rng = np.random.default_rng(1)
    metric = np.array([0.9, 0.9, 0.1])
    for _ in range(20):
        pusher = int(rng.integers(len(square.pushers)))
        state = np.append(square.pad_region.sample(rng, 1)[0], rng.uniform(-0.2, 0.2))
        delta = rng.normal(size=3) * [0.002, 0.002, 0.02]
        cone = mechanics.motion_cone(square, pusher, state[:2])
        step = in_cone(square, pusher, state, delta, "exact")
        assert cone.contains(step, rel_tol=1e-6)
        assert np.linalg.norm((step - delta) * metric) <= np.linalg.norm(delta * metric) + 1e-12
        step = in_cone(square, pusher, state, delta, "either")
        assert cone.contains(step, rel_tol=1e-6) or cone.contains_polyhedral(step, rel_tol=1e-6)
        assert np.linalg.norm((step - delta) * metric) <= np.linalg.norm(delta * metric) + 1e-12

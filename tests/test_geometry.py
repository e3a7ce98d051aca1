"""Polygon geometry, the pad region and the conservative sigmoid blend (docs/mechanics.md)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from drake_prepush import convex, geometry, polygons
from drake_prepush.geometry import Region


def test_polygon_checks():
    square = [[0, 0], [1, 0], [1, 1], [0, 1]]
    assert geometry.polygon_problem(square) is None
    assert geometry.polygon_problem(square[::-1]) is None                 # clockwise: reoriented
    assert "simple" in geometry.polygon_problem([[0, 0], [1, 1], [1, 0], [0, 1]])
    assert geometry.polygon_problem([[0, 0], [1, 0]]) is not None


def test_centroid_of_t_and_area(t_shape):
    assert t_shape.object.area_m2 == pytest.approx(0.003 + 0.0021)
    np.testing.assert_allclose(t_shape.object.center_of_mass, [-0.0144118, 0.0], atol=1e-6)


@pytest.mark.parametrize("name", ["square", "t_shape", "l_shape"])
def test_convex_decomposition_covers_the_polygon(request, name):
    scenario = request.getfixturevalue(name)
    pieces = scenario.object.pieces
    assert all(geometry.is_convex(p) for p in pieces)
    assert sum(geometry.polygon_area(p) for p in pieces) == pytest.approx(scenario.object.area_m2)
    assert len(pieces) == (1 if name == "square" else 2)
    rng = np.random.default_rng(0)
    points = rng.uniform(-0.05, 0.05, size=(2000, 2))
    in_polygon = geometry.contains(scenario.object.vertices, points)
    in_pieces = np.any([geometry.contains(p, points) for p in pieces], axis=0)
    np.testing.assert_array_equal(in_polygon, in_pieces)


def test_support_segments(square):
    contacts = {p.name: p.contacts for p in square.pushers}
    np.testing.assert_allclose(contacts["floor"], [[-0.05, -0.05], [0.05, -0.05]])
    np.testing.assert_allclose(contacts["right_wall"], [[0.05, -0.05], [0.05, 0.05]])
    np.testing.assert_allclose(contacts["left_wall"], [[-0.05, 0.05], [-0.05, -0.05]])
    point = geometry.support_segment([[0, 0], [1, 0], [0.5, 1]], [0, 1])
    np.testing.assert_allclose(point, [[0.5, 1], [0.5, 1]])


def test_pad_region_is_the_object_inset_by_the_pad_radius(square, t_shape):
    np.testing.assert_allclose(square.pad_region.bounds, [-0.04, -0.04, 0.04, 0.04])
    region = t_shape.pad_region
    rng = np.random.default_rng(1)
    samples = region.sample(rng, 500)
    assert np.all(region.contains(samples))
    # Every pad centre in the region keeps the whole pad disc on the object.
    assert np.all(geometry.distance_to_boundary(t_shape.object.vertices, samples) >= 0.01 - 1e-12)
    assert np.all(geometry.contains(t_shape.object.vertices, samples))


def test_sampling_is_seeded(t_shape):
    a = geometry.sample_poses(t_shape.pad_region, np.random.default_rng(7), 10, 0.2)
    b = geometry.sample_poses(t_shape.pad_region, np.random.default_rng(7), 10, 0.2)
    np.testing.assert_array_equal(a, b)
    assert np.all(np.abs(a[:, 2]) <= 0.2)


def test_inset_too_large_is_refused():
    with pytest.raises(ValueError, match="pad small enough.*leaves no room: the object is nowhere as wide as the "
                                         "pad's diameter, 0.022 m"):
        Region.inset([[0, 0], [0.02, 0], [0.02, 0.02], [0, 0.02]], 0.011)


def grid(region, step=2.5e-4):
    x0, z0, x1, z1 = region.bounds
    xs, zs = np.meshgrid(np.arange(x0 - 0.003, x1 + 0.003, step), np.arange(z0 - 0.003, z1 + 0.003, step))
    return np.column_stack([xs.ravel(), zs.ravel()])


@pytest.mark.parametrize("name", ["t_shape", "l_shape"])
@pytest.mark.parametrize("alpha", [200.0, 2000.0, 10000.0])
def test_sigmoid_blend_is_conservative(request, name, alpha):
    """Item 13 made strict: every point the smooth constraints accept is in the exact region."""
    region = request.getfixturevalue(name).pad_region
    points = grid(region)
    values = np.array(region.smooth_constraints(points[:, 0], points[:, 1], alpha))
    accepted = np.all(values >= 0, axis=0)
    assert accepted.any()
    assert np.all(region.contains(points[accepted]))


@pytest.mark.parametrize("name", ["t_shape", "l_shape"])
def test_sigmoid_blend_is_close_to_exact_away_from_junctions(request, name):
    """Item 13: away from a junction the blend matches the piecewise bounds to
    |jump| (sigmoid(-k) + exp(-(alpha |x - x_hat| - k))), k = 6."""
    region = request.getfixturevalue(name).pad_region
    alpha, k = 2000.0, 6.0
    junctions = [s.x1 for s in region.slabs[:-1]]
    for x in np.linspace(region.bounds[0], region.bounds[2], 161):
        lo, hi = region.piecewise_bounds(x)
        g = region.smooth_constraints(x, 0.0, alpha, sharpness=k)
        hi_smooth, lo_smooth = g[2], -g[3]
        jump = max(abs(a.hi[1] - b.hi[0]) + abs(a.lo[1] - b.lo[0]) for a, b in zip(region.slabs, region.slabs[1:]))
        distance = min(abs(x - xh) for xh in junctions)
        bound = jump * (1 / (1 + np.exp(k)) + np.exp(-(alpha * distance - k)))
        assert hi_smooth <= hi + 1e-12 and lo_smooth >= lo - 1e-12
        assert hi - hi_smooth <= bound + 1e-12 and lo_smooth - lo <= bound + 1e-12


def test_paper_blend_is_not_conservative():
    """docs/mechanics.md: the paper's plain blend lets the pad leave the stem near the junction."""
    def paper_allowed_z(x, alpha=300.0, x_hat=-0.02, a=0.012, b=0.047):
        s = 1 / (1 + np.exp(-alpha * (x - x_hat)))
        return np.sqrt(s * a * a + (1 - s) * b * b)
    assert paper_allowed_z(-0.015) == pytest.approx(0.0228, abs=2e-4)
    assert paper_allowed_z(-0.010) > 0.015  # outside the true stem half-width


def test_convex_region_uses_exact_halfplanes(square):
    g = square.pad_region.smooth_constraints(0.04, -0.04, 200.0)
    assert min(g) == pytest.approx(0.0, abs=1e-15)
    assert all(v >= -1e-15 for v in g)
    assert min(square.pad_region.smooth_constraints(0.041, 0.0, 200.0)) < 0


@pytest.mark.parametrize("deviation, kept", [(2e-5, 200), (5e-5, 72), (1e-3, 24)])
def test_inner_simplification_keeps_vertices_within_the_deviation_inside_the_polygon(deviation, kept):
    # A 200-gon circle of 5 cm, whose chords over two edges sag 2.5e-5 m: a subset of its vertices, convex,
    # inside it, no boundary point moved by more than the deviation.
    vertices = circle(200, 0.05)
    simpler = polygons.inner_simplification(vertices, deviation)
    original, inner = shapely.Polygon(vertices), shapely.Polygon(simpler)
    assert len(simpler) == kept
    assert {tuple(v) for v in simpler} <= {tuple(v) for v in vertices}
    assert geometry.is_convex(simpler) and original.buffer(1e-12).contains(inner)
    assert original.exterior.hausdorff_distance(inner.exterior) <= deviation
    square = np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.1], [0.0, 0.1]])
    np.testing.assert_array_equal(polygons.inner_simplification(square, deviation), square)


def test_a_convex_region_is_planned_inside_its_simplification():
    # The planners' rows for an inset circle: fewer than its edges, and every point they admit is in the region.
    region = Region.inset(circle(200, 0.05), 0.01)
    A, b = region.planning_halfplanes
    assert len(b) < len(region.polygon) == 200
    points = np.random.default_rng(3).uniform(-0.045, 0.045, (4000, 2))
    admitted = np.all(points @ A.T <= b[None, :], axis=1)
    assert admitted.sum() > 2000 and np.all(region.contains(points[admitted]))
    near = region.polygon * (1 - 1e-6)    # just inside each corner of the region: some are outside the rows
    assert not np.all(near @ A.T <= b[None, :] + 1e-12)
    g = region.smooth_constraints(*points[0], 200.0)
    assert len(g) == len(b)


def test_smooth_constraints_are_generic(t_shape):
    from pydrake.symbolic import Variable
    x, z = Variable("x"), Variable("z")
    expressions = t_shape.pad_region.smooth_constraints(x, z, 2000.0)
    floats = t_shape.pad_region.smooth_constraints(-0.01, 0.002, 2000.0)
    for e, f in zip(expressions, floats):
        assert e.Evaluate({x: -0.01, z: 0.002}) == pytest.approx(f, rel=1e-12)


def test_segment_inside(t_shape):
    region = t_shape.pad_region.polygon
    assert geometry.segment_inside(region, (0.02, 0.0), (-0.035, 0.0))        # along the stem into the bar
    assert geometry.segment_inside(region, (-0.035, -0.03), (-0.035, 0.03))   # along the bar
    assert not geometry.segment_inside(region, (0.0, -0.004), (-0.035, -0.02))  # cuts the junction corner
    assert not geometry.segment_inside(region, (0.03, 0.0), (0.05, 0.0))      # leaves through the end
    assert geometry.segment_inside(region, (-0.03, -0.005), (0.04, -0.005))   # along the boundary


@pytest.mark.parametrize("name", ["square", "t_shape", "l_shape", "sim_t_shape"])
def test_cover_pieces_are_convex_inside_the_region_and_cover_it(name):
    from drake_prepush.scenario import load_scenario

    region = load_scenario(name).pad_region
    pieces = region.cover
    assert len(pieces) == (1 if name == "square" else 2)
    x0, z0, x1, z1 = region.bounds
    rng = np.random.default_rng(4)
    points = rng.uniform([x0 - 0.005, z0 - 0.005], [x1 + 0.005, z1 + 0.005], size=(4000, 2))
    in_piece = np.array([np.all(points @ A.T <= b, axis=1) for A, b in pieces])
    inside = region.contains(points)
    np.testing.assert_array_equal(np.any(in_piece, axis=0), inside)    # the union is the region
    for A, _ in pieces:                                                   # unit outward normals
        np.testing.assert_allclose(np.hypot(A[:, 0], A[:, 1]), 1.0)
    if name != "square":
        # The pieces overlap across the junction (a segment can cross it inside one piece).
        assert np.any(np.all(in_piece, axis=0))


@pytest.mark.parametrize("name", ["t_shape", "l_shape"])
def test_cover_value_implies_the_whole_segment_is_inside(name):
    """A non-negative cover value is a certificate: the exact segment test agrees, on random segments."""
    from drake_prepush.scenario import load_scenario

    region = load_scenario(name).pad_region
    rng = np.random.default_rng(5)
    a = region.sample(rng, 3000)
    b = a + rng.normal(scale=0.02, size=a.shape)
    certified = inside = 0
    for p, q in zip(a, b):
        value = region.cover_value([p, q], 1e-5)
        exact = geometry.segment_inside(region.polygon, p, q)
        inside += exact
        if value >= 0:
            assert exact, (p, q, value)
            certified += 1
        # The smooth value is below the exact one-piece depth by at most 1.5 levels x s / 2 ...
        depth = max(min(np.min(bb - A @ p), np.min(bb - A @ q)) for A, bb in region.cover)
        assert depth - 3e-5 <= value <= depth + 1e-15
    # ... and certifies most segments that are inside.
    assert certified >= 0.8 * inside


def test_cover_value_is_generic_and_excludes_a_relieved_piece(t_shape):
    from pydrake.symbolic import Variable

    region = t_shape.pad_region
    x, z = Variable("x"), Variable("z")
    expression = region.cover_value([(x, z), (0.0, 0.0)], 1e-5)
    assert expression.Evaluate({x: -0.035, z: 0.001}) == pytest.approx(
        region.cover_value([(-0.035, 0.001), (0.0, 0.0)], 1e-5), rel=1e-12)
    # From the stem along it into the bar: one piece (the stem runs on into the bar).
    assert region.cover_value([(0.02, 0.0), (-0.035, 0.0)], 1e-5) > 0.004
    # Excluding that piece leaves only the bar, which does not hold the stem point.
    assert region.cover_value([(0.02, 0.0), (-0.035, 0.0)], 1e-5, relief=[0.0, -1.0]) < 0
    np.testing.assert_array_equal(region.cover_membership((-0.035, 0.02)), [True, False])
    np.testing.assert_array_equal(region.cover_membership((-0.035, 0.0)), [True, True])


def test_cover_of_a_slanted_object_has_pieces_of_different_sizes_and_both_forms_agree():
    """A vertically convex polygon with slanted edges: pieces with different half-plane counts."""
    vertices = [[-0.05, -0.05], [0.0, -0.05], [0.0, -0.01], [0.05, -0.02], [0.05, 0.02], [0.0, 0.01],
                [0.0, 0.05], [-0.05, 0.05]]
    region = Region.inset(vertices, 0.005)
    sizes = {len(b) for _, b in region.cover}
    assert len(region.cover) >= 2 and len(sizes) >= 2
    rng = np.random.default_rng(8)
    ends = region.sample(rng, 40).reshape(20, 2, 2)
    value, _, _ = region.cover_value_and_gradient(ends, 1e-5)
    np.testing.assert_allclose(value, [region.cover_value(list(e), 1e-5) for e in ends], rtol=1e-12, atol=1e-15)
    for e, v in zip(ends, value):
        if v >= 0:
            assert geometry.segment_inside(region.polygon, e[0], e[1])


# --- any simple polygon (shapely 2): normalisation, validation, cover, segment test ---------------

def star(points=5, outer=0.05, inner=0.025):
    angles = np.arange(2 * points) * np.pi / points + np.pi / 2
    radii = np.where(np.arange(2 * points) % 2 == 0, outer, inner)
    return np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])


def circle(count=200, radius=0.05):
    angles = np.arange(count) * 2 * np.pi / count
    return np.column_stack([radius * np.cos(angles), radius * np.sin(angles)])


def comb(teeth=8, width=0.03, gap=0.01, height=0.06, back=0.03):
    """A comb with its teeth up: 2 (teeth - 1) reflex vertices, past the ray-cell limit."""
    top = []
    for k in range(teeth):
        x0 = k * (width + gap)
        top += [[x0, back], [x0, back + height], [x0 + width, back + height], [x0 + width, back]]
    right = top[-1][0]
    return np.array([[0.0, 0.0], [right, 0.0]] + top[::-1])


C_SHAPE = [[-0.05, -0.05], [0.05, -0.05], [0.05, -0.015], [0.0, -0.015], [0.0, 0.015], [0.05, 0.015],
           [0.05, 0.05], [-0.05, 0.05]]


def test_normalisation_reorients_and_drops_collinear_and_duplicate_vertices_with_notes():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    clockwise = polygons.simple_polygon(square[::-1])
    assert geometry.polygon_area(clockwise.vertices) == pytest.approx(1.0)
    assert any("clockwise" in note for note in clockwise.notes)
    # A collinear midpoint, a near-duplicate (1e-12 of the size) and the closing point repeated.
    messy = [[0, 0], [0.5, 0], [1, 0], [1, 1e-12], [1, 1], [0, 1], [0, 0]]
    clean = polygons.simple_polygon(messy)
    assert len(clean.vertices) == 4 and geometry.polygon_area(clean.vertices) == pytest.approx(1.0)
    assert any("collinear" in n for n in clean.notes) and any("near-duplicate" in n for n in clean.notes)
    assert polygons.simple_polygon(square).notes == ()
    # Tolerances scale with the polygon: the same shape in micrometres normalises the same way.
    tiny = polygons.simple_polygon(np.array(messy) * 1e-6)
    np.testing.assert_allclose(tiny.vertices * 1e6, clean.vertices, atol=1e-9)


def test_a_tip_split_over_the_first_and_last_vertex_keeps_one_of_them():
    # A slab at a finely sampled bean's tip: its two tip corners 2e-11 m apart, vertex 0 and the last
    # one, each on the line through its neighbours. Dropping both (neighbours across the wrap) left
    # two vertices and refused the piece, so the bean's computed pieces missed 1.5e-8 m^2 of it.
    tip = np.array([[-0.057188596411, -1.042e-11], [-0.057171659362, -8.913940480740164e-04],
                    [-0.057171659362, 8.561824064256618e-04], [-0.057188596411, 1.000861616891682e-11]])
    for turn in range(4):
        triangle = polygons.simple_polygon(np.roll(tip, turn, axis=0)).vertices
        assert len(triangle) == 3
        assert geometry.polygon_area(triangle) == pytest.approx(geometry.polygon_area(tip), rel=1e-6)


@pytest.mark.parametrize("vertices, expected", [
    ([[0, 0], [1, 1], [1, 0], [0, 1]], "simple polygon"),                          # bow tie
    ([[0, 0], [2, 0], [2, 2], [1, 0], [0, 2]], "simple polygon"),                  # touches itself
    ([[0, 0], [1, 0], [2, 0]], "non-zero area"),                                    # collinear
    ([[0, 0], [1, 0], [1, 1], [1, 2], [1, 1], [0, 1]], "simple polygon"),          # a spike back
    ([[0, 0], [0, 0], [0, 0]], "non-zero area"),
    ([[0, 0], [1, 0]], "at least 3"),
])
def test_bad_polygons_are_refused_with_one_line(tmp_path, vertices, expected):
    import yaml

    from drake_prepush.errors import ScenarioError
    from drake_prepush.scenario import load_scenario, models_dir

    data = yaml.safe_load((models_dir() / "scenarios" / "square.yaml").read_text())
    data["object"]["vertices"] = vertices
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ScenarioError) as error:
        load_scenario(path)
    message = str(error.value)
    assert "\n" not in message and "object.vertices" in message and expected in message


def test_a_long_bad_polygon_is_quoted_briefly():
    from drake_prepush.errors import ScenarioError
    from drake_prepush.scenario import load_scenario, scenario_from_dict

    data = load_scenario("square").to_dict()
    zigzag = circle(300)
    zigzag[::2] *= 0.5
    zigzag[[10, 200]] = zigzag[[200, 10]]                 # swapping two vertices makes edges cross
    data["object"]["vertices"] = zigzag.tolist()
    with pytest.raises(ScenarioError, match="simple polygon") as error:
        scenario_from_dict(data)
    assert len(str(error.value)) < 400


SHAPES = {"c": C_SHAPE, "star": star(), "star7": star(7, 0.06, 0.035), "circle": circle(64),
          "comb": comb()}


def _region(name):
    from drake_prepush.scenario import load_scenario

    if name in SHAPES:
        return Region.inset(SHAPES[name], 0.005) if name != "comb" else Region(np.asarray(comb()), 0.0)
    return load_scenario(name).pad_region


@pytest.mark.parametrize("name", ["square", "t_shape", "l_shape", "c_shape", "u_shape", "zigzag",
                                  "c", "star", "star7", "circle", "comb"])
def test_cover_pieces_are_convex_inside_and_their_union_is_the_region(name):
    from shapely.geometry import Point, Polygon

    region = _region(name)
    shape, tol = Polygon(region.polygon), region.tolerance_m
    pieces = [Polygon(p) for p in region.cover_polygons]
    assert len(pieces) == len(region.cover)
    for piece, (A, b) in zip(region.cover_polygons, region.cover):
        assert geometry.is_convex(piece)
        assert shape.buffer(tol).covers(Polygon(piece))
        np.testing.assert_allclose(np.hypot(A[:, 0], A[:, 1]), 1.0)
        slack = b[None, :] - piece @ A.T                          # every row holds at the piece's corners
        assert np.all(slack >= -tol) and np.all(np.min(slack, axis=0) <= tol)
    union = shapely.union_all(pieces)
    assert union.symmetric_difference(shape).area <= 1e-9 * shape.area
    for vertex in region.polygon:                                 # every corner of the region is covered
        assert any(np.all(A @ vertex <= b + tol) for A, b in region.cover)
    assert all(shape.buffer(tol).covers(Point(j)) for j in region.junctions)


def test_disjoint_pieces_partition_any_polygon():
    for vertices in (C_SHAPE, star(), comb()):
        v = polygons.simple_polygon(vertices).vertices
        pieces = geometry.convex_decomposition(v)
        assert all(geometry.is_convex(p) and geometry.polygon_area(p) > 0 for p in pieces)
        assert sum(geometry.polygon_area(p) for p in pieces) == pytest.approx(geometry.polygon_area(v), rel=1e-12)
        union = shapely.union_all([shapely.Polygon(p) for p in pieces])
        assert union.symmetric_difference(shapely.Polygon(v)).area <= 1e-12


@pytest.mark.parametrize("name", ["square", "t_shape", "l_shape", "sim_t_shape", "sim_l_shape", "u_shape"])
def test_general_cover_is_as_good_as_the_slab_runs(name):
    """On the vertically convex objects the general cover has no more pieces than the runs of
    slabs, and holds each of them (to 1e-12); the Region keeps the slab runs themselves."""
    from drake_prepush.slabs import SLAB_RUN_LIMIT, slab_run_cover

    region = _region(name)
    if region.is_convex:
        assert len(region.cover) == 1 and len(convex.convex_cover(region.polygon)) == 1
        return
    runs = slab_run_cover(region.slabs)
    general = [geometry.halfplanes(p) for p in convex.convex_cover(region.polygon)]
    assert len(general) <= len(runs)
    for A, b in runs:
        corners = geometry.halfplane_polygon(A, b)
        assert any(np.all(corners @ G.T <= g + 1e-12) for G, g in general), (A, b)
    if len(region.slabs) <= SLAB_RUN_LIMIT:            # the T and L keep their cover to the last bit
        for (A, b), (A0, b0) in zip(region.cover, runs):
            np.testing.assert_array_equal(A, A0)
            np.testing.assert_array_equal(b, b0)


@pytest.mark.parametrize("name", ["t_shape", "c_shape", "zigzag", "star"])
def test_segment_test_agrees_with_shapely_and_with_dense_samples(name):
    from shapely.geometry import LineString, Polygon

    region = _region(name)
    shape = Polygon(region.polygon)
    rng = np.random.default_rng(11)
    a = region.sample(rng, 400)
    b = np.where(rng.uniform(size=(400, 1)) < 0.5, region.sample(rng, 400),
                 a + rng.normal(scale=0.01, size=a.shape))
    mine = region.segments_inside(a, b)
    exact = np.array([shape.covers(LineString([p, q])) for p, q in zip(a, b)])
    np.testing.assert_array_equal(mine, exact)
    assert mine.any() and not mine.all()
    t = np.linspace(0, 1, 201)[:, None]
    for p, q, inside in zip(a[:80], b[:80], mine[:80]):
        if inside:
            assert region.contains((1 - t) * p + t * q, tol=region.tolerance_m).all()
    assert all(rrt_segment(region, p, q) == m for p, q, m in zip(a[:50], b[:50], mine[:50]))


def rrt_segment(region, p, q):
    from drake_prepush.rrt import segment_in_region

    return segment_in_region(region, p, q)


@pytest.mark.parametrize("name", ["c_shape", "zigzag", "star"])
def test_cover_value_certifies_segments_on_any_cover(name):
    region = _region(name)
    rng = np.random.default_rng(12)
    a = region.sample(rng, 400)
    b = a + rng.normal(scale=0.015, size=a.shape)
    values, _, _ = region.cover_value_and_gradient(np.stack([a, b], axis=1), 1e-5)
    inside = region.segments_inside(a, b)
    assert np.all(inside[values >= 0])
    assert np.sum(values >= 0) >= 0.7 * np.sum(inside)


def test_slabs_and_the_sigmoid_blend_are_refused_for_a_region_that_is_not_vertically_convex():
    from drake_prepush.errors import InputError

    region = _region("c_shape")
    assert not region.is_vertically_convex and region.pieces
    for call in (lambda: region.slabs, lambda: region.smooth_constraints(0.0, 0.0, 200.0),
                 lambda: region.piecewise_bounds(0.0)):
        with pytest.raises(InputError, match="--region sigmoid"):
            call()
    assert _region("u_shape").is_vertically_convex and len(_region("u_shape").slabs) == 3


def test_inset_of_any_polygon_keeps_the_pad_on_the_object():
    rng = np.random.default_rng(0)
    angles, radii = np.sort(rng.uniform(0, 2 * np.pi, 100)), rng.uniform(0.035, 0.06, 100)
    spiky = np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])   # edges vanish: buffer path
    for vertices in (C_SHAPE, star(), spiky):
        region = Region.inset(vertices, 0.005)
        samples = np.concatenate([region.polygon, region.sample(np.random.default_rng(2), 300)])
        assert np.all(geometry.distance_to_boundary(np.asarray(vertices), samples) >= 0.005 - 1e-12)
        assert np.all(geometry.contains(np.asarray(vertices), samples))
    dumbbell = [[0, 0], [0.03, 0], [0.03, 0.014], [0.05, 0.014], [0.05, 0], [0.08, 0], [0.08, 0.03],
                [0.05, 0.03], [0.05, 0.016], [0.03, 0.016], [0.03, 0.03], [0, 0.03]]
    with pytest.raises(ValueError, match="pad small enough.*splits it into 2 parts: a neck of the object is "
                                         "narrower than the pad's diameter, 0.01 m"):
        polygons.inset_polygon(dumbbell, 0.005)            # the neck is narrower than the pad: not one polygon


def test_a_region_a_neck_splits_has_every_part_and_a_segment_never_crosses_the_neck(caplog):
    dumbbell = [[0, 0], [0.03, 0], [0.03, 0.014], [0.05, 0.014], [0.05, 0], [0.08, 0], [0.08, 0.03],
                [0.05, 0.03], [0.05, 0.016], [0.03, 0.016], [0.03, 0.03], [0, 0.03]]
    with caplog.at_level("WARNING", logger="drake_prepush.geometry"):
        region = Region.inset(np.array(dumbbell) * 1.0001, 0.005)   # (not the memoised one of the test above)
    assert "has 2 parts: a neck of the object is narrower than the pad's diameter" in caplog.text
    assert len(region.parts) == 2 and not region.is_convex and not region.is_vertically_convex
    left, right = (region.parts if region.polygon[:, 0].mean() < 0.04 else region.parts[::-1])
    np.testing.assert_allclose(shapely.Polygon(left).bounds, [0.005, 0.005, 0.025, 0.025], atol=1e-5)
    np.testing.assert_allclose(shapely.Polygon(right).bounds, [0.055, 0.005, 0.075, 0.025], atol=1e-5)
    samples = region.sample(np.random.default_rng(3), 400)
    assert np.all(geometry.distance_to_boundary(np.array(dumbbell) * 1.0001, samples) >= 0.005 - 1e-12)
    assert {bool(x < 0.04) for x in samples[:, 0]} == {True, False}          # both parts are sampled
    a, b = np.array([0.015, 0.015]), np.array([0.065, 0.015])
    assert region.contains([a, b]).all() and not region.contains([[0.04, 0.015]]).any()
    assert region.segments_inside(np.array([a, a]), np.array([a + 0.005, b])).tolist() == [True, False]
    membership = [region.cover_membership(point) for point in (a, b)]
    assert not np.any(membership[0] & membership[1])                      # no piece holds both parts
    assert sum(len(p) for p in region.pieces) > 0 and "mm outside the pad region" in region.miss([0.04, 0.015])


def test_a_heart_whose_offset_falls_nanometres_short_still_gets_its_pad_region():
    t = np.linspace(0, 2 * np.pi, 120, endpoint=False)
    heart = 0.003 * np.c_[16 * np.sin(t) ** 3, 13 * np.cos(t) - 5 * np.cos(2 * t) - 2 * np.cos(3 * t) - np.cos(4 * t)]
    shortfall = 0.01 - shapely.distance(shapely.Polygon(heart).exterior,
                                        shapely.Polygon(heart).buffer(-0.01, join_style="mitre", mitre_limit=1.0))
    assert 0 < shortfall < 1e-8                            # shapely's own offset, a hair too shallow
    region = Region.inset(heart, 0.01)
    samples = np.concatenate([region.polygon, region.sample(np.random.default_rng(4), 300)])
    assert np.all(geometry.distance_to_boundary(heart, samples) >= 0.01 - 1e-12)
    assert shapely.Polygon(region.polygon).area > 0.98 * shapely.Polygon(heart).buffer(-0.01).area   # 98.4 %


def test_a_sharp_notch_is_squared_off_one_margin_from_its_tip_and_a_right_angle_keeps_its_mitre():
    r = 0.01
    # A trapezoid with a V notch (56 degrees open) cut up into its bottom edge, tip at (0, -0.01).
    notched = np.array([[-4, -2.5], [-0.8, -2.5], [0, -1], [0.8, -2.5], [4, -2.5], [2, 2.5], [-2, 2.5]]) * 0.01
    region = Region.inset(notched, r)
    above_tip = np.array([[0.0, -0.01 + 1.2 * r]])        # 1.2 margins from the tip: the pad fits there
    assert geometry.distance_to_boundary(notched, above_tip)[0] >= r
    assert region.contains(above_tip)[0]                  # the exact mitre (2.1 margins) cut it off
    assert not region.contains(np.array([[0.0, -0.01 + 0.99 * r]]))[0]
    samples = np.concatenate([region.polygon, region.sample(np.random.default_rng(3), 300)])
    assert np.all(geometry.distance_to_boundary(notched, samples) >= r - 1e-12)   # still conservative
    # The U's right-angle inner corners keep their exact mitres: a vertex r from both walls.
    u = np.array([[-5, -4], [5, -4], [5, 3], [2, 3], [2, -1], [-2, -1], [-2, 3], [-5, 3]]) * 0.01
    mitres = Region.inset(u, r).polygon
    for corner in ([0.02, -0.01], [-0.02, -0.01]):
        expected = np.array(corner) + [np.sign(corner[0]) * r, -r]
        assert np.min(np.hypot(*(mitres - expected).T)) < 1e-12


def test_a_200_vertex_circle_loads_fast_once_and_a_star_loads():
    import time

    from drake_prepush.scenario import load_scenario, scenario_from_dict

    data = load_scenario("square").to_dict()
    data["object"].pop("pieces")
    data["object"]["vertices"] = circle(200, 0.0501).tolist()
    data["problem"].update(start=[0.02, 0.0, 0.0], goal=[-0.02, 0.01, 0.1])
    began = time.perf_counter()
    scenario = scenario_from_dict(data, "circle")
    assert len(scenario.pad_region.cover) == 1 and len(scenario.pad_region.polygon) == 200
    assert time.perf_counter() - began < 0.5
    assert scenario.with_changes(name="copy").pad_region is scenario.pad_region   # memoised
    data["object"]["vertices"] = star(5, 0.06, 0.035).tolist()
    data["problem"].update(start=[0.0, 0.0, 0.0], goal=[0.0, 0.02, 0.1])
    region = scenario_from_dict(data, "star").pad_region
    assert len(region.cover) >= 5 and not region.is_vertically_convex


@pytest.mark.parametrize("name", ["c_shape", "u_shape", "zigzag"])
def test_new_scenarios_have_a_grasp_holding_problem_within_two_pieces(name):
    from drake_prepush import mechanics
    from drake_prepush.scenario import load_scenario
    from drake_prepush.nlp.guess import restart_waypoints

    scenario = load_scenario(name)
    region, problem = scenario.pad_region, scenario.problem
    assert len(region.cover) >= 3
    for pose in (problem.start, problem.goal):
        assert mechanics.grasp_margin(scenario, pose[:2]) > 0
    held = [region.cover_membership(p[:2]) for p in (problem.start, problem.goal)]
    shapes = [shapely.Polygon(p) for p in region.cover_polygons]
    assert any(shapes[i].intersection(shapes[j]).area > 0 or i == j
               for i in np.flatnonzero(held[0]) for j in np.flatnonzero(held[1]))
    waypoints = restart_waypoints(scenario, problem.start, problem.goal, 4, np.random.default_rng(0))
    assert len(waypoints) == 4 and np.all(region.contains(np.array(waypoints)[:, :2]))


@pytest.mark.parametrize("radius", [1e-5, 0.05, 10.0])
def test_a_regular_200_gon_keeps_every_corner_at_any_size(radius):
    # Collinearity is judged relative to the polygon's size: a 10 um 200-gon is a polygon, not a line.
    angles = 2 * np.pi * np.arange(200) / 200
    vertices = radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    assert len(polygons.remove_collinear(vertices)) == 200
    region = Region.inset(vertices, 0.1 * radius)
    assert len(region.polygon) == 200
    assert region.contains(np.zeros((1, 2)))[0] and not region.contains(np.array([[0.95 * radius, 0.0]]))[0]
    straight = np.array([[0.0, 0.0], [radius, 0.0], [2 * radius, 1e-13 * radius], [radius, radius]])
    assert len(polygons.remove_collinear(straight)) == 3


@pytest.mark.parametrize("vertices", [
    # x-monotone but not convex, with a single vertex at each end of x (slabs that end in a tip)
    [[0.0604, 0.0031], [0.0302, 0.0285], [-0.0064, 0.0679], [-0.0333, 0.0284], [-0.0626, -0.0035],
     [-0.0292, -0.0258], [-0.0004, -0.0646], [0.024, -0.0288]],
    [[0.05, 0.0], [0.01, 0.01], [0.0, 0.05], [-0.01, 0.01], [-0.05, 0.0], [-0.01, -0.01], [0.0, -0.05], [0.01, -0.01]],
])
def test_the_pieces_of_a_polygon_with_tips_cover_it_and_reload(vertices, square):
    import shapely

    from drake_prepush.scenario import scenario_from_dict
    from tests.conftest import vary

    pieces = geometry.convex_decomposition(vertices)
    assert all(len(p) >= 3 for p in pieces)
    assert sum(shapely.Polygon(p).area for p in pieces) == pytest.approx(shapely.Polygon(vertices).area, rel=1e-9)
    scenario = vary(square, **{"object.vertices": vertices, "problem.start": [0.0, 0.0, 0.0],
                               "problem.goal": [0.005, 0.0, 0.0]})
    again = scenario_from_dict(scenario.to_dict(), "<copy>")
    assert [p.tolist() for p in again.object.pieces] == [p.tolist() for p in scenario.object.pieces]


def test_pieces_that_only_touch_are_joined_by_a_bridge_inside_the_polygon():
    """convex._bridges: a cover whose pieces only share an edge gets a convex piece across it (else no
    path could cross from one to the other inside one piece); pieces that overlap get none."""
    from shapely.geometry import Polygon

    shape = Polygon([[0, 0], [0.1, 0], [0.1, 0.04], [0.04, 0.04], [0.04, 0.1], [0, 0.1]])   # an L
    bottom, left = Polygon([[0, 0], [0.1, 0], [0.1, 0.04], [0, 0.04]]), Polygon([[0, 0.04], [0.04, 0.04], [0.04, 0.1], [0, 0.1]])
    tol = 1e-9 * 0.1
    inside = shape.buffer(tol, join_style="mitre")
    (bridge,) = convex._bridges([bottom, left], inside, tol)
    assert inside.covers(bridge) and bridge.convex_hull.area == pytest.approx(bridge.area)
    assert bridge.intersection(bottom).area > 1e-6 and bridge.intersection(left).area > 1e-6
    taller = Polygon([[0, 0], [0.04, 0], [0.04, 0.1], [0, 0.1]])                              # overlaps bottom
    assert convex._bridges([bottom, taller], inside, tol) == []


def bean(count: int) -> np.ndarray:
    """A 12 x 8 cm ellipse with a dent on top, sampled at `count` vertices: a finely sampled concave curve."""
    t = 2 * np.pi * np.arange(count) / count
    r = 1 - 0.25 * np.exp(-((t - np.pi / 2) / 0.5) ** 2)
    return np.stack([0.06 * r * np.cos(t), 0.04 * r * np.sin(t)], axis=1)


def test_planning_cover_drops_only_boundary_vertices_and_keeps_the_overlaps():
    region = Region.inset(bean(400), 0.01)
    cover, planning = region.cover_polygons, region.planning_cover
    assert len(planning) == len(cover)
    assert sum(len(b) for _, b in planning) < 0.6 * sum(len(b) for _, b in region.cover)
    ring = shapely.Polygon(region.polygon).exterior
    shapes = []
    for piece, (A, b) in zip(cover, planning):
        original = shapely.Polygon(piece)
        inner = shapely.Polygon(geometry.halfplane_polygon(A, b))
        shapes.append(inner)
        assert original.buffer(1e-12).contains(inner)                    # inside its own piece
        assert original.exterior.hausdorff_distance(inner.exterior) <= geometry.PLANNING_DEVIATION_M + 1e-12
        # A vertex of the piece off the region's boundary (an end of a cut) is kept.
        off = [v for v in piece if ring.distance(shapely.Point(v)) > 1e-6]
        assert all(inner.exterior.distance(shapely.Point(v)) < 1e-9 for v in off)
    originals = [shapely.Polygon(p) for p in cover]
    for i in range(len(cover)):
        for j in range(i + 1, len(cover)):
            if originals[i].intersection(originals[j]).area > 1e-8:       # an overlap the cover has ...
                assert shapes[i].intersection(shapes[j]).area > 0         # ... the planners keep
    # The cover constraint on the simplified pieces still certifies whole segments.
    rng = np.random.default_rng(5)
    a = region.sample(rng, 300)
    b = a + rng.normal(scale=0.01, size=a.shape)
    values, _, _ = region.cover_value_and_gradient(np.stack([a, b], axis=1), 1e-5)
    assert np.all(region.segments_inside(a, b)[values >= 0]) and np.sum(values >= 0) > 100


@pytest.mark.parametrize("name", ["t_shape", "l_shape", "c_shape", "u_shape", "zigzag", "star", "comb"])
def test_planning_cover_of_straight_boundaries_is_the_cover(name):
    region = _region(name)
    assert all(np.array_equal(A, C) and np.array_equal(b, d)
               for (A, b), (C, d) in zip(region.cover, region.planning_cover))


def c_ring(segments: int) -> np.ndarray:
    """A C-shaped ring (radii 5 and 2 cm, a 3 cm gap at the top), its arcs of `segments` per quarter, CCW."""
    ring = shapely.Point(0, 0).buffer(0.05, segments).difference(shapely.Point(0, 0).buffer(0.02, segments))
    return np.array(ring.difference(shapely.box(-0.015, 0, 0.015, 0.06)).exterior.coords[:-1])[::-1]


def test_a_cover_of_many_pieces_is_logged_as_a_warning_and_the_bundled_ones_are_not(caplog, monkeypatch):
    monkeypatch.setattr(geometry, "COARSEN_REFLEX", 10 ** 6)          # the ring as sampled, not coarsened
    with caplog.at_level("WARNING", logger="drake_prepush.geometry"):
        pieces = Region.inset(c_ring(15), 0.01).cover_polygons
    assert len(pieces) > geometry.MANY_PIECES
    assert f"convex cover has {len(pieces)} pieces" in caplog.text and "more coarsely" in caplog.text
    for name in ("u_shape", "c_shape", "zigzag", "t_shape"):          # the bundled objects stay far below
        assert len(_region(name).cover_polygons) <= geometry.MANY_PIECES // 5


def test_a_finely_sampled_concave_curve_is_coarsened_inside_the_region_within_its_deviation(caplog):
    with caplog.at_level("WARNING", logger="drake_prepush.geometry"):
        region = Region.inset(c_ring(64), 0.01)                        # 422 vertices
    exact = polygons.inset_polygon(c_ring(64), 0.01)
    assert len(polygons.reflex_vertices(exact)) == 350 and len(polygons.reflex_vertices(region.polygon)) == 18
    assert "350 inner corners" in caplog.text and "coarsened to 18" in caplog.text
    inside, coarse = shapely.Polygon(exact), shapely.Polygon(region.polygon)
    assert coarse.is_valid and inside.buffer(1e-12).covers(coarse)
    assert shapely.hausdorff_distance(inside.exterior, coarse.exterior) <= geometry.COARSE_DEVIATION_M
    convex = np.setdiff1d(np.arange(len(exact)), polygons.reflex_vertices(exact))
    assert all(np.min(np.hypot(*(region.polygon - exact[i]).T)) < 1e-12 for i in convex)   # convex corners kept
    assert len(region.cover) < geometry.MANY_PIECES                   # 37 pieces instead of 701
    # A region with few inner corners is left as it is, to the bit.
    from drake_prepush.scenario import load_scenario

    zigzag = load_scenario("zigzag")
    np.testing.assert_array_equal(zigzag.pad_region.polygon,
                                  polygons.inset_polygon(zigzag.object.vertices, zigzag.grasp.pad_radius_m))


def test_coarsening_seeded_lobed_outlines_stays_a_simple_polygon_inside_within_its_deviation():
    rng, coarsened = np.random.default_rng(0), 0
    for _ in range(40):
        count, lobes = int(rng.integers(60, 400)), int(rng.integers(2, 7))
        t = np.sort(rng.uniform(0, 2 * np.pi, count))
        radii = 0.05 * (1 + 0.3 * np.sin(lobes * t + rng.uniform(0, 6)) + 0.02 * rng.uniform(-1, 1, count))
        exact = polygons.inset_polygon(np.c_[radii * np.cos(t), radii * np.sin(t)], 0.01)
        coarse = polygons.coarsen_concave_runs(exact, 2.5e-4)
        inside, kept = shapely.Polygon(exact), shapely.Polygon(coarse)
        assert kept.is_valid and inside.buffer(1e-12).covers(kept)
        assert shapely.hausdorff_distance(inside.exterior, kept.exterior) <= 2.5e-4 + 1e-12
        assert len(polygons.reflex_vertices(coarse)) <= len(polygons.reflex_vertices(exact))
        coarsened += len(polygons.reflex_vertices(coarse)) < len(polygons.reflex_vertices(exact))
    assert coarsened >= 36                               # not the outline given back (its fallback) for most

"""Footprint polygons (``scenes.polygons``): validation errors name the vertex; the convex decomposition's union is
the footprint, checked against shapely's area and point-in-polygon on random points."""

import numpy as np
import pytest
import shapely

from mjx_push.scenes import objects, polygons

#: Areas of the parts against the footprint's (relative): float64 sums of the same shoelace terms.
AREA_RTOL = 1e-9
T_BLOCK = [(0, -100), (50, -100), (50, -25), (200, -25), (200, 25), (50, 25), (50, 100), (0, 100)]
L_SHAPE = [(0, 0), (80, 0), (80, 30), (30, 30), (30, 100), (0, 100)]
U_SHAPE = [(0, 0), (90, 0), (90, 80), (65, 80), (65, 25), (25, 25), (25, 80), (0, 80)]


def random_simple_polygon(rng, n):
    """A random star-shaped (so simple) polygon of ``n`` vertices, counter-clockwise, usually non-convex."""
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    r = rng.uniform(20, 100, n)
    return np.column_stack([r * np.cos(ang), r * np.sin(ang)])


def inside_any(parts, pts):
    """Points inside any convex CCW part (half-plane tests in NumPy)."""
    hit = np.zeros(len(pts), bool)
    for v in parts:
        e = np.roll(v, -1, axis=0) - v
        rel = pts[:, None] - v[None]
        hit |= np.all(e[None, :, 0] * rel[..., 1] - e[None, :, 1] * rel[..., 0] >= 0, axis=1)
    return hit


def check_decomposition(v, parts, rng, n_points=4000):
    poly = shapely.Polygon(v)
    for p in parts:
        assert 3 <= len(p) <= objects.MAX_VERTICES_PER_PART
        turn = np.cross(p - np.roll(p, 1, axis=0), np.roll(p, -1, axis=0) - p)
        assert np.all(turn > 0), "every part strictly convex, counter-clockwise"
        objects.Prism(tuple(map(tuple, p)), 0.0, 10.0)  # the contact model's part accepts it
    area = sum(shapely.Polygon(p).area for p in parts)
    np.testing.assert_allclose(area, poly.area, rtol=AREA_RTOL)  # sum of areas: no overlaps, no gaps ...
    np.testing.assert_allclose(shapely.union_all([shapely.Polygon(p) for p in parts]).area, poly.area, rtol=AREA_RTOL)
    lo, hi = v.min(0), v.max(0)
    pts = rng.uniform(lo, hi, (n_points, 2))
    want = shapely.contains_xy(poly, pts[:, 0], pts[:, 1])
    np.testing.assert_array_equal(inside_any(parts, pts), want)  # ... and the same points inside


@pytest.mark.parametrize("shape, n_parts", [(T_BLOCK, 2), (L_SHAPE, 2), (U_SHAPE, 3)])
def test_letters_split_into_the_fewest_convex_parts(shape, n_parts):
    v = polygons.validate_polygon(shape)
    parts = polygons.convex_parts(v)
    assert len(parts) == n_parts
    check_decomposition(v, parts, np.random.default_rng(0))


def test_random_simple_polygons_decompose_exactly():
    rng = np.random.default_rng(1)
    for n in (5, 8, 13, 30, 60, 120):
        for _ in range(3):
            v = polygons.validate_polygon(random_simple_polygon(rng, n))
            check_decomposition(v, polygons.convex_parts(v), rng)


def test_clockwise_and_collinear_points():
    cw = polygons.validate_polygon(L_SHAPE[::-1])
    assert objects.polygon_area_mm2(cw) > 0
    with_collinear = [(0, 0), (40, 0), (80, 0), (80, 30), (30, 30), (30, 100), (0, 100), (0, 50)]
    v = polygons.validate_polygon(with_collinear)
    parts = polygons.convex_parts(v)
    assert len(parts) == 2
    check_decomposition(v, parts, np.random.default_rng(2))


def test_vertex_limit_splits_big_convex_pieces():
    a = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    v = polygons.validate_polygon(np.column_stack([40 * np.cos(a), 40 * np.sin(a)]))
    parts = polygons.convex_parts(v)
    assert len(parts) == 4  # ceil(62 / 18): the fewest pieces of <= 20 vertices
    check_decomposition(v, parts, np.random.default_rng(3))
    assert len(polygons.convex_parts(v, max_vertices=8)) == 11  # ceil(62 / 6)


@pytest.mark.parametrize(
    "verts, match",
    [
        (
            [(0, 0), (40, 40), (40, 0), (0, 40)],
            r"vertices_mm: the outline crosses itself: edge 2-3 meets edge 0-1; "
            r"first offending vertex 3 \(0, 40\)",
        ),
        (
            [
                (50 * np.cos(np.pi / 2 + 4 * np.pi * k / 5), 50 * np.sin(np.pi / 2 + 4 * np.pi * k / 5))
                for k in range(5)
            ],
            r"crosses itself: .* first offending vertex 3",
        ),
        ([(0, 0), (40, 0), (40, 40), (40, 0), (0, 40)], r"vertex 3 \(40, 0\) repeats vertex 1 \(40, 0\)"),
        (
            [(0, 0), (40, 0), (40, 40), (0, 40), (0, 0)],
            r"vertex 4 \(0, 0\) repeats vertex 0 .*do not close the outline",
        ),
        ([(0, 0), (40, 0), (20, 0), (20, 40)], r"doubles back on itself at vertex 1 \(40, 0\)"),
        ([[(0, 0), (40, 0), (0, 40)], [(5, 5), (10, 5), (5, 10)]], r"holes are not supported"),
        ([(0, 0), (5, 0), (0, 5)], r"area 12.5 mm\^2 is below the minimum 100 mm\^2"),
        ([(0, 0), (5, 0)], r"needs 3 to 256 vertices, got 2"),
        ([(0, 0), (50, float("nan")), (0, 50)], r"vertex 1 is not finite"),
        ("square", r"must be a list of \[x, y\] points"),
    ],
)
def test_bad_polygons_name_the_vertex(verts, match):
    with pytest.raises(ValueError, match=match) as e:
        polygons.validate_polygon(verts)
    assert str(e.value).startswith("vertices_mm: ")


def test_touching_vertex_is_not_simple():
    # vertex 4 lies on edge 0-1: the outline touches itself
    with pytest.raises(ValueError, match="crosses itself: edge 3-4 meets edge 0-1"):
        polygons.validate_polygon([(0, 0), (60, 0), (60, 40), (40, 40), (30, 0), (20, 40), (0, 40)])


def test_true_outlines():
    spec = objects.ObjectSpec("t", polygons.footprint_prisms(T_BLOCK, 0.0, 40.0), 0.3, 0.5)
    (ring,) = polygons.top_view_outlines_mm(spec)
    assert len(ring) == 8  # a T, without the parts' shared edge or collinear junction points
    np.testing.assert_allclose(shapely.Polygon(ring).area, shapely.Polygon(T_BLOCK).area, rtol=AREA_RTOL)
    assert objects.polygon_area_mm2(ring) > 0
    np.testing.assert_array_equal(polygons.footprint_outline_mm(spec), ring)

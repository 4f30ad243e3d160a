"""The shared plane geometry (cabletow_env.geometry) against hand values, and the modules that use it."""

import math

import numpy as np
import pytest

from baselines.duality import halfspaces_from_vertices
from cabletow_env.geometry import box_polygon, convex_hull, polygon_halfplanes, polygons_overlap, wrap_angle
from cabletow_env.scenarios import load_scenario_spec


def test_wrap_angle():
    assert wrap_angle(1.5 * math.pi) == pytest.approx(-0.5 * math.pi)
    assert wrap_angle(-1.5 * math.pi) == pytest.approx(0.5 * math.pi)
    assert wrap_angle(math.pi) == pytest.approx(-math.pi)  # [-pi, pi)
    assert wrap_angle(7.0) == pytest.approx(7.0 - 2 * math.pi)
    assert isinstance(wrap_angle(0.3), float)
    np.testing.assert_allclose(wrap_angle(np.array([0.0, 2 * math.pi + 0.1, -0.1])), [0.0, 0.1, -0.1], atol=1e-12)


def test_box_polygon_corners_by_hand():
    # 0.5 x 0.3 box at (1, 2) turned 90 deg: its front-left corner (0.25, 0.15) goes to (-0.15, 0.25)
    got = box_polygon(1.0, 2.0, math.pi / 2, 0.5, 0.3)
    np.testing.assert_allclose(got, [[0.85, 2.25], [0.85, 1.75], [1.15, 1.75], [1.15, 2.25]], atol=1e-12)
    np.testing.assert_allclose(box_polygon(0, 0, 0, 2, 1), [[1, 0.5], [-1, 0.5], [-1, -0.5], [1, -0.5]])


def test_scenario_boxes_keep_their_vertex_order():
    """narrow_gap's upper wall piece, box centre (4, 2.9), size (0.4, 3.2): from its lower-right corner on."""
    upper = load_scenario_spec("narrow_gap").obstacles[0]
    np.testing.assert_allclose(upper, [[4.2, 1.3], [4.2, 4.5], [3.8, 4.5], [3.8, 1.3]], atol=1e-12)
    rotated = load_scenario_spec({"name": "t", "bounds": [-5, -5, 5, 5], "start": {"x": 0, "y": 0},
                                  "goal": {"x": 4, "y": 0},
                                  "obstacles": [{"box": {"center": [0, 3], "size": [2, 1], "angle": 90}}]})
    np.testing.assert_allclose(rotated.obstacles[0], [[0.5, 4.0], [-0.5, 4.0], [-0.5, 2.0], [0.5, 2.0]], atol=1e-12)


def test_halfplanes_of_a_box_and_the_checked_variant_agree():
    sq = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]])
    A, b = polygon_halfplanes(sq)
    np.testing.assert_allclose(A, [[0, -1], [1, 0], [0, 1], [-1, 0]], atol=1e-12)
    np.testing.assert_allclose(b, [0, 2, 1, 0], atol=1e-12)
    A2, b2 = halfspaces_from_vertices(sq)
    np.testing.assert_array_equal(A, A2)
    np.testing.assert_array_equal(b, b2)
    with pytest.raises(ValueError, match="anticlockwise"):
        halfspaces_from_vertices(sq[::-1])
    # a degenerate hull (two points) still gives its two normals
    assert polygon_halfplanes(np.array([[0.0, 0.0], [1.0, 0.0]]))[0].shape == (2, 2)


def test_hull_and_overlap():
    hull = convex_hull(np.array([[0, 0], [2, 0], [1, 0], [2, 2], [0, 2], [1, 1]]))
    np.testing.assert_allclose(hull, [[0, 0], [2, 0], [2, 2], [0, 2]])  # collinear (1, 0), inner (1, 1) dropped
    a = box_polygon(0, 0, 0, 2, 2)
    assert polygons_overlap(a, box_polygon(1.9, 0, 0, 2, 2))
    assert not polygons_overlap(a, box_polygon(2.0, 0, 0, 2, 2))  # touching
    assert not polygons_overlap(a, box_polygon(2.2, 0, math.pi / 4, 1, 1))  # corner at 2.2 - 0.707 = 1.49 > 1

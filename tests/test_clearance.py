"""Clearance over many obstacles: the nearest-obstacle selection returns the exact minimum (hand geometry)."""

import math

import numpy as np
import pytest

from cabletow_env.geometry import Clearance


def square(cx, cy, h):
    return np.array([[cx - h, cy - h], [cx + h, cy - h], [cx + h, cy + h], [cx - h, cy + h]])


def test_nearest_obstacle_ranked_late_by_its_bound_is_still_found():
    # ten thin walls (20 m x 0.2 m) tangent to a circle: inner faces 10.4 m from the origin, so the
    # 0.5 m body at the origin is at least 10.4 - 0.25 * sqrt(2) = 10.05 m from each; their
    # circumscribed circles (radius about 10) reach within 0.15 m of it, ranking them first.
    walls = []
    for j in range(10):
        phi = 2 * math.pi * j / 10
        u, v = np.array([math.cos(phi), math.sin(phi)]), np.array([-math.sin(phi), math.cos(phi)])
        c = 10.5 * u
        walls.append(np.array([c - 0.1 * u - 10 * v, c + 0.1 * u - 10 * v, c + 0.1 * u + 10 * v, c - 0.1 * u + 10 * v]))
    small = square(2.0, 0.0, 0.1)  # spans x 1.9..2.1: 1.9 - 0.25 = 1.65 m from the body's right face
    cl = Clearance(walls + [small], [(0.25, 0.25)])
    assert cl.team(np.array([[0.0, 0.0, 0.0]])) == pytest.approx(1.65, abs=1e-12)
    cl = Clearance(walls, [(0.25, 0.25)])
    # without the small box: the body's corner reaches 0.25 (|cos phi| + |sin phi|) toward a wall at phi,
    # most at phi = 36 degrees (0.25 * 1.397), so the walls at 36, 144, 216, 324 degrees are nearest
    phi = math.radians(36)
    assert cl.team(np.array([[0.0, 0.0, 0.0]])) == pytest.approx(10.4 - 0.25 * (math.cos(phi) + math.sin(phi)), abs=1e-9)


def test_one_near_box_among_two_thousand_far_ones():
    far = [square(100.0 + 2 * (i % 50), 100.0 + 2 * (i // 50), 0.2) for i in range(2000)]
    near = np.array([[3.0, -1.0], [4.0, -1.0], [4.0, 1.0], [3.0, 1.0]])
    cl = Clearance(far + [near], [(0.25, 0.25), (0.25, 0.15)])
    # load (0.5 m box) at x = 2: right face 2.25, 0.75 m from the box; the robot (0.5 x 0.3) far behind
    st = np.array([[2.0, 0.0, 0.0], [-5.0, 0.0, 0.0]])
    assert cl.team(st) == pytest.approx(0.75, abs=1e-12)
    # the robot at x = 2.5, heading 90 degrees: its long side along y, faces at x 2.35..2.65 -> 0.35 m
    st = np.array([[-5.0, 0.0, 0.0], [2.5, 0.0, math.pi / 2]])
    assert cl.team(st) == pytest.approx(0.35, abs=1e-12)



def test_a_team_that_moved_is_measured_from_its_new_place():
    """Twenty 0.2 m squares in a row, centres (5 j, 2), lower faces y = 1.9 (more than the FIRST_K = 8 measured
    first).  The 0.5 m body at (0, 0) is below square 0: 1.9 - 0.25 = 1.65 m.  Moved to (50, 0) it is below
    square 10, again 1.65 m; the squares near its old place are farther than 14.65 m (square 7 ends at x = 35.1,
    the body's corner is at x = 49.75), so ranking the obstacles by the old place's bounds would miss square 10."""
    row = [square(5.0 * j, 2.0, 0.1) for j in range(20)]
    cl = Clearance(row, [(0.25, 0.25)])
    assert cl.team(np.array([[0.0, 0.0, 0.0]])) == pytest.approx(1.65, abs=1e-12)
    assert cl.team(np.array([[50.0, 0.0, 0.0]])) == pytest.approx(1.65, abs=1e-12)
    assert cl.body(np.array([[95.0, 0.5, 0.0]]), 0) == pytest.approx(1.15, abs=1e-12)  # square 19: 1.9 - 0.75

def test_obstacle_vertex_to_team_edge():
    # a triangle pointing at the body's flat face: its apex (0.5, 0) is 0.25 m from the face x = 0.25
    tri = np.array([[0.5, 0.0], [1.5, -0.5], [1.5, 0.5]])
    cl = Clearance([tri], [(0.25, 0.25)])
    assert cl.team(np.array([[0.0, 0.0, 0.0]])) == pytest.approx(0.25, abs=1e-12)


def test_lidar_culls_far_edges_without_changing_ranges():
    from cabletow_env.lidar import Lidar

    def rect(x0, y0, x1, y1):
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)

    near = [rect(3.0, -0.2, 3.4, 0.2),     # ray 0 (east) meets its face x = 3.0
            rect(-0.2, 5.5, 0.2, 5.9),     # ray 1 (north) meets y = 5.5, just inside the 6 m range
            rect(-6.5, -0.2, -6.1, 0.2)]   # ray 2 (west): face at 6.1 m, beyond the range
    far = [square(100.0 + 2 * (i % 50), 100.0 + 2 * (i // 50), 0.2) for i in range(2000)]
    # load parked far away; robot 0 at the origin facing east; 4 rays at 0, 90, 180, 270 degrees
    st = np.array([[-30.0, -30.0, 0.0], [0.0, 0.0, 0.0]])
    for polys in (near, near + far):
        lid = Lidar(1, 4, 6.0, polys, (0.25, 0.15), (0.25, 0.25))
        np.testing.assert_allclose(lid.scan(st)[0], [3.0, 5.5, 6.0, 6.0], atol=1e-5)
    lid = Lidar(1, 4, 6.0, near + far, (0.25, 0.15), (0.25, 0.25))
    # edges 0-11 are the three near boxes (gathered within the 6 m range plus the 1 m reuse margin);
    # none of the far boxes (edges 12 on) is kept
    assert set(lid._near_static(st[1:, :2]).tolist()) == set(range(12))
    # the robot moves 0.5 m west, inside the reuse margin: the west box (face x = -6.1) is now 5.6 m away,
    # and the north ray at x = -0.5 passes beside the north box (x -0.2..0.2)
    st2 = np.array([[-30.0, -30.0, 0.0], [-0.5, 0.0, 0.0]])
    np.testing.assert_allclose(lid.scan(st2)[0], [3.5, 6.0, 5.6, 6.0], atol=1e-5)
    # 20 m north-east, beyond the margin: the near set is gathered again (nothing there: all rays at range)
    st3 = np.array([[-30.0, -30.0, 0.0], [20.0, 20.0, 0.0]])
    np.testing.assert_allclose(lid.scan(st3)[0], [6.0] * 4, atol=1e-5)
    assert len(lid._near_static(st3[1:, :2])) == 0
    # and back: the east box is found again (face x = 3 from x = 1: 2 m)
    np.testing.assert_allclose(lid.scan(np.array([[-30.0, -30.0, 0.0], [1.0, 0.0, 0.0]]))[0][0], 2.0, atol=1e-5)

"""The shared plane geometry (cabletow_env.geometry) against hand values, and the modules that use it."""

import math

import numpy as np
import pytest

from baselines.duality import halfspaces_from_vertices
from cabletow_env.geometry import box_polygon, convex_hull, polygon_halfplanes, polygons_overlap, wrap_angle
from cabletow_env.scenarios import load_scenario_spec
from placed import placed_env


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


# Cable geometry by hand: a load at (1, 2) turned 90 deg (cos 0, sin 1), attachment (0.25, 0.1) in the load frame,
# so the attachment is at (1 - 0.1, 2 + 0.25) = (0.9, 2.25); a robot 1 m "north" of it, at (0.9, 3.25), has a cable
# of length 1 pointing along +y (world angle pi/2), i.e. -alpha from the attachment's outward direction, which in
# the world points along pi/2 + alpha with alpha = atan2(0.1, 0.25) = 0.380506 rad.
_LOAD, _ATT, _ROBOT = (1.0, 2.0, math.pi / 2), (0.25, 0.1), (0.9, 3.25)
_ALPHA = math.atan2(0.1, 0.25)


def test_attachment_world_by_hand_for_floats_arrays_and_casadi():
    import casadi as ca

    from cabletow_env.geometry import attachment_world

    x, y, th = _LOAD
    got = attachment_world(x, y, math.cos(th), math.sin(th), *_ATT)
    np.testing.assert_allclose(got, (0.9, 2.25), atol=1e-12)
    # arrays broadcast: the same load with two attachments, and heading 0 (no rotation)
    gx, gy = attachment_world(x, y, np.array([0.0, 1.0]), np.array([1.0, 0.0]), np.array([0.25, -0.25]), 0.1)
    np.testing.assert_allclose(gx, [0.9, 0.75], atol=1e-12)
    np.testing.assert_allclose(gy, [2.25, 2.1], atol=1e-12)
    sym = ca.SX.sym("q", 3)
    fn = ca.Function("att", [sym], [ca.vertcat(*attachment_world(sym[0], sym[1], ca.cos(sym[2]), ca.sin(sym[2]), *_ATT))])
    np.testing.assert_allclose(np.asarray(fn(_LOAD)).ravel(), (0.9, 2.25), atol=1e-12)


def test_cable_length_and_angle_by_hand():
    from cabletow_env.geometry import cable_length_angle

    length, ang = cable_length_angle(0.0, 1.0, _LOAD[2], _ALPHA)
    assert length == pytest.approx(1.0) and ang == pytest.approx(-_ALPHA)
    # a cable straight out of the attachment has angle 0; one turned a full turn further wraps back to 0
    out = _LOAD[2] + _ALPHA
    length, ang = cable_length_angle(np.array([2 * math.cos(out)]), np.array([2 * math.sin(out)]),
                                     _LOAD[2] + 2 * math.pi, _ALPHA)
    np.testing.assert_allclose(length, [2.0])
    np.testing.assert_allclose(ang, [0.0], atol=1e-12)


def _one_robot_nlp():
    from baselines.centralized import CentralizedConfig, CentralNLP
    from cabletow_env.params import PhysicalParams

    cfg = CentralizedConfig(parallel=False, horizon=4, dt=0.3, max_obstacles=1)
    return CentralNLP(PhysicalParams(n_robots=1, attachments=(_ATT,)), cfg)


def test_the_planners_cable_rows_use_the_hand_geometry():
    """The NLP's l_i^2 row at knot 0 (the CasADi model) and CentralNLP.unpack (the numeric readout of a plan) give
    the hand numbers above; with the robot moved to (2.9, 2.25), 2 m along +x, l^2 = 4."""
    nlp = _one_robot_nlp()
    w = np.zeros(nlp.nw)
    w[0:3] = _LOAD
    w[6:8] = _ROBOT
    p = np.zeros(nlp.npar)
    g = np.asarray(nlp.eval_fn(w, p)[1]).ravel()
    assert g[nlp.len_rows[0, 0]] == pytest.approx(1.0, abs=1e-12)
    plan = nlp.unpack(w)
    np.testing.assert_allclose(plan["attach"][0, 0], (0.9, 2.25), atol=1e-12)
    assert plan["cable_length"][0, 0] == pytest.approx(1.0)
    assert plan["cable_angle"][0, 0] == pytest.approx(-_ALPHA)
    w[6:8] = (2.9, 2.25)
    g = np.asarray(nlp.eval_fn(w, p)[1]).ravel()
    assert g[nlp.len_rows[0, 0]] == pytest.approx(4.0, abs=1e-12)


def test_simulator_and_planner_agree_on_the_cable_geometry():
    """World.cable_geometry (the env's readout) and the planner's unpack on the same placed state."""
    from cabletow_env.params import PhysicalParams
    from cabletow_env.physics import World

    prm = PhysicalParams(n_robots=1, attachments=(_ATT,))
    world = World(prm, (-10, -10, 10, 10), [], _LOAD, np.array([[*_ROBOT, 0.0]]))
    state = np.zeros((2, 6))
    state[0, :3], state[1, :2] = _LOAD, _ROBOT
    att, length, ang = world.cable_geometry(state)
    np.testing.assert_allclose(att, [[0.9, 2.25]], atol=1e-12)
    np.testing.assert_allclose(length, [1.0])
    np.testing.assert_allclose(ang, [-_ALPHA])
    nlp = _one_robot_nlp()
    w = np.zeros(nlp.nw)
    w[0:3], w[6:8] = _LOAD, _ROBOT
    plan = nlp.unpack(w)
    np.testing.assert_allclose(plan["attach"][0], att, atol=1e-12)
    np.testing.assert_allclose(plan["cable_angle"][0], ang, atol=1e-12)


def test_snapshot_corners_of_a_long_load_and_a_robot_turned_a_quarter_turn():
    """A 0.8 x 0.4 m load (width along its x axis) at the origin with heading 90 degrees and one robot
    (0.5 m long along its heading, 0.3 m wide) at 0.98 l0 out from the front attachment (0.4, 0).

    Turning a load-frame point (u, v) by 90 degrees gives (-v, u).  Load corners, anticlockwise from the front-left
    (0.4, 0.2): (-0.2, 0.4), (-0.2, -0.4), (0.2, -0.4), (0.2, 0.4).  The front attachment is at (0, 0.4) in the
    world, so the robot sits at (0, 0.4 + 0.98) = (0, 1.38) facing +y; its corners, from the front-left (0.25, 0.15):
    (-0.15, 1.63), (-0.15, 1.13), (0.15, 1.13), (0.15, 1.63).  With length and width swapped the load would be 0.4 m
    along +y and the robot 0.3 m."""
    env = placed_env(n=1, start=(0.0, 0.0, 90.0), physics={"load": {"width": 0.8, "height": 0.4}})
    env.reset(seed=0)
    snap = env.unwrapped.snapshot()
    np.testing.assert_allclose([snap.robots[0].x, snap.robots[0].y, snap.robots[0].theta], [0.0, 1.38, math.pi / 2],
                               atol=1e-9)
    np.testing.assert_allclose(snap.load_corners(), [[-0.2, 0.4], [-0.2, -0.4], [0.2, -0.4], [0.2, 0.4]], atol=1e-9)
    np.testing.assert_allclose(snap.robot_corners(0), [[-0.15, 1.63], [-0.15, 1.13], [0.15, 1.13], [0.15, 1.63]],
                               atol=1e-9)


def test_convex_hull_by_hand_sorted_distinct_anticlockwise():
    """The square (0, 0), (2, 0), (2, 2), (0, 2) given with a repeated corner, the midpoint (1, 0) of an edge
    and the interior point (1, 1): the hull is the four corners, anticlockwise from the lowest x (then y).
    Two distinct points (one of them given twice) come back as they are, sorted and without the repeat; one
    point given twice comes back once."""
    pts = np.array([[2, 2], [1, 1], [0, 2], [2, 0], [1, 0], [2, 2], [0, 0]], float)
    np.testing.assert_array_equal(convex_hull(pts), [[0, 0], [2, 0], [2, 2], [0, 2]])
    np.testing.assert_array_equal(convex_hull(np.array([[1, 1], [0, 3], [1, 1]], float)), [[0, 3], [1, 1]])
    np.testing.assert_array_equal(convex_hull(np.array([[1, 1], [1, 1]], float)), [[1, 1]])

"""Duality-based distance (eq. 11) and the independent polygon distance, against hand-computed numbers."""

import casadi as ca
import numpy as np
import pytest

from baselines.duality import (
    add_separation,
    add_vertex_separation,
    halfspaces_from_vertices,
    hform_from_vertices,
    initial_duals,
    polygon_distance,
    separation_hform,
    separation_vertices,
    transform_hform,
)


def box(cx, cy, w, h):
    return np.array([[cx + w / 2, cy + h / 2], [cx - w / 2, cy + h / 2], [cx - w / 2, cy - h / 2], [cx + w / 2, cy - h / 2]])


IPOPT = ({"print_time": False}, {"print_level": 0, "sb": "yes"})


def test_halfspaces_unit_box():
    A, b = halfspaces_from_vertices(box(0, 0, 2, 4))
    # edges anticlockwise from (1,2): top (+y), left (-x), bottom (-y), right (+x)
    np.testing.assert_allclose(A, [[0, 1], [-1, 0], [0, -1], [1, 0]], atol=1e-12)
    np.testing.assert_allclose(b, [2, 1, 2, 1], atol=1e-12)


@pytest.mark.parametrize(
    "bad, word",
    [(box(0, 0, 1, 1)[::-1], "anticlockwise"), (np.array([[0, 0], [1, 0]]), "shape"),
     (np.array([[0, 0], [2, 0], [1, 0.1], [1, 1], [0, 1]]), "convex")],
)
def test_halfspaces_rejects_bad_polygons(bad, word):
    with pytest.raises(ValueError, match=word):
        halfspaces_from_vertices(bad)


def test_polygon_distance_hand_numbers():
    # face to face: unit box at origin, box spanning x in [2.5, 3.5]: gap 2.0
    assert polygon_distance(box(0, 0, 1, 1), box(3, 0.5, 1, 2)) == pytest.approx(2.0)
    # corner to corner: (0.5, 0.5) to (1.5, 1.5): sqrt(2)
    assert polygon_distance(box(0, 0, 1, 1), box(2, 2, 1, 1)) == pytest.approx(np.sqrt(2))
    # overlapping and containing
    assert polygon_distance(box(0, 0, 1, 1), box(0.8, 0, 1, 1)) == 0.0
    assert polygon_distance(box(0, 0, 4, 4), box(0, 0, 1, 1)) == 0.0
    # a point and a segment: point (0, 3) to segment x in [-1, 1] at y = 0 -> 3; to box top at y=0.5 -> 2.5
    assert polygon_distance([[0, 3]], [[-1, 0], [1, 0]]) == pytest.approx(3.0)
    assert polygon_distance([[0, 3]], box(0, 0, 1, 1)) == pytest.approx(2.5)
    # crossing segments
    assert polygon_distance([[-1, 0], [1, 0]], [[0, -1], [0, 1]]) == 0.0
    # rotated square (diamond with vertex at (1, 0)) vs box whose left face is x = 3: 2
    diamond = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]])
    assert polygon_distance(diamond, box(4, 0, 2, 2)) == pytest.approx(2.0)


def _max_dual_distance_hform(P, Q):
    opti = ca.Opti()
    G, g = hform_from_vertices(P)
    A, b = halfspaces_from_vertices(Q)
    lam, nu = opti.variable(len(b)), opti.variable(len(g))
    opti.subject_to(lam >= 0)
    opti.subject_to(nu >= 0)
    dist, bal, norm = separation_hform(G, g, A, b, lam, nu, 0.0, 0.0)
    opti.subject_to(bal[0] == 0)
    opti.subject_to(norm[0] <= 0)
    opti.minimize(-dist[0])
    opti.solver("ipopt", *IPOPT)
    return -float(opti.solve().value(opti.f))


def _max_dual_distance_vertices(P, Q):
    opti = ca.Opti()
    A, b = halfspaces_from_vertices(Q)
    lam, t = opti.variable(len(b)), opti.variable()
    opti.subject_to(lam >= 0)
    margins, norm = separation_vertices(P, A, b, lam, 0.0, 0.0)
    opti.subject_to(margins[0] >= t)
    opti.subject_to(norm[0] <= 0)
    opti.minimize(-t)
    opti.solver("ipopt", *IPOPT)
    return float(opti.solve().value(t))


@pytest.mark.parametrize(
    "P, Q, dist",
    [(box(0, 0, 1, 1), box(3, 0.5, 1, 2), 2.0), (box(0, 0, 1, 1), box(2, 2, 1, 1), np.sqrt(2)),
     (np.array([[1.0, 0], [0, 1], [-1, 0], [0, -1]]), box(4, 0, 2, 2), 2.0)],
)
def test_dual_distance_matches_hand_numbers(P, Q, dist):
    assert _max_dual_distance_hform(P, Q) == pytest.approx(dist, abs=1e-5)
    assert _max_dual_distance_vertices(P, Q) == pytest.approx(dist, abs=1e-5)
    # the vertex form also works for a segment ego (two vertices): segment x=0.5, y in [-0.5,0.5] -> gap 2
    if dist == 2.0 and P.shape[0] == 4 and P[0, 0] == 0.5:
        assert _max_dual_distance_vertices(P[[0, 3]], Q) == pytest.approx(2.0, abs=1e-5)


def test_initial_duals_are_feasible():
    P, Q = box(0, 0, 1, 1), box(3, 0.5, 1, 2)
    A, b = halfspaces_from_vertices(Q)
    G, g = halfspaces_from_vertices(P)
    lam, nu, lb = initial_duals(A, b, P, G)
    assert lb == pytest.approx(2.0)
    np.testing.assert_allclose(G.T @ nu + A.T @ lam, 0.0, atol=1e-12)
    assert np.all(lam >= 0) and np.all(nu >= 0)
    assert -g @ nu - b @ lam == pytest.approx(2.0)


def test_opti_front_ends_keep_clearance():
    """A box pulled towards an obstacle stops at distance d (minus the tiny penalised slack)."""
    A, b = halfspaces_from_vertices(box(3, 0.5, 1, 2))
    for form in ("hform", "vertices"):
        opti = ca.Opti()
        p, th = opti.variable(2), opti.variable()
        R = ca.vertcat(ca.horzcat(ca.cos(th), -ca.sin(th)), ca.horzcat(ca.sin(th), ca.cos(th)))
        if form == "hform":
            G, g = transform_hform(*hform_from_vertices(box(0, 0, 1, 1)), R, p)
            sep = add_separation(opti, G, g, A, b, 0.2)
        else:
            V = ca.mtimes(ca.DM(box(0, 0, 1, 1)), R.T) + ca.repmat(p.T, 4, 1)
            sep = add_vertex_separation(opti, V, A, b, 0.2)
        opti.minimize(ca.sumsqr(p - np.array([3.0, 0.5])) + 1e5 * sep.eps**2)
        opti.solver("ipopt", *IPOPT)
        sol = opti.solve()
        c, s = np.cos(sol.value(th)), np.sin(sol.value(th))
        V = box(0, 0, 1, 1) @ np.array([[c, -s], [s, c]]).T + sol.value(p)
        assert polygon_distance(V, box(3, 0.5, 1, 2)) == pytest.approx(0.2, abs=1e-3)
        # without the obstacle it would sit on the goal; it must stay >= 0.5 + 0.5 + 0.2 away (left face)
        assert np.linalg.norm(sol.value(p) - [3.0, 0.5]) >= 1.2 - 1e-3


def test_polygon_distance_is_zero_for_a_polygon_inside_the_other_either_way_round():
    """A unit box inside a 4 x 4 box: no edge of one meets an edge of the other (their edges are 1.5 m
    apart), yet they intersect, so the distance is 0 whichever is given first; a point inside a box too."""
    assert polygon_distance(box(0, 0, 4, 4), box(0, 0, 1, 1)) == 0.0
    assert polygon_distance(box(0, 0, 1, 1), box(0, 0, 4, 4)) == 0.0
    assert polygon_distance([[0.2, -0.3]], box(0, 0, 1, 1)) == 0.0  # the expert's load-centre query
    assert polygon_distance(box(0, 0, 1, 1), [[0.2, -0.3]]) == 0.0


def test_numpy_transform_hform_rotates_and_translates_the_faces():
    """The 2 x 1 box's local faces (rows (e_y, -e_x) of its anticlockwise edges): (0, 2), (-1, 0), (0, -2),
    (1, 0), each with offset 1.  Turned by +90 deg (R = [[0, -1], [1, 0]]) and moved to t = (2, 1): rows
    R n = (-2, 0), (0, -1), (2, 0), (0, 1), offsets 1 + (R n) . t = -3, 0, 5, 2, i.e. x >= 1.5, y >= 0,
    x <= 2.5, y <= 2: the box 1 m wide and 2 m tall centred on (2, 1)."""
    G, g = hform_from_vertices(box(0, 0, 2, 1))
    R = np.array([[0.0, -1.0], [1.0, 0.0]])
    Gw, gw = transform_hform(G, g, R, np.array([2.0, 1.0]))
    np.testing.assert_allclose(Gw, [[-2, 0], [0, -1], [2, 0], [0, 1]], atol=1e-12)
    np.testing.assert_allclose(gw, [-3, 0, 5, 2], atol=1e-12)


def test_hform_from_vertices_by_hand_numeric_and_casadi():
    """The 2 x 4 box's vertices anticlockwise from (1, 2): edges e = (-2, 0), (0, -4), (2, 0), (0, 4); rows
    (e_y, -e_x) = (0, 2), (-4, 0), (0, -2), (4, 0), offsets n . v_j = 4 each: y <= 2, x >= -1, y >= -2, x <= 1.
    The CasADi branch (symbolic vertices, the planners' decision variables) must give the same faces."""
    G, g = hform_from_vertices(box(0, 0, 2, 4))
    np.testing.assert_allclose(G, [[0, 2], [-4, 0], [0, -2], [4, 0]], atol=1e-12)
    np.testing.assert_allclose(g, [4, 4, 4, 4], atol=1e-12)
    Gc, gc = hform_from_vertices(ca.DM(box(0, 0, 2, 4)))
    np.testing.assert_allclose(np.array(Gc), [[0, 2], [-4, 0], [0, -2], [4, 0]], atol=1e-12)
    np.testing.assert_allclose(np.array(gc).ravel(), [4, 4, 4, 4], atol=1e-12)


@pytest.mark.parametrize("signed", [False, True])
def test_the_signed_vertex_form_measures_a_penetration(signed):
    """Robot box x in [-0.25, 0.25], y in [-0.15, 0.15] (faces +x, +y, -x, -y); margin d = 0.1.

    Obstacle x in [0.20, 0.60], y in [-0.1, 0.1]: it overlaps the robot by 0.05 m along x (0.25 along y), so
    its signed distance is -0.05 and the least slack is d + 0.05 = 0.15 with ||A^T lam|| = 1. With
    ||A^T lam|| <= 1, lam = 0 gives 0 >= d - eps for any overlap: the least slack is d = 0.1, whatever the
    depth. Separated by 0.2 m (x in [0.45, 0.8]), both forms need no slack."""
    A = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    b = np.array([0.25, 0.15, 0.25, 0.15])
    for (x0, x1), want in (((0.20, 0.60), 0.15 if signed else 0.10), ((0.45, 0.80), 0.0)):
        V = box((x0 + x1) / 2, 0.0, x1 - x0, 0.2)
        lam, eps = ca.SX.sym("lam", 4), ca.SX.sym("eps")
        rows = separation_vertices(V, A, b, lam, eps, 0.1, signed=signed)
        g = ca.vertcat(*[r[0] for r in rows])
        lbg = np.concatenate([np.full(r[0].shape[0], r[1]) for r in rows])
        ubg = np.concatenate([np.full(r[0].shape[0], r[2]) for r in rows])
        s = ca.nlpsol("s", "ipopt", {"x": ca.vertcat(lam, eps), "f": eps, "g": g}, {**IPOPT[0], "ipopt": IPOPT[1]})
        sol = s(x0=[1.0, 0.0, 0.0, 0.0, 0.5], lbx=0.0, ubx=ca.inf, lbg=lbg, ubg=ubg)
        assert s.stats()["success"]
        assert float(sol["x"][4]) == pytest.approx(want, abs=1e-6)

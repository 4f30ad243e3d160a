"""Duality-based collision avoidance between convex polygons (Zhang, Liniger & Borrelli 2020; paper eq. 11).

The distance between an ego polygon ``E = {y : G y <= g}`` and an obstacle
``O = {y : A y <= b}`` is the optimum of the dual problem

    dist(E, O) = max  -g^T nu - b^T lam   s.t.  G^T nu + A^T lam = 0,  ||A^T lam||_2 <= 1,  lam, nu >= 0.

So ``dist(E, O) >= d`` holds iff dual variables exist with ``-g^T nu - b^T lam >= d``;
a slack ``eps >= 0`` softens it to ``>= d - eps`` and the caller adds ``K * eps**2``
to its cost.  ``||A^T lam||^2 <= 1`` is used (squared: smooth).  Neither ``G`` nor
``A`` needs unit rows: scaling a row of (G, g) or (A, b) only rescales its dual
variable, and the norm constraint bounds the separating direction ``A^T lam``.

When the ego polygon is given by its vertices ``V`` (k, 2) rather than its
faces, the equivalent *vertex form* needs no ``nu`` and no vertex ordering:

    dist(conv V, O) = max_{lam >= 0, ||A^T lam|| <= 1}  min_j (A v_j - b)^T lam,

so ``dist >= d - eps`` iff ``(A v_j - b)^T lam >= d - eps`` for every vertex j.
It is exact for points (k = 1), segments (k = 2) and polygons, and cannot
be fooled by a triangle whose vertices (decision variables) flip orientation
(the H-form of a flipped triangle is the empty set, whose "distance" is
infinite).  The centralized planner uses it for the robot-team triangles.

API (stable; the decentralized planner uses it too)
---------------------------------------------------
numpy helpers
    ``halfspaces_from_vertices(V) -> (A, b)``   unit outward normals of a convex anticlockwise polygon.
    ``polygon_distance(P, Q) -> float``          exact Euclidean distance of two convex vertex sets (0 if they meet);
                                                 independent of any solver, for checking solutions.
    ``initial_duals(A, b, V, G=None) -> (lam, nu, dist_lb)``  a feasible dual guess (one obstacle face).
symbolic helpers (CasADi SX/MX or numpy)
    ``hform_from_vertices(V) -> (G, g)``        un-normalised outward faces of an anticlockwise polygon.
    ``transform_hform(G, g, R, t) -> (G, g)``   faces of the polygon ``R y + t`` from local faces.
    ``separation_hform(G, g, A, b, lam, nu, eps, d)``     -> list of ``(expr, lb, ub)`` constraints.
    ``separation_vertices(V, A, b, lam, eps, d)``         -> list of ``(expr, lb, ub)`` constraints.
``casadi.Opti`` front ends (add the dual variables with their sign constraints and the rows above)
    ``add_separation(opti, G, g, A, b, d) -> Separation``            H-form ego polygon.
    ``add_vertex_separation(opti, V, A, b, d) -> Separation``        vertex-form ego polygon.
    ``Separation`` holds ``lam``, ``nu`` (None for the vertex form) and ``eps``; add ``K * sumsqr(sep.eps)``.

Example::

    opti = ca.Opti(); p = opti.variable(2)
    G, g = transform_hform(*hform_from_vertices(box_local), rot(theta), p)
    A, b = halfspaces_from_vertices(obstacle)
    sep = add_separation(opti, G, g, A, b, d=0.2)
    opti.minimize(... + 1e3 * sep.eps**2)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from cabletow_env.geometry import polygon_halfplanes

__all__ = [
    "Separation",
    "halfspaces_from_vertices",
    "polygon_distance",
    "initial_duals",
    "hform_from_vertices",
    "transform_hform",
    "separation_hform",
    "separation_vertices",
    "add_separation",
    "add_vertex_separation",
    "signed_area",
]


# ----------------------------------------------------------------------------- numpy geometry


def _as_vertices(V: Any, name: str = "V", min_vertices: int = 1) -> np.ndarray:
    arr = np.asarray(V, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < min_vertices:
        raise ValueError(f"{name} must be an array of shape (k, 2) with k >= {min_vertices}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must hold finite numbers")
    return arr


def signed_area(V: Any) -> float:
    """Shoelace area of a polygon, positive when its vertices run anticlockwise."""
    P = _as_vertices(V)
    x, y = P[:, 0], P[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def halfspaces_from_vertices(V: Any, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Unit outward normals ``A`` (k, 2) and offsets ``b`` (k,) with ``polygon = {y : A y <= b}``.

    ``V`` must be a convex polygon with its vertices anticlockwise (no repeated
    vertex); anything else raises ``ValueError`` saying what is wrong.
    """
    P = _as_vertices(V, min_vertices=3)
    if signed_area(P) <= tol:
        raise ValueError("polygon vertices must be anticlockwise with positive area (got clockwise or degenerate)")
    E = np.roll(P, -1, axis=0) - P
    lengths = np.linalg.norm(E, axis=1)
    if np.any(lengths <= tol):
        raise ValueError("polygon has a repeated vertex (zero-length edge)")
    cross = E[:, 0] * np.roll(E, -1, axis=0)[:, 1] - E[:, 1] * np.roll(E, -1, axis=0)[:, 0]
    if np.any(cross < -tol * lengths * np.roll(lengths, -1)):
        raise ValueError("polygon must be convex (found a clockwise turn)")
    return polygon_halfplanes(P)


def _point_segment_distance(p: np.ndarray, a: np.ndarray, c: np.ndarray) -> float:
    ac = c - a
    denom = float(ac @ ac)
    t = 0.0 if denom <= 0.0 else float(np.clip((p - a) @ ac / denom, 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ac)))


def _segments_intersect(p1, p2, q1, q2) -> bool:
    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    if ((d1 > 0 > d2) or (d1 < 0 < d2)) and ((d3 > 0 > d4) or (d3 < 0 < d4)):
        return True
    # Touching / collinear cases are covered by the point-segment distances being 0.
    return False


def _segment_distance(p1, p2, q1, q2) -> float:
    if _segments_intersect(p1, p2, q1, q2):
        return 0.0
    return min(
        _point_segment_distance(p1, q1, q2),
        _point_segment_distance(p2, q1, q2),
        _point_segment_distance(q1, p1, p2),
        _point_segment_distance(q2, p1, p2),
    )


def _inside_convex(p: np.ndarray, P: np.ndarray) -> bool:
    """Is point p in the convex hull of the ordered convex polygon P (either orientation, k >= 3)?"""
    E = np.roll(P, -1, axis=0) - P
    R = p - P
    cr = E[:, 0] * R[:, 1] - E[:, 1] * R[:, 0]
    return bool(np.all(cr >= -1e-12) or np.all(cr <= 1e-12))


def polygon_distance(P: Any, Q: Any) -> float:
    """Exact Euclidean distance between two convex polygons given by ordered vertices (0 if they intersect).

    Points (k = 1) and segments (k = 2) are accepted.  Computed from vertex/edge
    geometry only (no optimisation), so it checks solver output independently.
    """
    P = _as_vertices(P, "P")
    Q = _as_vertices(Q, "Q")
    if len(P) >= 3 and _inside_convex(Q[0], P):
        return 0.0
    if len(Q) >= 3 and _inside_convex(P[0], Q):
        return 0.0
    edges_p = [(P[i], P[(i + 1) % len(P)]) for i in range(len(P))] if len(P) > 1 else [(P[0], P[0])]
    edges_q = [(Q[i], Q[(i + 1) % len(Q)]) for i in range(len(Q))] if len(Q) > 1 else [(Q[0], Q[0])]
    return min(_segment_distance(a, b, c, d) for a, b in edges_p for c, d in edges_q)


def initial_duals(
    A: np.ndarray, b: np.ndarray, V: np.ndarray, G: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray | None, float]:
    """A feasible dual point for the separation of ``conv V`` from ``{A y <= b}`` (unit rows of A).

    Picks the obstacle face ``j`` that best separates the vertices, ``lam = e_j``
    (so ``||A^T lam|| = 1``), and, when the ego faces ``G`` (unnormalised rows,
    world frame) are given, the least-norm ``nu >= 0`` with ``G^T nu = -A^T lam``
    (non-negative least squares on the two-dimensional balance).  Returns
    ``(lam, nu, dist_lb)`` where ``dist_lb = min_v (A_j v - b_j)`` is a lower
    bound on the distance (negative when the face does not separate).
    """
    A = np.asarray(A, float)
    b = np.asarray(b, float)
    V = _as_vertices(V)
    margins = (V @ A.T - b).min(axis=0)  # per face: worst vertex
    j = int(np.argmax(margins))
    lam = np.zeros(len(b))
    lam[j] = 1.0
    nu = None
    if G is not None:
        G = np.asarray(G, float)
        target = -A[j]
        # nu >= 0 with G^T nu = target: try each pair of faces (2-D), keep the cheapest feasible.
        best = None
        m = len(G)
        for p in range(m):
            for q in range(p + 1, m):
                M = np.stack([G[p], G[q]], axis=1)
                if abs(np.linalg.det(M)) < 1e-12:
                    continue
                sol = np.linalg.solve(M, target)
                if np.all(sol >= -1e-12):
                    cand = np.zeros(m)
                    cand[p], cand[q] = max(sol[0], 0.0), max(sol[1], 0.0)
                    if best is None or cand.sum() < best.sum():
                        best = cand
        nu = best if best is not None else np.zeros(m)
    return lam, nu, float(margins[j])


# ----------------------------------------------------------------------------- symbolic helpers


def _lib(x: Any):
    return ca if isinstance(x, (ca.SX, ca.MX, ca.DM)) else np


def hform_from_vertices(V: Any) -> tuple[Any, Any]:
    """Faces of an anticlockwise polygon from its vertices, un-normalised: rows ``(e_y, -e_x)`` per edge.

    ``V`` is (k, 2), numeric or CasADi (each row one vertex, k >= 3).  Returns
    ``(G, g)`` with ``G`` (k, 2) and ``g`` (k, 1) (CasADi) or (k,) (numpy).
    """
    if isinstance(V, (ca.SX, ca.MX, ca.DM)):
        k = V.shape[0]
        if V.shape[1] != 2 or k < 3:
            raise ValueError(f"V must be (k, 2) with k >= 3, got {V.shape}")
        rows, offs = [], []
        for j in range(k):
            a, c = V[j, :], V[(j + 1) % k, :]
            e = c - a
            n = ca.horzcat(e[1], -e[0])
            rows.append(n)
            offs.append(ca.dot(n, a))
        return ca.vertcat(*rows), ca.vertcat(*offs)
    P = _as_vertices(V, min_vertices=3)
    E = np.roll(P, -1, axis=0) - P
    G = np.stack([E[:, 1], -E[:, 0]], axis=1)
    return G, np.einsum("ij,ij->i", G, P)


def transform_hform(G: Any, g: Any, R: Any, t: Any) -> tuple[Any, Any]:
    """Faces of ``{R y + t : G y <= g}``: ``G R^T`` and ``g + G R^T t`` (R a 2x2 rotation, t a 2-vector)."""
    if any(isinstance(z, (ca.SX, ca.MX)) for z in (G, g, R, t)):
        Gw = ca.mtimes(G, R.T)
        return Gw, ca.vec(g) + ca.mtimes(Gw, ca.vec(t))
    Gw = np.asarray(G) @ np.asarray(R).T
    return Gw, np.asarray(g).ravel() + Gw @ np.asarray(t).ravel()


def separation_hform(G, g, A, b, lam, nu, eps, d) -> list[tuple[Any, float, float]]:
    """Rows ``(expr, lb, ub)`` of eq. (11) for an H-form ego polygon (signs of lam, nu, eps are the caller's bounds).

    ``-g^T nu - b^T lam + eps - d >= 0``,  ``G^T nu + A^T lam = 0`` (2 rows),  ``||A^T lam||^2 - 1 <= 0``.
    """
    At_lam = ca.mtimes(ca.DM(A).T if not isinstance(A, (ca.SX, ca.MX)) else A.T, lam)
    dist = -ca.dot(ca.vec(g), nu) - ca.dot(ca.vec(ca.DM(b) if isinstance(b, np.ndarray) else b), lam)
    bal = ca.mtimes(G.T if isinstance(G, (ca.SX, ca.MX)) else ca.DM(G).T, nu) + At_lam
    return [
        (dist + eps - d, 0.0, ca.inf),
        (bal, 0.0, 0.0),
        (ca.sumsqr(At_lam) - 1.0, -ca.inf, 0.0),
    ]


def separation_vertices(V, A, b, lam, eps, d, signed: bool = False) -> list[tuple[Any, float, float]]:
    """Rows ``(expr, lb, ub)`` of the vertex form: ``(A v_j - b)^T lam + eps - d >= 0`` per vertex, ``||A^T lam||^2 <= 1``
    (``== 1`` when ``signed``).

    ``V`` is (k, 2) (CasADi or numpy, one vertex per row); ``A`` (m, 2), ``b`` (m,) numeric or CasADi.
    """
    A_ = A if isinstance(A, (ca.SX, ca.MX)) else ca.DM(np.asarray(A, float))
    b_ = b if isinstance(b, (ca.SX, ca.MX)) else ca.DM(np.asarray(b, float).ravel())
    V_ = V if isinstance(V, (ca.SX, ca.MX)) else ca.DM(np.asarray(V, float))
    At_lam = ca.mtimes(A_.T, lam)
    margins = ca.mtimes(V_, At_lam) - ca.dot(b_, lam)  # (k,1): (A v_j)^T lam - b^T lam
    return [
        (margins + eps - d, 0.0, ca.inf),
        (ca.sumsqr(At_lam) - 1.0, 0.0 if signed else -ca.inf, 0.0),
    ]


@dataclass
class Separation:
    """Dual variables of one ego-obstacle pair; add ``K * eps**2`` to the cost."""

    lam: Any
    nu: Any | None
    eps: Any


def _add_rows(opti: ca.Opti, rows) -> None:
    for expr, lb, ub in rows:
        if lb == ub:
            opti.subject_to(expr == lb)
        elif np.isinf(ub):
            opti.subject_to(expr >= lb)
        else:
            opti.subject_to(expr <= ub)


def add_separation(opti: ca.Opti, G, g, A, b, d: float) -> Separation:
    """Add eq. (11) for ego ``{G y <= g}`` vs obstacle ``{A y <= b}`` to ``opti``: variables lam, nu, eps >= 0."""
    m_o = int(np.shape(A)[0]) if not isinstance(A, (ca.SX, ca.MX)) else A.shape[0]
    m_e = int(np.shape(G)[0]) if not isinstance(G, (ca.SX, ca.MX)) else G.shape[0]
    lam, nu, eps = opti.variable(m_o), opti.variable(m_e), opti.variable()
    opti.subject_to(lam >= 0)
    opti.subject_to(nu >= 0)
    opti.subject_to(eps >= 0)
    _add_rows(opti, separation_hform(G, g, A, b, lam, nu, eps, d))
    opti.set_initial(lam, 0.1)
    opti.set_initial(nu, 0.1)
    return Separation(lam, nu, eps)


def add_vertex_separation(opti: ca.Opti, V, A, b, d: float) -> Separation:
    """Add the vertex form for ego ``conv V`` vs obstacle ``{A y <= b}``: variables lam, eps >= 0."""
    m_o = int(np.shape(A)[0]) if not isinstance(A, (ca.SX, ca.MX)) else A.shape[0]
    lam, eps = opti.variable(m_o), opti.variable()
    opti.subject_to(lam >= 0)
    opti.subject_to(eps >= 0)
    _add_rows(opti, separation_vertices(V, A, b, lam, eps, d))
    opti.set_initial(lam, 0.1)
    return Separation(lam, None, eps)

"""Plane geometry shared by the environment and the planners: angle wrapping, boxes, convex hulls, half-planes,
overlap tests, and the vectorized team clearance of the metrics.

Conventions: polygons are (k, 2) vertex arrays, anticlockwise, without a repeated vertex; a box's vertices start
at its front-left corner (+length/2, +width/2 in its own frame) and run anticlockwise.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["Clearance", "wrap_angle", "box_polygon", "convex_hull", "polygon_halfplanes", "polygons_overlap"]


def wrap_angle(a):
    """Angle(s) in radians wrapped to [-pi, pi): a float for a scalar, an array for an array."""
    w = (np.asarray(a, dtype=float) + np.pi) % (2 * np.pi) - np.pi
    return float(w) if w.ndim == 0 else w


def box_polygon(cx: float, cy: float, theta: float, length: float, width: float) -> np.ndarray:
    """Corners (4, 2), anticlockwise from the front-left one, of a length x width box centred at (cx, cy) with
    heading theta (length along the heading)."""
    w, h = length / 2, width / 2
    local = np.array([[w, h], [-w, h], [-w, -h], [w, -h]])
    c, s = math.cos(theta), math.sin(theta)
    return local @ np.array([[c, -s], [s, c]]).T + np.array([cx, cy])


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (Andrew's monotone chain), anticlockwise, no repeated vertex, collinear points dropped.
    Shape (k, 2); two or fewer distinct points are returned as they are (sorted)."""
    pts = np.unique(np.asarray(points, dtype=float).reshape(-1, 2), axis=0)
    if len(pts) <= 2:
        return pts

    def cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[np.ndarray] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-12:
            lower.pop()
        lower.append(p)
    upper: list[np.ndarray] = []
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-12:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def polygon_halfplanes(poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A, b) with unit-norm rows so that the anticlockwise convex polygon is {y : A y <= b}.

    Zero-length edges are skipped, so degenerate input (a hull of two points) still gives its normals;
    ``baselines.duality.halfspaces_from_vertices`` is the checked variant that rejects such polygons."""
    p = np.asarray(poly, dtype=float)
    e = np.roll(p, -1, axis=0) - p
    n = np.stack([e[:, 1], -e[:, 0]], axis=1)  # outward normal of an anticlockwise polygon
    norm = np.linalg.norm(n, axis=1)
    keep = norm > 1e-12
    n = n[keep] / norm[keep, None]
    b = np.einsum("ij,ij->i", n, p[keep])
    return n, b


def polygons_overlap(p: np.ndarray, q: np.ndarray, tol: float = 1e-9) -> bool:
    """Separating-axis test for two convex polygons (touching counts as no overlap)."""
    for poly in (p, q):
        a, _ = polygon_halfplanes(poly)
        for n in a:
            sp, sq = np.asarray(p) @ n, np.asarray(q) @ n
            if sp.max() <= sq.min() + tol or sq.max() <= sp.min() + tol:
                return False
    return True


class Clearance:
    """Distance between the team's boxes and a fixed set of convex obstacles.

    For disjoint convex polygons the distance is attained between a vertex of
    one and an edge of the other, so it is the smaller of vertex-to-edge
    distances both ways; this is exact until bodies touch (contacts are
    counted separately as collisions).  Both directions are computed in one
    points x segments matrix whose same-set pairs are masked out.
    """

    def __init__(self, obstacles: list[np.ndarray], box_half_sizes: np.ndarray | None = None):
        self.empty = len(obstacles) == 0
        if self.empty:
            return
        verts = np.concatenate(obstacles)
        edges = np.concatenate([np.roll(p, -1, axis=0) - p for p in obstacles])
        self.obs_verts, self.obs_edges = verts, edges
        self.centres = np.array([p.mean(axis=0) for p in obstacles])
        self.radii = np.array([np.linalg.norm(p - p.mean(axis=0), axis=1).max() for p in obstacles])
        if box_half_sizes is not None:
            hs = np.asarray(box_half_sizes, dtype=float)  # (m, 2) half length, half width per body
            sx = np.array([1.0, -1.0, -1.0, 1.0])
            sy = np.array([1.0, 1.0, -1.0, -1.0])
            self._lx = hs[:, :1] * sx  # (m, 4) local corner coordinates, anticlockwise
            self._ly = hs[:, 1:] * sy
            m4, nv = 4 * len(hs), len(verts)
            # points: team corners then obstacle vertices; segments: obstacle edges then team edges
            mask = np.zeros((m4 + nv, nv + m4), dtype=bool)
            mask[:m4, nv:] = True
            mask[m4:, :nv] = True
            self._same = mask
            self._nxt = (np.arange(4) + 1) % 4

    def centre_gaps(self, centres: np.ndarray) -> np.ndarray:
        """Distance (m, O) from each point to each obstacle's circumscribed circle."""
        dx = centres[:, None, 0] - self.centres[None, :, 0]
        dy = centres[:, None, 1] - self.centres[None, :, 1]
        return np.sqrt(dx * dx + dy * dy) - self.radii[None, :]

    def team(self, state: np.ndarray) -> float:
        """Clearance of the boxes given by body state rows [x, y, theta, ...] (the half sizes given at init)."""
        if self.empty:
            return np.inf
        c, s = np.cos(state[:, 2:3]), np.sin(state[:, 2:3])
        x = state[:, 0:1] + c * self._lx - s * self._ly  # (m, 4)
        y = state[:, 1:2] + s * self._lx + c * self._ly
        ex = x[:, self._nxt] - x
        ey = y[:, self._nxt] - y
        px = np.concatenate((x.ravel(), self.obs_verts[:, 0]))
        py = np.concatenate((y.ravel(), self.obs_verts[:, 1]))
        ax = np.concatenate((self.obs_verts[:, 0], x.ravel()))
        ay = np.concatenate((self.obs_verts[:, 1], y.ravel()))
        sx = np.concatenate((self.obs_edges[:, 0], ex.ravel()))
        sy = np.concatenate((self.obs_edges[:, 1], ey.ravel()))
        rx = px[:, None] - ax[None, :]
        ry = py[:, None] - ay[None, :]
        t = np.clip((rx * sx + ry * sy) / (sx * sx + sy * sy), 0.0, 1.0)
        dx = rx - t * sx
        dy = ry - t * sy
        d2 = dx * dx + dy * dy
        d2[self._same] = np.inf
        return float(np.sqrt(d2.min()))

"""Plane geometry shared by the environment and the planners: angle wrapping, the cable geometry, boxes, convex
hulls, half-planes, overlap tests, and the vectorized team clearance of the metrics.

Conventions: polygons are (k, 2) vertex arrays, anticlockwise, without a repeated vertex; a box's vertices start
at its front-left corner (+length/2, +width/2 in its own frame) and run anticlockwise.
"""

from __future__ import annotations

import functools
import math

import numpy as np

__all__ = ["Clearance", "BatchClearance", "wrap_angle", "attachment_world", "cable_length_angle", "box_polygon", "convex_hull", "polygon_halfplanes", "polygons_overlap"]


def wrap_angle(a):
    """Angle(s) in radians wrapped to [-pi, pi): a float for a scalar, an array for an array."""
    w = (np.asarray(a, dtype=float) + np.pi) % (2 * np.pi) - np.pi
    return float(w) if w.ndim == 0 else w


def attachment_world(x, y, c, s, ax, ay):
    """World point of the load-frame point (ax, ay) on a load at (x, y) whose heading has cosine ``c`` and sine
    ``s``: ``(x + c ax - s ay, y + s ax + c ay)``.

    The one definition of where a cable is fixed to the load. It is written with ``+ - *`` only, so it takes
    floats, numpy arrays (broadcast) and CasADi symbols alike: the simulator's readout
    (:meth:`cabletow_env.physics.World.cable_geometry`, :meth:`cabletow_env.stages.Worlds.readout`) and the
    planner's model (``baselines.central_nlp``: the NLP's cable rows and ``CentralNLP.unpack``) call it."""
    return x + c * ax - s * ay, y + s * ax + c * ay


def cable_length_angle(dx, dy, load_theta, alpha):
    """Cable length ``l_i`` and angle ``theta_i`` (numpy) of the cable vectors (dx, dy) = robot - attachment point:
    the angle is measured from the attachment's outward direction ``alpha_i`` (load frame) on a load with heading
    ``load_theta``, wrapped to [-pi, pi). Arrays broadcast; the env's observation and the planner's unpacked plans
    use this one definition."""
    return np.hypot(dx, dy), wrap_angle(np.arctan2(dy, dx) - load_theta - alpha)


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
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    # the distinct points in lexicographic (x, y) order: what np.unique(pts, axis=0) returns, without its
    # structured-array machinery, which cost about 100 us per call here (two-thirds of a small hull)
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]
    if len(pts) > 1:
        pts = pts[np.concatenate(([True], (pts[1:] != pts[:-1]).any(axis=1)))]
    if len(pts) <= 2:
        return pts

    # plain Python floats (the same IEEE arithmetic as numpy's float64 scalars, at a fraction of the cost per
    # element: the global planner builds a hull per obstacle and heading at every grid)
    def cross(o: list[float], a: list[float], b: list[float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    rows = pts.tolist()
    lower: list[list[float]] = []
    for p in rows:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-12:
            lower.pop()
        lower.append(p)
    upper: list[list[float]] = []
    for p in reversed(rows):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-12:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], dtype=float)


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


# padding for worlds with fewer obstacles than the largest scene of a batch: far away, so never the nearest
_FAR = 1.0e6


class Clearance:
    """Distance between the team's boxes and a fixed set of convex obstacles.

    For disjoint convex polygons the distance is attained between a vertex of
    one and an edge of the other, so it is the smaller of vertex-to-edge
    distances both ways; this is exact until bodies touch (contacts are
    counted separately as collisions).

    Only obstacles that can hold the minimum are measured.  Each body lies in
    a disc about its centre and each obstacle in its circumscribed circle, so
    ``centre distance - both radii`` is a lower bound on their distance.
    :meth:`team` measures the ``k`` obstacles with the smallest bounds
    (``k = 8`` first) and stops when the best distance found is no larger than
    the next bound; otherwise it takes four times as many.  The result is the
    same minimum as over all vertex pairs, at a cost that grows with the
    obstacles near the team (a world of 2,000 boxes: 8,000 vertices; all pairs
    took 9 s per call and 3.6 GB, see ``cabletow bench env --obstacles``).
    """

    FIRST_K = 8

    def __init__(self, obstacles: list[np.ndarray], box_half_sizes: np.ndarray | None = None):
        self.empty = len(obstacles) == 0
        self._last_gaps = None
        if self.empty:
            return
        counts = np.array([len(p) for p in obstacles])
        verts = np.concatenate(obstacles).astype(float)
        first = np.concatenate(([0], np.cumsum(counts)))
        nxt = np.arange(1, len(verts) + 1)
        nxt[first[1:] - 1] = first[:-1]  # each polygon's last vertex closes onto its first
        self.obs_verts, self.obs_edges, self._first = verts, verts[nxt] - verts, first
        # the same as contiguous columns, for the compiled search (_boxes_kernel)
        self._cols = tuple(np.ascontiguousarray(a) for a in (verts[:, 0], verts[:, 1], self.obs_edges[:, 0],
                                                               self.obs_edges[:, 1]))
        self.centres = np.add.reduceat(verts, first[:-1], axis=0) / counts[:, None]
        owner = np.repeat(np.arange(len(counts)), counts)
        self.radii = np.maximum.reduceat(np.linalg.norm(verts - self.centres[owner], axis=1), first[:-1])
        if box_half_sizes is not None:
            hs = np.asarray(box_half_sizes, dtype=float)  # (m, 2) half length, half width per body
            self._lx = hs[:, :1] * np.array([1.0, -1.0, -1.0, 1.0])  # (m, 4) local corners, anticlockwise
            self._ly = hs[:, 1:] * np.array([1.0, 1.0, -1.0, -1.0])
            self._body_r = np.hypot(hs[:, 0], hs[:, 1])

    def centre_gaps(self, centres: np.ndarray) -> np.ndarray:
        """Distance (m, O) from each point to each obstacle's circumscribed circle.

        The last result is kept: the env asks for the gaps of the same centres and then, often, for
        :meth:`team` of the same state, which needs them again (one (m, O) pass instead of two)."""
        last = self._last_gaps
        if last is not None and last[0].shape == centres.shape and np.array_equal(last[0], centres):
            return last[1]
        dx = centres[:, None, 0] - self.centres[None, :, 0]
        dy = centres[:, None, 1] - self.centres[None, :, 1]
        gaps = np.sqrt(dx * dx + dy * dy) - self.radii[None, :]
        gaps.setflags(write=False)
        self._last_gaps = (np.array(centres, dtype=float), gaps)
        return gaps

    def team(self, state: np.ndarray) -> float:
        """Clearance of the boxes given by body state rows [x, y, theta, ...] (the half sizes given at init)."""
        if self.empty:
            return np.inf
        return self._boxes(state, self._lx, self._ly, self._body_r, self.centre_gaps(state[:, :2]))

    def body(self, state: np.ndarray, i: int) -> float:
        """Clearance of body ``i`` alone (row ``i`` of ``state`` and of the half sizes given at init)."""
        if self.empty:
            return np.inf
        rows = slice(i, i + 1)
        return self._boxes(state[rows], self._lx[rows], self._ly[rows], self._body_r[rows],
                           self.centre_gaps(state[:, :2])[rows])

    def _boxes(self, state: np.ndarray, lx: np.ndarray, ly: np.ndarray, body_r: np.ndarray,
               gaps: np.ndarray) -> float:
        """Smallest distance between the boxes (corners ``lx``, ``ly`` in each body's frame) and the obstacles;
        ``gaps`` (m, O) are the bodies' centre distances to the obstacles' circumscribed circles."""
        th = state[:, 2]
        bound = (gaps - body_r[:, None]).min(axis=0)  # (O,)
        return _boxes_kernel()(np.ascontiguousarray(state[:, 0]), np.ascontiguousarray(state[:, 1]), np.cos(th),
                               np.sin(th), np.ascontiguousarray(lx), np.ascontiguousarray(ly), bound, self._first,
                               *self._cols, self.FIRST_K)


@functools.cache
def _boxes_kernel():
    """:meth:`Clearance._boxes`' search over the obstacles, compiled by numba on first use (cached on disk).

    The obstacles are taken in the order of their bounds: the ``k`` smallest (``FIRST_K`` first), then four
    times as many, until the best distance found is no larger than the next bound. Per vertex-edge pair it does
    the squared distance from the point to the closest point of the segment, ``t`` clipped to ``[0, 1]``. The
    same search written with numpy arrays cost 128 us per call against 33 us compiled (medians of 2,520 team
    states over 42 worlds, identical results): it is computed at most steps of the random worlds (an obstacle's
    circumscribed circle is a loose bound for a long wall) and took a third of a batched world's step there."""
    from .jit import njit

    @njit(error_model="numpy")
    def point_segment_d2(px, py, ax, ay, sx, sy, lo, hi, best):  # pragma: no cover - compiled
        # smallest squared distance from the points (px, py) to the segments lo..hi of (ax, ay) + t (sx, sy)
        for p in range(px.shape[0]):
            for q in range(lo, hi):
                rx, ry = px[p] - ax[q], py[p] - ay[q]
                t = min(max((rx * sx[q] + ry * sy[q]) / (sx[q] * sx[q] + sy[q] * sy[q]), 0.0), 1.0)
                dx, dy = rx - t * sx[q], ry - t * sy[q]
                d2 = dx * dx + dy * dy
                if d2 < best or d2 != d2:  # a NaN spreads, as in numpy's min
                    best = d2
        return best

    @njit(error_model="numpy")
    def boxes(sx, sy, c, s, lx, ly, bound, first, vx, vy, wx, wy, k):  # pragma: no cover - compiled
        # the boxes' corners (anticlockwise, 4 per body) and edges, in the world frame
        m = lx.shape[0]
        x, y = np.empty(4 * m), np.empty(4 * m)
        for b in range(m):
            for q in range(4):
                x[4 * b + q] = sx[b] + c[b] * lx[b, q] - s[b] * ly[b, q]
                y[4 * b + q] = sy[b] + s[b] * lx[b, q] + c[b] * ly[b, q]
        ex, ey = np.empty(4 * m), np.empty(4 * m)
        for b in range(m):
            for q in range(4):
                nq = 4 * b + (q + 1) % 4
                ex[4 * b + q], ey[4 * b + q] = x[nq] - x[4 * b + q], y[nq] - y[4 * b + q]
        order = np.argsort(bound, kind="mergesort")
        n_obs = bound.shape[0]
        d2, done = np.inf, 0
        while True:
            upto = min(k, n_obs)
            for q in range(done, upto):
                o = order[q]
                lo, hi = first[o], first[o + 1]
                d2 = point_segment_d2(x, y, vx, vy, wx, wy, lo, hi, d2)  # team corners to obstacle edges
                # obstacle vertices to team edges
                d2 = point_segment_d2(vx[lo:hi], vy[lo:hi], x, y, ex, ey, 0, x.shape[0], d2)
            done = upto
            best = math.sqrt(d2)
            if upto >= n_obs or best <= bound[order[upto]]:
                return best
            k *= 4

    return boxes


class BatchClearance:
    """:class:`Clearance` of ``B`` worlds with the same team; each world keeps its own obstacles, padded to
    the largest count with far-away ones (``_FAR``), which are never the nearest, so every world's result is
    the one its own :class:`Clearance` gives.  ``has_obstacles[b]`` is False for a world without obstacles."""

    def __init__(self, clearances: list[Clearance]):
        self.items = list(clearances)
        self.proto = next((c for c in self.items if not c.empty and hasattr(c, "_lx")), None)
        self._pad()

    def _pad(self) -> None:
        B = len(self.items)
        nv = max([len(c.obs_verts) for c in self.items if not c.empty] or [1])
        no = max([len(c.centres) for c in self.items if not c.empty] or [1])
        self.verts = np.full((B, nv, 2), _FAR)
        self.edges = np.zeros((B, nv, 2))
        self.edges[:, :, 0] = 1.0
        self.centres = np.full((B, no, 2), _FAR)
        self.radii = np.zeros((B, no))
        self.has_obstacles = np.zeros(B, dtype=bool)
        for b, c in enumerate(self.items):
            self._fill(b, c)

    def _fill(self, b: int, c: Clearance) -> None:
        self.verts[b], self.edges[b] = _FAR, (1.0, 0.0)
        self.centres[b], self.radii[b] = _FAR, 0.0
        self.has_obstacles[b] = not c.empty
        if c.empty:
            return
        if self.proto is None:
            self.proto = c
        k, o = len(c.obs_verts), len(c.centres)
        self.verts[b, :k], self.edges[b, :k] = c.obs_verts, c.obs_edges
        self.centres[b, :o], self.radii[b, :o] = c.centres, c.radii

    def set_world(self, b: int, c: Clearance) -> None:
        self.items[b] = c
        if not c.empty and (len(c.obs_verts) > self.verts.shape[1] or len(c.centres) > self.centres.shape[1]):
            self._pad()
        else:
            self._fill(b, c)

    def centre_gaps(self, centres: np.ndarray) -> np.ndarray:
        """Distance (B, m, O) from each point (B, m, 2) to each obstacle's circumscribed circle."""
        dx = centres[:, :, None, 0] - self.centres[:, None, :, 0]
        dy = centres[:, :, None, 1] - self.centres[:, None, :, 1]
        return np.sqrt(dx * dx + dy * dy) - self.radii[:, None, :]

    def team(self, states: np.ndarray, worlds: np.ndarray) -> np.ndarray:
        """Team clearance (len(worlds),) of the given worlds (indices) from their body states (B, m, 6).

        One :meth:`Clearance.team` per world: it measures only the obstacles near the team, so the cost
        follows the obstacles near each team rather than all vertex pairs of the padded batch (a
        2,000-box world would need an (8,000 x 8,000) array per world).  The env asks for it only when
        a body's circle bound comes below the clearance seen so far, so the loop is rare."""
        return np.array([self.items[int(b)].team(states[int(b)]) for b in np.atleast_1d(worlds)], dtype=float)

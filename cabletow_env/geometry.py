"""Small vectorized geometry used by the environment's metrics."""

from __future__ import annotations

import numpy as np

__all__ = ["Clearance"]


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
        self.centres = np.add.reduceat(verts, first[:-1], axis=0) / counts[:, None]
        owner = np.repeat(np.arange(len(counts)), counts)
        self.radii = np.maximum.reduceat(np.linalg.norm(verts - self.centres[owner], axis=1), first[:-1])
        if box_half_sizes is not None:
            hs = np.asarray(box_half_sizes, dtype=float)  # (m, 2) half length, half width per body
            self._lx = hs[:, :1] * np.array([1.0, -1.0, -1.0, 1.0])  # (m, 4) local corners, anticlockwise
            self._ly = hs[:, 1:] * np.array([1.0, 1.0, -1.0, -1.0])
            self._body_r = np.hypot(hs[:, 0], hs[:, 1])
            self._nxt = (np.arange(4) + 1) % 4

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

    def _vertex_rows(self, idx: np.ndarray) -> np.ndarray:
        """Rows of ``obs_verts`` of the obstacles ``idx``, in one vectorized gather."""
        starts = self._first[idx]
        counts = self._first[idx + 1] - starts
        return np.repeat(starts - np.cumsum(counts) + counts, counts) + np.arange(int(counts.sum()))

    @staticmethod
    def _point_segment_d2(px, py, ax, ay, sx, sy) -> float:
        """Smallest squared distance from points (P,) to segments a + t s (S,)."""
        rx = px[:, None] - ax[None, :]
        ry = py[:, None] - ay[None, :]
        t = np.clip((rx * sx + ry * sy) / (sx * sx + sy * sy), 0.0, 1.0)
        dx = rx - t * sx
        dy = ry - t * sy
        return float((dx * dx + dy * dy).min())

    def team(self, state: np.ndarray) -> float:
        """Clearance of the boxes given by body state rows [x, y, theta, ...] (the half sizes given at init)."""
        if self.empty:
            return np.inf
        c, s = np.cos(state[:, 2:3]), np.sin(state[:, 2:3])
        x = state[:, 0:1] + c * self._lx - s * self._ly  # (m, 4)
        y = state[:, 1:2] + s * self._lx + c * self._ly
        ex, ey = (x[:, self._nxt] - x).ravel(), (y[:, self._nxt] - y).ravel()
        x, y = x.ravel(), y.ravel()
        bound = (self.centre_gaps(state[:, :2]) - self._body_r[:, None]).min(axis=0)  # (O,)
        n_obs = len(bound)
        k = self.FIRST_K
        while True:
            if k >= n_obs:
                idx, rest = np.arange(n_obs), np.inf
            else:
                part = np.argpartition(bound, k)
                idx, rest = part[:k], bound[part[k]]
            rows = self._vertex_rows(idx)
            vx, vy = self.obs_verts[rows, 0], self.obs_verts[rows, 1]
            wx, wy = self.obs_edges[rows, 0], self.obs_edges[rows, 1]
            d2 = min(self._point_segment_d2(x, y, vx, vy, wx, wy),   # team corners to obstacle edges
                     self._point_segment_d2(vx, vy, x, y, ex, ey))   # obstacle vertices to team edges
            best = float(np.sqrt(d2))
            if best <= rest:
                return best
            k *= 4

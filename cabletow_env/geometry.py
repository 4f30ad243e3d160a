"""Small vectorized geometry used by the environment's metrics."""

from __future__ import annotations

import numpy as np

__all__ = ["Clearance"]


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

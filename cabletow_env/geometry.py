"""Small vectorized geometry used by the environment's metrics."""

from __future__ import annotations

import numpy as np

__all__ = ["points_segments_min_distance", "Clearance"]


def points_segments_min_distance(x: np.ndarray, a: np.ndarray, e: np.ndarray) -> float:
    """Smallest distance from points x (p, 2) to segments a + s e, s in [0, 1] (q, 2 each)."""
    if len(x) == 0 or len(a) == 0:
        return np.inf
    rx = x[:, None, 0] - a[None, :, 0]
    ry = x[:, None, 1] - a[None, :, 1]
    ee = e[:, 0] * e[:, 0] + e[:, 1] * e[:, 1]
    t = np.clip((rx * e[None, :, 0] + ry * e[None, :, 1]) / ee[None, :], 0.0, 1.0)
    dx = rx - t * e[None, :, 0]
    dy = ry - t * e[None, :, 1]
    return float(np.sqrt(np.min(dx * dx + dy * dy)))


class Clearance:
    """Distance between the team's boxes and a fixed set of convex obstacles.

    For disjoint convex polygons the distance is attained between a vertex of
    one and an edge of the other, so it is the smaller of vertex-to-edge
    distances both ways; this is exact until bodies touch (contacts are
    counted separately as collisions).
    """

    def __init__(self, obstacles: list[np.ndarray]):
        self.empty = len(obstacles) == 0
        if not self.empty:
            self.verts = np.concatenate(obstacles)
            self.a = self.verts
            self.e = np.concatenate([np.roll(p, -1, axis=0) - p for p in obstacles])

    def __call__(self, box_a: np.ndarray, box_e: np.ndarray) -> float:
        """box_a, box_e: edge starts and vectors (4m, 2) of the team's boxes (their vertices are box_a)."""
        if self.empty:
            return np.inf
        return min(points_segments_min_distance(box_a, self.a, self.e),
                   points_segments_min_distance(self.verts, box_a, box_e))

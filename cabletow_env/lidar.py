"""2D LiDAR: ray casting from each robot's centre against all edges in the world.

The rays of all robots are intersected with all segments (obstacle and wall
edges, the load's edges, the other robots' edges) in one vectorized numpy
computation per policy step.  Measured on this machine (3 robots x 64 rays in
``narrow_gap``, medians of 7 rounds, machine shared with other jobs): 215 us
per scan here against 899 us for the equivalent loop of 192
``Space.segment_query_first`` calls, which is why pymunk's query is not used
here; ``tests/test_lidar.py`` checks that both give the same ranges.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Lidar", "box_edges"]


def box_edges(centers: np.ndarray, angles: np.ndarray, half_len: float, half_wid: float) -> tuple[np.ndarray, np.ndarray]:
    """Edge start points and edge vectors (m*4, 2) of m rotated boxes."""
    local = np.array([[half_len, -half_wid], [half_len, half_wid], [-half_len, half_wid], [-half_len, -half_wid]])
    c, s = np.cos(angles), np.sin(angles)
    xs = centers[:, None, 0] + c[:, None] * local[None, :, 0] - s[:, None] * local[None, :, 1]
    ys = centers[:, None, 1] + s[:, None] * local[None, :, 0] + c[:, None] * local[None, :, 1]
    pts = np.stack([xs, ys], axis=-1)  # (m, 4, 2)
    a = pts.reshape(-1, 2)
    e = (np.roll(pts, -1, axis=1) - pts).reshape(-1, 2)
    return a, e


class Lidar:
    """Ranges (n, rays) in metres, clipped at ``max_range``; rays start at each robot's heading."""

    def __init__(self, n_robots: int, rays: int, max_range: float, static_polys: list[np.ndarray],
                 robot_half: tuple[float, float], load_half: tuple[float, float]):
        self.n, self.rays, self.max_range = n_robots, rays, float(max_range)
        self.offsets = np.arange(rays) * (2 * np.pi / rays)
        if static_polys:
            a = np.concatenate([p for p in static_polys])
            e = np.concatenate([np.roll(p, -1, axis=0) - p for p in static_polys])
        else:
            a, e = np.zeros((0, 2)), np.zeros((0, 2))
        self.static_a, self.static_e = a, e
        self.robot_half, self.load_half = robot_half, load_half
        # Each robot ignores its own four edges.
        k = len(a) + 4
        own = np.zeros((n_robots, k + 4 * n_robots), dtype=bool)
        for i in range(n_robots):
            own[i, k + 4 * i: k + 4 * i + 4] = True
        self._own = own

    def scan(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ranges (n, rays) and world hit points (n, rays, 2) for the body state rows [load, robots...]."""
        la, le = box_edges(state[:1, :2], state[:1, 2], *self.load_half)
        ra, re = box_edges(state[1:, :2], state[1:, 2], *self.robot_half)
        a = np.concatenate([self.static_a, la, ra])  # (S, 2)
        e = np.concatenate([self.static_e, le, re])
        origins = state[1:, :2]  # (n, 2)
        ang = state[1:, 2:3] + self.offsets[None, :]  # (n, R)
        dx, dy = np.cos(ang), np.sin(ang)  # (n, R)
        # ray o + t d meets segment a + s e:  t = cross(a - o, e) / cross(d, e),  s = cross(a - o, d) / cross(d, e)
        ao_x = a[None, :, 0] - origins[:, None, 0]  # (n, S)
        ao_y = a[None, :, 1] - origins[:, None, 1]
        num_t = ao_x * e[None, :, 1] - ao_y * e[None, :, 0]  # (n, S)
        den = dx[:, :, None] * e[None, None, :, 1] - dy[:, :, None] * e[None, None, :, 0]  # (n, R, S)
        num_s = ao_x[:, None, :] * dy[:, :, None] - ao_y[:, None, :] * dx[:, :, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / den
            t = num_t[:, None, :] * inv
            s = num_s * inv
        valid = (t >= 0.0) & (s >= 0.0) & (s <= 1.0) & ~self._own[:, None, :]
        t = np.where(valid, t, np.inf)
        rng = np.minimum(t.min(axis=2), self.max_range)
        hits = np.stack([origins[:, None, 0] + rng * dx, origins[:, None, 1] + rng * dy], axis=-1)
        return rng, hits

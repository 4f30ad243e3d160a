"""Small vectorized geometry used by the environment's metrics."""

from __future__ import annotations

import numpy as np

__all__ = ["Clearance", "BatchClearance"]

# padding for worlds with fewer obstacles than the largest scene of a batch: far away, so never the nearest
_FAR = 1.0e6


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
        return float(_team_batch(state[None], self.obs_verts[None], self.obs_edges[None], self)[0])


def _team_batch(states: np.ndarray, verts: np.ndarray, edges: np.ndarray, boxes: "Clearance") -> np.ndarray:
    """Team clearance (B,) for body states (B, m, >=3) and obstacle vertices/edges (B, V, 2) (``boxes``
    gives the body half sizes, the same in every world)."""
    B = states.shape[0]
    c, s = np.cos(states[:, :, 2:3]), np.sin(states[:, :, 2:3])
    x = states[:, :, 0:1] + c * boxes._lx - s * boxes._ly  # (B, m, 4)
    y = states[:, :, 1:2] + s * boxes._lx + c * boxes._ly
    ex = x[:, :, boxes._nxt] - x
    ey = y[:, :, boxes._nxt] - y
    x, y, ex, ey = (v.reshape(B, -1) for v in (x, y, ex, ey))
    px = np.concatenate((x, verts[:, :, 0]), axis=1)
    py = np.concatenate((y, verts[:, :, 1]), axis=1)
    ax = np.concatenate((verts[:, :, 0], x), axis=1)
    ay = np.concatenate((verts[:, :, 1], y), axis=1)
    sx = np.concatenate((edges[:, :, 0], ex), axis=1)
    sy = np.concatenate((edges[:, :, 1], ey), axis=1)
    rx = px[:, :, None] - ax[:, None, :]
    ry = py[:, :, None] - ay[:, None, :]
    t = np.clip((rx * sx[:, None, :] + ry * sy[:, None, :]) / (sx * sx + sy * sy)[:, None, :], 0.0, 1.0)
    dx = rx - t * sx[:, None, :]
    dy = ry - t * sy[:, None, :]
    d2 = dx * dx + dy * dy
    m4, nv = x.shape[1], verts.shape[1]
    d2[:, :m4, nv:] = np.inf  # team corners against team edges
    d2[:, m4:, :nv] = np.inf  # obstacle vertices against obstacle edges
    return np.sqrt(d2.reshape(B, -1).min(axis=1))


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
        """Team clearance (len(worlds),) of the given worlds (indices) from their body states (B, m, 6)."""
        return _team_batch(states[worlds], self.verts[worlds], self.edges[worlds], self.proto)

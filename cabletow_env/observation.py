"""The per-agent observation: layout, bounds, and a vectorized builder.

The layout table (index, meaning, bounds) is on the documentation page,
:mod:`cabletow_env.cabletow_v0`; ``ObservationLayout.names`` gives each index
its name.  Every entry is clipped to its bounds.  The teammate block has a
fixed size k (``observation.teammates``), so a policy trained with one team
size runs on another.
"""

from __future__ import annotations

import numpy as np

__all__ = ["ObservationLayout"]

_BASE = [
    ("x", 50), ("y", 50), ("cos_phi", 1), ("sin_phi", 1), ("vx", 5), ("vy", 5), ("omega", 10),
    ("load_dx", 20), ("load_dy", 20), ("load_cos", 1), ("load_sin", 1), ("load_vx", 10), ("load_vy", 10),
    ("load_omega", 10), ("cable_length", None), ("cable_angle", None), ("tension", None), ("taut", None),
    ("goal_dx", 50), ("goal_dy", 50), ("attach_dx", 20), ("attach_dy", 20),
]
BASE_SIZE = len(_BASE)
# observation columns of the x and y components of the rotated vectors (see build)
_ROT_X = [4, 7, 11, 18, 20]
_ROT_Y = [5, 8, 12, 19, 21]
TENSION_MAX = 200.0


class ObservationLayout:
    """Sizes, names and bounds of the observation vector for given settings."""

    def __init__(self, teammates: int, lidar_rays: int):
        self.teammates, self.lidar_rays = int(teammates), int(lidar_rays)
        names, lo, hi = [], [], []
        for name, b in _BASE:
            names.append(name)
            if name == "cable_length":
                lo.append(0.0), hi.append(3.0)
            elif name == "cable_angle":
                lo.append(-np.pi), hi.append(np.pi)
            elif name == "tension":
                lo.append(0.0), hi.append(TENSION_MAX)
            elif name == "taut":
                lo.append(0.0), hi.append(1.0)
            else:
                lo.append(-b), hi.append(b)
        for j in range(self.teammates):
            names += [f"mate{j}_dx", f"mate{j}_dy", f"mate{j}_mask"]
            lo += [-50.0, -50.0, 0.0]
            hi += [50.0, 50.0, 1.0]
        for j in range(self.lidar_rays):
            names.append(f"lidar{j}")
            lo.append(0.0), hi.append(1.0)
        self.names = names
        self.low = np.array(lo, dtype=np.float32)
        self.high = np.array(hi, dtype=np.float32)
        self.size = len(names)
        self.teammate_slice = slice(BASE_SIZE, BASE_SIZE + 3 * self.teammates)
        self.lidar_slice = slice(BASE_SIZE + 3 * self.teammates, self.size)

    def index(self, name: str) -> int:
        return self.names.index(name)

    def build(self, state: np.ndarray, att: np.ndarray, length: np.ndarray, angle: np.ndarray,
              tension: np.ndarray, taut: np.ndarray, goal: np.ndarray, l0: float,
              lidar_ranges: np.ndarray | None, lidar_range: float) -> np.ndarray:
        """Observations (n, size) float32 for body state rows [load, robot_0, ...]."""
        return self.build_batch(state[None], att[None], length[None], angle[None], tension[None], taut[None],
                                np.asarray(goal)[None], l0, None if lidar_ranges is None else lidar_ranges[None],
                                lidar_range)[0]

    def build_batch(self, state: np.ndarray, att: np.ndarray, length: np.ndarray, angle: np.ndarray,
                    tension: np.ndarray, taut: np.ndarray, goal: np.ndarray, l0: float,
                    lidar_ranges: np.ndarray | None, lidar_range: float) -> np.ndarray:
        """Observations (B, n, size) float32 of B worlds: state (B, n+1, 6), att (B, n, 2), length, angle,
        tension, taut (B, n), goal (B, 2), lidar_ranges (B, n, rays) or None."""
        load, rob = state[:, 0], state[:, 1:]
        B, n = rob.shape[0], rob.shape[1]
        c, s = np.cos(rob[:, :, 2]), np.sin(rob[:, :, 2])
        out = np.empty((B, n, self.size), dtype=np.float64)
        # the world-frame vectors that are observed in the robot frame, rotated in one go:
        # own velocity, load - robot, load velocity - robot velocity, goal - load, attachment - robot
        vec = np.empty((B, n, 5, 2))
        vec[:, :, 0] = rob[:, :, 3:5]
        vec[:, :, 1] = load[:, None, :2] - rob[:, :, :2]
        vec[:, :, 2] = load[:, None, 3:5] - rob[:, :, 3:5]
        vec[:, :, 3] = (goal - load[:, :2])[:, None, :]
        vec[:, :, 4] = att - rob[:, :, :2]
        rx = c[..., None] * vec[..., 0] + s[..., None] * vec[..., 1]
        ry = c[..., None] * vec[..., 1] - s[..., None] * vec[..., 0]
        out[:, :, :2] = rob[:, :, :2]
        out[:, :, 2] = c
        out[:, :, 3] = s
        out[:, :, _ROT_X] = rx
        out[:, :, _ROT_Y] = ry
        out[:, :, 6] = rob[:, :, 5]
        dth = load[:, None, 2] - rob[:, :, 2]
        out[:, :, 9] = np.cos(dth)
        out[:, :, 10] = np.sin(dth)
        out[:, :, 13] = load[:, None, 5]
        out[:, :, 14] = length / l0
        out[:, :, 15] = angle
        out[:, :, 16] = tension
        out[:, :, 17] = taut
        k = self.teammates
        if k:
            block = np.zeros((B, n, k, 3))
            if n > 1:
                dx = rob[:, None, :, 0] - rob[:, :, None, 0]  # (b, i, j): j relative to i
                dy = rob[:, None, :, 1] - rob[:, :, None, 1]
                d2 = dx * dx + dy * dy
                d2[:, np.arange(n), np.arange(n)] = np.inf
                m = min(k, n - 1)
                order = np.argsort(d2, axis=2, kind="stable")[:, :, :m]
                bi, ii = np.arange(B)[:, None, None], np.arange(n)[None, :, None]
                sx = dx[bi, ii, order]
                sy = dy[bi, ii, order]
                block[:, :, :m, 0] = c[..., None] * sx + s[..., None] * sy
                block[:, :, :m, 1] = -s[..., None] * sx + c[..., None] * sy
                block[:, :, :m, 2] = 1.0
            out[:, :, self.teammate_slice] = block.reshape(B, n, 3 * k)
        if self.lidar_rays:
            out[:, :, self.lidar_slice] = lidar_ranges / lidar_range
        np.clip(out, self.low, self.high, out=out)
        return out.astype(np.float32)

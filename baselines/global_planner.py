"""The expert's global planner: A* over the load's discretized (x, y, theta).

Paper, Sec. "System Integration / Global Planner": A* search in the three
dimensional discretized load configuration space on an occupancy grid, for
the cable-towed load only.  Here the grid is built from the snapshot's convex
obstacles and world bounds.  For every theta bin the configuration-space
obstacles are the Minkowski sums of each obstacle with the load's footprint
rotated to that bin's angle (exact for convex polygons), rasterized on the
cell centres with numpy half-plane tests.  Two footprints are checked:

* the bare load (``width x height`` from ``params.load``): never entered;
* the load grown by ``margin`` on every side (room for the robots and their
  cables): entered only at ``margin_cost`` times the normal step cost, so the
  path keeps that clearance where it can and still squeezes through where it
  must (and can leave a start pose that lies within the margin).

The raw A* path is pruned by line of sight (a straight segment is kept when
every sample along it is free in the theta bins it sweeps) to give short,
smooth paths.  Plain :mod:`heapq` A* is fast enough here: a 20 m x 12 m world
at 0.1 m with 16 theta bins (384k states) plans in well under a second for
the shipped scenarios (``python -m baselines.global_planner`` prints timings).
"""

from __future__ import annotations

import functools
import heapq
import math
import time
from typing import Any, Sequence

import numpy as np

from cabletow_env.geometry import box_polygon, convex_hull, polygon_halfplanes, wrap_angle

__all__ = [
    "GlobalPlanner",
    "NoPathError",
    "lookahead_point",
    "path_waypoints",
    "project_onto_path",
    "point_at_arclength",
]


class NoPathError(RuntimeError):
    """A* found no collision-free path for the load from its pose to the goal."""


# ---------------------------------------------------------------- planner

_NEIGHBOURS_XY = [(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if (dx, dy) != (0, 0)]


class GlobalPlanner:
    """A* for the load's (x, y, theta) on an occupancy grid; see the module docs.

    Parameters
    ----------
    resolution: grid cell size (m).
    theta_bins: number of heading bins over [-pi, pi).
    margin: clearance (m) kept around the load's footprint where possible.
    margin_cost: step-cost multiplier inside the margin (>= 1).
    theta_weight: cost (m) of turning the load by one radian.
    replan_distance: a cached path is reused while the load stays this close to it (m)
        and the obstacle set and goal are unchanged.
    prune: shorten the path by line of sight.
    """

    def __init__(
        self,
        resolution: float = 0.1,
        theta_bins: int = 16,
        margin: float = 0.3,
        margin_cost: float = 4.0,
        theta_weight: float = 0.3,
        replan_distance: float = 1.0,
        prune: bool = True,
        **kw: Any,
    ) -> None:
        if kw:
            allowed = "resolution, theta_bins, margin, margin_cost, theta_weight, replan_distance, prune"
            raise TypeError(f"GlobalPlanner got unknown argument(s) {sorted(kw)}; allowed: {allowed}")
        if not resolution > 0:
            raise ValueError(f"resolution must be > 0 m, got {resolution}")
        if int(theta_bins) != theta_bins or theta_bins < 1:
            raise ValueError(f"theta_bins must be a positive integer, got {theta_bins}")
        if margin < 0:
            raise ValueError(f"margin must be >= 0 m, got {margin}")
        if margin_cost < 1:
            raise ValueError(f"margin_cost must be >= 1, got {margin_cost}")
        if theta_weight < 0:
            raise ValueError(f"theta_weight must be >= 0, got {theta_weight}")
        self.resolution = float(resolution)
        self.theta_bins = int(theta_bins)
        self.margin = float(margin)
        self.margin_cost = float(margin_cost)
        self.theta_weight = float(theta_weight)
        self.replan_distance = float(replan_distance)
        self.prune = bool(prune)
        self._grid_key: Any = None
        self._hard: np.ndarray | None = None  # (T, W, H) bool: bare footprint collides
        self._soft: np.ndarray | None = None  # (T, W, H) bool: grown footprint collides
        self._h2d_cache: dict[Any, np.ndarray] = {}  # A* heuristic per goal cell, for the current grid
        self._origin = np.zeros(2)
        self._origin_xy = (0.0, 0.0)  # the same as plain floats, for cell_of
        # the grids flattened to bytes (index (t * nx + i) * ny + j): the search loops read one cell at a time,
        # and a bytes lookup costs a fraction of a numpy element access
        self._hard_bytes = self._soft_bytes = b""
        self._path_key: Any = None
        self._path: np.ndarray | None = None
        #: Figures of the last call: plan time (s), expansions, whether cached.
        self.last_info: dict[str, Any] = {}

    # ---------------------------------------------------------- grid

    @property
    def thetas(self) -> np.ndarray:
        return -np.pi + (np.arange(self.theta_bins) + 0.5) * (2 * np.pi / self.theta_bins) if self.theta_bins > 1 else np.zeros(1)

    def _theta_bin(self, theta: float) -> int:
        if self.theta_bins == 1:
            return 0
        return int(((float(wrap_angle(theta)) + np.pi) / (2 * np.pi) * self.theta_bins)) % self.theta_bins

    def build_grid(self, snap: Any, obstacles: Sequence[np.ndarray]) -> None:
        """Rasterize the configuration-space obstacles for every theta bin."""
        xmin, ymin, xmax, ymax = map(float, snap.bounds)
        lw, lh = float(snap.params.load.width), float(snap.params.load.height)
        r = self.resolution
        nx = max(1, int(math.floor((xmax - xmin) / r)))
        ny = max(1, int(math.floor((ymax - ymin) / r)))
        self._origin = np.array([xmin + 0.5 * r, ymin + 0.5 * r])
        self._origin_xy = (float(self._origin[0]), float(self._origin[1]))
        xs = self._origin[0] + r * np.arange(nx)
        ys = self._origin[1] + r * np.arange(ny)
        gx, gy = np.meshgrid(xs, ys, indexing="ij")  # (nx, ny)
        hard = np.zeros((self.theta_bins, nx, ny), dtype=bool)
        soft = np.zeros_like(hard)
        for t, th in enumerate(self.thetas):
            for grown, out in ((0.0, hard[t]), (self.margin, soft[t])):
                fw, fh = lw + 2 * grown, lh + 2 * grown
                foot = box_polygon(0.0, 0.0, th, fw, fh)
                # world walls: the footprint must stay within the bounds
                ex = abs(math.cos(th)) * fw / 2 + abs(math.sin(th)) * fh / 2
                ey = abs(math.sin(th)) * fw / 2 + abs(math.cos(th)) * fh / 2
                out |= (gx - ex < xmin) | (gx + ex > xmax) | (gy - ey < ymin) | (gy + ey > ymax)
                for obs in obstacles:
                    # footprint is point-symmetric, so obstacle (+) (-footprint) = obstacle (+) footprint
                    cs = convex_hull((np.asarray(obs, float)[:, None, :] + foot[None, :, :]).reshape(-1, 2))
                    self._rasterize(cs, xs, ys, out)
        self._hard, self._soft = hard, soft
        self._hard_bytes, self._soft_bytes = hard.tobytes(), soft.tobytes()
        self._h2d_cache = {}

    def _rasterize(self, poly: np.ndarray, xs: np.ndarray, ys: np.ndarray, out: np.ndarray) -> None:
        """Mark cells whose centre lies in the convex polygon (strictly inside, small tolerance)."""
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        i0, i1 = np.searchsorted(xs, lo[0]), np.searchsorted(xs, hi[0], side="right")
        j0, j1 = np.searchsorted(ys, lo[1]), np.searchsorted(ys, hi[1], side="right")
        if i0 >= i1 or j0 >= j1:
            return
        a, b = polygon_halfplanes(poly)
        px, py = np.meshgrid(xs[i0:i1], ys[j0:j1], indexing="ij")
        inside = np.ones(px.shape, dtype=bool)
        for (nx_, ny_), bb in zip(a, b):
            inside &= nx_ * px + ny_ * py < bb - 1e-9
        out[i0:i1, j0:j1] |= inside

    def cell_of(self, xy: np.ndarray) -> tuple[int, int]:
        """The grid cell ``(i, j)`` nearest to ``xy``, clamped to the grid."""
        return self._cell(float(xy[0]), float(xy[1]))

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        # plain floats: Python's round() rounds half to even as np.round does, so the cell is numpy's, at a
        # tenth of the cost (this runs for every sample of every line-of-sight check)
        assert self._hard is not None
        _, nx, ny = self._hard.shape
        ox, oy = self._origin_xy
        i, j = round((x - ox) / self.resolution), round((y - oy) / self.resolution)
        return min(max(i, 0), nx - 1), min(max(j, 0), ny - 1)

    def cell_center(self, i: int, j: int) -> np.ndarray:
        return self._origin + self.resolution * np.array([i, j], dtype=float)

    def occupancy(self, theta: float = 0.0, soft: bool = False) -> np.ndarray:
        """The (nx, ny) configuration-space occupancy for the bin holding ``theta`` (True = blocked)."""
        if self._hard is None:
            raise RuntimeError("call plan() or build_grid() first")
        grid = self._soft if soft else self._hard
        assert grid is not None
        return grid[self._theta_bin(theta)]

    # ---------------------------------------------------------- planning

    def forget_path(self) -> None:
        """Drop the cached path (a new episode must not reuse the last one's); the grid cache stays valid."""
        self._path_key, self._path = None, None

    def plan(self, snap: Any, obstacles: Sequence[np.ndarray] | None = None) -> np.ndarray:
        """Path (K, 3) of load poses (x, y, theta) from the load's pose to the snapshot's goal.

        ``obstacles`` defaults to ``snap.obstacles`` (pass perceived ones instead).
        Raises :class:`NoPathError` when the goal cannot be reached.
        """
        t0 = time.perf_counter()
        obstacles = list(snap.obstacles if obstacles is None else obstacles)
        for k, o in enumerate(obstacles):
            o = np.asarray(o, dtype=float)
            if o.ndim != 2 or o.shape[1] != 2 or len(o) < 3:
                raise ValueError(f"obstacle {k} must be a (k>=3, 2) array of vertices, got shape {o.shape}")
        grid_key = (
            tuple(np.round(np.asarray(o, float), 6).tobytes() for o in obstacles),
            tuple(map(float, snap.bounds)),
            float(snap.params.load.width),
            float(snap.params.load.height),
        )
        goal = np.asarray(snap.goal, dtype=float)
        start = np.array([snap.load.x, snap.load.y, snap.load.theta], dtype=float)
        path_key = (grid_key, tuple(goal))
        if path_key == self._path_key and self._path is not None:
            if _distance_to_path(self._path, start[:2]) <= self.replan_distance:
                self.last_info = {"time_s": time.perf_counter() - t0, "cached": True, "expansions": 0}
                return self._path
        if grid_key != self._grid_key:
            self.build_grid(snap, obstacles)
            self._grid_key = grid_key
        path, expansions = self._astar(start, goal)
        self._path_key, self._path = path_key, path
        self.last_info = {"time_s": time.perf_counter() - t0, "cached": False, "expansions": expansions}
        return path

    def _astar(self, start: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, int]:
        hard, soft = self._hard, self._soft
        assert hard is not None and soft is not None
        T, nx, ny = hard.shape
        r = self.resolution
        si, sj = self.cell_of(start[:2])
        st = self._theta_bin(start[2])
        gi, gj = self.cell_of(goal[:2])
        dtheta = 2 * np.pi / T
        # Escape: if the start itself collides with the bare load (it should not), allow leaving it.
        start_hard = bool(hard[st, si, sj])
        if not (~hard[:, gi, gj]).any():
            raise NoPathError(f"goal {tuple(goal)} is inside an obstacle (or a wall) for every load heading")
        step = [(dx, dy, r * math.hypot(dx, dy)) for dx, dy in _NEIGHBOURS_XY]
        turn_cost = self.theta_weight * dtheta
        mc = self.margin_cost

        # Heuristic: exact 2-D cost-to-goal over the cells that are free for SOME heading, a step
        # into a cell costing the least the 3-D search can pay there (x margin_cost only if the
        # cell is in the margin for every heading), no turning: a lower bound of the 3-D cost, so
        # admissible and consistent, and far better informed than the straight line around walls.
        # It depends only on the grid, the goal cell and (when the start collides) the start cell, so it
        # is cached per grid: a new episode or a replan toward the same goal reuses it (one Dijkstra over
        # the grid costs about as much as the A* search itself).
        h_key = (gi, gj, (si, sj) if start_hard else None)
        h2d = self._h2d_cache.get(h_key)
        if h2d is None:
            free2d = ~hard.all(axis=0)
            if start_hard:
                free2d[si, sj] = True
            weight = np.where(soft.all(axis=0), mc, 1.0)
            h2d = self._h2d_cache[h_key] = _grid_distance(free2d, gi, gj, r, weight)
        if not np.isfinite(h2d[si, sj]):
            raise NoPathError(
                f"no collision-free path for the load from ({start[0]:.2f}, {start[1]:.2f}) to "
                f"({goal[0]:.2f}, {goal[1]:.2f}): they are not connected for any heading"
            )

        hb, sb = self._hard_bytes, self._soft_bytes
        hl = h2d.ravel().tolist()

        def h(i: int, j: int) -> float:
            return hl[i * ny + j]

        start_s = (st, si, sj)
        g_cost = {start_s: 0.0}
        parent: dict[tuple[int, int, int], tuple[int, int, int] | None] = {start_s: None}
        heap = [(h(si, sj), 0.0, start_s)]
        closed: set[tuple[int, int, int]] = set()
        expansions = 0
        goal_s = None
        while heap:
            _, g, s = heapq.heappop(heap)
            if s in closed:
                continue
            closed.add(s)
            expansions += 1
            t, i, j = s
            if i == gi and j == gj:
                goal_s = s
                break
            moves = [(t, i + dx, j + dy, c) for dx, dy, c in step]
            if T > 1:
                moves += [((t + 1) % T, i, j, turn_cost), ((t - 1) % T, i, j, turn_cost)]
            for t2, i2, j2, c in moves:
                if not (0 <= i2 < nx and 0 <= j2 < ny):
                    continue
                k2 = (t2 * nx + i2) * ny + j2
                if hb[k2] and not (start_hard and hb[(t * nx + i) * ny + j]):
                    continue
                if sb[k2]:
                    c *= mc
                s2 = (t2, i2, j2)
                if s2 in closed:
                    continue
                g2 = g + c
                if g2 < g_cost.get(s2, math.inf):
                    g_cost[s2] = g2
                    parent[s2] = s
                    heapq.heappush(heap, (g2 + h(i2, j2), g2, s2))
        if goal_s is None:
            raise NoPathError(
                f"no collision-free path for the load from ({start[0]:.2f}, {start[1]:.2f}) to "
                f"({goal[0]:.2f}, {goal[1]:.2f}) with margin {self.margin} m "
                f"({expansions} states expanded)"
            )
        cells = []
        s: tuple[int, int, int] | None = goal_s
        while s is not None:
            cells.append(s)
            s = parent[s]
        cells.reverse()
        thetas = self.thetas
        pts = np.array([[*self.cell_center(i, j), thetas[t]] for t, i, j in cells])
        pts[0] = start
        pts[-1, :2] = goal
        bins = [c[0] for c in cells]
        if self.prune and len(pts) > 2:
            pts, bins = self._prune(pts, bins)
        # unwrap theta along the path so interpolation is meaningful, then wrap the output
        pts[:, 2] = wrap_angle(pts[:, 2])
        return _dedupe(pts), expansions

    def _segment_free(self, a: np.ndarray, ta: int, b: np.ndarray, tb: int) -> bool:
        """Every sample along a -> b is outside the grown footprint (soft grid) in the swept bins."""
        hard, soft = self._hard, self._soft
        assert hard is not None and soft is not None
        T = hard.shape[0]
        d = float(np.linalg.norm(b[:2] - a[:2]))
        n = max(2, int(math.ceil(d / (0.5 * self.resolution))) + 1)
        # shortest signed bin difference
        db = (tb - ta + T // 2) % T - T // 2 if T > 1 else 0
        a_soft, b_soft = self._soft_at(a, ta), self._soft_at(b, tb)
        near = self.margin + self.resolution
        _, nx, ny = hard.shape
        hb, sb = self._hard_bytes, self._soft_bytes
        ax, ay, bx, by = float(a[0]), float(a[1]), float(b[0]), float(b[1])
        for k in range(n):
            f = k / (n - 1)
            # a + f (b - a) per coordinate, as numpy computes it on the pair
            i, j = self._cell(ax + f * (bx - ax), ay + f * (by - ay))
            t = int(round(ta + f * db)) % T
            cell = (t * nx + i) * ny + j
            if hb[cell]:
                return False
            if sb[cell]:
                # margin cells are tolerated only next to an endpoint that is itself in the margin
                if not ((a_soft and f * d <= near) or (b_soft and (1 - f) * d <= near)):
                    return False
        return True

    def _soft_at(self, p: np.ndarray, t: int) -> bool:
        assert self._soft is not None
        i, j = self.cell_of(p[:2])
        return bool(self._soft[t, i, j])

    def _prune(self, pts: np.ndarray, bins: list[int]) -> tuple[np.ndarray, list[int]]:
        out, out_bins = [pts[0]], [bins[0]]
        i = 0
        n = len(pts)
        while i < n - 1:
            j = n - 1
            while j > i + 1 and not self._segment_free(pts[i], bins[i], pts[j], bins[j]):
                j -= 1
            out.append(pts[j])
            out_bins.append(bins[j])
            i = j
        return np.array(out), out_bins


def _grid_distance(free: np.ndarray, gi: int, gj: int, r: float, weight: np.ndarray) -> np.ndarray:
    """Dijkstra cost from every free cell to cell (gi, gj), 8-connected; inf where unreachable.

    The search runs from the goal, so the cost of the move a -> b (the A* step into b, times
    ``weight[b]``) is charged when relaxing b -> a as ``weight[b]``.

    The loop runs compiled by numba (:func:`_dijkstra_kernel`), with the arithmetic and the heap order of
    the same loop in Python, so the same costs to the bit: on 20 random worlds (150 x 100 cells) 2.7 ms per
    grid against 59 ms in Python (medians, one run), which was a quarter of a path plan's time, paid at
    every episode reset of training.
    """
    free = np.ascontiguousarray(free, dtype=np.bool_)
    if not free[gi, gj]:
        free = free.copy()
        free[gi, gj] = True
    steps = np.array([(dx, dy, r * math.hypot(dx, dy)) for dx, dy in _NEIGHBOURS_XY], dtype=float)
    return _dijkstra_kernel()(free, int(gi), int(gj), np.ascontiguousarray(weight, dtype=float), steps)


@functools.cache
def _dijkstra_kernel():
    """The compiled loop of :func:`_grid_distance`, built on first use (numba caches it on disk)."""
    from cabletow_env.jit import njit

    @njit()
    def dijkstra(free, gi, gj, weight, steps):  # pragma: no cover - compiled
        nx, ny = free.shape
        dist = np.full((nx, ny), np.inf)
        done = np.zeros((nx, ny), dtype=np.bool_)
        dist[gi, gj] = 0.0
        heap = [(0.0, gi, gj)]
        while len(heap) > 0:
            d, i, j = heapq.heappop(heap)
            if done[i, j]:
                continue
            done[i, j] = True
            wij = weight[i, j]
            for s in range(steps.shape[0]):
                i2, j2 = i + int(steps[s, 0]), j + int(steps[s, 1])
                if 0 <= i2 < nx and 0 <= j2 < ny and free[i2, j2] and not done[i2, j2]:
                    d2 = d + steps[s, 2] * wij
                    if d2 < dist[i2, j2]:
                        dist[i2, j2] = d2
                        heapq.heappush(heap, (d2, i2, j2))
        return dist

    return dijkstra


def _dedupe(pts: np.ndarray) -> np.ndarray:
    keep = [0]
    for k in range(1, len(pts)):
        if np.linalg.norm(pts[k, :2] - pts[keep[-1], :2]) > 1e-9 or k == len(pts) - 1:
            keep.append(k)
    out = pts[keep]
    if len(out) == 1:
        out = np.vstack([out, out])
    return out


# ---------------------------------------------------------------- path queries


def _segments(path: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = np.asarray(path, dtype=float)
    seg = p[1:, :2] - p[:-1, :2]
    seglen = np.linalg.norm(seg, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seglen)])
    return seg, seglen, cum


def _project(path: np.ndarray, position: np.ndarray) -> tuple[float, float]:
    """Arc length of the closest point on the polyline, and the distance to it."""
    p = np.asarray(path, dtype=float)
    if p.ndim != 2 or p.shape[1] < 2 or len(p) < 1:
        raise ValueError(f"path must be a (K>=1, 2 or 3) array, got shape {p.shape}")
    q = np.asarray(position, dtype=float)[:2]
    if len(p) == 1:
        return 0.0, float(np.linalg.norm(q - p[0, :2]))
    seg, seglen, cum = _segments(p)
    l2 = np.maximum(seglen**2, 1e-18)
    f = np.clip(np.einsum("ij,ij->i", q - p[:-1, :2], seg) / l2, 0.0, 1.0)
    closest = p[:-1, :2] + f[:, None] * seg
    d = np.linalg.norm(closest - q, axis=1)
    k = int(np.argmin(d))
    return float(cum[k] + f[k] * seglen[k]), float(d[k])


def _distance_to_path(path: np.ndarray, position: np.ndarray) -> float:
    return _project(path, position)[1]


def _point_at(path: np.ndarray, s: float) -> np.ndarray:
    p = np.asarray(path, dtype=float)
    if p.shape[1] == 2:
        p = np.hstack([p, np.zeros((len(p), 1))])
    if len(p) == 1:
        return p[0].copy()
    _, seglen, cum = _segments(p)
    s = float(np.clip(s, 0.0, cum[-1]))
    k = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seglen) - 1))
    f = 0.0 if seglen[k] < 1e-12 else (s - cum[k]) / seglen[k]
    xy = p[k, :2] + f * (p[k + 1, :2] - p[k, :2])
    dth = float(wrap_angle(p[k + 1, 2] - p[k, 2]))
    return np.array([xy[0], xy[1], float(wrap_angle(p[k, 2] + f * dth))])


def project_onto_path(path: np.ndarray, position: np.ndarray) -> tuple[float, float]:
    """(arc length of the point of ``path`` closest to ``position``, distance to it)."""
    return _project(path, position)


def point_at_arclength(path: np.ndarray, s: float) -> np.ndarray:
    """The point (x, y, theta) at arc length ``s`` along ``path`` (clamped to its ends)."""
    return _point_at(path, s)


def lookahead_point(path: np.ndarray, position: np.ndarray, distance: float) -> np.ndarray:
    """Point (x, y, theta) ``distance`` metres along ``path`` past the point closest to ``position``.

    Clamped at the path's end; theta is interpolated along segments (0 for a 2-column path).
    """
    if distance < 0:
        raise ValueError(f"distance must be >= 0 m, got {distance}")
    s, _ = _project(path, position)
    return _point_at(path, s + float(distance))


def path_waypoints(path: np.ndarray, position: np.ndarray, k: int, spacing: float) -> np.ndarray:
    """The next ``k`` waypoints (k, 2), ``spacing`` metres apart along ``path`` ahead of ``position``.

    Waypoints past the path's end are the goal (the last point), so the result is padded with it.
    """
    if int(k) != k or k < 1:
        raise ValueError(f"k must be a positive integer, got {k}")
    if not spacing > 0:
        raise ValueError(f"spacing must be > 0 m, got {spacing}")
    s, _ = _project(path, position)
    return np.array([_point_at(path, s + spacing * (m + 1))[:2] for m in range(int(k))])


def _main() -> None:  # pragma: no cover - benchmark entry point
    """Time the planner on the shipped scenarios: ``python -m baselines.global_planner``."""
    from cabletow_env import cabletow_v0

    for scenario in ("open_field", "narrow_gap", "diagonal_gap", "cluttered", "random"):
        env = cabletow_v0.parallel_env(scenario=scenario, n_robots=3)
        env.reset(seed=0)
        snap = env.unwrapped.snapshot()
        gp = GlobalPlanner()
        t0 = time.perf_counter()
        path = gp.plan(snap)
        dt = time.perf_counter() - t0
        print(f"{scenario:13s} plan {dt * 1000:7.1f} ms  expansions {gp.last_info['expansions']:7d}  vertices {len(path)}")
        env.close()


if __name__ == "__main__":  # pragma: no cover
    _main()

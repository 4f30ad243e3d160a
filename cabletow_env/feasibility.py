"""Content checks of a world for a given team: is the start free, does the load fit at the goal, is
there a path for it, and does the randomized start keep the team inside the walls.

The path test is a flood fill on a grid of the free space inflated by a radius (the configuration
space of a disc).  :func:`free_grid` rasterizes each obstacle only over its own bounding box, so its
cost grows with the obstacles' area, not with obstacles x grid cells; :func:`reachable` grows the
reached set along whole free runs of rows and columns per pass, so the number of passes is the number
of turns a path needs, not its length in cells.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .config import ConfigError

__all__ = ["free_grid", "reachable", "polygons_overlap", "team_extent", "check_world"]

GRID_MAX_CELLS = 1_000_000


def _grid(bounds: Sequence[float], res: float) -> tuple[np.ndarray, np.ndarray]:
    x0, y0, x1, y1 = bounds
    return np.arange(x0 + res / 2, x1, res), np.arange(y0 + res / 2, y1, res)


def free_grid(obstacles: Sequence[np.ndarray], bounds: Sequence[float], radius: float,
              res: float) -> np.ndarray:
    """Boolean grid (nx, ny) of cell centres farther than ``radius`` from every obstacle and wall.

    Obstacles are rasterized in batches of the same vertex count, each over a window of cells as large
    as the batch's largest bounding box (batches are cut so that a window array stays under
    ``_BATCH_CELLS`` entries): one set of array operations per batch instead of per obstacle."""
    x0, y0, x1, y1 = bounds
    xs, ys = _grid(bounds, res)
    free = np.ones((len(xs), len(ys)), dtype=bool)
    free[(xs - x0 <= radius) | (x1 - xs <= radius), :] = False
    free[:, (ys - y0 <= radius) | (y1 - ys <= radius)] = False
    if len(xs) == 0 or len(ys) == 0 or not len(obstacles):
        return free
    by_count: dict[int, list[np.ndarray]] = {}
    for o in obstacles:
        by_count.setdefault(len(o), []).append(np.asarray(o, dtype=float))
    for polys in by_count.values():
        a = np.stack(polys)  # (B, k, 2)
        lo, hi = a.min(axis=1) - radius, a.max(axis=1) + radius
        i0, i1 = np.searchsorted(xs, lo[:, 0]), np.searchsorted(xs, hi[:, 0], side="right")
        j0, j1 = np.searchsorted(ys, lo[:, 1]), np.searchsorted(ys, hi[:, 1], side="right")
        order = np.argsort((i1 - i0) * (j1 - j0))
        start = 0
        while start < len(order):
            stop = start + 1
            while stop < len(order):
                sel = order[start:stop + 1]
                if (stop + 1 - start) * (i1 - i0)[sel].max() * (j1 - j0)[sel].max() * a.shape[1] > _BATCH_CELLS:
                    break
                stop += 1
            _rasterize(free, xs, ys, a[order[start:stop]], i0[order[start:stop]], i1[order[start:stop]],
                       j0[order[start:stop]], j1[order[start:stop]], radius)
            start = stop
    return free


_BATCH_CELLS = 2_000_000


def _rasterize(free, xs, ys, a, i0, i1, j0, j1, radius) -> None:
    """Mark cells of ``free`` within ``radius`` of (or inside) the convex polygons ``a`` (B, k, 2)."""
    w, h = int((i1 - i0).max()), int((j1 - j0).max())
    if w <= 0 or h <= 0:
        return
    ii = i0[:, None] + np.arange(w)  # (B, w)
    jj = j0[:, None] + np.arange(h)  # (B, h)
    ok = (ii < i1[:, None])[:, :, None] & (jj < j1[:, None])[:, None, :]  # (B, w, h)
    px = xs[np.minimum(ii, len(xs) - 1)][:, :, None, None]  # (B, w, 1, 1)
    py = ys[np.minimum(jj, len(ys) - 1)][:, None, :, None]  # (B, 1, h, 1)
    e = np.roll(a, -1, axis=1) - a  # (B, k, 2)
    ax, ay = a[:, None, None, :, 0], a[:, None, None, :, 1]
    ex, ey = e[:, None, None, :, 0], e[:, None, None, :, 1]
    rx, ry = px - ax, py - ay  # (B, w, h, k)
    t = np.clip((rx * ex + ry * ey) / (ex * ex + ey * ey), 0.0, 1.0)
    dx, dy = rx - t * ex, ry - t * ey
    d2 = (dx * dx + dy * dy).min(axis=3)
    inside = np.all(ex * ry - ey * rx >= 0, axis=3)
    blocked = ok & ((d2 <= radius * radius) | inside)
    b, i, j = np.nonzero(blocked)
    free[ii[b, i], jj[b, j]] = False


def _fill_runs(reach: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Spread ``reach`` along each row's maximal runs of free cells."""
    nx, ny = free.shape
    flat = free.ravel()
    starts = flat & ~np.concatenate(([False], flat[:-1]))
    starts[::ny] = flat[::ny]  # a run never continues from the end of one row into the next
    run = np.cumsum(starts) - 1
    hit = np.zeros(int(run[-1]) + 2 if run.size else 1, dtype=bool)
    r = reach.ravel() & flat
    hit[run[r]] = True
    return (flat & hit[np.maximum(run, 0)]).reshape(nx, ny)


def reachable(free: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> bool:
    """Whether cell ``goal`` can be reached from cell ``start`` through 4-connected free cells."""
    if not free[start] or not free[goal]:
        return False
    reach = np.zeros_like(free)
    reach[start] = True
    while True:
        grown = _fill_runs(reach, free)
        grown = _fill_runs(grown.T.copy(), free.T.copy()).T
        if grown[goal]:
            return True
        if np.array_equal(grown, reach):
            return False
        reach = grown


def polygons_overlap(p: np.ndarray, q: np.ndarray) -> bool:
    """Whether two convex polygons overlap with positive area (separating-axis test; touching is no overlap)."""
    for poly in (p, q):
        e = np.roll(poly, -1, axis=0) - poly
        normals = np.column_stack((-e[:, 1], e[:, 0]))
        a, b = p @ normals.T, q @ normals.T
        if np.any((a.max(axis=0) <= b.min(axis=0) + 1e-12) | (b.max(axis=0) <= a.min(axis=0) + 1e-12)):
            return False
    return True


def _box(x: float, y: float, th: float, hl: float, hw: float) -> np.ndarray:
    c, s = math.cos(th), math.sin(th)
    local = np.array([[hl, -hw], [hl, hw], [-hl, hw], [-hl, -hw]])
    return local @ np.array([[c, -s], [s, c]]).T + (x, y)


def team_extent(spec, params, samples: int = 17) -> tuple[float, float, float, float]:
    """Axis-aligned box (xmin, ymin, xmax, ymax) covering the load and every robot over the whole range
    of ``start_noise`` (heading sampled at ``samples`` values, position noise added per axis, robots at
    the largest cable fraction, which is the farthest out)."""
    from .scenarios import formation_poses

    sn = spec.start_noise
    lp, rp = params.load, params.robot
    x, y, th0 = spec.start
    dth = math.radians(sn["theta"])
    pts = []
    for th in np.linspace(th0 - dth, th0 + dth, samples if dth > 0 else 1):
        pts.append(_box(x, y, th, lp.width / 2, lp.height / 2))
        for rx, ry, rth in formation_poses((x, y, th), params.attachments, params.cable.length, sn["cable"][1]):
            pts.append(_box(rx, ry, rth, rp.length / 2, rp.width / 2))
    p = np.concatenate(pts)
    d = sn["xy"]
    return (float(p[:, 0].min() - d), float(p[:, 1].min() - d), float(p[:, 0].max() + d), float(p[:, 1].max() + d))


def check_world(spec, params, wall_radius: float) -> None:
    """Raise :class:`ConfigError` if ``spec`` (its fixed obstacles) cannot hold an episode for ``params``:
    the team leaves the walls under the start noise, the load at its start pose overlaps an obstacle,
    the load does not fit at the goal, or no path for the load leads from start to goal."""
    where = f"scenario {spec.name!r}"
    lp = params.load
    x0, y0, x1, y1 = spec.bounds
    inner = (x0 + wall_radius, y0 + wall_radius, x1 - wall_radius, y1 - wall_radius)
    ex = team_extent(spec, params)
    if ex[0] < inner[0] or ex[1] < inner[1] or ex[2] > inner[2] or ex[3] > inner[3]:
        raise ConfigError(
            f"{where}: with start_noise {spec.start_noise} the team at the start reaches "
            f"x {ex[0]:.2f}..{ex[2]:.2f}, y {ex[1]:.2f}..{ex[3]:.2f}, outside the walls' inner faces "
            f"x {inner[0]:.2f}..{inner[2]:.2f}, y {inner[1]:.2f}..{inner[3]:.2f}; move start or reduce start_noise")
    load_box = _box(*spec.start, lp.width / 2, lp.height / 2)
    obstacles = spec.obstacles
    if obstacles:
        lo = np.array([o.min(axis=0) for o in obstacles])
        hi = np.array([o.max(axis=0) for o in obstacles])
    else:
        lo = hi = np.zeros((0, 2))

    def within(point: np.ndarray, reach: float) -> np.ndarray:
        """Obstacles whose bounding box comes within ``reach`` of ``point`` (the only ones to test exactly)."""
        return np.flatnonzero(np.all((lo <= point + reach) & (hi >= point - reach), axis=1))

    start_xy = np.array(spec.start[:2], dtype=float)
    for k in within(start_xy, 0.5 * math.hypot(lp.width, lp.height)):
        o = obstacles[k]
        if polygons_overlap(load_box, o):
            raise ConfigError(f"{where}.start: the load ({lp.width} x {lp.height} m) at the start pose "
                              f"overlaps obstacles[{k}]")
    r = 0.5 * min(lp.width, lp.height)  # the load covers this disc at any heading
    gx, gy = spec.goal
    if not (inner[0] + r <= gx <= inner[2] - r and inner[1] + r <= gy <= inner[3] - r):
        raise ConfigError(f"{where}.goal: ({gx}, {gy}) is closer than the load's half-size {r} m to the walls")
    g = np.array(spec.goal, dtype=float)
    from .scenarios import _point_polygon_distance

    for k in within(g, r):
        o = obstacles[k]
        if _point_polygon_distance(g, o) < r:
            raise ConfigError(f"{where}.goal: ({gx}, {gy}) is inside or within the load's half-size {r} m "
                              f"of obstacles[{k}]; the load cannot reach it")
    if not spec.obstacles:
        return
    area = (x1 - x0) * (y1 - y0)
    res = max(0.1, math.sqrt(area / GRID_MAX_CELLS))
    # inflated by r minus one cell (0.1 m cells; coarser only above 10**6 cells), so that the grid can never
    # close a gap the load fits through: the test is a necessary condition (a gap narrower than 2 (r - res),
    # 0.3 m for the default load, is refused; one between that and the load's 0.5 m passes).  A 0.05 m grid
    # took 30 ms per random world, the 0.1 m grid 15 ms (200 random seeds in tests/test_scenario_content.py)
    free = free_grid(spec.obstacles, inner, max(r - res, 0.0), res)
    xs, ys = _grid(inner, res)

    def nearest_free(px: float, py: float) -> tuple[int, int] | None:
        i, j = int(np.argmin(np.abs(xs - px))), int(np.argmin(np.abs(ys - py)))
        for di in (0, -1, 1):
            for dj in (0, -1, 1):
                a, b = i + di, j + dj
                if 0 <= a < len(xs) and 0 <= b < len(ys) and free[a, b]:
                    return a, b
        return None

    s, t = nearest_free(*spec.start[:2]), nearest_free(gx, gy)
    if s is None or t is None or not reachable(free, s, t):
        raise ConfigError(f"{where}.goal: ({gx}, {gy}) cannot be reached: no path for the load "
                          f"(a disc of its half-size {r} m) leads from the start ({spec.start[0]}, {spec.start[1]}) "
                          "to the goal (the goal is walled in by obstacles)")

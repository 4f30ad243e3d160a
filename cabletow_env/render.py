"""Top-down drawing of a :class:`~cabletow_env.snapshot.Snapshot` with pygame-ce.

The renderer reads only the plain snapshot record, so it draws whatever the
environment (or a hand-made snapshot in a test) says the world is:

* the world bounds (a dark frame) and a 1 m grid,
* obstacles as grey filled convex polygons,
* the load as a rotated brown box, robots as rotated rectangles in distinct
  colours (:data:`ROBOT_COLOURS`) with a white heading triangle at the nose,
* cables from the attachment point to the robot centre: taut cables as thick
  solid dark lines, slack cables as thinner dashed slate-grey curves that sag sideways so
  that the drawn curve is as long as the cable (:func:`slack_cable_curve`);
  a cable whose straight segment crosses an obstacle is drawn red,
* the goal (green disc and tolerance circle), optional LiDAR hit points
  (orange dots) and policy overlays (:data:`~cabletow_env.policy.Overlay`),
* a small text panel (time, step, scenario, cable tensions in N, ``~`` marking
  a slack cable) when pygame's font module is available (``hud=False`` omits it).

In ``"human"`` mode the window's close button sets :attr:`Renderer.window_closed`.

World y points up; screen rows grow downwards, so ``row = (ymax - y) * scale``.
The pixel covering world point ``(x, y)`` is ``(floor((x - xmin) * scale),
floor((ymax - y) * scale))`` (:meth:`Renderer.world_to_pixel`).

pygame is imported lazily inside the renderer, never at module import, and
``pygame.init()`` is never called: ``"rgb_array"`` draws on an off-screen
``pygame.Surface`` without initialising any subsystem except ``pygame.font``
(which needs no display), and ``"human"`` initialises only ``pygame.display``.
The output is a pure function of the snapshot and the arguments.
"""

from __future__ import annotations

import math
import os
from typing import Any, Sequence

import numpy as np

from .snapshot import Snapshot

__all__ = [
    "RENDER_MODES",
    "BACKGROUND",
    "GRID",
    "WALL",
    "OBSTACLE",
    "LOAD",
    "TAUT_CABLE",
    "SLACK_CABLE",
    "CROSSING_CABLE",
    "GOAL",
    "LIDAR",
    "ROBOT_COLOURS",
    "robot_colour",
    "slack_cable_curve",
    "Renderer",
    "draw_to_array",
]

RENDER_MODES = ("human", "rgb_array")

# Colours (r, g, b).  Tests and plots import these, so a change here shows everywhere.
BACKGROUND = (247, 246, 241)
GRID = (228, 226, 218)
WALL = (60, 60, 60)
OBSTACLE = (150, 150, 150)
OBSTACLE_EDGE = (95, 95, 95)
LOAD = (176, 122, 72)
LOAD_EDGE = (95, 60, 30)
TAUT_CABLE = (35, 35, 35)
SLACK_CABLE = (100, 100, 125)
CROSSING_CABLE = (215, 40, 40)
GOAL = (46, 160, 67)
LIDAR = (255, 140, 0)
HEADING = (255, 255, 255)
HUD_TEXT = (30, 30, 30)

#: One colour per robot (matplotlib's tab10 followed by two more); robot i gets
#: ``ROBOT_COLOURS[i % len(ROBOT_COLOURS)]``.
ROBOT_COLOURS: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180),
    (214, 39, 40),
    (44, 160, 44),
    (148, 103, 189),
    (255, 127, 14),
    (23, 190, 207),
    (227, 119, 194),
    (140, 86, 75),
    (188, 189, 34),
    (127, 127, 127),
    (0, 0, 128),
    (128, 0, 64),
)

TAUT_WIDTH_PX = 3
SLACK_WIDTH_PX = 2
DASH_PX = 6.0
GOAL_MARKER_M = 0.08  # radius of the goal disc (m)
LIDAR_DOT_PX = 2


def robot_colour(i: int) -> tuple[int, int, int]:
    """The colour of robot ``i`` (cycles after :data:`ROBOT_COLOURS` runs out)."""
    return ROBOT_COLOURS[i % len(ROBOT_COLOURS)]


def slack_cable_curve(a: Sequence[float], b: Sequence[float], cable_length: float, n: int = 24) -> np.ndarray:
    """Points (n, 2) of a drawn slack cable from ``a`` to ``b``.

    A slack cable of length ``L`` between points a chord ``c < L`` apart lies
    on the ground in some curve; we draw the parabola through ``a`` and ``b``
    that bulges to the left of ``a -> b`` with the sag ``h`` for which its arc
    length is ``L`` to second order, ``L ~= c + 8 h^2 / (3 c)``, i.e.
    ``h = sqrt(3 c (L - c) / 8)``.  The sag is capped at ``c / 2`` (very short
    chords).  With ``c >= L`` the curve is the straight segment.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    t = np.linspace(0.0, 1.0, n)
    chord = b - a
    c = float(np.hypot(*chord))
    pts = a + t[:, None] * chord
    if c < 1e-9 or cable_length <= c:
        return pts
    h = min(math.sqrt(3.0 * c * (cable_length - c) / 8.0), 0.5 * c)
    normal = np.array([-chord[1], chord[0]]) / c
    return pts + (4.0 * h * t * (1.0 - t))[:, None] * normal


def _validate_bounds(bounds: Any) -> tuple[float, float, float, float]:
    try:
        xmin, ymin, xmax, ymax = (float(v) for v in bounds)
    except (TypeError, ValueError):
        raise ValueError(f"bounds must be four numbers (xmin, ymin, xmax, ymax), got {bounds!r}") from None
    if not (np.isfinite([xmin, ymin, xmax, ymax]).all() and xmax > xmin and ymax > ymin):
        raise ValueError(f"bounds must be finite with xmax > xmin and ymax > ymin, got {bounds!r}")
    return xmin, ymin, xmax, ymax


class Renderer:
    """Draws snapshots to an RGB array or a pygame window.

    ``bounds`` is the world rectangle shown (``None``: taken from the first
    snapshot rendered).  The image is ``round(width_m * scale)`` by
    ``round(height_m * scale)`` pixels with ``scale = pixels_per_metre``,
    reduced so that neither side exceeds ``max_size``.
    """

    def __init__(
        self,
        render_mode: str,
        bounds: Sequence[float] | None = None,
        pixels_per_metre: float = 60.0,
        max_size: int = 900,
        fps: int = 20,
        hud: bool = True,
    ) -> None:
        if render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {RENDER_MODES}, got {render_mode!r}")
        if not (isinstance(pixels_per_metre, (int, float)) and pixels_per_metre > 0):
            raise ValueError(f"pixels_per_metre must be a positive number, got {pixels_per_metre!r}")
        if not (isinstance(max_size, int) and max_size >= 16):
            raise ValueError(f"max_size must be an int >= 16, got {max_size!r}")
        if not (isinstance(fps, (int, float)) and fps > 0):
            raise ValueError(f"fps must be a positive number, got {fps!r}")
        self.render_mode = render_mode
        self.pixels_per_metre = float(pixels_per_metre)
        self.max_size = max_size
        self.fps = fps
        self.hud = hud
        self.bounds: tuple[float, float, float, float] | None = None
        self.scale = 0.0
        self.size = (0, 0)  # (width, height) in pixels
        if bounds is not None:
            self._set_bounds(bounds)
        self._pg: Any = None
        self._surface: Any = None
        self._window: Any = None
        self._clock: Any = None
        self._font: Any = None
        self._font_tried = False
        self.window_closed = False

    # ------------------------------------------------------------------ geometry
    def _set_bounds(self, bounds: Sequence[float]) -> None:
        self.bounds = _validate_bounds(bounds)
        xmin, ymin, xmax, ymax = self.bounds
        wm, hm = xmax - xmin, ymax - ymin
        self.scale = min(self.pixels_per_metre, self.max_size / max(wm, hm))
        self.size = (max(1, int(round(wm * self.scale))), max(1, int(round(hm * self.scale))))

    def world_to_screen(self, pts: Any) -> np.ndarray:
        """World points (..., 2) to float screen coordinates (..., 2) (column, row)."""
        if self.bounds is None:
            raise ValueError("the renderer has no bounds yet: pass bounds or render a snapshot first")
        p = np.asarray(pts, dtype=float)
        xmin, _, _, ymax = self.bounds
        out = np.empty_like(p)
        out[..., 0] = (p[..., 0] - xmin) * self.scale
        out[..., 1] = (ymax - p[..., 1]) * self.scale
        return out

    def world_to_pixel(self, x: float, y: float) -> tuple[int, int]:
        """The (column, row) of the pixel covering world point (x, y)."""
        c, r = self.world_to_screen([x, y])
        return int(math.floor(c)), int(math.floor(r))

    # ------------------------------------------------------------------ pygame
    def _pygame(self) -> Any:
        if self._pg is None:
            os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
            import pygame

            self._pg = pygame
        return self._pg

    def _get_font(self) -> Any:
        if not self._font_tried:
            self._font_tried = True
            pg = self._pygame()
            try:
                if not pg.font.get_init():
                    pg.font.init()
                self._font = pg.font.Font(None, 18)
            except (ImportError, NotImplementedError, pg.error):
                # pygame built without SDL_ttf: the frame is drawn without its text panel.
                self._font = None
        return self._font

    # ------------------------------------------------------------------ public API
    def render(
        self,
        snap: Snapshot,
        lidar_points: Sequence[np.ndarray] | None = None,
        overlays: Sequence[Any] = (),
    ) -> np.ndarray | None:
        """Draw ``snap``; ``"rgb_array"`` returns an (H, W, 3) uint8 array, ``"human"`` returns None.

        ``lidar_points``: one (k, 2) array of world hit points per robot, or a single (m, 2) array of
        all hits (non-finite rows are skipped).
        ``overlays``: ``{"kind": "polyline" | "points", "points": (k, 2), "color": (r, g, b), "width": px}``.
        """
        if not isinstance(snap, Snapshot):
            raise ValueError(f"render() needs a Snapshot, got {type(snap).__name__}")
        if self.bounds is None:
            self._set_bounds(snap.bounds)
        pg = self._pygame()
        if self._surface is None:
            self._surface = pg.Surface(self.size)
        surf = self._surface
        self._draw_world(surf, snap)
        if lidar_points is not None:
            self._draw_lidar(surf, lidar_points)
        self._draw_overlays(surf, overlays)
        if self.hud:
            self._draw_hud(surf, snap)
        if self.render_mode == "rgb_array":
            w, h = self.size
            return np.frombuffer(pg.image.tobytes(surf, "RGB"), dtype=np.uint8).reshape(h, w, 3).copy()
        self._show(surf)
        return None

    def close(self) -> None:
        """Close the window (human mode) and drop the drawing surface."""
        if self._window is not None and self._pg is not None:
            self._pg.display.quit()
        self._window = None
        self._surface = None
        self._clock = None

    # ------------------------------------------------------------------ drawing
    def _poly(self, surf: Any, pts_world: np.ndarray, fill: tuple, edge: tuple | None = None, edge_px: int = 1) -> None:
        pg = self._pygame()
        pts = [tuple(p) for p in self.world_to_screen(pts_world)]
        pg.draw.polygon(surf, fill, pts)
        if edge is not None:
            pg.draw.polygon(surf, edge, pts, edge_px)

    def _draw_world(self, surf: Any, snap: Snapshot) -> None:
        pg = self._pygame()
        w, h = self.size
        surf.fill(BACKGROUND)
        xmin, ymin, xmax, ymax = self.bounds  # type: ignore[misc]
        # 1 m grid (1 px lines at integer metres).
        for gx in range(math.ceil(xmin), math.floor(xmax) + 1):
            c = int(math.floor((gx - xmin) * self.scale))
            pg.draw.line(surf, GRID, (c, 0), (c, h - 1))
        for gy in range(math.ceil(ymin), math.floor(ymax) + 1):
            r = int(math.floor((ymax - gy) * self.scale))
            pg.draw.line(surf, GRID, (0, r), (w - 1, r))
        # Goal: tolerance circle and a disc at the goal.
        gc = self.world_to_screen(snap.goal)
        tol_px = max(2, int(round(snap.goal_tolerance * self.scale)))
        pg.draw.circle(surf, GOAL, (float(gc[0]), float(gc[1])), tol_px, 2)
        pg.draw.circle(surf, GOAL, (float(gc[0]), float(gc[1])), max(3, GOAL_MARKER_M * self.scale))
        for obs in snap.obstacles:
            self._poly(surf, np.asarray(obs, dtype=float), OBSTACLE, OBSTACLE_EDGE, 2)
        # Walls at the world bounds.
        pg.draw.rect(surf, WALL, pg.Rect(0, 0, w, h), 3)
        # Cables (under the load and robots).
        l0 = snap.params.cable.length
        for i, cab in enumerate(snap.cables):
            if i >= len(snap.robots):
                break
            a = np.asarray(cab.attachment_world, dtype=float)
            b = snap.robots[i].position
            if cab.taut:
                colour = CROSSING_CABLE if cab.crosses_obstacle else TAUT_CABLE
                sa, sb = self.world_to_screen(a), self.world_to_screen(b)
                pg.draw.line(surf, colour, tuple(sa), tuple(sb), TAUT_WIDTH_PX)
            else:
                colour = CROSSING_CABLE if cab.crosses_obstacle else SLACK_CABLE
                self._dashed(surf, self.world_to_screen(slack_cable_curve(a, b, l0)), colour, SLACK_WIDTH_PX)
        self._poly(surf, snap.load_corners(), LOAD, LOAD_EDGE, 2)
        rp = snap.params.robot
        for i, r in enumerate(snap.robots):
            col = robot_colour(i)
            edge = tuple(int(0.55 * v) for v in col)
            self._poly(surf, snap.robot_corners(i), col, edge, 1)
            # Heading: a white triangle in the front quarter of the body.
            c, s = math.cos(r.theta), math.sin(r.theta)
            fwd, left = np.array([c, s]), np.array([-s, c])
            tip = r.position + fwd * (0.45 * rp.length)
            base = r.position + fwd * (0.2 * rp.length)
            tri = np.array([tip, base + left * 0.3 * rp.width, base - left * 0.3 * rp.width])
            self._poly(surf, tri, HEADING)

    def _dashed(self, surf: Any, pts: np.ndarray, colour: tuple, width: int) -> None:
        """A dashed polyline through screen points: dashes of DASH_PX with equal gaps."""
        pg = self._pygame()
        seg = np.diff(pts, axis=0)
        seg_len = np.hypot(seg[:, 0], seg[:, 1])
        total = float(seg_len.sum())
        if total < 1e-9:
            return
        # Resample densely by arc length, then draw every other dash.
        n = max(2, int(total) + 1)
        s = np.concatenate([[0.0], np.cumsum(seg_len)])
        u = np.linspace(0.0, total, n)
        xs = np.interp(u, s, pts[:, 0])
        ys = np.interp(u, s, pts[:, 1])
        on = (np.floor(u / DASH_PX).astype(int) % 2) == 0
        for k in range(n - 1):
            if on[k]:
                pg.draw.line(surf, colour, (xs[k], ys[k]), (xs[k + 1], ys[k + 1]), width)

    def _draw_lidar(self, surf: Any, lidar_points: Sequence[np.ndarray]) -> None:
        pg = self._pygame()
        for arr in lidar_points:
            p = np.asarray(arr, dtype=float).reshape(-1, 2)
            p = p[np.isfinite(p).all(axis=1)]
            for c, r in self.world_to_screen(p):
                pg.draw.circle(surf, LIDAR, (float(c), float(r)), LIDAR_DOT_PX)

    def _draw_overlays(self, surf: Any, overlays: Sequence[Any]) -> None:
        pg = self._pygame()
        for k, ov in enumerate(overlays):
            try:
                kind = ov["kind"]
                pts = np.asarray(ov["points"], dtype=float).reshape(-1, 2)
            except (KeyError, TypeError, ValueError):
                raise ValueError(
                    f"overlay {k} must be a mapping with 'kind' and 'points' ((k, 2) world coordinates), got {ov!r}"
                ) from None
            colour = tuple(int(v) for v in ov.get("color", (128, 0, 128)))
            width = max(1, int(ov.get("width", 2)))
            spts = [tuple(p) for p in self.world_to_screen(pts[np.isfinite(pts).all(axis=1)])]
            if kind == "polyline":
                if len(spts) >= 2:
                    pg.draw.lines(surf, colour, False, spts, width)
            elif kind == "points":
                for p in spts:
                    pg.draw.circle(surf, colour, p, width)
            else:
                raise ValueError(f"overlay {k} has kind {kind!r}; allowed: 'polyline', 'points'")

    def _draw_hud(self, surf: Any, snap: Snapshot) -> None:
        font = self._get_font()
        if font is None:
            return
        pg = self._pygame()
        lines = [f"t = {snap.time:6.2f} s   step {snap.step}   {snap.scenario}   grid 1 m"]
        if snap.cables:
            lines.append(
                "T [N]: " + "  ".join(f"{c.tension:5.1f}{'' if c.taut else '~'}" for c in snap.cables)
            )
        texts = [font.render(t, True, HUD_TEXT) for t in lines]
        wmax = max(t.get_width() for t in texts)
        hsum = sum(t.get_height() for t in texts)
        panel = pg.Surface((wmax + 8, hsum + 6), pg.SRCALPHA)
        panel.fill((255, 255, 255, 200))
        y = 3
        for t in texts:
            panel.blit(t, (4, y))
            y += t.get_height()
        surf.blit(panel, (6, 6))

    def _show(self, surf: Any) -> None:
        pg = self._pygame()
        if self._window is None:
            pg.display.init()
            self._window = pg.display.set_mode(self.size)
            pg.display.set_caption("cabletow")
            self._clock = pg.time.Clock()
        for event in pg.event.get():
            if event.type == pg.QUIT:
                self.window_closed = True
        self._window.blit(surf, (0, 0))
        pg.display.flip()
        self._clock.tick(self.fps)


def draw_to_array(
    snap: Snapshot,
    lidar_points: Sequence[np.ndarray] | None = None,
    overlays: Sequence[Any] = (),
    **renderer_kwargs: Any,
) -> np.ndarray:
    """One-off rendering of ``snap`` to an (H, W, 3) uint8 array (bounds from the snapshot)."""
    r = Renderer("rgb_array", snap.bounds, **renderer_kwargs)
    try:
        out = r.render(snap, lidar_points, overlays)
    finally:
        r.close()
    assert out is not None
    return out

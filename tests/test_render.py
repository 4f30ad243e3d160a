"""Renderer tests on hand-placed snapshots: expected pixels come from the placed geometry."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from cabletow_env import render as R
from cabletow_env.params import PhysicalParams
from cabletow_env.snapshot import BodyState, CableState, Snapshot

BOUNDS = (0.0, 0.0, 10.0, 7.0)


def box(cx: float, cy: float, w: float, h: float) -> np.ndarray:
    return np.array([[cx - w / 2, cy - h / 2], [cx + w / 2, cy - h / 2], [cx + w / 2, cy + h / 2], [cx - w / 2, cy + h / 2]])


def make_snapshot(load=(2.0, 3.0, 0.0), lengths=(1.0, 1.0, 1.0), taut=(True, True, True), obstacles=None, bounds=BOUNDS):
    """Three robots at distance lengths[i] from their attachments along the attachment's outward direction."""
    p = PhysicalParams(n_robots=3)
    lx, ly, lt = load
    c, s = math.cos(lt), math.sin(lt)
    rot = np.array([[c, -s], [s, c]])
    robots, cables = [], []
    for i, a in enumerate(p.attachments):
        aw = rot @ np.array(a) + [lx, ly]
        d = rot @ (np.array(a) / np.linalg.norm(a))
        rpos = aw + lengths[i] * d
        robots.append(BodyState(float(rpos[0]), float(rpos[1]), math.atan2(d[1], d[0]), 0.0, 0.0, 0.0))
        cables.append(CableState(lengths[i], 0.0, 5.0 * taut[i], taut[i], tuple(a), (float(aw[0]), float(aw[1])), False))
    if obstacles is None:
        obstacles = (box(6.0, 1.0, 1.5, 2.0),)
    return Snapshot(
        time=0.0, step=0, load=BodyState(lx, ly, lt, 0.0, 0.0, 0.0), robots=tuple(robots), cables=tuple(cables),
        obstacles=tuple(obstacles), goal=(8.5, 3.5), goal_tolerance=0.3, bounds=bounds, params=p, scenario="test",
    )


def pixel(img: np.ndarray, x: float, y: float, scale: float, bounds=BOUNDS) -> tuple[int, ...]:
    """Colour of the pixel covering world point (x, y), computed from the bounds and scale alone."""
    col = int(math.floor((x - bounds[0]) * scale))
    row = int(math.floor((bounds[3] - y) * scale))
    return tuple(int(v) for v in img[row, col])


def test_shape_and_dtype_follow_bounds_and_cap():
    snap = make_snapshot()
    img = R.draw_to_array(snap, pixels_per_metre=60.0)
    assert img.shape == (7 * 60, 10 * 60, 3) and img.dtype == np.uint8
    # Capped: the longer side (10 m) gets max_size pixels -> 30 px/m.
    img = R.draw_to_array(snap, pixels_per_metre=60.0, max_size=300)
    assert img.shape == (210, 300, 3)


def test_pixels_at_placed_objects_have_their_colours():
    snap = make_snapshot()
    img = R.draw_to_array(snap, pixels_per_metre=60.0)
    for i, r in enumerate(snap.robots):
        assert pixel(img, r.x, r.y, 60.0) == R.robot_colour(i)
    assert len({R.robot_colour(i) for i in range(3)}) == 3
    assert pixel(img, 6.0, 1.0, 60.0) == R.OBSTACLE  # obstacle centre
    assert pixel(img, 2.0, 3.0, 60.0) == R.LOAD  # load centre
    assert pixel(img, 8.5, 3.5, 60.0) == R.GOAL  # goal centre
    assert pixel(img, 8.5, 5.5, 60.0) == R.BACKGROUND  # free spot, off the 1 m grid lines
    assert pixel(img, 8.5, 5.0, 60.0) == R.GRID  # on the y = 5 m grid line


def test_rotated_load_covers_its_corner_region():
    # Load rotated 45 deg: the point 0.3 m to the right of the centre is inside
    # (the rotated half-diagonal is 0.354 m) and the point 0.3 m along x and y is outside.
    snap = make_snapshot(load=(5.0, 4.5, math.pi / 4))
    img = R.draw_to_array(snap, pixels_per_metre=60.0, hud=False)
    assert pixel(img, 5.3, 4.5, 60.0) == R.LOAD
    assert pixel(img, 5.3, 4.8, 60.0) != R.LOAD


def test_y_axis_points_up():
    snap = make_snapshot(obstacles=(box(8.5, 6.0, 1.0, 1.0),))
    img = R.draw_to_array(snap, pixels_per_metre=50.0, hud=False)
    # World y = 6 is near the top of the image (row (7 - 6) * 50 = 50).
    assert tuple(img[50, 425]) == R.OBSTACLE
    assert tuple(img[7 * 50 - 50, 425]) != R.OBSTACLE


def test_taut_and_slack_cables_are_drawn_differently():
    lengths = (1.0, 0.6, 1.0)
    snap = make_snapshot(lengths=lengths, taut=(True, False, True))
    ppm = 60.0
    img = R.draw_to_array(snap, pixels_per_metre=ppm, hud=False)
    # Taut cable 0 (right side, pointing -y from (2.0, 2.75) to (2.0, 1.75)):
    # solid along the straight segment between the load face and the robot's rear.
    a0, r0 = np.array(snap.cables[0].attachment_world), snap.robots[0].position
    for t in np.linspace(0.1, 0.7, 13):
        x, y = a0 + t * (r0 - a0)
        assert pixel(img, x, y, ppm) == R.TAUT_CABLE
    # Slack cable 1 (front, chord 0.6 m): nothing on the straight chord (it sags aside) ...
    a1, r1 = np.array(snap.cables[1].attachment_world), snap.robots[1].position
    for t in np.linspace(0.2, 0.5, 7):
        x, y = a1 + t * (r1 - a1)
        assert pixel(img, x, y, ppm) in (R.BACKGROUND, R.GRID)
    # ... but dashed along the sagging curve: some samples are cable-coloured, some are gaps.
    curve = R.slack_cable_curve(a1, r1, snap.params.cable.length, n=200)
    mid = curve[(curve[:, 0] > a1[0] + 0.05) & (curve[:, 0] < r1[0] - 0.3)]
    colours = [pixel(img, x, y, ppm) for x, y in mid]
    on = sum(c == R.SLACK_CABLE for c in colours)
    assert on >= 0.25 * len(colours)
    assert sum(c in (R.BACKGROUND, R.GRID) for c in colours) >= 0.15 * len(colours)
    assert R.TAUT_CABLE not in colours


def test_slack_curve_sag_and_length():
    # Chord c = 0.6, cable L = 1.0: h = sqrt(3 * 0.6 * 0.4 / 8) = 0.3 (capped at c/2 = 0.3).
    a, b = np.array([0.0, 0.0]), np.array([0.6, 0.0])
    pts = R.slack_cable_curve(a, b, 1.0, n=201)
    assert np.allclose(pts[0], a) and np.allclose(pts[-1], b)
    assert pts[100, 1] == pytest.approx(0.3)  # sag to the left of a -> b (+y)
    # Chord 0.9: h = sqrt(3 * 0.9 * 0.1 / 8) = 0.18371; arc length close to L = 1.0.
    pts = R.slack_cable_curve(a, np.array([0.9, 0.0]), 1.0, n=2001)
    assert pts[1000, 1] == pytest.approx(math.sqrt(3 * 0.9 * 0.1 / 8))
    arc = np.hypot(*np.diff(pts, axis=0).T).sum()
    assert arc == pytest.approx(1.0, abs=0.01)
    # A cable at (or beyond) full length is a straight segment.
    pts = R.slack_cable_curve(a, np.array([1.0, 0.0]), 1.0)
    assert np.allclose(pts[:, 1], 0.0)


def test_lidar_points_and_overlays_are_drawn():
    snap = make_snapshot()
    lidar = [np.array([[7.5, 5.5], [np.inf, np.inf]]), np.zeros((0, 2)), np.array([[np.nan, 1.0]])]
    overlays = [
        {"kind": "polyline", "points": np.array([[3.0, 6.0], [5.0, 6.0]]), "color": (128, 0, 128), "width": 3},
        {"kind": "points", "points": np.array([[9.0, 1.0]]), "color": (0, 0, 255), "width": 4},
    ]
    img = R.draw_to_array(snap, lidar, overlays, pixels_per_metre=60.0, hud=False)
    assert pixel(img, 7.5, 5.5, 60.0) == R.LIDAR
    assert pixel(img, 4.0, 6.0, 60.0) == (128, 0, 128)
    assert pixel(img, 9.0, 1.0, 60.0) == (0, 0, 255)
    # A single (m, 2) array of all hits works too.
    img = R.draw_to_array(snap, np.array([[7.5, 5.5], [8.0, 6.0]]), pixels_per_metre=60.0, hud=False)
    assert pixel(img, 7.5, 5.5, 60.0) == R.LIDAR and pixel(img, 8.0, 6.0 - 0.01, 60.0) == R.LIDAR


def test_deterministic_output():
    snap = make_snapshot(load=(3.0, 3.5, 0.4), lengths=(0.8, 1.0, 0.5), taut=(False, True, False))
    r = R.Renderer("rgb_array", BOUNDS)
    a = r.render(snap)
    b = r.render(snap)
    c = R.draw_to_array(snap)
    r.close()
    assert np.array_equal(a, b) and np.array_equal(a, c)


def test_bad_input_raises_value_error():
    with pytest.raises(ValueError, match="render_mode"):
        R.Renderer("ascii", BOUNDS)
    with pytest.raises(ValueError, match="bounds"):
        R.Renderer("rgb_array", (0, 0, -1, 5))
    with pytest.raises(ValueError, match="pixels_per_metre"):
        R.Renderer("rgb_array", BOUNDS, pixels_per_metre=0)
    with pytest.raises(ValueError, match="allowed"):
        R.draw_to_array(make_snapshot(), overlays=[{"kind": "circle", "points": [[1, 1]]}])
    with pytest.raises(ValueError, match="Snapshot"):
        R.Renderer("rgb_array", BOUNDS).render({"load": None})


def _run(code: str) -> str:
    env = dict(os.environ, SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy")
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, env=env, timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_import_does_not_import_pygame_and_rgb_array_does_not_init_display():
    out = _run(
        """
        import sys
        import cabletow_env.render as R
        print("imported", "pygame" in sys.modules)
        from cabletow_env.params import PhysicalParams
        from cabletow_env.snapshot import BodyState, CableState, Snapshot
        b = BodyState(1.0, 1.0, 0.0, 0.0, 0.0, 0.0)
        snap = Snapshot(0.0, 0, b, (BodyState(2.5, 1.0, 0.0, 0, 0, 0),),
                        (CableState(1.0, 0.0, 0.0, True, (0.25, 0.0), (1.25, 1.0), False),),
                        (), (3.0, 3.0), 0.3, (0.0, 0.0, 4.0, 4.0), PhysicalParams(n_robots=1), "t")
        img = R.Renderer("rgb_array", snap.bounds).render(snap)
        import pygame
        print("shape", img.shape, "display", pygame.display.get_init())
        """
    )
    assert "imported False" in out
    assert "shape (240, 240, 3) display False" in out


def test_human_mode_opens_a_window_and_returns_none():
    out = _run(
        """
        import pygame
        import cabletow_env.render as R
        from cabletow_env.params import PhysicalParams
        from cabletow_env.snapshot import BodyState, CableState, Snapshot
        b = BodyState(1.0, 1.0, 0.0, 0.0, 0.0, 0.0)
        snap = Snapshot(0.0, 0, b, (BodyState(2.5, 1.0, 0.0, 0, 0, 0),),
                        (CableState(1.0, 0.0, 0.0, True, (0.25, 0.0), (1.25, 1.0), False),),
                        (), (3.0, 3.0), 0.3, (0.0, 0.0, 4.0, 4.0), PhysicalParams(n_robots=1), "t")
        r = R.Renderer("human", snap.bounds, fps=1000)
        print("ret", r.render(snap), "display", pygame.display.get_init(), pygame.display.get_surface().get_size())
        r.close()
        print("after close", pygame.display.get_init())
        """
    )
    assert "ret None display True (240, 240)" in out
    assert "after close False" in out


def test_env_render_takes_no_arguments_and_draws_the_overlays_set():
    from cabletow_env import cabletow_v0

    env = cabletow_v0.env(scenario="open_field", render_mode="rgb_array")  # AEC: PettingZoo's wrapper calls render()
    env.reset(seed=0)
    base = env.unwrapped
    bounds = base.scenario.bounds
    scale = min(60.0, 900 / max(bounds[2] - bounds[0], bounds[3] - bounds[1]))  # the Renderer's documented rule
    x, y = bounds[2] - 1.5, bounds[1] + 1.5  # free floor 1.5 m inside the bottom-right corner
    magenta = (255, 0, 255)
    mark = [{"kind": "points", "points": [[x, y]], "color": magenta, "width": 4}]
    assert pixel(env.render(), x, y, scale, bounds) != magenta
    base.set_overlays(mark)
    assert pixel(env.render(), x, y, scale, bounds) == magenta
    calls = []
    base.set_overlays(lambda: calls.append(1) or mark)  # a provider is asked at every render
    env.render()
    assert pixel(env.render(), x, y, scale, bounds) == magenta and len(calls) == 2
    base.set_overlays(None)
    assert pixel(env.render(), x, y, scale, bounds) != magenta
    with pytest.raises(ValueError, match="set_overlays expects a sequence"):
        base.set_overlays(5)


def test_run_episode_draws_the_policy_overlay_and_clears_it():
    from cabletow_env.evaluation import make_env, run_episode
    from tests_helpers_module import MyPolicy

    class Marked(MyPolicy):
        def overlay(self):
            return [{"kind": "points", "points": [[self.x, self.y]], "color": (255, 0, 255), "width": 4}]

    env = make_env("open_field", max_cycles=3, render_mode="rgb_array")
    env.reset(seed=0)
    bounds = env.scenario.bounds
    scale = min(60.0, 900 / max(bounds[2] - bounds[0], bounds[3] - bounds[1]))
    pol = Marked()
    pol.x, pol.y = bounds[2] - 1.5, bounds[1] + 1.5
    res = run_episode(env, pol, seed=0, render=True)
    assert len(res.frames) == 4  # the reset frame and one per step
    assert all(pixel(f, pol.x, pol.y, scale, bounds) == (255, 0, 255) for f in res.frames)
    env.reset(seed=0)
    assert pixel(env.render(), pol.x, pol.y, scale, bounds) != (255, 0, 255)


def test_a_cable_crossing_an_obstacle_is_red_taut_or_slack():
    """The taut-and-slack snapshot of test_taut_and_slack_cables_are_drawn_differently with every cable flagged
    crosses_obstacle: the taut cable 0's straight segment and the slack cable 1's dashes are CROSSING_CABLE,
    and no pixel of either keeps the plain TAUT_CABLE / SLACK_CABLE colour."""
    from dataclasses import replace

    snap = make_snapshot(lengths=(1.0, 0.6, 1.0), taut=(True, False, True))
    snap = replace(snap, cables=tuple(replace(c, crosses_obstacle=True) for c in snap.cables))
    ppm = 60.0
    img = R.draw_to_array(snap, pixels_per_metre=ppm, hud=False)
    a0, r0 = np.array(snap.cables[0].attachment_world), snap.robots[0].position
    for t in np.linspace(0.1, 0.7, 13):
        assert pixel(img, *(a0 + t * (r0 - a0)), ppm) == R.CROSSING_CABLE
    a1, r1 = np.array(snap.cables[1].attachment_world), snap.robots[1].position
    curve = R.slack_cable_curve(a1, r1, snap.params.cable.length, n=200)
    mid = curve[(curve[:, 0] > a1[0] + 0.05) & (curve[:, 0] < r1[0] - 0.3)]
    colours = [pixel(img, x, y, ppm) for x, y in mid]
    assert sum(c == R.CROSSING_CABLE for c in colours) >= 0.25 * len(colours)
    assert R.SLACK_CABLE not in colours and R.TAUT_CABLE not in colours


def test_slack_curve_sag_is_capped_at_half_the_chord():
    """Chord 0.2 m, cable 1.0 m: the arc-length sag sqrt(3 x 0.2 x 0.8 / 8) = 0.245 m exceeds c / 2 = 0.1 m, so the
    mid point bulges 0.1 m to the left (+y), not 0.245."""
    pts = R.slack_cable_curve(np.array([0.0, 0.0]), np.array([0.2, 0.0]), 1.0, n=201)
    assert pts[100] == pytest.approx([0.1, 0.1])


def test_the_goal_tolerance_circle_is_drawn_at_the_images_scale():
    """max_size 300 on the 10 m x 7 m world gives 30 px/m; the goal (8.5, 3.5) is at column 255, row 105 and its
    0.3 m tolerance circle has radius 0.3 x 30 = 9 px: along the goal's row the outermost GOAL pixel right of the
    centre is 8 or 9 columns away (a 2 px ring), not 18 (0.3 m at the nominal 60 px/m)."""
    snap = make_snapshot()
    img = R.draw_to_array(snap, pixels_per_metre=60.0, max_size=300, hud=False)
    assert img.shape == (210, 300, 3)
    row = img[105]
    goal_cols = [c for c in range(255, 300) if tuple(int(v) for v in row[c]) == R.GOAL]
    assert goal_cols and 8 <= max(goal_cols) - 255 <= 9, goal_cols


def test_robot_colours_cycle_after_the_twelfth():
    """12 colours: robot 12 gets robot 0's colour again and robot 13 robot 1's (i % 12), not the last one's."""
    assert len(R.ROBOT_COLOURS) == 12
    assert R.robot_colour(12) == R.ROBOT_COLOURS[0] and R.robot_colour(13) == R.ROBOT_COLOURS[1]
    assert R.robot_colour(11) == R.ROBOT_COLOURS[11]


def test_the_heading_triangle_sits_at_the_robots_nose():
    """The white triangle spans 0.2 L to 0.45 L ahead of the centre (L = 0.5 m: 0.1 to 0.225 m), 0.09 m either
    side at its base: the point 0.15 m ahead on the robot's axis is HEADING, the point 0.15 m behind keeps the
    robot's colour."""
    snap = make_snapshot()
    img = R.draw_to_array(snap, pixels_per_metre=60.0, hud=False)
    for i, r in enumerate(snap.robots):
        fwd = np.array([math.cos(r.theta), math.sin(r.theta)])
        assert pixel(img, *(r.position + 0.15 * fwd), 60.0) == R.HEADING
        assert pixel(img, *(r.position - 0.15 * fwd), 60.0) == R.robot_colour(i)


def test_grid_lines_sit_at_whole_metres_of_the_world_not_of_the_image():
    """Bounds (-2.5, -1.25, 7.5, 5.75) at 60 px/m: the line x = 0 is column 2.5 x 60 = 150 and the line y = 0 is
    row 5.75 x 60 = 345; the image's column 120 (x = -0.5) and row 315 (y = 0.5) are between lines."""
    bounds = (-2.5, -1.25, 7.5, 5.75)
    img = R.draw_to_array(make_snapshot(bounds=bounds), pixels_per_metre=60.0, hud=False)
    assert img.shape == (420, 600, 3)
    assert pixel(img, 0.0, 4.5, 60.0, bounds) == R.GRID and tuple(img[75, 150]) == R.GRID
    assert pixel(img, 4.5, 0.0, 60.0, bounds) == R.GRID and tuple(img[345, 420]) == R.GRID
    assert tuple(img[75, 120]) == R.BACKGROUND and tuple(img[315, 420]) == R.BACKGROUND


def test_the_goal_disc_is_8_cm_wide_at_the_images_scale():
    """Bounds (6, 1, 11, 6), 5 m square capped at 900 px: 180 px/m; the goal (8.5, 3.5) is at column and row 450
    and its disc has radius 0.08 x 180 = 14.4 px: the GOAL run from the centre along its row is at least 12
    pixels long (a fixed 3 px disc would give 3 or 4), and ends before the tolerance ring at 0.3 x 180 = 54 px."""
    bounds = (6.0, 1.0, 11.0, 6.0)
    img = R.draw_to_array(make_snapshot(bounds=bounds), pixels_per_metre=200.0, hud=False)
    assert img.shape == (900, 900, 3)
    row = img[450]
    run = 0
    while tuple(int(v) for v in row[450 + run]) == R.GOAL:
        run += 1
    assert 12 <= run <= 16, run


def test_bounds_of_zero_width_or_height_and_a_size_cap_below_16_px_are_refused():
    with pytest.raises(ValueError, match="xmax > xmin and ymax > ymin"):
        R.Renderer("rgb_array", (0, 0, 0, 5))
    with pytest.raises(ValueError, match="xmax > xmin and ymax > ymin"):
        R.Renderer("rgb_array", (0, 2, 5, 2))
    with pytest.raises(ValueError, match="max_size must be an int >= 16, got 15"):
        R.Renderer("rgb_array", BOUNDS, max_size=15)
    assert R.Renderer("rgb_array", (0, 0, 1, 1), max_size=16).size == (16, 16)  # 1 m at min(60, 16) px/m

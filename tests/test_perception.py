"""Perception: LiDAR hit points -> clusters -> boxes; the load Kalman filter beats raw measurements."""

import numpy as np
import pytest

from cabletow_env.geometry import polygons_overlap
from baselines.perception import (
    LoadKalmanFilter,
    Perception,
    bounding_box,
    euclidean_clusters,
    lidar_hit_points,
    remove_points_in_polygons,
)
from cabletow_env.params import PhysicalParams
from cabletow_env.snapshot import BodyState, Snapshot


def rect(x0, y0, x1, y1):
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


def box_outline(poly, spacing=0.05):
    pts = []
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        n = int(np.ceil(np.linalg.norm(b - a) / spacing))
        pts.append(a + np.linspace(0, 1, n, endpoint=False)[:, None] * (b - a))
    return np.vstack(pts)


def test_hit_points_hand_numbers():
    # robot at (1, 2) heading +90 deg; a ray at relative angle 0 with range 3 hits (1, 5);
    # the ray at -90 deg (world 0) with range 0.5 hits (1.5, 2); a max-range ray hits nothing
    pts = lidar_hit_points([1, 2], np.pi / 2, [0.0, -np.pi / 2, np.pi], [3.0, 0.5, 8.0], max_range=8.0)
    np.testing.assert_allclose(pts, [[1, 5], [1.5, 2]], atol=1e-12)


def test_two_boxes_give_two_boxes():
    rng = np.random.default_rng(0)
    a = rect(0, 0, 1, 2)
    theta = np.deg2rad(30)
    rot = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    b = (rect(-0.4, -0.3, 0.4, 0.3) @ rot.T) + [3.0, 1.0]
    pts = np.vstack([box_outline(a), box_outline(b)]) + rng.normal(0, 0.005, (1, 2))
    pts = pts[rng.permutation(len(pts))]
    clusters = euclidean_clusters(pts, tolerance=0.2, min_points=3)
    assert len(clusters) == 2
    boxes = sorted((bounding_box(c) for c in clusters), key=lambda p: p[:, 0].mean())
    # the fitted boxes have the true areas (2.0 and 0.48 m^2) and centres
    for box, true, area in ((boxes[0], a, 2.0), (boxes[1], b, 0.48)):
        x, y = box[:, 0], box[:, 1]
        got = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
        assert got == pytest.approx(area, rel=0.05)
        np.testing.assert_allclose(box.mean(axis=0), true.mean(axis=0), atol=0.03)
    assert not polygons_overlap(boxes[0], boxes[1])


def test_clusters_chain_and_noise_is_dropped():
    line = np.stack([np.arange(0, 3, 0.1), np.zeros(30)], axis=1)  # chained at 0.1 m < 0.15
    lone = np.array([[10.0, 10.0]])
    clusters = euclidean_clusters(np.vstack([line, lone]), tolerance=0.15, min_points=2)
    assert len(clusters) == 1 and len(clusters[0]) == 30
    assert len(euclidean_clusters(line, tolerance=0.05)) == 30


def test_remove_points_on_own_footprint():
    pts = np.array([[0.0, 0.0], [0.3, 0.0], [0.5, 0.0]])
    out = remove_points_in_polygons(pts, [rect(-0.25, -0.25, 0.25, 0.25)], margin=0.1)
    np.testing.assert_allclose(out, [[0.5, 0.0]])


def test_kalman_filter_beats_raw_measurements():
    rng = np.random.default_rng(1)
    dt, sxy, sth = 0.05, 0.05, 0.05
    kf = LoadKalmanFilter(sxy, sth, accel_std=0.5, alpha_std=0.5)
    raw_err, kf_err = [], []
    for k in range(400):
        t = k * dt
        truth = np.array([0.3 * t, 0.1 * t, np.pi - 0.01 + 0.2 * t])  # crosses the +-pi wrap
        truth[2] = (truth[2] + np.pi) % (2 * np.pi) - np.pi
        z = truth + rng.normal(0, 1, 3) * [sxy, sxy, sth]
        if k:
            kf.predict(dt)
        est = kf.update(z)
        if k >= 50:
            raw_err.append(np.hypot(*(z[:2] - truth[:2])))
            kf_err.append(np.hypot(*(est[:2] - truth[:2])))
            dth = (est[2] - truth[2] + np.pi) % (2 * np.pi) - np.pi
            assert abs(dth) < 0.1
    assert np.sqrt(np.mean(np.square(kf_err))) < 0.5 * np.sqrt(np.mean(np.square(raw_err)))
    np.testing.assert_allclose(kf.x[3:5], [0.3, 0.1], atol=0.05)


def make_snap(t=0.0):
    p = PhysicalParams()
    return Snapshot(time=t, step=int(t / 0.05), load=BodyState(0, 0, 0, 0, 0, 0),
                    robots=(BodyState(1.3, 0, 0, 0, 0, 0),), cables=(), obstacles=(rect(3, -1, 4, 1),),
                    goal=(8, 0), goal_tolerance=0.3, bounds=(-5, -5, 10, 5), params=p, scenario="t")


def test_perception_lidar_mode_maps_obstacle_and_ignores_self_and_walls():
    per = Perception(mode="lidar", seed=0)
    snap = make_snap()
    obstacle_pts = box_outline(rect(3, -1, 4, 1))[:, :]
    seen = obstacle_pts[obstacle_pts[:, 0] < 3.01]  # only the face towards the robots
    load_pts = box_outline(rect(-0.25, -0.25, 0.25, 0.25))
    wall_pts = np.stack([np.linspace(-5, 10, 100), np.full(100, 5.0)], axis=1)
    out = per.update(snap, np.vstack([seen, load_pts, wall_pts]))
    assert out.refreshed and len(out.obstacles) == 1
    box = out.obstacles[0]
    assert box[:, 1].min() < -0.95 and box[:, 1].max() > 0.95 and abs(box[:, 0].mean() - 3.0) < 0.1
    # 5 Hz: the next step (0.05 s later) does not refresh, 0.2 s later does
    assert not per.update(make_snap(0.05)).refreshed
    assert per.update(make_snap(0.2)).refreshed


def test_perception_modes():
    with pytest.raises(ValueError, match="allowed: ground_truth, lidar"):
        Perception(mode="camera")
    snap = make_snap()
    out = Perception().update(snap)
    assert len(out.obstacles) == 1 and np.allclose(out.load, snap.load.as_array())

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


def test_kalman_prediction_covariance_by_hand():
    """Reset from a measurement with meas_std 0.1 (variance 0.01), unit velocity variance; one predict of
    dt = 0.1 s with accel_std = 1 (q = 1).  F = [[I, dt I], [0, I]], G = [0.5 dt^2 I; dt I]:
    P_xx = 0.01 + dt^2 * 1 + (0.5 dt^2)^2 q = 0.01 + 0.01 + 2.5e-5 = 0.020025,
    P_xv = dt * 1 + 0.5 dt^2 * dt * q = 0.1 + 5e-4 = 0.1005,   P_vv = 1 + dt^2 q = 1.01;
    the state moves by dt times the velocity (0 here, so it stays at the measurement)."""
    kf = LoadKalmanFilter(0.1, 0.1, accel_std=1.0, alpha_std=1.0)
    kf.update(np.array([1.0, 2.0, 0.5]))
    kf.predict(0.1)
    np.testing.assert_allclose(kf.x, [1.0, 2.0, 0.5, 0.0, 0.0, 0.0], atol=1e-12)
    for axis in range(3):
        assert kf.p[axis, axis] == pytest.approx(0.020025, rel=1e-12)
        assert kf.p[axis, axis + 3] == pytest.approx(0.1005, rel=1e-12)
        assert kf.p[axis + 3, axis + 3] == pytest.approx(1.01, rel=1e-12)


def test_perception_tracks_a_moving_load_with_its_velocity():
    """The load slides at 0.5 m/s along x, measured every 0.05 s with 2 cm / 0.02 rad noise.  A constant-
    velocity filter that predicts between the measurements ends with vx near the true 0.5 m/s and no lag;
    one that never predicts keeps vx = 0 (its velocity never correlates with the position)."""
    import dataclasses

    per = Perception(mode="lidar", load_noise_xy=0.02, load_noise_theta=0.02, seed=3)
    base = make_snap()
    for k in range(81):  # 4 s
        t = 0.05 * k
        snap = dataclasses.replace(base, time=t, step=k, load=BodyState(0.5 * t, 0.0, 0.0, 0.5, 0.0, 0.0))
        est = per.update(snap).load
    assert est[3] == pytest.approx(0.5, abs=0.1) and abs(est[4]) < 0.1
    assert est[0] == pytest.approx(2.0, abs=0.05)


def test_perceived_boxes_cover_the_whole_voxels_plus_the_padding():
    """Ten hits at x = 3.02, 3.12, ..., 3.92, y = 2.02 fill the 0.1 m voxels [3.0, 4.0] x [2.0, 2.1] (centres
    3.05 .. 3.95, 2.05).  The box is those cells grown by box_padding 0.05: x in [2.95, 4.05],
    y in [1.95, 2.15], i.e. the voxel centres grown by 0.05 + half a voxel."""
    per = Perception(mode="lidar", voxel=0.1, box_padding=0.05, seed=0)
    hits = np.stack([3.02 + 0.1 * np.arange(10), np.full(10, 2.02)], axis=1)
    out = per.update(make_snap(), hits)
    assert len(out.obstacles) == 1
    box = out.obstacles[0]
    np.testing.assert_allclose([box[:, 0].min(), box[:, 0].max(), box[:, 1].min(), box[:, 1].max()],
                               [2.95, 4.05, 1.95, 2.15], atol=1e-9)


def test_hits_near_any_of_the_four_walls_are_dropped():
    """Bounds (-5, -5, 10, 5), wall_margin 0.15: hits 0.1 m inside each wall are the wall, dropped; hits
    0.2 m inside are kept (they could be an obstacle against the wall)."""
    def ring(d):
        s = np.linspace(-3, 3, 7)
        return np.vstack([np.stack([np.full(7, -5 + d), s], 1), np.stack([np.full(7, 10 - d), s], 1),
                          np.stack([s + 4, np.full(7, -5 + d)], 1), np.stack([s + 4, np.full(7, 5 - d)], 1)])

    per = Perception(mode="lidar", seed=0)
    per.add_points(make_snap(), ring(0.1))
    assert len(per.map_points()) == 0
    per.add_points(make_snap(), ring(0.2))
    assert len(per.map_points()) == 28

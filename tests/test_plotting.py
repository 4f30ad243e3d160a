"""Trajectory plot, evaluation bars and video writer."""

from __future__ import annotations


import numpy as np
import pytest

from cabletow_env.params import PhysicalParams
from cabletow_env.plotting import plot_eval_bars, plot_trajectory, snapshot_indices_every, team_polygon
from cabletow_env.snapshot import BodyState, CableState, Snapshot
from cabletow_env.video import write_video

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def snap_at(t: float, load_xy=(2.0, 3.0), robots=((2.0, 1.75), (3.25, 3.0), (2.0, 4.25))) -> Snapshot:
    p = PhysicalParams(n_robots=len(robots))
    lx, ly = load_xy
    rs = tuple(BodyState(x, y, 0.0, 0.0, 0.0, 0.0) for x, y in robots)
    cabs = tuple(
        CableState(1.0, 0.0, 1.0, True, a, (lx + a[0], ly + a[1]), False) for a in p.attachments
    )
    obs = (np.array([[5.0, 0.0], [6.0, 0.0], [6.0, 2.4], [5.0, 2.4]]), np.array([[5.0, 4.6], [6.0, 4.6], [6.0, 7.0], [5.0, 7.0]]))
    return Snapshot(t, int(round(t / 0.05)), BodyState(lx, ly, 0.0, 0.0, 0.0, 0.0), rs, cabs, obs, (9.0, 3.5), 0.3,
                    (0.0, 0.0, 10.0, 7.0), p, "narrow_gap")


def episode(n_steps: int = 80) -> list[Snapshot]:
    out = []
    for k in range(n_steps):
        t = 0.05 * k
        dx = 0.1 * k
        out.append(snap_at(t, (2.0 + dx, 3.0), ((2.0 + dx, 1.75), (3.25 + dx, 3.0), (2.0 + dx, 4.25))))
    return out


def test_team_polygon_is_the_hull_of_robot_centres():
    s = snap_at(0.0, robots=((0.0, 0.0), (2.0, 0.0), (1.0, 0.5), (1.0, 2.0)))  # (1, 0.5) is inside
    hull = team_polygon(s)
    assert {tuple(p) for p in hull} == {(0.0, 0.0), (2.0, 0.0), (1.0, 2.0)}
    # Anticlockwise: positive shoelace area = 0.5 * base 2 * height 2 = 2.
    x, y = hull[:, 0], hull[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) == pytest.approx(2.0)


def test_snapshot_indices_every():
    times = [0.05 * k for k in range(101)]  # 0 .. 5 s
    assert snapshot_indices_every(times, 2.0) == [0, 40, 80, 100]
    assert snapshot_indices_every(times, 5.0) == [0, 100]
    with pytest.raises(ValueError, match="every"):
        snapshot_indices_every(times, 0.0)


def test_plot_trajectory_writes_png(tmp_path):
    plan = np.array([[2.0, 3.0], [6.0, 3.2], [9.0, 3.5]])
    out = plot_trajectory(episode(), tmp_path / "sub" / "traj.png", title="test", every=1.0, plan_paths=plan)
    data = out.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 10_000
    import imageio.v3 as iio

    img = iio.imread(out)
    assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 600
    # Several plans of different lengths and (k, 3) paths are accepted too.
    out2 = plot_trajectory(episode(10), tmp_path / "t2.png", plan_paths=[plan, np.zeros((5, 3))])
    assert out2.stat().st_size > 0


def test_plot_trajectory_rejects_bad_input(tmp_path):
    with pytest.raises(ValueError, match="at least one"):
        plot_trajectory([], tmp_path / "x.png")
    with pytest.raises(ValueError, match="plan path"):
        plot_trajectory(episode(3), tmp_path / "x.png", plan_paths=np.zeros((4, 5)))


def test_plot_eval_bars_writes_png_and_validates(tmp_path):
    rows = [
        {"policy": "expert", "scenario": "narrow_gap", "success_rate": 0.9, "time_to_goal_mean": 31.0},
        {"policy": "ppo", "scenario": "narrow_gap", "success_rate": 0.0, "time_to_goal_mean": None},
        {"policy": "expert", "scenario": "open_field", "success_rate": 1.0, "time_to_goal_mean": 20.0, "time_to_goal_std": 1.5},
    ]
    out = plot_eval_bars(rows, tmp_path / "bars.png")
    assert out.read_bytes()[:8] == PNG_MAGIC
    with pytest.raises(ValueError, match="success_rate"):
        plot_eval_bars([{"policy": "a", "scenario": "b"}], tmp_path / "x.png")
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        plot_eval_bars([{"policy": "a", "scenario": "b", "success_rate": 80}], tmp_path / "x.png")
    with pytest.raises(ValueError, match="repeats"):
        plot_eval_bars(rows + rows[:1], tmp_path / "x.png")


def frames(n: int, h: int = 41, w: int = 61) -> list[np.ndarray]:
    """Distinct frames: frame k is uniformly grey level 30 k with a white square at column 4 k."""
    out = []
    for k in range(n):
        f = np.full((h, w, 3), 30 * k, np.uint8)
        f[5:15, 4 * k : 4 * k + 10] = 255
        out.append(f)
    return out


def test_write_mp4_round_trip_pads_to_even(tmp_path):
    import imageio.v2 as iio

    path = write_video(iter(frames(7)), tmp_path / "a" / "v.mp4", fps=10)
    reader = iio.get_reader(str(path))
    got = [f for f in reader]
    assert reader.get_meta_data()["fps"] == pytest.approx(10.0)
    reader.close()
    assert len(got) == 7
    assert got[0].shape == (42, 62, 3)  # 41 x 61 padded by one row and column
    # Lossy, but the grey level of the background survives: frame 3 is level 90.
    assert abs(int(got[3][30, 50, 0]) - 90) <= 6


def test_write_gif_round_trip(tmp_path):
    import imageio.v3 as iio

    path = write_video(frames(5), tmp_path / "v.gif", fps=20)
    got = iio.imread(path, index=None)
    assert got.shape[:3] == (5, 41, 61)
    assert iio.immeta(path)["duration"] == pytest.approx(50)  # ms per frame at 20 fps


def test_write_video_of_rendered_frames(tmp_path):
    from cabletow_env.render import Renderer

    r = Renderer("rgb_array", (0.0, 0.0, 10.0, 7.0), pixels_per_metre=20)
    path = write_video((r.render(s) for s in episode(6)), tmp_path / "ep.gif")
    r.close()
    import imageio.v3 as iio

    assert iio.imread(path, index=None).shape[:3] == (6, 140, 200)


def test_write_video_rejects_bad_input(tmp_path):
    with pytest.raises(ValueError, match=r"allowed: \.mp4, \.gif"):
        write_video(frames(2), tmp_path / "v.avi")
    with pytest.raises(ValueError, match="first frame"):
        write_video([frames(1)[0], frames(1, 20, 20)[0]], tmp_path / "v.mp4")
    assert not (tmp_path / "v.mp4").exists()
    with pytest.raises(ValueError, match="no frames"):
        write_video([], tmp_path / "v.gif")
    with pytest.raises(ValueError, match="uint8"):
        write_video([np.zeros((4, 4, 3))], tmp_path / "v.gif")

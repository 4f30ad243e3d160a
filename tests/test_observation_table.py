"""Every block of the observation table (cabletow_v0's docstring, README) against numbers worked out by hand.

Two placements.  The first feeds ``ObservationLayout.build`` a state written down here, with velocities and a
robot turned 90 degrees, so that a vector left in the world frame, or rotated the wrong way, gives different
numbers.  The second builds a whole environment from a scenario (no start noise) and reads the observations at
``reset``: the same blocks through the env's wiring, a cable's geometry, and LiDAR ranges to walls, an obstacle
and the load at known distances.
"""

import math

import numpy as np
import pytest
from placed import box, placed_env

from cabletow_env.observation import ObservationLayout

# a robot at heading 90 deg sees a world vector (vx, vy) as (vy, -vx); at 180 deg as (-vx, -vy)


def _names(layout, obs):
    return dict(zip(layout.names, obs.astype(float)))


def test_build_rotates_every_vector_into_the_robot_frame():
    layout = ObservationLayout(teammates=4, lidar_rays=4)
    assert layout.size == 22 + 3 * 4 + 4
    # rows [x, y, theta, vx, vy, omega]: load, robot 0 (heading 90 deg), robot 1, robot 2
    state = np.array([
        [1.0, 2.0, 0.0, 0.3, -0.2, 0.4],
        [3.0, 2.0, math.pi / 2, 0.1, 0.5, -0.7],
        [3.0, 5.0, 0.0, 0.0, 0.0, 0.0],
        [0.5, 2.0, math.pi, 0.0, 0.0, 0.0],
    ])
    att = np.array([[1.25, 2.0], [1.0, 2.25], [0.75, 2.0]])
    obs = layout.build(state, att, length=np.array([1.5, 0.9, 0.8]), angle=np.array([0.3, 0.0, -0.2]),
                       tension=np.array([12.5, 0.0, 0.0]), taut=np.array([1.0, 0.0, 0.0]),
                       goal=np.array([4.0, 6.0]), l0=1.0,
                       lidar_ranges=np.array([[3.0, 6.0, 7.0, 0.6]] * 3), lidar_range=6.0)
    assert obs.shape == (3, layout.size) and obs.dtype == np.float32
    o = obs[0].astype(float)
    want = {
        "x": 3.0, "y": 2.0, "cos_phi": 0.0, "sin_phi": 1.0,
        "vx": 0.5, "vy": -0.1,               # (0.1, 0.5) in the world
        "omega": -0.7,
        "load_dx": 0.0, "load_dy": 2.0,      # the load is 2 m to the robot's left: (-2, 0) in the world
        "load_cos": 0.0, "load_sin": -1.0,   # load heading 0, robot heading 90 deg
        "load_vx": -0.7, "load_vy": -0.2,    # (0.3 - 0.1, -0.2 - 0.5) = (0.2, -0.7) in the world
        "load_omega": 0.4,
        "cable_length": 1.5, "cable_angle": 0.3, "tension": 12.5, "taut": 1.0,
        "goal_dx": 4.0, "goal_dy": -3.0,     # goal - load = (3, 4) in the world
        "attach_dx": 0.0, "attach_dy": 1.75,  # (1.25 - 3, 0) in the world
        # nearest first: robot 2 is 2.5 m away on the left ((-2.5, 0) in the world); robot 1 is 3 m away,
        # straight ahead ((0, 3) in the world; nearer by dx^2 - dy^2, so a wrong distance swaps them);
        # the two further slots are empty
        "mate0_dx": 0.0, "mate0_dy": 2.5, "mate0_mask": 1.0,
        "mate1_dx": 3.0, "mate1_dy": 0.0, "mate1_mask": 1.0,
        "mate2_dx": 0.0, "mate2_dy": 0.0, "mate2_mask": 0.0,
        "mate3_dx": 0.0, "mate3_dy": 0.0, "mate3_mask": 0.0,
        "lidar0": 0.5, "lidar1": 1.0, "lidar2": 1.0, "lidar3": 0.1,  # 7 m is clipped to the 6 m range
    }
    assert set(want) == set(layout.names)
    got = _names(layout, o)
    for k, v in want.items():
        assert got[k] == pytest.approx(v, abs=1e-6), k


def test_cable_length_is_a_fraction_of_l0_and_two_robots_see_each_other():
    """l0 = 2 m: a 1.5 m cable is observed as 0.75.  Two robots 1 m apart along x, both facing +y: each sees the
    other 1 m to its side (robot 1 on robot 0's right, robot 0 on robot 1's left)."""
    layout = ObservationLayout(teammates=2, lidar_rays=0)
    state = np.array([[0.0, 0.0, 0.0, 0, 0, 0],
                      [0.0, 2.0, math.pi / 2, 0, 0, 0],
                      [1.0, 2.0, math.pi / 2, 0, 0, 0]])
    obs = layout.build(state, np.array([[0.0, 0.25], [0.0, 0.25]]), np.array([1.5, 2.0]), np.zeros(2), np.zeros(2),
                       np.zeros(2), np.array([0.0, 5.0]), 2.0, None, 6.0)
    r0, r1 = _names(layout, obs[0]), _names(layout, obs[1])
    assert r0["cable_length"] == pytest.approx(0.75) and r1["cable_length"] == pytest.approx(1.0)
    assert (r0["mate0_dx"], r0["mate0_dy"], r0["mate0_mask"]) == pytest.approx((0.0, -1.0, 1.0))
    assert (r1["mate0_dx"], r1["mate0_dy"], r1["mate0_mask"]) == pytest.approx((0.0, 1.0, 1.0))
    assert r0["mate1_mask"] == 0.0 and r1["mate1_mask"] == 0.0


def test_observation_space_bounds_are_the_documented_table():
    layout = ObservationLayout(teammates=2, lidar_rays=3)
    table = {"x": 50, "y": 50, "cos_phi": 1, "sin_phi": 1, "vx": 5, "vy": 5, "omega": 10, "load_dx": 20,
             "load_dy": 20, "load_cos": 1, "load_sin": 1, "load_vx": 10, "load_vy": 10, "load_omega": 10,
             "cable_angle": math.pi, "goal_dx": 50, "goal_dy": 50, "attach_dx": 20, "attach_dy": 20,
             "mate0_dx": 50, "mate0_dy": 50, "mate1_dx": 50, "mate1_dy": 50}
    one_sided = {"cable_length": 3.0, "tension": 200.0, "taut": 1.0, "mate0_mask": 1.0, "mate1_mask": 1.0,
                 "lidar0": 1.0, "lidar1": 1.0, "lidar2": 1.0}
    assert set(table) | set(one_sided) == set(layout.names) and layout.size == 22 + 6 + 3
    for name, b in table.items():
        i = layout.index(name)
        assert (layout.low[i], layout.high[i]) == pytest.approx((-b, b), rel=1e-6), name
    for name, b in one_sided.items():
        i = layout.index(name)
        assert (layout.low[i], layout.high[i]) == (0.0, pytest.approx(b)), name
    assert layout.lidar_slice == slice(28, 31) and layout.teammate_slice == slice(22, 28)


def test_build_clips_each_entry_to_its_documented_bound():
    layout = ObservationLayout(teammates=1, lidar_rays=0)
    state = np.array([[0.0, 0.0, 0.0, 30.0, 0.0, 20.0],
                      [60.0, -70.0, 0.0, 8.0, -9.0, 12.0]])
    obs = layout.build(state, np.array([[0.25, 0.0]]), np.array([4.0]), np.array([0.0]), np.array([500.0]),
                       np.array([1.0]), np.array([-60.0, 70.0]), 1.0, None, 6.0)
    got = _names(layout, obs[0])
    assert (got["x"], got["y"], got["vx"], got["vy"], got["omega"]) == (50.0, -50.0, 5.0, -5.0, 10.0)
    assert (got["load_dx"], got["load_dy"]) == (-20.0, 20.0)  # (-60, 70)
    assert (got["load_vx"], got["load_vy"], got["load_omega"]) == (10.0, 9.0, 10.0)  # (22, 9), 20
    assert (got["cable_length"], got["tension"]) == (3.0, 200.0)
    assert (got["goal_dx"], got["goal_dy"]) == (-50.0, 50.0)  # goal - load = (-60, 70)
    assert got["mate0_mask"] == 0.0  # a lone robot has no teammate


# ---------------------------------------------------------------------------- the same blocks through the env

# load at (1, 2) turned 90 deg; attachments right (0, -0.25), front (0.25, 0), left (0, 0.25) land at
# (1.25, 2), (1, 2.25), (0.75, 2); robots 0.9 m out along 0, 90 and 180 deg, facing out:
# robot 0 at (2.15, 2) heading 0, robot 1 at (1, 3.15) heading 90 deg, robot 2 at (-0.15, 2) heading 180 deg.
# An obstacle x 4.15 .. 6.15, y 0 .. 3; walls at the bounds, whose inner faces are 0.05 m inside them.
PLACED = dict(n=3, start=(1.0, 2.0, 90.0), cable=0.9, goal=(3.0, -2.0), bounds=(-5.0, -3.0, 10.0, 8.0),
              obstacles=[box((5.15, 1.5), (2.0, 3.0))], lidar=4)

ENV_WANT = {
    "robot_0": {"x": 2.15, "y": 2.0, "cos_phi": 1.0, "sin_phi": 0.0,
                "load_dx": -1.15, "load_dy": 0.0, "load_cos": 0.0, "load_sin": 1.0,
                "goal_dx": 2.0, "goal_dy": -4.0, "attach_dx": -0.9, "attach_dy": 0.0,
                "mate0_dx": -1.15, "mate0_dy": 1.15, "mate1_dx": -2.3, "mate1_dy": 0.0,
                # +x: the obstacle's face at 4.15; +y: top wall 7.95; -x: the load's face at 1.25; -y: wall -2.95
                "lidar": [2.0, 5.95, 0.9, 4.95]},
    "robot_1": {"x": 1.0, "y": 3.15, "cos_phi": 0.0, "sin_phi": 1.0,
                "load_dx": -1.15, "load_dy": 0.0, "load_cos": 1.0, "load_sin": 0.0,
                "goal_dx": -4.0, "goal_dy": -2.0, "attach_dx": -0.9, "attach_dy": 0.0,
                # +y: top wall; -x: left wall -4.95; -y: the load's face at 2.25; +x passes over the
                # obstacle (y = 3.15 > 3) to the right wall 8.95 m away, clipped at 6 m
                "lidar": [4.8, 5.95, 0.9, 6.0]},
    "robot_2": {"x": -0.15, "y": 2.0, "cos_phi": -1.0, "sin_phi": 0.0,
                "load_dx": -1.15, "load_dy": 0.0, "load_cos": 0.0, "load_sin": -1.0,
                "goal_dx": -2.0, "goal_dy": 4.0, "attach_dx": -0.9, "attach_dy": 0.0,
                "mate0_dx": -1.15, "mate0_dy": -1.15, "mate1_dx": -2.3, "mate1_dy": 0.0,
                # -x: left wall; -y: bottom wall; +x: the load's face at 0.75; +y: top wall
                "lidar": [4.8, 4.95, 0.9, 5.95]},
}


def test_reset_observation_of_a_placed_world():
    env = placed_env(**PLACED)
    obs, infos = env.reset(seed=0)
    layout = env.layout
    assert layout.lidar_rays == 4 and layout.teammates == 4
    for agent, want in ENV_WANT.items():
        got = _names(layout, obs[agent])
        for k, v in want.items():
            if k == "lidar":
                np.testing.assert_allclose(obs[agent][layout.lidar_slice], np.array(v) / 6.0, atol=2e-6,
                                           err_msg=agent)
            else:
                assert got[k] == pytest.approx(v, abs=1e-6), (agent, k)
        # at rest, cables 0.9 l0 along the attachments' outward directions: slack, no tension
        for k, v in {"vx": 0, "vy": 0, "omega": 0, "load_vx": 0, "load_vy": 0, "load_omega": 0,
                     "cable_length": 0.9, "cable_angle": 0.0, "tension": 0.0, "taut": 0.0,
                     "mate0_mask": 1.0, "mate1_mask": 1.0, "mate2_mask": 0.0, "mate3_mask": 0.0}.items():
            assert got[k] == pytest.approx(v, abs=1e-6), (agent, k)
    # robot 1's two teammates are equally far (1.15 * sqrt 2): robot 0 at (1.15, -1.15) and robot 2 at
    # (-1.15, -1.15) in the world, both behind it, on its right and on its left
    got = _names(layout, obs["robot_1"])
    mates = sorted([(got["mate0_dx"], got["mate0_dy"]), (got["mate1_dx"], got["mate1_dy"])], key=lambda m: m[1])
    np.testing.assert_allclose(mates, [(-1.15, -1.15), (-1.15, 1.15)], atol=1e-6)
    assert infos["robot_1"]["cable_length"] == pytest.approx(0.9) and not infos["robot_1"]["taut"]


def test_cable_geometry_of_a_swung_robot():
    """Robot 1 (front cable, attachment (1, 2.25) of the load turned 90 deg) moved to 45 deg off the outward
    direction (+y), towards the load's left, which is -x: length 0.8, angle +45 deg."""
    env = placed_env(**PLACED)
    env.reset(seed=0)
    w = env.unwrapped.world
    st = w.body_state()
    d = 0.8 / math.sqrt(2)
    st[2, :2] = (1.0 - d, 2.25 + d)
    att, length, angle = w.cable_geometry(st)
    np.testing.assert_allclose(att, [[1.25, 2.0], [1.0, 2.25], [0.75, 2.0]], atol=1e-12)
    assert length[1] == pytest.approx(0.8) and angle[1] == pytest.approx(math.pi / 4)
    st[2, :2] = (1.0 + d, 2.25 + d)  # the other way: -45 deg
    assert w.cable_geometry(st)[2][1] == pytest.approx(-math.pi / 4)
    st[2, :2] = (1.0, 2.25 - 0.5)  # straight back through the load: +-pi (wrapped)
    assert abs(w.cable_geometry(st)[2][1]) == pytest.approx(math.pi)

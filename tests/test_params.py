"""The default attachment layout and the parameter record's round trip, against hand values."""

import math

import numpy as np
import pytest

from cabletow_env.params import (CableParams, LoadParams, PhysicalParams, RobotParams, attachment_point,
                                 default_attachment_angles)


@pytest.mark.parametrize("n, degrees", [
    (1, [0]),
    (2, [-90, 90]),
    (3, [-90, 0, 90]),                     # the paper's right, front, left
    (5, [-90, -45, 0, 45, 90]),            # up to five: spread over the front half
    (6, [-90, -30, 30, 90, 150, 210]),     # six or more: all round, from the right face
])
def test_default_attachment_angles(n, degrees):
    np.testing.assert_allclose(default_attachment_angles(n), np.radians(degrees), atol=1e-12)


def test_attachment_points_on_the_half_metre_box():
    """A ray from the centre of the 0.5 x 0.5 box at -30 deg leaves through the right face x = 0.25, at
    y = -0.25 tan 30 = -0.1443; at 90 deg through the top face; at 150 deg through the left face."""
    assert attachment_point(math.radians(-30), 0.5, 0.5) == pytest.approx((0.25, -0.25 * math.tan(math.pi / 6)))
    assert attachment_point(math.pi / 2, 0.5, 0.5) == pytest.approx((0.0, 0.25), abs=1e-12)
    assert attachment_point(math.radians(150), 0.5, 0.5) == pytest.approx((-0.25, 0.25 * math.tan(math.pi / 6)))
    # a 1.0 x 0.5 box: at 45 deg the ray leaves through the top face y = 0.25 at x = 0.25
    assert attachment_point(math.pi / 4, 1.0, 0.5) == pytest.approx((0.25, 0.25))
    six = PhysicalParams(n_robots=6).attachments
    assert six[1] == pytest.approx((0.25, -0.25 * math.tan(math.pi / 6)))


def test_params_round_trip_and_replace():
    p = PhysicalParams(load=LoadParams(mass=5.0), robot=RobotParams(f_stall=20.0), cable=CableParams(length=1.2),
                       n_robots=2, attachments=((0.25, 0.1), (-0.25, 0.0)), substeps=4)
    q = PhysicalParams.from_dict(p.to_dict())
    assert q == p and q.load.mass == 5.0 and q.robot.f_stall == 20.0 and q.cable.length == 1.2
    assert q.attachments == ((0.25, 0.1), (-0.25, 0.0))
    # left-out sections and attachments take their defaults (the default layout for two robots: right, left)
    assert PhysicalParams.from_dict({}) == PhysicalParams()
    two = PhysicalParams.from_dict({"n_robots": 2, "attachments": None})
    assert two.load == LoadParams() and two.robot == RobotParams() and two.cable == CableParams()
    assert two.attachments == ((0.0, -0.25), (0.0, 0.25))
    assert p.to_dict()["robot"]["f_stall"] == 20.0 and p.to_dict()["policy_dt"] == 0.05
    r = p.replace(policy_dt=0.1)
    assert r.policy_dt == 0.1 and r.physics_dt == pytest.approx(0.025) and p.policy_dt == 0.05


def test_moments_of_inertia_of_the_load_and_the_robots_by_hand():
    """A uniform box of mass m and sides a, b turns about its centre with I = m (a^2 + b^2) / 12:
    nominal load 1 (0.5^2 + 0.5^2) / 12 = 1/24 = 0.041667 kg m^2, heavy load 5/24 = 0.208333, a robot
    12 (0.5^2 + 0.3^2) / 12 = 0.34 kg m^2, a 0.8 x 0.4 m load of 2 kg 2 (0.64 + 0.16) / 12 = 0.133333.
    The simulator's bodies carry these moments (a /6 would make every body twice as hard to turn)."""
    from cabletow_env import cabletow_v0

    assert LoadParams().moment == pytest.approx(1 / 24, rel=1e-12)
    assert LoadParams(mass=5.0).moment == pytest.approx(5 / 24, rel=1e-12)
    assert LoadParams(mass=2.0, width=0.8, height=0.4).moment == pytest.approx(0.8 / 6, rel=1e-12)
    assert RobotParams().moment == pytest.approx(0.34, rel=1e-12)
    for load, moment in (("nominal", 1 / 24), ("heavy", 5 / 24)):
        env = cabletow_v0.parallel_env(scenario="open_field", load=load, lidar=False)
        env.reset(seed=0)
        w = env.unwrapped.world
        assert w.load.moment == pytest.approx(moment, rel=1e-9)
        assert [r.moment for r in w.robots] == pytest.approx([0.34] * 3, rel=1e-9)

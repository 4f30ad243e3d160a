"""The traction envelope F(v) = f_stall * max(f_min_fraction, 1 - |v| / v_free): one function
(RobotParams.traction) for the simulator's drive caps and the planner's force bound, checked against hand
values with the defaults 14 N, 1.2 m/s, 0.2 (the floor 2.8 N from |v| = 0.96 m/s on)."""

import math

import casadi as ca
import numpy as np
import pytest

from baselines.centralized import CentralizedConfig, CentralNLP
from cabletow_env.params import PhysicalParams, RobotParams

# speed (m/s) -> traction (N), by hand
HAND = [(0.0, 14.0), (0.3, 10.5), (0.6, 7.0), (-0.6, 7.0), (0.9, 3.5), (0.96, 2.8), (1.0, 2.8), (1.5, 2.8)]


def test_traction_by_hand_for_floats_arrays_and_casadi():
    rp = RobotParams()
    v = np.array([s for s, _ in HAND])
    want = np.array([f for _, f in HAND])
    np.testing.assert_allclose([rp.traction(float(s)) for s in v], want, atol=1e-12)
    np.testing.assert_allclose(rp.traction(v), want, atol=1e-12)
    x = ca.SX.sym("v")
    fn = ca.Function("traction", [x], [rp.traction(x)])
    np.testing.assert_allclose([float(fn(s)) for s in v], want, atol=1e-12)
    # no floor: the plain linear envelope, zero at v_free
    assert RobotParams(f_min_fraction=0.0).traction(1.2) == pytest.approx(0.0, abs=1e-12)


def test_simulator_drive_cap_follows_the_envelope():
    from cabletow_env.physics import World

    prm = PhysicalParams(n_robots=3)
    w = World(prm, (-10, -10, 10, 10), [], (0.0, 0.0, 0.0),
              np.array([[0.0, -1.2, 0.0], [1.2, 0.0, 0.0], [0.0, 1.2, 0.0]]))
    w.command(np.zeros((3, 2)), np.zeros(3), np.array([0.0, 0.6, 1.0]))
    assert [d.max_force for d in w.drives] == pytest.approx([14.0, 7.0, 2.8])


def _planner_caps(speeds):
    """The force bound of the planner's NLP at knot 0 for one robot moving at each speed: the row
    |u|^2 - cap^2 <= 0 is the one that grows by exactly 4 when u goes from 0 to (2, 0), and at u = 0 its value
    is -cap^2."""
    cfg = CentralizedConfig(parallel=False, horizon=4, dt=0.3, max_obstacles=1)
    nlp = CentralNLP(PhysicalParams(n_robots=1), cfg)
    p = np.zeros(nlp.npar)
    caps = []
    for v in speeds:
        w = np.zeros(nlp.nw)
        w[8] = v  # robot 0's vx at knot 0
        g0 = np.asarray(nlp.eval_fn(w, p)[1]).ravel()
        w[nlp.nx] = 2.0  # robot 0's force x at knot 0
        g1 = np.asarray(nlp.eval_fn(w, p)[1]).ravel()
        rows = np.flatnonzero(np.abs(g1 - g0 - 4.0) < 1e-9)
        assert len(rows) == 1
        caps.append(math.sqrt(-g0[rows[0]]))
    return caps


def test_planner_force_bound_is_the_simulator_envelope():
    """The planner evaluates the envelope at its smoothed speed sqrt(v^2 + 1e-4); at 1 m/s that is on the
    2.8 N floor, where the linear envelope alone would allow 14 (1 - 1/1.2) = 2.33 N."""
    rp = RobotParams()
    speeds = [0.0, 0.3, 0.6, 1.0]
    caps = _planner_caps(speeds)
    np.testing.assert_allclose(caps, [rp.traction(math.sqrt(v * v + 1e-4)) for v in speeds], rtol=1e-9)
    assert caps[3] == pytest.approx(2.8)
    assert caps[1] == pytest.approx(10.5, abs=0.01)

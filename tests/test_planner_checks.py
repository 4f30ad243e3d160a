"""The expert's own bookkeeping, against numbers worked out by hand: the independent feasibility check of the
centralized NLP on infeasible points, the mode-switching penalty of the selection, and the wall boxes the
decentralized planners avoid."""

import math
import types

import numpy as np
import pytest

from baselines.centralized import CentralizedConfig, CentralizedPlanner
from baselines.expert import ExpertPolicy, load_expert_config, wall_boxes
from baselines.modes import select_best
from baselines.parallel import solve_task
from cabletow_env import cabletow_v0
from cabletow_env.params import PhysicalParams
from cabletow_env.snapshot import BodyState, CableState, Snapshot


def _one_robot_snap(l_start=1.0):
    """The load at the origin, one robot straight ahead of the front attachment (0.25, 0), its cable taut."""
    prm = PhysicalParams(n_robots=1)
    robot = BodyState(0.25 + l_start, 0.0, 0.0, 0.0, 0.0, 0.0)
    cable = CableState(l_start, 0.0, 0.0, True, (0.25, 0.0), (0.25, 0.0), False)
    return Snapshot(0.0, 0, BodyState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), (robot,), (cable,), (), (6.0, 0.0), 0.3,
                    (-10.0, -10.0, 10.0, 10.0), prm, "test")


@pytest.fixture(scope="module")
def solved():
    """A converged taut-mode solve for one robot towing the nominal load 1.5 m along +x."""
    cfg = CentralizedConfig(parallel=False, horizon=8, dt=0.3, max_obstacles=1)
    pl = CentralizedPlanner(PhysicalParams(n_robots=1), cfg)
    snap = _one_robot_snap()
    goal = np.array([1.5, 0.0, 0.0])
    A, b, _, _ = pl._obstacles(snap, goal, [])
    p = pl.nlp.params_vector(pl._x_init(snap), goal, 0.0, A, b)
    task = pl._task(snap, goal, (1,), p, A, b)
    out = solve_task(pl.nlp, task)
    assert out["converged"] and out["violation"] <= cfg.feasibility_tol
    yield pl.nlp, task, out["x"]
    pl.close()


def test_violation_of_a_point_outside_its_variable_bounds(solved):
    nlp, t, x = solved
    base = nlp.violation(x, t.p, t.lbx, t.ubx, t.lbg, t.ubg)[0]
    assert base <= nlp.cfg.feasibility_tol
    j = nlp.nk + 6  # robot 0's x at knot 1
    ubx = t.ubx.copy()
    ubx[j] = x[j] - 0.3
    assert nlp.violation(x, t.p, t.lbx, ubx, t.lbg, t.ubg)[0] == pytest.approx(0.3, abs=base + 1e-9)
    lbx = t.lbx.copy()
    lbx[j] = x[j] + 0.45
    assert nlp.violation(x, t.p, lbx, t.ubx, t.lbg, t.ubg)[0] == pytest.approx(0.45, abs=base + 1e-9)


def test_violation_of_a_constraint_row(solved):
    """The taut cable's l^2 row at the last knot is l0^2 = 1: a lower bound of 1.7 is missed by 0.7, an upper
    bound of 0.6 by 0.4."""
    nlp, t, x = solved
    row = nlp.len_rows[nlp.N - 1, 0]
    assert t.lbg[row] == t.ubg[row] == 1.0  # the taut mode holds l = l0
    lbg, ubg = t.lbg.copy(), t.ubg.copy()
    lbg[row] = 1.7
    assert nlp.violation(x, t.p, t.lbx, t.ubx, lbg, t.ubg)[0] == pytest.approx(0.7, abs=2e-3)
    ubg[row] = 0.6
    assert nlp.violation(x, t.p, t.lbx, t.ubx, t.lbg, ubg)[0] == pytest.approx(0.4, abs=2e-3)


def test_violation_of_an_overstretched_cable(solved):
    """Every knot of the robot moved 0.5 m further along +x, the direction of its cable: the cable is then
    1.5 m long against l0 = 1, an l^2 row off by 1.5^2 - 1 = 1.25 (the cable stays within a few degrees of +x
    while the load is towed along x, so at least 1.2)."""
    nlp, t, x = solved
    far = x.reshape(nlp.N, nlp.nk).copy()
    far[:, 6] += 0.5
    viol = nlp.violation(far.ravel(), t.p, t.lbx, t.ubx, t.lbg, t.ubg)[0]
    assert 1.2 <= viol <= 1.3


# ---------------------------------------------------------------------------- mode switching


def _result(mode, metric):
    out = {"converged": True, "violation": 0.0, "status": "Solve_Succeeded", "iters": 10, "time": 0.0,
           "cost": metric, "metric": metric, "x": np.zeros(1), "lam_x": np.zeros(1), "lam_g": np.zeros(1),
           "mode": mode}
    return (mode, out, None)


def _records(cfg, results, prev_mode):
    stub = types.SimpleNamespace(cfg=cfg, _warm={})
    return CentralizedPlanner._records(stub, types.SimpleNamespace(time=0.0), results, prev_mode)


@pytest.mark.parametrize("penalty", [0.5, 0.7])
def test_a_mode_switch_costs_the_configured_penalty_per_cable(penalty):
    cfg = CentralizedConfig(switch_penalty=penalty, warm_start=False)
    recs = _records(cfg, [_result((1, 1, 0), 3.0), _result((0, 1, 1), 3.0), _result((1, 1, 1), 3.0)], (1, 1, 0))
    assert [r["metric12"] for r in recs] == [3.0, 3.0, 3.0]
    # (0, 1, 1) differs from (1, 1, 0) in two cables, (1, 1, 1) in one
    assert [r["metric"] for r in recs] == pytest.approx([3.0, 3.0 + 2 * penalty, 3.0 + penalty])
    # without a previous mode nothing is a switch
    assert [r["metric"] for r in _records(cfg, [_result((0, 1, 1), 3.0)], None)] == [3.0]


def test_the_expert_keeps_its_mode_against_a_slightly_better_one():
    """The expert's configuration (configs/expert.yaml, CentralizedConfig defaults): a mode that is better by
    less than the penalty of its switches is not chosen.  (0, 1, 1) beats the previous (1, 1, 0) by 0.2 in the
    metric (12), and switching two cables costs more than that."""
    cfg = CentralizedConfig.from_dict(load_expert_config()["centralized"])
    assert cfg.switch_penalty > 0.1  # "plus a small penalty for switching modes" (README, the expert)
    recs = _records(cfg, [_result((0, 1, 1), 2.8), _result((1, 1, 0), 3.0)], (1, 1, 0))
    assert select_best(recs)["mode"] == (1, 1, 0)
    # and a mode better by more than the penalty is chosen
    recs = _records(cfg, [_result((0, 1, 1), 3.0 - 2 * cfg.switch_penalty - 0.1), _result((1, 1, 0), 3.0)],
                    (1, 1, 0))
    assert select_best(recs)["mode"] == (0, 1, 1)


# ---------------------------------------------------------------------------- walls


def _walls(xmin, ymin, xmax, ymax, t):
    """The four boxes written out: bottom and top span the corners, left and right sit between them."""
    def r(x0, y0, x1, y1):
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)
    return [r(xmin - t, ymin - t, xmax + t, ymin), r(xmin - t, ymax, xmax + t, ymax + t),
            r(xmin - t, ymin, xmin, ymax), r(xmax, ymin, xmax + t, ymax)]


def test_wall_boxes_are_half_a_metre_thick_just_outside_the_bounds():
    for got, want in zip(wall_boxes((0.0, 0.0, 4.0, 2.0)), _walls(0.0, 0.0, 4.0, 2.0, 0.5), strict=True):
        np.testing.assert_allclose(got, want)
    # bottom wall: x -0.5 .. 4.5, y -0.5 .. 0
    np.testing.assert_allclose(wall_boxes((0, 0, 4, 2), thickness=0.2)[0], [[-0.2, -0.2], [4.2, -0.2], [4.2, 0], [-0.2, 0]])


def test_the_decentralized_planners_avoid_the_scenario_obstacles_and_the_wall_boxes():
    """narrow_gap (bounds -3, -4.5, 11, 4.5; two wall pieces at x = 4): each robot's planner gets the two
    obstacles and the four 0.5 m wall boxes outside the bounds."""
    from test_expert import _StubExpert, _TranslatingPlanner

    env = cabletow_v0.parallel_env(scenario="narrow_gap", n_robots=3, lidar=False)
    obs, _ = env.reset(seed=0)
    pol = _StubExpert(_TranslatingPlanner())
    pol.reset(env, seed=0)
    seen = []
    for d in pol.decentralized:
        solve = d.solve

        def spy(state, goal, obstacles, *a, _solve=solve, **k):
            seen.append([np.asarray(o, float) for o in obstacles])
            return _solve(state, goal, obstacles, *a, **k)
        d.solve = spy
    pol.act(obs)
    assert len(seen) == 3
    scenario = [np.asarray(o, float) for o in env.unwrapped.snapshot().obstacles]
    want = scenario + _walls(-3.0, -4.5, 11.0, 4.5, 0.5)
    for got in seen:
        assert len(got) == len(want)
        for g, w in zip(got, want):
            np.testing.assert_allclose(g, w)
    pol.close()
    env.close()
    assert math.isclose(scenario[0][:, 0].min(), 3.8)  # the gap's wall pieces, x 3.8 .. 4.2

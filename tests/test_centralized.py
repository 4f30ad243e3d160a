"""Centralized trajectory optimization (problem 9): constraints checked independently of the solver."""

import dataclasses
import math
import multiprocessing as mp
import os
import subprocess
import sys

import numpy as np
import pytest

from baselines.centralized import CentralizedConfig, CentralizedPlanner, CentralPlan, neighbour_pairs, team_shapes
from baselines.duality import polygon_distance
from baselines.modes import all_modes, candidate_modes, select_best, switch_cost
from cabletow_env.params import LoadParams, PhysicalParams
from cabletow_env.snapshot import BodyState, CableState, Snapshot

OBSTACLE = np.array([[2.6, 1.9], [1.6, 1.9], [1.6, 0.9], [2.6, 0.9]])  # 1 m box up and to the left of the path


def make_snap(n=3, mass=1.0, l_start=0.95, obstacles=(), taut=False):
    prm = PhysicalParams(n_robots=n, load=LoadParams(mass=mass))
    robots, cables = [], []
    for a in prm.attachments:
        al = math.atan2(a[1], a[0])
        pos = np.array(a) + l_start * np.array([math.cos(al), math.sin(al)])
        robots.append(BodyState(pos[0], pos[1], al, 0.0, 0.0, 0.0))
        cables.append(CableState(l_start, 0.0, 0.0, taut, tuple(a), tuple(a), False))
    return Snapshot(0.0, 0, BodyState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), tuple(robots), tuple(cables),
                    tuple(obstacles), (6.0, 0.0), 0.3, (-10.0, -10.0, 10.0, 10.0), prm, "test")


def numpy_dynamics(prm, cfg, load, load_vel, robots, robot_vel, force, tension):
    """Eqs. (1)-(3) written again in numpy: d/dt of the state at one knot.  With ``friction="smooth"`` the load's
    accelerations include the documented smoothed friction; with "coulomb" they are the cables' alone (the
    friction acts per interval and is checked by ``check_coulomb``)."""
    lp, rp = prm.load, prm.robot
    att = np.asarray(prm.attachments)
    c, s = math.cos(load[2]), math.sin(load[2])
    R = np.array([[c, -s], [s, c]])
    F, tau = np.zeros(2), 0.0
    racc = []
    for i in range(len(att)):
        arm = R @ att[i]
        d = robots[i] - (load[:2] + arm)
        e = d / np.linalg.norm(d)
        F += tension[i] * e
        tau += tension[i] * (arm[0] * e[1] - arm[1] * e[0])
        racc.append((force[i] - tension[i] * e) / rp.mass)
    v = load_vel[:2]
    if cfg.friction == "smooth":
        fric = lp.mu_tan * lp.mass * prm.g * v / math.sqrt(v @ v + cfg.friction_eps_v**2)
        a_l = (F - fric) / lp.mass
        alpha = (tau - lp.mu_tor * lp.mass * prm.g * math.tanh(load_vel[2] / cfg.friction_eps_w)) / lp.moment
    else:
        a_l, alpha = F / lp.mass, tau / lp.moment
    return np.concatenate([load_vel, a_l, [alpha], robot_vel.ravel(), np.ravel(racc)])


def check_coulomb(plan, prm, cfg, f):
    """Coulomb's law on every interval, from the plan's trajectory alone: the friction force and torque that the
    load's velocity change leaves over after the cables' mean pull are within the limits mu_tan m g and
    mu_tor m g, and where the load moves at the end of the interval they are AT the limit and oppose the motion."""
    lp = prm.load
    Fc, Tc = lp.mu_tan * lp.mass * prm.g, lp.mu_tor * lp.mass * prm.g
    v = plan.load_vel
    fric = lp.mass * ((v[1:, :2] - v[:-1, :2]) / cfg.dt - (f[1:, 3:5] + f[:-1, 3:5]) / 2)
    torq = lp.moment * ((v[1:, 2] - v[:-1, 2]) / cfg.dt - (f[1:, 5] + f[:-1, 5]) / 2)
    assert np.linalg.norm(fric, axis=1).max() <= Fc * (1 + 1e-3) + 1e-3
    assert np.abs(torq).max() <= Tc * (1 + 1e-3) + 1e-3
    for k in range(len(fric)):
        speed = float(np.linalg.norm(v[k + 1, :2]))
        if speed > 0.02:  # sliding: friction at the limit, against the velocity
            np.testing.assert_allclose(fric[k], -Fc * v[k + 1, :2] / speed, atol=0.02 * Fc)
        if abs(v[k + 1, 2]) > 0.02:
            np.testing.assert_allclose(torq[k], -Tc * np.sign(v[k + 1, 2]), atol=0.02 * Tc)


@pytest.fixture(scope="module")
def planner3():
    cfg = CentralizedConfig(parallel=False, horizon=12, dt=0.3, max_obstacles=2)
    pl = CentralizedPlanner(PhysicalParams(n_robots=3), cfg)
    yield pl
    pl.close()


def check_plan(plan: CentralPlan, prm: PhysicalParams, cfg: CentralizedConfig, obstacles, tol=2e-3, slack_now=None):
    """Every constraint of (9), recomputed.  ``slack_now[i]``: cable i was slack at the start, so a taut cable
    of the mode must be at l0 only from knot cfg.taut_from_knot on, with no tension before."""
    N, n = plan.robots.shape[:2]
    l0 = prm.cable.length
    # trapezoidal collocation residual (9d), recomputed
    # [pose, vel, robot positions, robot velocities], the order numpy_dynamics returns derivatives in
    X = np.concatenate([plan.load, plan.load_vel,
                        np.stack([plan.robots[:, :, 0], plan.robots[:, :, 1]], -1).reshape(N, -1),
                        plan.robot_vel.reshape(N, -1)], 1)
    f = np.array([numpy_dynamics(prm, cfg, plan.load[k], plan.load_vel[k], plan.robots[k], plan.robot_vel[k],
                                 plan.force[k], plan.tension[k]) for k in range(N)])
    res = X[1:] - X[:-1] - cfg.dt / 2 * (f[1:] + f[:-1])
    if cfg.friction == "coulomb":
        check_coulomb(plan, prm, cfg, f)
        res[:, 3:6] = 0.0  # the load's velocities: checked against Coulomb's law there
    assert np.abs(res).max() < tol, f"dynamics residual {np.abs(res).max():.2e}"
    # cable modes (9e)
    for i, taut in enumerate(plan.mode):
        if taut:
            k0 = cfg.taut_from_knot if slack_now is not None and slack_now[i] else 0
            np.testing.assert_allclose(plan.cable_length[k0:, i], l0, atol=tol)
            assert plan.tension[:, i].min() >= -tol
            assert plan.cable_length[:k0, i].max(initial=0.0) <= l0 + tol
            np.testing.assert_allclose(plan.tension[:k0, i], 0.0, atol=tol)
        else:
            assert plan.cable_length[:, i].max() <= l0 + tol
            np.testing.assert_allclose(plan.tension[:, i], 0.0, atol=tol)
    assert plan.cable_length.min() >= prm.cable.min_length - tol
    # state and input limits (9b, 9c)
    assert np.abs(plan.cable_angle).max() <= math.pi / 2 + tol
    assert np.linalg.norm(plan.robot_vel, axis=-1).max() <= prm.robot.v_sagittal_max + tol
    assert np.linalg.norm(plan.force, axis=-1).max() <= prm.robot.f_stall + tol
    for i, j in neighbour_pairs(np.asarray(prm.attachments)):
        assert np.linalg.norm(plan.robots[:, i] - plan.robots[:, j], axis=-1).min() >= cfg.d_robot - tol
    # collision avoidance (9f), by vertex/edge geometry
    lw, lh = prm.load.width / 2, prm.load.height / 2
    box = np.array([[lw, lh], [-lw, lh], [-lw, -lh], [lw, -lh]])
    shapes = team_shapes(np.asarray(prm.attachments), cfg.team_polygon)
    slack = 0.02  # the penalised slack eps may eat a little of d
    for k in range(N):
        c, s = math.cos(plan.load[k, 2]), math.sin(plan.load[k, 2])
        corners = box @ np.array([[c, -s], [s, c]]).T + plan.load[k, :2]
        verts = {-1: plan.load[k, :2], **{i: plan.robots[k, i] for i in range(n)}}
        for obs in obstacles:
            assert polygon_distance(corners, obs) >= cfg.d_load - slack
            for sh in shapes:
                assert polygon_distance(np.array([verts[j] for j in sh]), obs) >= plan.d_team - slack


def test_two_clearances(planner3):
    """The preferred team clearance where it allows progress, the minimum one where it blocks the way."""
    # open space: one round of 8 modes with the preferred clearance
    free = planner3.plan(make_snap(3), np.array([2.0, 0.0]), [])
    assert free.success and free.n_solves == 8 and free.d_team == planner3.cfg.d_team == 0.6
    # a 1.4 m opening just ahead (x = 1.0 .. 1.4, y = -0.7 .. 0.7): robot centres 0.6 m from both sides
    # would have to be within 0.1 m of the centre line, impossible for a 3-robot team (a side robot is always
    # at least 0.25 m off its load's centre line); 0.35 m leaves 0.35 m
    top = np.array([[1.4, 0.7], [1.0, 0.7], [1.0, 3.0], [1.4, 3.0]])[::-1]
    bottom = np.array([[1.0, -0.7], [1.4, -0.7], [1.4, -3.0], [1.0, -3.0]])[::-1]
    obstacles = [top, bottom]
    planner = CentralizedPlanner(PhysicalParams(n_robots=3), CentralizedConfig(parallel=False))
    try:
        before = planner.n_relaxed
        plan = planner.plan(make_snap(3, obstacles=tuple(obstacles)), np.array([2.5, 0.0]), obstacles)
        assert plan.success and plan.n_solves == 16 and plan.d_team == planner.cfg.d_team_min == 0.35
        assert planner.n_relaxed == before + 1
        check_plan(plan, planner.params, planner.cfg, obstacles, slack_now=[True] * 3)
        assert plan.load[-1, 0] > 1.0  # and it goes into the opening
        # the next relax_hold (2) replans start with the minimum clearance: one round each
        for _ in range(planner.cfg.relax_hold):
            again = planner.plan(make_snap(3, obstacles=tuple(obstacles)), np.array([2.5, 0.0]), obstacles)
            assert again.n_solves == 8 and again.d_team == 0.35
        assert planner.n_relaxed == before + 1 + planner.cfg.relax_hold
    finally:
        planner.close()


def test_config_unknown_key_names_it():
    with pytest.raises(ValueError, match="horizn") as e:
        CentralizedConfig.from_dict({"horizn": 10})
    assert "horizon" in str(e.value)  # the allowed keys are listed
    with pytest.raises(ValueError, match="modes"):
        CentralizedConfig(modes="magic")
    assert CentralizedConfig.from_dict({"horizon": 10}).horizon == 10


def test_team_shapes_hand_cases():
    assert team_shapes(np.array([[0.25, 0.0]])) == [(-1, 0)]
    assert team_shapes(PhysicalParams(n_robots=2).attachments) == [(-1, 0, 1)]
    assert team_shapes(PhysicalParams(n_robots=3).attachments) == [(0, 1, 2)]
    # 4 robots over the front half: 3 fan triangles, no closing one (gap of 180 deg at the back)
    assert team_shapes(PhysicalParams(n_robots=4).attachments) == [(-1, 0, 1), (-1, 1, 2), (-1, 2, 3)]
    # 6 robots all round: 6 triangles incl. the closing one
    sh6 = team_shapes(PhysicalParams(n_robots=6).attachments)
    assert len(sh6) == 6 and all(t[0] == -1 for t in sh6)
    assert team_shapes(PhysicalParams(n_robots=6).attachments, "hull") == [(-1, 0, 1, 2, 3, 4, 5)]
    assert neighbour_pairs(PhysicalParams(n_robots=3).attachments) == [(0, 1), (1, 2)]
    assert len(neighbour_pairs(PhysicalParams(n_robots=6).attachments)) == 6


def test_modes_enumeration_and_budget():
    assert len(all_modes(3)) == 8 and len(set(all_modes(3))) == 8
    rng = np.random.default_rng(0)
    assert candidate_modes(3, None, 3, 4, rng) == all_modes(3)
    prev = (1, 0, 1, 0, 1, 0)
    c = candidate_modes(6, prev, 3, 5, rng)
    assert len(c) == 5 and len(set(c)) == 5
    assert c[0] == prev and (1,) * 6 in c
    assert any(switch_cost(m, prev) == 1 for m in c)  # the one-flip neighbour
    assert switch_cost((1, 1, 0), (0, 1, 1)) == 2 and switch_cost((1, 1), None) == 0
    recs = [{"success": False, "violation": 0.0, "metric": 0.0}, {"success": True, "violation": 1e-6, "metric": 5.0}]
    assert select_best(recs) is recs[1]


def test_fixed_mode_solve_satisfies_constraints(planner3):
    """Mode (1, 1, 0): robots 0 and 1 taut, robot 2 slack; obstacle near the path.

    (Mode (1, 0, 1), the two side robots taut and the front one slack, has a symmetric local minimum
    from this cold start in which the side robots pull against each other and the load stays put.)"""
    snap = make_snap(3, obstacles=(OBSTACLE,))
    plan = planner3.solve_mode(snap, np.array([2.0, 0.0, 0.0]), [OBSTACLE], (1, 1, 0))
    assert plan.success, plan.status
    # one solve, or two when the preferred team clearance blocked progress (see test_two_clearances)
    assert plan.mode == (1, 1, 0) and plan.n_solves == (1 if plan.d_team == planner3.cfg.d_team else 2)
    assert plan.n_obstacles == 1
    check_plan(plan, planner3.params, planner3.cfg, [OBSTACLE], slack_now=[True] * 3)
    # it went somewhere: the load moved towards the goal
    assert plan.load[-1, 0] > 0.1
    # taut cables pull (some tension), slack ones do not
    assert plan.tension[:, [0, 1]].max() > 0.1
    # cables taut at the start: (9e) over the whole horizon
    snap = make_snap(3, l_start=1.0, obstacles=(OBSTACLE,), taut=True)
    plan = planner3.solve_mode(snap, np.array([2.0, 0.0, 0.0]), [OBSTACLE], (1, 1, 0))
    assert plan.success, plan.status
    check_plan(plan, planner3.params, planner3.cfg, [OBSTACLE], slack_now=[False] * 3)
    assert plan.load[-1, 0] > 0.1


def test_plan_selects_among_all_modes_and_warm_starts(planner3):
    # cables taut at the start (from slack cables, mode (1, 0, 1) runs into max_iter cold and warm alike)
    snap = make_snap(3, l_start=1.0, taut=True)
    planner3.reset()  # no warm starts left from the tests before (the fixture is shared)
    plan = planner3.plan(snap, np.array([2.0, 0.5]), [])
    assert plan.n_solves == 8 and len(plan.per_mode) == 8
    assert plan.success, plan.status
    ok = [r for r in plan.per_mode if r["success"]]
    assert plan.metric == pytest.approx(min(r["metric"] for r in ok))
    check_plan(plan, planner3.params, planner3.cfg, [], slack_now=[False] * 3)
    # the same problem again: every mode starts warm (primal + dual) and needs far fewer iterations
    again = planner3.plan(snap, np.array([2.0, 0.5]), [], prev=plan)
    assert again.success
    assert sum(r["iters"] for r in again.per_mode) < sum(r["iters"] for r in plan.per_mode) / 3


def test_failing_solve_reports_instead_of_raising():
    cfg = CentralizedConfig(parallel=False, horizon=8, max_iter=1)
    with CentralizedPlanner(PhysicalParams(n_robots=2), cfg) as pl:
        plan = pl.plan(make_snap(2), np.array([3.0, 0.0, 0.0]), [])
        assert not plan.success
        # every mode failed with the preferred clearance, so all were tried again with the minimum one
        assert plan.n_failed == 4 and plan.n_solves == 8
        assert "failed" in plan.status
        assert plan.robots.shape == (8, 2, 2)  # a record is still returned


def test_solves_stop_at_an_iteration_count_not_at_a_cpu_time():
    """A replan depends on its inputs alone.  IPOPT's CPU-time limit counts the process's CPU time, which grows
    with what else runs on the machine, so solves stop at max_iter and max_cpu_time is only a safety net (the
    longest solve measured took 13 s of CPU)."""
    assert CentralizedConfig().max_cpu_time >= 30.0
    small = CentralizedConfig(parallel=False, horizon=8, max_iter=3)
    plans = []
    for _ in range(2):
        with CentralizedPlanner(PhysicalParams(n_robots=2), small) as pl:
            assert pl.nlp.ipopt_options["max_iter"] == 3
            assert pl.nlp.ipopt_options["max_cpu_time"] == small.max_cpu_time
            plans.append(pl.plan(make_snap(2), np.array([3.0, 0.0, 0.0]), []))
    assert all(r["iters"] <= 3 for r in plans[0].per_mode)
    assert any(r["status"] == "Maximum_Iterations_Exceeded" for r in plans[0].per_mode)
    # the same inputs give the same plan, number for number
    np.testing.assert_array_equal(plans[0].robots, plans[1].robots)
    assert [r["iters"] for r in plans[0].per_mode] == [r["iters"] for r in plans[1].per_mode]


def test_bad_inputs_raise_clear_errors(planner3):
    with pytest.raises(ValueError, match="n_robots=3"):
        planner3.plan(make_snap(2), np.array([1.0, 0.0]), [])
    with pytest.raises(ValueError, match="local_goal"):
        planner3.plan(make_snap(3), np.array([1.0]), [])
    with pytest.raises(ValueError, match="mode"):
        planner3.solve_mode(make_snap(3), np.array([1.0, 0.0]), [], (1, 2, 0))
    z = np.zeros((2, 1))
    other = CentralPlan(np.arange(2.0), np.zeros((2, 3)), np.zeros((2, 1, 2)), z, z, z, (1,), 0, 0, 0, True, "", 1, 0)
    with pytest.raises(ValueError, match="prev plan"):
        planner3.plan(make_snap(3), np.array([1.0, 0.0]), [], prev=other)
    with pytest.raises(ValueError, match="obstacles"):
        planner3.plan(make_snap(3), np.array([1.0, 0.0]), [np.zeros((2, 2))])


def test_shifted_plan_hand_numbers():
    N = 4
    t = np.arange(N) * 0.5
    load = np.stack([t, np.zeros(N), np.zeros(N)], 1)  # moving at 2 m/s... x = t
    robots = np.zeros((N, 1, 2))
    robots[:, 0, 0] = 2 * t
    z = np.zeros((N, 1))
    p = CentralPlan(t, load, robots, z, z + 1, z, (1,), 0.0, 0.0, 0.0, True, "ok", 1, 0)
    q = p.shifted(0.25)
    np.testing.assert_allclose(q.load[:, 0], [0.25, 0.75, 1.25, 1.5])  # held at the end
    np.testing.assert_allclose(q.robot_path(0)[:, 0], [0.5, 1.5, 2.5, 3.0])
    assert q.start_time == 0.25
    with pytest.raises(ValueError):
        p.robot_path(1)


def test_parallel_pool_matches_sequential_and_cleans_up():
    prm = PhysicalParams(n_robots=1)
    snap = make_snap(1)
    goal = np.array([1.5, 0.3, 0.0])
    kw = dict(horizon=8, dt=0.3, max_obstacles=1)
    with CentralizedPlanner(prm, CentralizedConfig(parallel=False, **kw)) as seq:
        a = seq.plan(snap, goal, [])
    par = CentralizedPlanner(prm, CentralizedConfig(parallel=True, workers=2, **kw))
    procs = list(par._pool._ex._processes.values())
    assert len(procs) == 2 and all(p.is_alive() for p in procs)
    b = par.plan(snap, goal, [])
    par.close()
    assert all(not p.is_alive() for p in procs)
    assert a.success and b.success and a.mode == b.mode
    assert a.metric == pytest.approx(b.metric, rel=1e-6, abs=1e-6)
    np.testing.assert_allclose(a.load, b.load, atol=1e-6)
    assert not mp.active_children() or all(p not in mp.active_children() for p in procs)


def test_complementarity_baseline_small():
    cfg = CentralizedConfig(parallel=False, horizon=8, dt=0.3, max_obstacles=1, modes="complementarity",
                            scholtes=(1e-1, 1e-3))
    with CentralizedPlanner(PhysicalParams(n_robots=1), cfg) as pl:
        plan = pl.plan(make_snap(1), np.array([1.5, 0.0, 0.0]), [])
    assert plan.n_solves == 1
    # relaxed complementarity T (l0 - l) <= s_final, checked on the returned trajectory
    comp = plan.tension * (1.0 - plan.cable_length)
    assert comp.max() <= 1e-3 + 2e-3
    assert plan.mode == tuple(int(v) for v in (plan.tension.max(0) > 1e-2))


def test_pool_recovers_from_a_dead_worker():
    prm = PhysicalParams(n_robots=1)
    # one clearance only: a round failed by the dead worker must not start the second (0.35 m) round here
    cfg = CentralizedConfig(parallel=True, workers=2, horizon=6, dt=0.3, max_obstacles=1, d_team_min=0.6)
    with CentralizedPlanner(prm, cfg) as pl:
        victim = next(iter(pl._pool._ex._processes.values()))
        victim.kill()
        victim.join(timeout=5)
        plan = pl.plan(make_snap(1), np.array([1.0, 0.0]), [])  # must not raise
        assert plan.n_solves == 2
        if plan.n_failed:
            assert any("worker error" in r["status"] for r in plan.per_mode)
        again = pl.plan(make_snap(1), np.array([1.0, 0.0]), [])  # the pool was rebuilt
        assert again.success and again.n_failed == 0


def test_modes_too_weak_for_the_heavy_load_keep_it_still():
    """14 N < 24.5 N: with one taut cable the heavy load stays put; 2 x 14 N > 24.5 N: with two it moves."""
    prm = PhysicalParams(n_robots=3, load=LoadParams(mass=5.0))
    assert prm.robot.f_stall < prm.load.mu_tan * 5.0 * prm.g < 2 * prm.robot.f_stall
    with CentralizedPlanner(prm, CentralizedConfig(parallel=False)) as pl:
        snap = make_snap(3, mass=5.0)
        one = pl.solve_mode(snap, np.array([2.0, 0.0, 0.0]), [], (0, 1, 0))
        assert np.abs(one.load_vel).max() == 0.0 and np.ptp(one.load[:, 0]) < 1e-9
        two = pl.solve_mode(snap, np.array([2.0, 0.0, 0.0]), [], (1, 1, 0))
        assert two.success and two.load[-1, 0] - two.load[0, 0] > 0.1


def test_warm_start_shift_interpolates_between_knots(planner3):
    """A replan period that is not a multiple of dt (1 s vs 0.3 s) shifts the previous solution by 3.33 knots."""
    nlp = planner3.nlp
    N, nk, dt = nlp.N, nlp.nk, nlp.cfg.dt
    W = np.tile(np.arange(N, dtype=float)[:, None], (1, nk))  # every entry of knot k is k
    W[:, 3] = 2.0  # load vx: 2 m/s (used to move the tail on)
    out = nlp.shift_primal(W.ravel(), 1.0 / dt).reshape(N, nk)
    k = 1.0 / dt
    np.testing.assert_allclose(out[: N - 4, 4], np.arange(N - 4) + k)  # between knots, e.g. 3.33, 4.33, ...
    # the tail is the last knot, its position moved on at its velocity for the time past the horizon
    past = (np.arange(N) + k - (N - 1)).clip(0) * dt
    np.testing.assert_allclose(out[:, 0], np.minimum(np.arange(N) + k, N - 1) + 2.0 * past)
    # a whole number of knots is a plain shift
    np.testing.assert_allclose(nlp.shift_primal(W.ravel(), 2, extrapolate=False).reshape(N, nk)[:, 7],
                               np.minimum(np.arange(N) + 2, N - 1))



# --------------------------------------------------------------------------- stick/slip (friction="coulomb")


@pytest.fixture(scope="module")
def one_robot_nominal():
    """One robot ahead of the 1 kg load (friction 0.5 x 1 x 9.81 = 4.905 N), cable taut along +x.  A constant
    traction bound (14 N) and 8 knots (2.1 s) let the robot keep up with a load accelerating at 0.3 m/s^2."""
    cfg = CentralizedConfig(parallel=False, horizon=8, max_obstacles=1, traction_envelope=False, friction="coulomb")
    with CentralizedPlanner(PhysicalParams(n_robots=1, load=LoadParams(mass=1.0)), cfg) as pl:
        yield pl


def test_pull_just_below_friction_predicts_no_motion(one_robot_nominal):
    """4.8 N < 4.905 N: the load stays at rest.  The relaxation bounds the creep by s r / (1 - r^2) with
    s = 1e-4 m/s, r = 4.8 / 4.905: 0.0023 m/s; the smooth model creeps 0.03 x 4.8 / sqrt(4.905^2 - 4.8^2) = 0.14 m/s."""
    pl = one_robot_nominal
    plan = pl.solve_mode(make_snap(1, l_start=1.0, taut=True), np.array([3.0, 0.0, 0.0]), [], (1,), tension=[4.8])
    assert plan.success, plan.status
    np.testing.assert_allclose(plan.tension[:, 0], 4.8)
    r = 4.8 / 4.905
    assert np.abs(plan.load_vel[:, :2]).max() <= 1e-4 * r / (1 - r * r) + 1e-4
    assert abs(plan.load[-1, 0] - plan.load[0, 0]) < 0.01


def test_pull_just_above_friction_predicts_the_coulomb_acceleration(one_robot_nominal):
    """5.205 N on 4.905 N of friction: a = (5.205 - 4.905) / 1 kg = 0.3 m/s^2 from rest, so v_k = 0.09 k m/s at
    the knots (dt = 0.3 s) and the load goes 0.5 x 0.3 x 2.1^2 = 0.66 m along the pull."""
    pl = one_robot_nominal
    plan = pl.solve_mode(make_snap(1, l_start=1.0, taut=True), np.array([3.0, 0.0, 0.0]), [], (1,), tension=[5.205])
    assert plan.success, plan.status
    k = np.arange(8)
    np.testing.assert_allclose(plan.load_vel[:, 0], 0.09 * k, atol=0.005)
    np.testing.assert_allclose(plan.load_vel[:, 1], 0.0, atol=0.005)
    assert plan.load[-1, 0] - plan.load[0, 0] == pytest.approx(0.66, abs=0.02)


def test_smooth_friction_creeps_below_the_limit():
    """The contrast: friction="smooth" (eps_v 0.03 m/s) lets the 4.8 N pull creep the load at about 0.14 m/s."""
    cfg = CentralizedConfig(parallel=False, horizon=8, max_obstacles=1, traction_envelope=False, friction="smooth")
    with CentralizedPlanner(PhysicalParams(n_robots=1, load=LoadParams(mass=1.0)), cfg) as pl:
        plan = pl.solve_mode(make_snap(1, l_start=1.0, taut=True), np.array([3.0, 0.0, 0.0]), [], (1,), tension=[4.8])
    assert plan.success and plan.load[-1, 0] - plan.load[0, 0] > 0.1


def test_friction_config_rejects_bad_values():
    with pytest.raises(ValueError, match="friction=.*'coulomb'"):
        CentralizedConfig(friction="stiction")
    with pytest.raises(ValueError, match="friction_comp"):
        CentralizedConfig(friction_comp=0.0)
    with CentralizedPlanner(PhysicalParams(n_robots=1), CentralizedConfig(parallel=False, horizon=4)) as pl:
        with pytest.raises(ValueError, match="tension must be 1 values in"):
            pl.solve_mode(make_snap(1), np.array([1.0, 0.0]), [], (1,), tension=[-1.0])


def _replay_on_simulated_load(plan, prm, substeps_per_knot=60):
    """Apply the plan's cable forces T_i e_i (interpolated between knots) at the attachment points of the
    simulator's load (cabletow_env.physics.World, its Coulomb friction joints; robots and cables removed) and
    return the simulated load pose at the plan's knots."""
    from cabletow_env.physics import World

    x0 = plan.load[0]
    world = World(prm, (-20.0, -20.0, 20.0, 20.0), [], x0, np.array([[10.0 + 2 * i, 10.0, 0.0] for i in range(prm.n_robots)]))
    sp = world.space
    for i in range(prm.n_robots):
        sp.remove(world.cables[i], world.drives[i], world.steers[i], world.robots[i], world.robot_shapes[i],
                  world.controls[i])
    load = world.load
    load.velocity = tuple(plan.load_vel[0, :2])
    load.angular_velocity = float(plan.load_vel[0, 2])
    h = (plan.t[1] - plan.t[0]) / substeps_per_knot
    att = np.asarray(prm.attachments, float)
    out = [np.array([load.position.x, load.position.y, load.angle])]
    for k in range(len(plan.t) - 1):
        for j in range(substeps_per_knot):
            tau = plan.t[k] + (j + 0.5) * h
            T = plan.sample(tau, plan.tension)
            robots = plan.sample(tau, plan.robots)
            c, s = math.cos(load.angle), math.sin(load.angle)
            for i in range(prm.n_robots):
                if T[i] <= 0:
                    continue
                a = np.array([load.position.x, load.position.y]) + np.array([[c, -s], [s, c]]) @ att[i]
                e = (robots[i] - a) / np.linalg.norm(robots[i] - a)
                load.apply_force_at_world_point(tuple(T[i] * e), tuple(a))
            sp.step(h)
        out.append(np.array([load.position.x, load.position.y, load.angle]))
    return np.array(out)


@pytest.mark.parametrize("friction, expect_close", [("coulomb", True), ("smooth", False)])
def test_plan_replayed_on_the_simulated_load(friction, expect_close):
    """The heavy load (24.5 N of friction) and three robots, all cables taut, from rest: the plan's cable forces,
    applied to the simulator's load, move it as the plan says within 1 cm over the 3.3 s horizon (errors:
    the model's friction acts per 0.3 s interval, the simulator's per substep, and forces are interpolated
    linearly between knots).  The smooth model's plan, whose pull dips below friction while it predicts motion,
    is off by more than 3 cm."""
    prm = PhysicalParams(n_robots=3, load=LoadParams(mass=5.0))
    cfg = CentralizedConfig(parallel=False, max_obstacles=1, friction=friction, w_tension_rate=0.01)
    snap = make_snap(3, mass=5.0, l_start=1.0, taut=True)
    # a towing formation: the side cables swung 45 degrees forward (pull along x up to 14 + 2 x 14 cos 45 = 33.8 N)
    robots = []
    for r, a in zip(snap.robots, prm.attachments):
        al = math.atan2(a[1], a[0])
        al -= math.copysign(math.radians(45), al) if abs(al) > 1e-6 else 0.0
        robots.append(BodyState(a[0] + math.cos(al), a[1] + math.sin(al), 0.0, 0.0, 0.0, 0.0))
    snap = dataclasses.replace(snap, robots=tuple(robots))
    with CentralizedPlanner(prm, cfg) as pl:
        plan = pl.solve_mode(snap, np.array([2.5, 0.0, 0.0]), [], (1, 1, 1))
    assert plan.success, plan.status
    sim = _replay_on_simulated_load(plan, prm)
    err = np.linalg.norm(sim[:, :2] - plan.load[:, :2], axis=1)
    moved = np.linalg.norm(plan.load[-1, :2] - plan.load[0, :2])
    assert moved > 0.3  # it is a towing plan, not a standstill
    if expect_close:
        assert err.max() < 0.01, (err.max(), moved)
    else:
        assert err.max() > 0.03, (err.max(), moved)


def test_plan_excludes_the_modes_it_is_told_to(planner3):
    """The expert's escape: with (1, 1, 1) and (0, 1, 1) excluded, 6 of the 8 modes are solved (12 with the second
    clearance round) and the choice is one of them; a malformed mode is named in the error."""
    planner3.reset()
    plan = planner3.plan(make_snap(3, l_start=1.0, taut=True), np.array([2.0, 0.0]), [],
                         exclude=[(1, 1, 1), (0, 1, 1)])
    assert plan.n_solves in (6, 12) and plan.mode not in ((1, 1, 1), (0, 1, 1))
    assert {r["mode"] for r in plan.per_mode} == set(all_modes(3)) - {(1, 1, 1), (0, 1, 1)}
    with pytest.raises(ValueError, match="exclude must hold modes of 3 values"):
        planner3.plan(make_snap(3), np.array([2.0, 0.0]), [], exclude=[(1, 1)])


def test_coulomb_plans_satisfy_every_constraint_and_coulombs_law():
    """friction="coulomb": a towing plan for the heavy load from taut cables keeps (9) and, interval by
    interval, Coulomb's law (check_coulomb), and it moves the load."""
    prm = PhysicalParams(n_robots=3, load=LoadParams(mass=5.0))
    cfg = CentralizedConfig(parallel=False, max_obstacles=2, friction="coulomb", w_tension_rate=0.01)
    with CentralizedPlanner(prm, cfg) as pl:
        plan = pl.solve_mode(make_snap(3, mass=5.0, l_start=1.0, taut=True, obstacles=(OBSTACLE,)),
                             np.array([2.0, 0.0, 0.0]), [OBSTACLE], (1, 1, 1))
        assert plan.success, plan.status
        check_plan(plan, pl.params, pl.cfg, [OBSTACLE], slack_now=[False] * 3)
        assert plan.load[-1, 0] - plan.load[0, 0] > 0.1


@pytest.mark.parametrize("planner", ["centralized", "decentralized"])
def test_the_planners_run_the_solvers_blas_on_one_thread(planner):
    """CasADi's OpenBLAS starts one thread per core; its threaded sums differ in the last digits, and an episode
    amplifies them (docs/expert.md, "Solve limits").  A fresh process (nothing pinned yet, no thread variable set)
    that builds one planner must end with one BLAS thread."""
    build = {"centralized": "from baselines.centralized import CentralizedPlanner, CentralizedConfig; "
                            "from cabletow_env.params import PhysicalParams; "
                            "CentralizedPlanner(PhysicalParams(n_robots=1), CentralizedConfig(parallel=False, horizon=4))",
             "decentralized": "from baselines.decentralized import DecentralizedPlanner, DecentralizedConfig; "
                              "from cabletow_env.params import PhysicalParams; "
                              "DecentralizedPlanner(PhysicalParams(), DecentralizedConfig())"}[planner]
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
    code = ("from baselines.solver_threads import solver_blas_threads as t; before = t(); "
            f"{build}; print(before, t())")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    before, after = out.stdout.split()
    assert after == "1", out.stdout  # (before: the library's default, one per core; the pin is what this checks)


def test_the_pool_gets_the_cold_starts_first_then_the_longest_by_last_iterations():
    """Scheduling order of one replan's modes on the pool (results do not depend on it): cold starts (the long,
    unpredictable solves) first, each group by the last replan's iteration count, longest first."""
    from baselines.parallel import SolveTask

    pl = CentralizedPlanner(PhysicalParams(n_robots=2), CentralizedConfig(parallel=False, horizon=3))
    warm = {(1, 1): True, (1, 0): False, (0, 1): True, (0, 0): False}
    pl._last_iters = {(1, 1): 40, (1, 0): 5, (0, 1): 9, (0, 0): 30}
    z = np.zeros(1)
    pl._task = lambda snap, goal, m, p, A, b: SolveTask(tuple(m), z, None, None, z, z, z, z, z, warm=warm[tuple(m)])
    seen = []

    class Pool:
        def map(self, tasks):
            seen.extend(t.mode for t in tasks)
            return [{"iters": 1, "mode": t.mode} for t in tasks]

    pl._pool = Pool()
    out = pl._solve_modes(None, None, list(warm), z, None, None)
    assert seen == [(0, 0), (1, 0), (1, 1), (0, 1)]  # cold 30, cold 5, warm 40, warm 9
    assert [m for m, o, _ in out] == list(warm) and [o["mode"] for _, o, _ in out] == list(warm)  # back in order
    assert pl._last_iters == {m: 1 for m in warm}
    pl._pool = None
    pl.close()

"""Re-engaging a slack robot (docs/expert.md, "Re-engaging a slack robot"; baselines.central_nlp, "Tautening" and
"Readiness"): hand numbers from the robots' force model.

The heavy load (5 kg, mu_tan 0.5) needs F_c = 0.5 * 5 * 9.81 = 24.525 N to slide.  A robot pulls at most
f_stall (1 - v / v_free) = 14 (1 - v / 1.2) N at speed v, so k robots pulling in line tow it at the steady speed
v_k = 1.2 (1 - 24.525 / (14 k)): v_2 = 0.149 m/s and v_3 = 0.499 m/s.  The planner's default friction model
(``friction: smooth``, eps_v = 0.03 m/s) lets two robots creep a little faster: 28 (1 - v / 1.2) =
24.525 v / sqrt(v^2 + 0.03^2) gives 0.166 m/s.  So a plan whose load reaches 0.3 m/s needs the third robot.

The constructed state is the one measured after the narrow gap (narrow_gap seed 0, docs/expert.md): the front
and the left robot taut and pulling the load forward at v_2, the right robot slack and trailing, its cable
pointing straight back (the way it went through the gap), 0.63 m of its 1 m long as measured, or 0.95 m.  No
obstacles, the local goal 2 m ahead, as the expert sets it.

A slack cable of s metres needs its robot (12 kg, 14 N) to move out s relative to the load, from rest and back
to rest: with a = 14 / 12 = 1.167 m/s^2, t = 2 sqrt(s / a).  s = 0.105 m takes 0.6 s (knot 2 of the 0.3 s
knots), s = 0.3 m 1.01 s (knot 4), s = 0.37 m 1.13 s (knot 4), s = 0.7 m 1.55 s (knot 6).
"""

import math

import numpy as np
import pytest

from baselines.centralized import CentralizedConfig, CentralizedPlanner
from cabletow_env.params import LoadParams, PhysicalParams
from cabletow_env.snapshot import BodyState, CableState, Snapshot

PRM = PhysicalParams(n_robots=3, load=LoadParams(mass=5.0))
ATT = np.array(PRM.attachments)  # right (0, -0.25), front (0.25, 0), left (0, 0.25)
FC = PRM.load.mu_tan * PRM.load.mass * PRM.g  # 24.525 N
V2 = PRM.robot.v_free * (1 - FC / (2 * PRM.robot.f_stall))  # 0.149 m/s: two robots in line
V3 = PRM.robot.v_free * (1 - FC / (3 * PRM.robot.f_stall))  # 0.499 m/s: three robots in line
V2_SMOOTH = 0.166  # two robots in the smooth-friction model (module docstring)


def test_hand_numbers_of_the_force_model():
    assert FC == pytest.approx(24.525)
    assert V2 == pytest.approx(0.149, abs=1e-3) and V3 == pytest.approx(0.499, abs=1e-3)
    v, eps = V2_SMOOTH, 0.03
    assert 2 * 14 * (1 - v / 1.2) == pytest.approx(FC * v / math.hypot(v, eps), rel=2e-3)


def snapshot(t, load, load_vel, robots, robot_vel):
    c, s = math.cos(load[2]), math.sin(load[2])
    R = np.array([[c, -s], [s, c]])
    bodies, cables = [], []
    for i in range(3):
        ra = np.asarray(load[:2]) + R @ ATT[i]
        d = np.asarray(robots[i]) - ra
        length = float(np.linalg.norm(d))
        ang = math.atan2(d[1], d[0]) - load[2] - math.atan2(ATT[i][1], ATT[i][0])
        bodies.append(BodyState(float(robots[i][0]), float(robots[i][1]), 0.0, float(robot_vel[i][0]),
                                float(robot_vel[i][1]), 0.0))
        cables.append(CableState(length, (ang + math.pi) % (2 * math.pi) - math.pi, 0.0,
                                 length >= 0.995 * PRM.cable.length, tuple(ATT[i]), tuple(ra), False))
    return Snapshot(float(t), int(round(t / 0.05)), BodyState(*map(float, load), *map(float, load_vel)),
                    tuple(bodies), tuple(cables), (), (20.0, 0.0), 0.3, (-10.0, -10.0, 30.0, 10.0), PRM, "test")


def after_the_gap(slack_length=0.95):
    """Front and left robots taut (cables at l0, 0 and 29 deg off the motion), the right one slack
    (``slack_length`` of its 1 m cable) straight behind its attachment; everything moves at v_2."""
    robots = [ATT[0] + [-slack_length, 0.0], ATT[1] + [1.0, 0.0], ATT[2] + [math.cos(0.5), math.sin(0.5)]]
    return snapshot(0.0, [0.0, 0.0, 0.0], [V2, 0.0, 0.0], robots, [[V2, 0.0]] * 3)


def cable_alignment(plan, i, k=-1):
    """e_i . x^ at knot k: the cosine between cable i and the direction of travel (+x)."""
    th = plan.load[k, 2]
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    d = plan.robots[k, i] - (plan.load[k, :2] + R @ ATT[i])
    return float(d[0] / np.linalg.norm(d))


@pytest.fixture(scope="module")
def planner():
    pl = CentralizedPlanner(PRM, CentralizedConfig(parallel=False))
    yield pl
    pl.close()


def test_tautening_time_hand_numbers(planner):
    nlp = planner.nlp
    assert PRM.robot.f_stall / PRM.robot.mass == pytest.approx(1.1667, abs=1e-4)
    assert [nlp.taut_knot(s) for s in (0.0, 0.02, 0.105, 0.3, 0.37, 0.7)] == [0, 2, 2, 4, 4, 6]
    assert nlp.taut_knot(True) == planner.cfg.taut_from_knot and nlp.taut_knot(False) == 0
    # the bounds of the all-taut mode with cable 0 slack by 0.3 m: l_0 = l0 from knot 4 on, no tension before
    lbx, ubx, lbg, ubg = nlp.bounds((1, 1, 1), None, [0.3, 0.0, 0.0])
    ubx = ubx.reshape(nlp.N, -1)
    rows = nlp.len_rows[:, 0]
    assert np.all(lbg[rows[4:]] == PRM.cable.length**2) and np.all(lbg[rows[:4]] < PRM.cable.length**2)
    assert np.all(ubx[:4, nlp.T_cols[0]] == 0.0) and np.all(ubx[4:, nlp.T_cols[0]] > 0.0)
    assert np.all(lbg[nlp.len_rows[:, 1]] == PRM.cable.length**2)  # taut now: l0 from knot 0


def test_slack_robot_plans_to_be_ready_to_pull(planner):
    """In the mode that keeps it slack, the trailing robot's plan swings it past the side of the load: its
    cable starts at alignment -1 (straight back, where it could only pull the load backwards) and ends with a
    forward component (alignment > 0), on the way to its ready direction (45 deg off the motion)."""
    snap = after_the_gap()
    planner.reset()
    plan = planner.solve_mode(snap, np.array([2.0, 0.0, 0.0]), [], (0, 1, 1))
    assert plan.success, plan.status
    assert cable_alignment(plan, 0, 0) < -0.99
    assert cable_alignment(plan, 0) > 0.0


@pytest.mark.parametrize("slack_length", [0.63, 0.95])
def test_team_reengages_within_five_replans(planner, slack_length):
    """Receding horizon: replan, let the team execute 1 s (the expert's replan period) of the chosen plan,
    replan.  Within five replans (4 s of execution) the chosen plan is all-taut and its load reaches 0.3 m/s at
    the end of the horizon, a speed that two robots cannot give (0.149 m/s; 0.166 m/s in the smooth model)."""
    snap = after_the_gap(slack_length)
    planner.reset()
    prev, speeds, modes = None, [], []
    for _ in range(5):
        goal = np.array([snap.load.x + 2.0, 0.0, 0.0])
        plan = planner.plan(snap, goal, [], prev=prev)
        assert plan.success, plan.status
        modes.append(tuple(plan.mode))
        speeds.append(float(np.hypot(*plan.load_vel[-1, :2])))
        tau = 1.0
        snap = snapshot(snap.time + tau, plan.sample(tau, plan.load), plan.sample(tau, plan.load_vel),
                        plan.sample(tau, plan.robots), plan.sample(tau, plan.robot_vel))
        prev = plan
    best = int(np.argmax(speeds))
    assert speeds[best] > 0.3 > V2_SMOOTH, (modes, speeds)
    assert modes[best] == (1, 1, 1), (modes, speeds)

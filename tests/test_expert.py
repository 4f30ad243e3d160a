"""ExpertPolicy: configuration, the cascade's plumbing and fallbacks (fast, with a stand-in centralized
planner defined here), and full expert episodes on the paper's scenarios (slow)."""

import math

from types import SimpleNamespace

import numpy as np
import pytest

from baselines.expert import ExpertPolicy, load_expert_config, wall_boxes
from cabletow_env import cabletow_v0
from cabletow_env.policy import make_policy

#: The requirement for random worlds (issue 11, "an expert that does not stall"): at least 95 % of them reached,
#: and as many without contact.
RANDOM_SUCCESS_MIN = 0.95


# --------------------------------------------------------------------------- configuration


def test_config_defaults_and_overrides():
    cfg = load_expert_config()
    assert cfg["perception"] == "ground_truth" and cfg["decentralized"]["lookahead"] == 0.3
    cfg = load_expert_config({"replan_period": 0.5}, decentralized={"horizon": 5})
    assert cfg["replan_period"] == 0.5 and cfg["decentralized"]["horizon"] == 5
    assert cfg["decentralized"]["dt"] == 0.1  # untouched neighbours are kept


def test_decentralized_defaults_have_one_source():
    """configs/expert.yaml holds no copy of a DecentralizedConfig default (a changed default would otherwise be
    silently overridden by the YAML's old value), and the resolved config is the dataclass's, every field."""
    import dataclasses

    from baselines.decentralized import DecentralizedConfig
    from baselines.expert import _default_config_path
    from cabletow_env.config import load_yaml

    defaults = dataclasses.asdict(DecentralizedConfig())
    repeated = {k: v for k, v in (load_yaml(_default_config_path())["decentralized"] or {}).items()
                if defaults.get(k) == v}
    assert not repeated
    assert load_expert_config()["decentralized"] == defaults
    assert DecentralizedConfig.from_dict(load_expert_config()["decentralized"]) == DecentralizedConfig()


@pytest.mark.parametrize("bad, match", [
    ({"replan_perod": 1.0}, "unknown key 'replan_perod'.*allowed keys:.*replan_period"),
    ({"decentralized": {"horizn": 4}}, "decentralized: unknown key 'horizn'.*allowed keys:.*horizon"),
    ({"perception": "camera"}, "allowed: ground_truth, lidar"),
    ({"replan_period": 0.0}, "replan_period: must be > 0"),
])
def test_config_rejects_bad_values(bad, match):
    with pytest.raises(ValueError, match=match):
        ExpertPolicy(**bad)


def test_registry_builds_expert():
    pol = make_policy("expert", replan_period=2.0)
    assert isinstance(pol, ExpertPolicy) and pol.cfg["replan_period"] == 2.0


def test_registry_builds_expert_from_a_yaml_file(tmp_path):
    cfg = tmp_path / "wide.yaml"
    cfg.write_text("replan_period: 2.5\ncentralized: {d_team: 0.7}\n")
    pol = make_policy(f"expert:{cfg}")
    assert isinstance(pol, ExpertPolicy) and pol.name == "expert:wide"
    assert pol.cfg["replan_period"] == 2.5 and pol.cfg["centralized"]["d_team"] == 0.7
    assert pol.cfg["local_goal_distance"] == 2.0  # keys the file leaves out keep their defaults
    bad = tmp_path / "typo.yaml"
    bad.write_text("replan_perod: 2.5\n")
    with pytest.raises(ValueError, match="replan_perod.*replan_period"):
        make_policy(f"expert:{bad}")
    with pytest.raises(ValueError, match="does not exist"):
        make_policy(f"expert:{tmp_path / 'nope.yaml'}")


def test_wall_boxes_surround_bounds():
    walls = wall_boxes((0, 0, 4, 2), thickness=0.5)
    assert len(walls) == 4
    lo = np.min([w.min(axis=0) for w in walls], axis=0)
    hi = np.max([w.max(axis=0) for w in walls], axis=0)
    np.testing.assert_allclose(lo, [-0.5, -0.5])
    np.testing.assert_allclose(hi, [4.5, 2.5])


# --------------------------------------------------------------------------- plumbing with a stand-in


class _Plan:
    """Minimal stand-in with the fields of a CentralPlan that the expert reads."""

    def __init__(self, t, load, robots, robot_vel, success, start_time, mode):
        self.t, self.load, self.robots, self.robot_vel = t, load, robots, robot_vel
        self.success, self.start_time, self.mode, self.n_failed = success, start_time, mode, 0 if success else 1

    @property
    def n_robots(self):
        return self.robots.shape[1]

    def robot_path(self, i):
        return self.robots[:, i, :].copy()

    def sample(self, tau, arr):
        tau = np.clip(tau, self.t[0], self.t[-1])
        flat = arr.reshape(len(self.t), -1)
        return np.array([np.interp(tau, self.t, flat[:, j]) for j in range(flat.shape[1])]).reshape(arr.shape[1:])


class _TranslatingPlanner:
    """Test-only stand-in for the centralized planner: the whole formation slides to the local goal at
    ``speed``; ``fail`` (a set of call indices) makes those calls report failure."""

    def __init__(self, speed=0.3, fail=()):
        self.speed, self.fail, self.calls, self.closed = speed, set(fail), 0, False

    def plan(self, snap, local_goal, obstacles, prev=None, exclude=()):  # exclude: modes the escape skips
        k = self.calls
        self.calls += 1
        t = np.arange(16) * 0.25
        d = np.asarray(local_goal[:2]) - snap.load.position
        dist = float(np.linalg.norm(d))
        u = d / dist if dist > 1e-9 else np.zeros(2)
        shift = np.minimum(self.speed * t, dist)[:, None] * u  # (N, 2)
        load = np.column_stack([snap.load.position + shift, np.full(len(t), snap.load.theta)])
        robots = snap.robot_positions()[None, :, :] + shift[:, None, :]
        vel = np.repeat((self.speed * u)[None, None, :], len(t), axis=0).repeat(snap.n_robots, axis=1)
        return _Plan(t, load, robots, vel, k not in self.fail, snap.time, (1,) * snap.n_robots)

    def close(self):
        self.closed = True


class _StubExpert(ExpertPolicy):
    def __init__(self, planner, exact=None, **kw):
        self._stub, self._stub_exact, self.built_exact = planner, exact, 0
        super().__init__(**kw)

    def _make_centralized(self, params, exact=False):
        if exact:
            self.built_exact += 1
            return self._stub_exact
        return self._stub


def _run(policy, steps, scenario="open_field", n=3):
    env = cabletow_v0.parallel_env(scenario=scenario, n_robots=n, max_cycles=steps + 5)
    obs, _ = env.reset(seed=0)
    policy.reset(env, seed=0)
    start = env.unwrapped.snapshot().load.position
    acts = []
    for _ in range(steps):
        a = policy.act(obs)
        acts.append(a)
        obs, *_ = env.step(a)
    end = env.unwrapped.snapshot()
    env.close()
    return start, end, acts


def test_expert_cascade_moves_the_load_with_a_stand_in_planner():
    planner = _TranslatingPlanner(speed=0.3)
    pol = _StubExpert(planner, replan_period=1.0)
    start, end, acts = _run(pol, 80)  # 4 s of sim time
    assert planner.calls == 4  # replans at t = 0, 1, 2, 3 s
    for a in acts:
        assert set(a) == {"robot_0", "robot_1", "robot_2"}
        for v in a.values():
            assert v.shape == (3,) and v.dtype == np.float32 and np.all(np.abs(v) <= 1)
    goal = np.array(end.goal)
    assert np.linalg.norm(goal - start) - np.linalg.norm(goal - end.load.position) > 0.3
    m = pol.metrics()
    assert m["n_replans"] == 4 and len(m["replan_time_s"]) == 4
    assert m["solver_failures"] == 0 and m["fallbacks"] == 0 and m["mode_switches"] == 0
    assert m["decentralized_time_median_s"] > 0 and m["decentralized_failures"] == 0
    kinds = [o["kind"] for o in pol.overlay()]
    assert kinds.count("polyline") == 1 + 1 + 3 and kinds.count("points") == 2
    for o in pol.overlay():
        assert o["points"].ndim == 2 and o["points"].shape[1] == 2
    pol.close()
    assert planner.closed


def test_local_goal_stays_ahead_past_the_final_goal():
    """0.5 m before the goal the local goal is 2 m from the load through the goal (x = 6 + 1.5), clipped to the
    world (x <= 10 - half-diagonal - 0.05); with extend_goal off it is the final goal itself."""
    import dataclasses

    from cabletow_env.snapshot import BodyState

    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=3)
    env.reset(seed=0)
    snap = env.unwrapped.snapshot()
    gx, gy = snap.goal  # (6, 0); bounds x <= 10
    path = np.array([[0.0, gy, 0.0], [gx, gy, 0.0]])
    for extend, load_x, want in [(True, gx - 0.5, gx + 1.5), (False, gx - 0.5, gx), (True, gx - 3.0, gx - 1.0)]:
        pol = _StubExpert(_TranslatingPlanner(), extend_goal=extend)
        pol.global_path = path
        s = dataclasses.replace(snap, load=BodyState(load_x, gy, 0.0, 0.0, 0.0, 0.0))
        np.testing.assert_allclose(pol._local_goal(s)[:2], [want, gy], atol=1e-9)
    lp = snap.params.load
    far = np.array([[0.0, gy, 0.0], [9.5, gy, 0.0]])
    pol = _StubExpert(_TranslatingPlanner())
    pol.global_path = far
    s = dataclasses.replace(snap, load=BodyState(9.0, gy, 0.0, 0.0, 0.0, 0.0))
    xmax = snap.bounds[2] - 0.5 * math.hypot(lp.width, lp.height) - 0.05
    np.testing.assert_allclose(pol._local_goal(s)[:2], [xmax, gy], atol=1e-9)
    env.close()


def test_stall_detector_hand_numbers():
    """The last plan moves the load 0.3 m/s; 1 s later a load that moved 0.05 m (< 0.3 x 0.3 m) is stalled,
    one that moved 0.25 m is not, and so is a plan that moves it less than stall_planned (0.1 m)."""
    import dataclasses

    from cabletow_env.snapshot import BodyState

    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=3)
    env.reset(seed=0)
    snap = env.unwrapped.snapshot()
    planner = _TranslatingPlanner(speed=0.3)
    pol = _StubExpert(planner)
    pol.plan = planner.plan(snap, np.array([snap.goal[0], snap.goal[1]]), [])
    pol._plan_load = snap.load.position.copy()
    x0, y0 = snap.load.position

    def at(t, dx):
        return dataclasses.replace(snap, time=snap.time + t, load=BodyState(x0 + dx, y0, 0.0, 0.0, 0.0, 0.0))

    assert pol._stalled(at(1.0, 0.05)) and not pol._stalled(at(1.0, 0.25))
    assert not pol._stalled(at(0.3, 0.0))  # planned 0.09 m < 0.1 m: too little to judge
    env.close()


class _RecordingPlanner(_TranslatingPlanner):
    """The stand-in, taking ``exclude`` like the real planner: it records it and answers with the first mode of
    (1,1,1), (0,1,1), (1,1,0), ... that is not excluded."""

    ORDER = [(1, 1, 1), (0, 1, 1), (1, 1, 0), (1, 0, 1)]

    def __init__(self, **kw):
        super().__init__(**kw)
        self.excluded = []

    def plan(self, snap, local_goal, obstacles, prev=None, exclude=()):
        self.excluded.append(sorted(tuple(m) for m in exclude))
        p = super().plan(snap, local_goal, obstacles, prev)
        p.mode = next(m for m in self.ORDER if m not in set(map(tuple, exclude)))
        return p


def test_escape_from_a_constructed_stall():
    """The plan moves the load 0.3 m/s and the load stays where it was: at the next replan the stalled mode is
    excluded and another one chosen (an escape); a second stall in a row excludes both modes; once the load
    follows its plan again (0.25 m of 0.3 m), nothing is excluded."""
    import dataclasses

    from cabletow_env.snapshot import BodyState

    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=3)
    env.reset(seed=0)
    pol = _StubExpert(_RecordingPlanner(speed=0.3))
    pol.reset(env, seed=0)
    snap = env.unwrapped.snapshot()
    x0, y0 = snap.load.position

    def at(t, dx):
        return dataclasses.replace(snap, time=snap.time + t, load=BodyState(x0 + dx, y0, 0.0, 0.0, 0.0, 0.0))

    planner = pol.centralized
    pol._replan(at(0.0, 0.0))
    assert pol.plan.mode == (1, 1, 1) and planner.excluded[-1] == []
    pol._replan(at(1.0, 0.0))  # planned 0.3 m, moved 0: stalled
    assert planner.excluded[-1] == [(1, 1, 1)] and pol.plan.mode == (0, 1, 1)
    pol._replan(at(2.0, 0.0))  # stalled again
    assert planner.excluded[-1] == [(0, 1, 1), (1, 1, 1)] and pol.plan.mode == (1, 1, 0)
    m = pol.metrics()
    assert m["stalls"] == 2 and m["escapes"] == 2
    pol._replan(at(3.0, 0.25))  # followed the plan: the stall is over
    assert planner.excluded[-1] == [] and pol.plan.mode == (1, 1, 1)
    assert pol.metrics()["escapes"] == 2
    with pytest.raises(ValueError, match="escape_modes"):
        load_expert_config(escape_modes="yes")
    env.close()


def test_a_standstill_is_a_stall_whatever_the_plans_predict():
    """Every plan predicts no motion (speed 0), so the comparison with the plan never fires.  Replans every 1 s:
    the load moving 0.09 m in the 5 s from t = 0 (< stall_planned 0.1 m) is a standstill at t = 5 s, not before;
    it excludes the mode, as any stall does.  Moving 0.021 m/s (0.105 m in 5 s) is none, and no motion is none with
    ``stall_standstill_s: 0``; with 2 s, no motion is a standstill at t = 2, 3 and 4 s."""
    import dataclasses

    from cabletow_env.snapshot import BodyState

    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=3)
    env.reset(seed=0)
    snap = env.unwrapped.snapshot()
    x0, y0 = snap.load.position

    def at(t, dx):
        return dataclasses.replace(snap, time=snap.time + t, load=BodyState(x0 + dx, y0, 0.0, 0.0, 0.0, 0.0))

    pol = _StubExpert(_RecordingPlanner(speed=0.0))
    pol.reset(env, seed=0)
    for t in range(5):
        pol._replan(at(float(t), 0.018 * t))
    assert pol.metrics()["stalls"] == 0
    pol._replan(at(5.0, 0.09))
    m = pol.metrics()
    assert m["stalls"] == 1 and m["standstills"] == 1 and pol.centralized.excluded[-1] == [(1, 1, 1)]
    assert pol.replan_log[-1]["standstill"] and pol.replan_log[-1]["stalled"]
    assert "1 standstills: less than 0.1 m in 5 s" in " ".join(pol.failure_reasons())

    for cfg, step, expected in (({}, 0.021, 0), ({"stall_standstill_s": 0}, 0.0, 0), ({"stall_standstill_s": 2.0}, 0.0, 3)):
        pol = _StubExpert(_RecordingPlanner(speed=0.0), **cfg)
        pol.reset(env, seed=0)
        for t in range(7 if step else 5):
            pol._replan(at(float(t), step * t))
        assert pol.metrics()["standstills"] == expected, (cfg, step)
    for bad in (-1.0, "5", True):
        with pytest.raises(ValueError, match="stall_standstill_s: (must be|expected)"):
            load_expert_config(stall_standstill_s=bad)


class _FrictionPlanner(_RecordingPlanner):
    """The stand-in with a friction model in its config, as the real planner has (``cfg.friction``), and
    ``tension`` N in every cable of its plans."""

    def __init__(self, friction, tension=0.0, **kw):
        super().__init__(**kw)
        self.cfg = SimpleNamespace(friction=friction, d_team=0.0)
        self.seeds, self.holds, self.tension = [], 0, tension

    def plan(self, snap, local_goal, obstacles, prev=None, exclude=()):
        p = super().plan(snap, local_goal, obstacles, prev, exclude)
        p.tension = np.full((len(p.t), snap.n_robots), float(self.tension))
        return p

    def reset(self, seed):
        self.seeds.append(seed)

    def hold_min_clearance(self):
        self.holds += 1


def test_a_stall_hands_the_next_replans_to_the_exact_friction_model():
    """With the smooth model configured, a stall (0.3 m planned, 0 moved) of a plan whose cables pull nothing
    (so its motion was creep) makes the next
    ``escape_exact_replans`` = 2 replans plan with the exact stick/slip planner, built once at that stall
    and reset with the episode's seed; the replan after them is the smooth planner's again.  A second stall
    while the exact planner plans starts the count again.  With ``escape_exact_replans: 0`` the exact planner
    is never built."""
    import dataclasses

    from cabletow_env.snapshot import BodyState

    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=3)
    env.reset(seed=0)
    smooth, exact = _FrictionPlanner("smooth", speed=0.3), _FrictionPlanner("coulomb", speed=0.3)
    pol = _StubExpert(smooth, exact=exact, escape_exact_replans=2)
    pol.reset(env, seed=7)
    snap = env.unwrapped.snapshot()
    x0, y0 = snap.load.position

    def at(t, dx):
        return dataclasses.replace(snap, time=snap.time + t, load=BodyState(x0 + dx, y0, 0.0, 0.0, 0.0, 0.0))

    pol._replan(at(0.0, 0.0))
    assert (smooth.calls, exact.calls, pol.built_exact) == (1, 0, 0)
    pol._replan(at(1.0, 0.0))  # planned 0.3 m, moved 0: a stall, the exact model plans
    assert (smooth.calls, exact.calls, pol.built_exact) == (1, 1, 1) and exact.seeds == [7]
    assert smooth.holds == 1  # the clearance hold goes to the planner that was built then
    pol._replan(at(2.0, 0.3))  # the load followed (0.3 of 0.3 m): the second of the two exact replans
    assert (smooth.calls, exact.calls) == (1, 2)
    pol._replan(at(3.0, 0.6))  # back to the configured model
    assert (smooth.calls, exact.calls) == (2, 2)
    pol._replan(at(4.0, 0.6))  # another stall: the exact model again, built once only
    pol._replan(at(5.0, 0.6))  # a stall while the exact one plans: two more from here
    pol._replan(at(6.0, 0.9))
    pol._replan(at(7.0, 1.2))
    assert (smooth.calls, exact.calls, pol.built_exact) == (3, 5, 1)
    m = pol.metrics()
    assert m["exact_replans"] == 5 and m["stalls"] == 3
    log = pol.replan_log  # one record per replan, naming the model that planned it
    assert [r["friction"] for r in log] == ["smooth", "coulomb", "coulomb", "smooth", "coulomb", "coulomb", "coulomb",
                                            "smooth"]
    assert [r["stalled"] for r in log] == [False, True, False, False, True, True, False, False]
    assert log[1]["load"][0] == pytest.approx(x0, abs=1e-3) and log[1]["excluded"] == [[1, 1, 1]]
    assert log[0]["plan_load_end"][0] == pytest.approx(x0 + 0.3 * 3.75, abs=1e-3)  # 0.3 m/s over the 3.75 s plan

    off = _StubExpert(_FrictionPlanner("smooth", speed=0.3), exact=_FrictionPlanner("coulomb"), escape_exact_replans=0)
    off.reset(env, seed=0)
    off._replan(at(0.0, 0.0))
    off._replan(at(1.0, 0.0))
    assert off.metrics()["stalls"] == 1 and off.built_exact == 0 and off.metrics()["exact_replans"] == 0
    # the same stall of plans that pull 10 N per cable (open_field's robots stand ahead of the 1 kg load, whose
    # friction is 4.905 N): not creep, so the configured model keeps planning
    strong = _StubExpert(_FrictionPlanner("smooth", tension=10.0, speed=0.3), exact=_FrictionPlanner("coulomb"),
                         escape_exact_replans=2)
    strong.reset(env, seed=0)
    strong._replan(at(0.0, 0.0))
    strong._replan(at(1.0, 0.0))
    assert strong.metrics()["stalls"] == 1 and strong.built_exact == 0 and not strong.replan_log[1]["creep"]
    every = _StubExpert(_FrictionPlanner("smooth", tension=10.0, speed=0.3), exact=_FrictionPlanner("coulomb"),
                        escape_exact_replans=2, escape_exact_when="stall")  # every stall hands over
    every.reset(env, seed=0)
    every._replan(at(0.0, 0.0))
    every._replan(at(1.0, 0.0))
    assert every.built_exact == 1 and every.metrics()["exact_replans"] == 1
    with pytest.raises(ValueError, match="escape_exact_when.*allowed: creep, stall"):
        load_expert_config(escape_exact_when="always")
    assert log[1]["creep"]
    for bad in (-1, 1.5, True, "5"):
        with pytest.raises(ValueError, match="escape_exact_replans: (expected|must be)"):
            load_expert_config(escape_exact_replans=bad)
    env.close()


def test_planned_pull_below_friction_by_hand():
    """The creep test of a stalled plan, on the 1 kg load (friction mu m g = 0.5 x 9.81 = 4.905 N) at rest at
    the origin, heading 0, over a 1 s plan executed to its end.  One cable straight ahead of its attachment
    point at 4.8 N: below.  At 5.0 N: not.  Two cables at +-60 deg from the x axis, 4 N each: 8 N of tension,
    but a net pull of 2 x 4 cos 60 = 4 N, below; at 5 N each the net 5 N is not."""
    import dataclasses

    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=3, load="nominal")
    env.reset(seed=0)
    pol = ExpertPolicy()
    snap = env.unwrapped.snapshot()
    snap = dataclasses.replace(snap, time=1.0)
    att = [np.asarray(c.attachment_local, float) for c in snap.cables]  # load frame = world frame here
    t = np.array([0.0, 0.5, 1.0])

    def plan(angles_deg, tensions):
        robots = np.zeros((3, 3, 2))
        for i, (a, _) in enumerate(zip(angles_deg, tensions)):
            robots[:, i] = att[i] + 0.9 * np.array([np.cos(np.radians(a)), np.sin(np.radians(a))])
        T = np.zeros((3, 3))
        T[:, : len(tensions)] = tensions
        return SimpleNamespace(t=t, start_time=0.0, load=np.zeros((3, 3)), robots=robots, tension=T)

    for angles, tensions, below in [((0,), (4.8,), True), ((0,), (5.0,), False),
                                    ((60, -60), (4.0, 4.0), True), ((60, -60), (5.0, 5.0), False)]:
        pol.plan = plan(angles, tensions)
        assert pol._planned_pull_below_friction(snap) is below, (angles, tensions)
    pol.plan = SimpleNamespace(t=t, start_time=0.0)  # a plan without tensions (a stand-in): never creep
    assert pol._planned_pull_below_friction(snap) is False
    env.close()


def test_close_closes_the_exact_planner_when_the_first_close_raises():
    class _Raising(_TranslatingPlanner):
        def close(self):
            raise RuntimeError("pool already gone")

    exact = _TranslatingPlanner()
    pol = _StubExpert(_Raising(), exact=exact)
    pol.centralized, pol.exact = pol._stub, exact
    with pytest.raises(RuntimeError, match="pool already gone"):
        pol.close()
    assert exact.closed and pol.centralized is None and pol.exact is None


def test_the_exact_planner_keeps_the_configured_planner_settings():
    """The escape's planner is the configured one with ``friction: coulomb`` and nothing else changed."""
    env = cabletow_v0.parallel_env(scenario="narrow_gap", n_robots=3)
    env.reset(seed=0)
    pol = ExpertPolicy(centralized={"d_team": 0.4, "parallel": False})
    planner = pol._make_centralized(env.unwrapped.snapshot().params, exact=True)
    try:
        assert planner.cfg.friction == "coulomb" and planner.cfg.d_team == 0.4 and planner.cfg.parallel is False
    finally:
        planner.close()
    assert pol.cfg["centralized"] == {"d_team": 0.4, "parallel": False}  # the expert's own config is unchanged
    env.close()


def test_failed_first_plan_commands_stop():
    pol = _StubExpert(_TranslatingPlanner(fail={0}), replan_period=1.0)
    _, _, acts = _run(pol, 10)
    assert all(np.all(v == 0) for a in acts for v in a.values())
    m = pol.metrics()
    assert m["solver_failures"] == 1 and m["fallbacks"] == 1 and m["stop_commands"] == 10


def test_failed_replan_keeps_previous_plan():
    planner = _TranslatingPlanner(fail={1})
    pol = _StubExpert(planner, replan_period=0.5)
    _run(pol, 25)  # replans at t = 0, 0.5 (fails), 1.0
    m = pol.metrics()
    assert planner.calls == 3 and m["solver_failures"] == 1 and m["fallbacks"] == 1 and m["stop_commands"] == 0
    assert pol.plan is not None and pol.plan.success


def test_lidar_perception_needs_lidar():
    pol = _StubExpert(_TranslatingPlanner(), perception="lidar")
    env = cabletow_v0.parallel_env(scenario="narrow_gap", n_robots=3, lidar=False)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="lidar enabled"):
        pol.reset(env, seed=0)
    env.close()


def test_lidar_perception_sees_the_gap_wall():
    pol = _StubExpert(_TranslatingPlanner(), perception="lidar")
    env = cabletow_v0.parallel_env(scenario="narrow_gap", n_robots=3, lidar=True)
    env.reset(seed=0)
    pol.reset(env, seed=0)
    snap = pol._perceive(env.unwrapped.snapshot())
    # both wall segments at x = 4 are seen as boxes near x = 3.8 (their faces towards the team)
    xs = sorted(float(np.mean(o[:, 0])) for o in snap.obstacles)
    assert len(xs) >= 2 and all(3.6 < x < 4.3 for x in xs), xs
    env.close()


# --------------------------------------------------------------------------- full episodes (slow)


def _episode(scenario, n, load, seed=0, **overrides):
    from cabletow_env.evaluation import make_env, run_episode

    env = make_env(scenario, n_robots=n, load=load)
    pol = ExpertPolicy(**overrides)
    try:
        res = run_episode(env, pol, seed, record=True)
    finally:
        pol.close()
        env.close()
    return res


@pytest.mark.slow
@pytest.mark.paper
def test_narrow_gap_heavy_three_robots_through_the_gap_with_a_slack_cable():
    """The paper's manoeuvre, in one episode: the load reaches the goal through the 2.2 m gap in the wall at x = 4
    (y from -0.9 to 1.3; the wall is at x = 3.8 .. 4.2), without collision, with a cable slack while the team
    passes the wall."""
    res = _episode("narrow_gap", 3, "heavy")
    m = res.metrics
    assert m["success"], m
    assert m["collisions"] == 0, m["collisions_by_kind"]
    assert m["solver_failures"] <= 2 and m["decentralized_failures"] <= 10
    at_wall = [s for s in res.snapshots if 3.8 <= s.load.x <= 4.2]
    assert at_wall and all(-0.9 + 0.25 < s.load.y < 1.3 - 0.25 for s in at_wall)
    in_gap = [s for s in res.snapshots if 3.0 <= s.load.x <= 5.0 or any(3.6 <= r.x <= 4.4 for r in s.robots)]
    slack_steps = sum(any(not c.taut for c in s.cables) for s in in_gap)
    assert slack_steps >= 0.5 * len(in_gap), (slack_steps, len(in_gap))


@pytest.mark.slow
def test_narrow_gap_heavy_with_lidar_perception():
    """The planners see only LiDAR boxes and a Kalman-filtered noisy load pose."""
    m = _episode("narrow_gap", 3, "heavy", perception="lidar").metrics
    assert m["perception"] == "lidar"
    assert m["success"], m
    assert m["collisions"] == 0, m["collisions_by_kind"]


@pytest.mark.paper
@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["diagonal_gap", "cluttered"])
def test_gap_scenarios_nominal(scenario):
    m = _episode(scenario, 3, "nominal").metrics
    assert m["success"], m
    assert m["collisions"] == 0, m["collisions_by_kind"]


@pytest.mark.slow
@pytest.mark.parametrize("n", [pytest.param(n, marks=pytest.mark.paper) if n in (1, 2, 3, 6) else n for n in range(1, 13)])
def test_scaling_gap_reaches_goal(n):
    m = _episode("scaling_gap", n, "nominal").metrics
    assert m["success"], m


@pytest.fixture(scope="module")
def random_worlds_summary():
    """20 seeded random worlds, 3 robots (43 min on this 2-core machine beside other jobs)."""
    from cabletow_env.evaluation import evaluate

    return evaluate("expert", "random", episodes=20, seed=0, n_robots=3, progress=False)["summary"]


@pytest.mark.slow
def test_random_success_rate_three_robots(random_worlds_summary):
    """Issue 11's target: at least RANDOM_SUCCESS_MIN of the episodes reach the goal."""
    assert random_worlds_summary["success_rate"] >= RANDOM_SUCCESS_MIN, random_worlds_summary


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured (docs/results.md, expert_random): 16 of 20 episodes without a "
                                       "contact, seeds 0, 8, 17 and 18 with 1-3 each")
def test_random_contact_free_rate_three_robots(random_worlds_summary):
    """As many of the same episodes without a contact (strict: passing means the xfail must go)."""
    assert random_worlds_summary["collision_free_rate"] >= RANDOM_SUCCESS_MIN, random_worlds_summary


def test_episode_does_not_depend_on_the_one_before():
    """reset() clears the planners' memory (warm starts, last mode, held clearance, mode sampler)."""
    from cabletow_env.evaluation import make_env

    def actions(pol, env, seed):
        obs, _ = env.reset(seed=seed)
        pol.reset(env, seed)
        out = []
        while env.agents:
            a = pol.act(obs)
            out.append(np.concatenate([a[k] for k in sorted(a)]))
            obs, *_ = env.step(a)
        return np.array(out)

    env = make_env("cluttered", n_robots=3, max_cycles=30)
    first = ExpertPolicy(centralized={"parallel": False})
    second = ExpertPolicy(centralized={"parallel": False})
    try:
        actions(first, env, 0)
        after = actions(first, env, 1)
        fresh = actions(second, env, 1)
    finally:
        first.close(), second.close(), env.close()
    np.testing.assert_array_equal(after, fresh)


def test_the_decentralized_planners_get_the_teammates_where_they_are_and_their_velocities():
    """With ``moving_slots`` (the default) each robot's planner gets the load's and the teammates' footprints
    at their present poses (not the boxes they sweep) and their present velocities, which the NLP moves on."""
    from cabletow_env.geometry import box_polygon

    pol = _StubExpert(_TranslatingPlanner(speed=0.3), replan_period=1.0)
    seen = []
    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=3, max_cycles=40)
    obs, _ = env.reset(seed=0)
    pol.reset(env, seed=0)
    for _ in range(30):  # 1.5 s: the team is moving
        obs, *_ = env.step(pol.act(obs))
    planner = pol.decentralized[0]
    real = planner.solve

    def spy(state, goal, obstacles, load_poly, others, load_vel=None, robots_vel=None):
        seen.append((env.unwrapped.snapshot(), load_poly, others, load_vel, robots_vel))
        return real(state, goal, obstacles, load_poly, others, load_vel, robots_vel)

    planner.solve = spy
    pol.act(obs)
    (snap, load_poly, others, load_vel, robots_vel), = seen
    rp, lp = snap.params.robot, snap.params.load
    key = lambda q: sorted(map(tuple, np.round(np.asarray(q), 9)))  # noqa: E731
    for j, q, v in zip((1, 2), others, robots_vel):
        r = snap.robots[j]
        assert key(q) == key(box_polygon(r.x, r.y, r.theta, rp.length, rp.width))
        np.testing.assert_allclose(v, [r.vx, r.vy])
    assert key(load_poly) == key(box_polygon(snap.load.x, snap.load.y, snap.load.theta, lp.width, lp.height))
    np.testing.assert_allclose(load_vel, [snap.load.vx, snap.load.vy])
    assert max(float(np.hypot(r.vx, r.vy)) for r in snap.robots[1:]) > 0.05  # a sweep would have differed
    env.close()

"""The expert names why an episode went wrong: no global path, every mode failing, stalls (stand-in planner)."""

from __future__ import annotations

from cabletow_env import cabletow_v0
from test_expert import _StubExpert, _TranslatingPlanner, _run


def test_no_reason_when_all_goes_well():
    pol = _StubExpert(_TranslatingPlanner(), replan_period=0.5)
    _run(pol, 25)
    m = pol.metrics()
    assert m["failure_reason"] is None and m["failure_reasons"] == []


def test_every_mode_failing_is_named():
    pol = _StubExpert(_TranslatingPlanner(fail=set(range(100))), replan_period=0.5)
    _run(pol, 25)  # replans at t = 0, 0.5, 1.0: all three fail
    m = pol.metrics()
    assert m["failure_reason"].startswith("every mode failed: no cable mode gave a feasible plan in 3 consecutive")


def test_two_failures_in_a_row_are_not_yet_a_reason():
    pol = _StubExpert(_TranslatingPlanner(fail={0, 1}), replan_period=0.5)
    _run(pol, 25)
    assert pol.metrics()["failure_reasons"] == []


def test_no_global_path_is_named():
    # a wall across the world at x = 3 with a 0.4 m gap: the env's check (a disc of 0.25 - 0.1 m) lets it
    # pass, but the 0.5 m load cannot go through, so A* finds no path
    gap = 0.4
    h = (6 - gap) / 2
    sc = {"name": "slit", "bounds": [-3, -3, 8, 3], "start": {"x": 0, "y": 0, "theta": 0}, "goal": {"x": 6, "y": 0},
          "obstacles": [{"box": {"center": [3, gap / 2 + h / 2], "size": [0.4, h]}},
                        {"box": {"center": [3, -gap / 2 - h / 2], "size": [0.4, h]}}]}
    env = cabletow_v0.parallel_env(scenario=sc, max_cycles=5)
    obs, _ = env.reset(seed=0)
    pol = _StubExpert(_TranslatingPlanner(), replan_period=0.5)
    pol.reset(env, seed=0)
    obs, *_ = env.step(pol.act(obs))
    m = pol.metrics()
    assert m["failure_reason"].startswith("no global path: A* found no path for the load to the goal in")
    assert m["failure_reason"].endswith("including the last")


class _StallablePlanner(_TranslatingPlanner):
    def hold_min_clearance(self):
        pass


def test_stall_is_named():
    # one robot cannot move the 5 kg load (14 N stall force < 24.5 N of friction), while the stand-in
    # plans it moving at 0.3 m/s: by the next replan (0.5 s) the plan predicted 0.15 m >= 0.1 m, moved ~0
    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=1, load="heavy", max_cycles=40)
    obs, _ = env.reset(seed=0)
    pol = _StubExpert(_StallablePlanner(), replan_period=0.5)
    pol.reset(env, seed=0)
    while env.agents:
        obs, *_ = env.step(pol.act(obs))
    reasons = pol.metrics()["failure_reasons"]
    assert any(r.startswith("stalled ") and "less than 0.3 of the distance" in r for r in reasons), reasons

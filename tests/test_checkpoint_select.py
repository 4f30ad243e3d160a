"""cabletow select: candidates expanded from run directories, ranked by hand-made summaries, and one
real sweep where the answer is known (the scripted tow against random actions)."""

from __future__ import annotations

import argparse
import json

import pytest

from agents import checkpoint_select as S


def _scene(success, contacts, time):
    return {"success_rate": success, "collisions_mean": contacts, "time_to_goal_mean_s": time}


def test_ranking_by_hand():
    a = {"policy": "A", "scenes": {"x": _scene(1.0, 2.0, 10.0), "y": _scene(0.5, 2.0, 20.0)}}  # mean .75, min .5
    b = {"policy": "B", "scenes": {"x": _scene(0.75, 1.0, 30.0), "y": _scene(0.75, 1.0, 30.0)}}  # mean .75, min .75
    c = {"policy": "C", "scenes": {"x": _scene(0.75, 1.0, 12.0), "y": _scene(0.75, 1.0, None)}}  # as B, faster
    d = {"policy": "D", "scenes": {"x": _scene(0.0, 0.0, None), "y": _scene(0.0, 0.0, None)}}  # no contacts, no goal
    mean = S.rank([a, b, c, d], "mean")
    assert [r["policy"] for r in mean] == ["C", "B", "A", "D"]  # ties at .75: fewer contacts, then shorter time
    assert [r["score"] for r in mean] == [0.75, 0.75, 0.75, 0.0]
    assert mean[0]["time_to_goal_mean_s"] == 12.0 and mean[1]["time_to_goal_mean_s"] == 30.0
    assert mean[2]["contacts_mean"] == 2.0
    assert [r["policy"] for r in S.rank([a, b, c, d], "min")] == ["C", "B", "A", "D"]
    assert [r["policy"] for r in S.rank([a, d], "min")] == ["A", "D"]
    with pytest.raises(ValueError, match="criterion must be one of mean, min, got 'median'"):
        S.rank([a], "median")


def test_the_table_shows_the_contact_time_averaged_over_the_scenes_and_does_not_rank_by_it():
    a = {"policy": "A", "scenes": {"x": dict(_scene(1.0, 2.0, 10.0), contact_time_mean_s=1.0),
                                   "y": dict(_scene(1.0, 2.0, 10.0), contact_time_mean_s=4.0)}}
    b = {"policy": "B", "scenes": {"x": dict(_scene(1.0, 3.0, 10.0), contact_time_mean_s=0.0),
                                   "y": _scene(1.0, 3.0, 10.0)}}  # an older summary without the metric
    ranking = S.rank([b, a])
    assert [r["policy"] for r in ranking] == ["A", "B"]  # fewer contacts first, whatever the contact time
    assert ranking[0]["contact_time_mean_s"] == 2.5 and ranking[1]["contact_time_mean_s"] == 0.0
    lines = S.table({"scenarios": ["x", "y"], "ranking": ranking}).splitlines()
    assert lines[0].endswith("| contact time (s/ep) |")
    assert lines[2].endswith("| 1.00 | 2.0 | 10.0 | 2.5 |") and lines[3].endswith("| 0.0 |")


def test_candidates_from_run_dirs_zips_and_specs(tmp_path):
    ck = tmp_path / "run" / "checkpoints"
    ck.mkdir(parents=True)
    for n in (10, 2, 300):
        (ck / f"step_{n}.zip").write_bytes(b"")
    (ck / "step_x.zip").write_bytes(b"")  # not a step checkpoint
    (tmp_path / "clone.zip").write_bytes(b"")
    got = S.expand_candidates([str(tmp_path / "run"), str(tmp_path / "clone.zip"), "expert", "expert",
                               f"shield:ppo:{tmp_path / 'clone.zip'}"])
    assert got == [f"ppo:{ck / 'step_2.zip'}", f"ppo:{ck / 'step_10.zip'}", f"ppo:{ck / 'step_300.zip'}",
                   f"ppo:{tmp_path / 'clone.zip'}", "expert", f"shield:ppo:{tmp_path / 'clone.zip'}"]
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="without checkpoints/step_<N>.zip"):
        S.expand_candidates([str(tmp_path / "empty")])
    with pytest.raises(ValueError, match="missing.zip'?: no such file"):
        S.expand_candidates([str(tmp_path / "missing.zip")])


def test_select_picks_the_scripted_tow_over_random_actions(tmp_path, capsys):
    p = argparse.ArgumentParser()
    S.add_arguments(p)
    out = tmp_path / "sel.json"
    args = p.parse_args(["random", "scripted", "--scenario", "open_field", "--episodes", "2", "--seed", "20000",
                         "--json", str(out), "--no-progress"])
    assert S.run(args) == 0
    res = json.loads(out.read_text())
    assert res["best"] == "scripted" and [r["policy"] for r in res["ranking"]] == ["scripted", "random"]
    assert res["ranking"][0]["scenes"]["open_field"]["episodes"] == 2
    assert res["ranking"][0]["score"] == 1.0 and res["ranking"][1]["score"] == 0.0
    assert res["seeds"] == [20000, 20001]
    assert "best: scripted" in capsys.readouterr().out
    bad = p.parse_args(["scripted", "--scenario", "open_field", "--copy-best", str(tmp_path / "x.zip")])
    assert S.run(bad) == 2
    assert "every candidate must then be a ppo checkpoint" in capsys.readouterr().err


def test_every_episode_of_a_candidate_runs_its_own_validation_seed(monkeypatch):
    """3 episodes from seed 20000 on two scenes: each (candidate, scene) runs seeds 20000, 20001, 20002.
    The stand-in episodes succeed by seed: A only on 20002, B on 20000 and 20001, so A's success is 1/3 and
    B's 2/3 on each scene (with one seed for all three episodes they would be 0 and 1)."""
    import cabletow_env.backends as backends

    ran = []

    def fake_run_tasks(tasks, backend, address, progress, desc=""):
        ran.extend((t.policy, t.scenario, t.seed) for t in tasks)
        wins = {"A": {20002}, "B": {20000, 20001}}
        return [{"policy": t.policy, "scenario": t.scenario, "n_robots": 3, "load": "nominal",
                 "success": t.seed in wins[t.policy], "time_to_goal_s": 10.0 if t.seed in wins[t.policy] else None,
                 "collisions": 0, "contact_time_s": 0.0, "min_clearance_m": 1.0, "slack_taut_switches": 0,
                 "effort_ns": 1.0, "act_time_s_median": 0.001, "end_reason": "goal"} for t in tasks]

    monkeypatch.setattr(backends, "run_tasks", fake_run_tasks)
    res = S.select(["A", "B"], ["x", "y"], episodes=3, seed=20000, progress=False)
    for c in "AB":
        for sc in "xy":
            assert sorted(s for p, q, s in ran if (p, q) == (c, sc)) == [20000, 20001, 20002]
    assert res["best"] == "B"
    rates = {r["policy"]: [r["scenes"][sc]["success_rate"] for sc in "xy"] for r in res["ranking"]}
    assert rates == {"A": [pytest.approx(1 / 3)] * 2, "B": [pytest.approx(2 / 3)] * 2}

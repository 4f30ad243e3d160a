"""Evaluation backends (cabletow_env.backends): episodes as independent tasks, here or on Ray."""

from __future__ import annotations

import os

import pytest

from cabletow_env.backends import EpisodeTask, failed_episode, run_local, run_task, run_tasks
from cabletow_env.evaluation import evaluate, is_compute_time, summarize, without_compute_times
from cabletow_env.policy import make_policy

def _same(a: dict, b: dict) -> None:
    assert without_compute_times(a) == without_compute_times(b)


def test_compute_times_are_the_machine_dependent_metrics_only():
    """The act, plan and label times depend on the machine; the simulated time to goal does not."""
    row = {"act_time_s_median": 1e-3, "act_time_s_max": 2e-3, "global_plan_time_s": 0.05, "label_time_s": 3.0,
           "time_to_goal_s": 12.5, "success": True, "collisions": 0, "effort_ns": 40.0}
    assert without_compute_times(row) == {"time_to_goal_s": 12.5, "success": True, "collisions": 0, "effort_ns": 40.0}
    assert not is_compute_time("time_to_goal_s") and is_compute_time("global_plan_time_s")



def test_the_contact_time_is_an_outcome_not_a_compute_time():
    """contact_time_s is simulated time (0.05 s per policy step with a contact in progress), as time_to_goal_s:
    the same seeded episode gives it on every machine, so the comparison of two runs keeps it."""
    row = {"contact_time_s": 0.35, "time_to_goal_s": 12.5, "act_time_s_median": 1e-3, "replan_time_max_s": 0.2}
    assert without_compute_times(row) == {"contact_time_s": 0.35, "time_to_goal_s": 12.5}
    assert not is_compute_time("contact_time_s") and is_compute_time("replan_time_max_s")

def _tasks(policy="scripted", seeds=(0, 1, 2), **kw):
    return [EpisodeTask(policy, "open_field", s, n_robots=2, env_kwargs={"max_cycles": 60}, **kw) for s in seeds]


def test_a_task_does_not_depend_on_the_episodes_before_it():
    """run_local shares one policy and env across a group; each task alone in a fresh process-state
    (run_task) gives the same metrics, in any order."""
    tasks = _tasks("random")
    together = run_local(tasks, progress=False)
    alone = [run_task(t) for t in reversed(tasks)][::-1]
    for a, b in zip(together, alone):
        _same(a, b)
    assert [r["seed"] for r in together] == [0, 1, 2]


def test_evaluate_local_is_the_task_sweep():
    r = evaluate("scripted", "open_field", 2, seed=5, n_robots=2, progress=False, env_kwargs={"max_cycles": 60})
    assert [e["seed"] for e in r["episodes"]] == [5, 6]
    for a, b in zip(r["episodes"], [run_task(t) for t in _tasks(seeds=(5, 6))]):
        _same(a, b)



def test_evaluate_with_a_policy_object_plays_seeds_seed_seed_plus_1_and_so_on():
    """A policy given as an object runs in this process: 3 episodes from seed 5 are the episodes of seeds 5, 6
    and 7, each the one the spec string's task sweep plays for that seed (the same seed three times would
    give three copies of the first)."""
    r = evaluate(make_policy("random"), "open_field", 3, seed=5, n_robots=2, progress=False,
                 env_kwargs={"max_cycles": 60})
    assert [e["seed"] for e in r["episodes"]] == [5, 6, 7]
    for a, b in zip(r["episodes"], run_tasks(_tasks("random", seeds=(5, 6, 7)), progress=False)):
        _same(a, b)

def test_bad_backend_arguments_are_named():
    with pytest.raises(ValueError, match="unknown backend 'dask'; allowed: local, ray"):
        run_tasks(_tasks(), backend="dask")
    with pytest.raises(ValueError, match="address 'auto' is for backend 'ray'"):
        run_tasks(_tasks(), backend="local", address="auto")
    with pytest.raises(ValueError, match="unknown policy 'scriptd'; allowed: .*scripted"):
        run_tasks(_tasks("scriptd"), progress=False)
    with pytest.raises(ValueError, match="PPO checkpoint not found"):
        run_tasks(_tasks("ppo:/nowhere/x.zip"), backend="ray", progress=False)  # checked before any task
    rows = run_tasks(_tasks("tests_helpers_module:MyPolicy", seeds=(0,)), progress=False)  # module:Class specs
    assert rows[0]["policy"] == "tests_helpers_module:MyPolicy"
    with pytest.raises(ValueError, match="needs the policy as a spec string"):
        evaluate(make_policy("scripted"), "open_field", 1, backend="ray")
    with pytest.raises(ValueError, match="cpus must be a positive integer"):
        evaluate("scripted", "open_field", 1, cpus=0)


def _eval_interrupted_at(episode, argv, tmp_path, monkeypatch):
    """``cabletow eval ARGV --json F`` with Ctrl-C in the ``episode``-th episode: (exit status, JSON)."""
    import json

    from cabletow_env import cli
    from cabletow_env import evaluation as ev

    real, calls = ev.run_episode, {"n": 0}

    def interrupted(env, policy, seed, **kw):
        calls["n"] += 1
        if calls["n"] == episode:
            raise KeyboardInterrupt
        return real(env, policy, seed, **kw)

    monkeypatch.setattr(ev, "run_episode", interrupted)
    out = tmp_path / "eval.json"
    code = cli.main(["eval", *argv, "--json", str(out)])
    return code, json.loads(out.read_text())


def test_ctrl_c_keeps_the_finished_episodes_in_the_json(tmp_path, monkeypatch):
    """Ctrl-C in the third episode of a local sweep: exit status 130 and the first two in the JSON."""
    code, data = _eval_interrupted_at(3, ["--policy", "scripted", "--scenario", "open_field", "--episodes", "5",
                                          "--seed", "3"], tmp_path, monkeypatch)
    assert code == 130
    assert data["interrupted"] is True
    assert [e["seed"] for e in data["runs"][0]["episodes"]] == [3, 4]


def test_ctrl_c_in_a_sweep_of_two_scenes_keeps_each_scenes_finished_episodes(tmp_path, monkeypatch):
    """Two scenes of two episodes, Ctrl-C in the fourth: open_field keeps seeds 7, 8, cluttered seed 7."""
    code, data = _eval_interrupted_at(4, ["--policy", "scripted", "--scenario", "open_field", "cluttered",
                                          "--episodes", "2", "--seed", "7"], tmp_path, monkeypatch)
    assert code == 130
    assert [(r["summary"]["scenario"], [e["seed"] for e in r["episodes"]]) for r in data["runs"]] == [
        ("open_field", [7, 8]), ("cluttered", [7])]
    assert all(r["interrupted"] for r in data["runs"])


def test_a_sweep_is_one_list_of_tasks_split_back_into_its_groups(monkeypatch):
    """evaluate_sweep hands the backend all 2 + 3 episodes at once (one Ray connection, all in flight)
    and gives each group its own episodes back, in order."""
    from cabletow_env import backends
    from cabletow_env.evaluation import EvalGroup, evaluate_sweep

    seen = []
    real = backends.run_tasks

    def once(tasks, *a, **kw):
        seen.append([(t.scenario, t.seed, t.n_robots) for t in tasks])
        return real(tasks, *a, **kw)

    monkeypatch.setattr(backends, "run_tasks", once)
    runs = evaluate_sweep([EvalGroup("scripted", "open_field", 2, seed=5, n_robots=2),
                           EvalGroup("scripted", "open_field", 3, seed=10, n_robots=3)], progress=False)
    assert seen == [[("open_field", 5, 2), ("open_field", 6, 2), ("open_field", 10, 3), ("open_field", 11, 3),
                     ("open_field", 12, 3)]]
    assert [[e["seed"] for e in r["episodes"]] for r in runs] == [[5, 6], [10, 11, 12]]
    assert [(r["summary"]["n_robots"], r["summary"]["episodes"]) for r in runs] == [(2, 2), (3, 3)]
    with pytest.raises(ValueError, match="episodes must be a positive integer, got 0"):
        evaluate_sweep([EvalGroup("scripted", "open_field", 0)])


def test_a_failed_episode_counts_as_a_failure_with_its_reason():
    t = _tasks()[0]
    row = failed_episode(t, "WorkerCrashedError: the worker died")
    assert row["success"] is False and row["failed"] is True
    assert row["end_reason"] == "error: WorkerCrashedError: the worker died"
    ok = run_task(EpisodeTask("scripted", "open_field", 1, n_robots=2))
    assert ok["success"]
    s = summarize([ok, row])
    assert s["episodes"] == 2 and s["success_rate"] == 0.5  # the lost episode is not dropped from the rate


def test_expert_sizes_its_pool_to_the_cpu_budget():
    pol = make_policy("expert")
    pol.set_cpu_budget(3)
    assert pol.cfg["centralized"]["workers"] == 3
    with pytest.raises(ValueError, match="cpu budget must be an integer >= 1"):
        pol.set_cpu_budget(0)


# ------------------------------------------------------------------ Ray (optional dependency)

def test_an_unreachable_or_malformed_address_is_a_quick_clear_error():
    import socket
    import time

    pytest.importorskip("ray", reason="the Ray backend is optional: pip install 'cabletow[ray]'")
    from cabletow_env.backends import BackendUnavailable, connect

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    with pytest.raises(BackendUnavailable, match=f"cannot reach a Ray cluster at 127.0.0.1:{port}"):
        connect(f"127.0.0.1:{port}")
    assert time.monotonic() - t0 < 10  # not Ray's minute of retries
    with pytest.raises(ValueError, match="is not 'auto' or HOST:PORT"):
        connect("localhost")


@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray", reason="the Ray backend is optional: pip install 'cabletow[ray]'")
    import sys

    from ray import cloudpickle

    # the workers cannot import this test module: ship its functions (flaky) by value
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield
    ray.shutdown()


def flaky(task: EpisodeTask) -> dict:
    """Fails on seed 1 every time; kills its worker on seed 2 every time; else runs the episode."""
    if task.seed == 1:
        raise RuntimeError("planted failure on seed 1")
    if task.seed == 2:
        os._exit(3)
    return run_task(task)


def test_ray_gives_the_local_metrics_per_episode(ray_local):
    tasks = _tasks("random", seeds=(0, 1, 2, 3))
    local = run_tasks(tasks, progress=False)
    remote = run_tasks(tasks, backend="ray", progress=False)
    assert [r["seed"] for r in remote] == [0, 1, 2, 3]
    for a, b in zip(local, remote):
        _same(a, b)


def test_ray_failures_become_failed_episodes_and_the_sweep_goes_on(ray_local):
    from cabletow_env.backends import run_ray

    rows = run_ray(_tasks(seeds=(0, 1, 2, 3)), progress=False, task_fn=flaky)
    assert [r["seed"] for r in rows] == [0, 1, 2, 3]
    assert not rows[0].get("failed") and not rows[3].get("failed") and rows[0]["steps"] == 60
    assert rows[1]["failed"] and "planted failure on seed 1" in rows[1]["end_reason"]
    assert rows[2]["failed"] and rows[2]["end_reason"].startswith("error: ")


def test_ray_collection_writes_the_local_episodes(ray_local, tmp_path):
    """The same units collected here and as Ray tasks hold the same actions and observations."""
    import numpy as np

    from agents.collect import collect
    from agents.dataset import EpisodeReader

    kw = dict(n_robots=[2], max_cycles=40, lidar=False, progress=False)
    a = collect("scripted", ["open_field"], tmp_path / "local.h5", 3, seed=4, **kw)
    b = collect("scripted", ["open_field"], tmp_path / "ray.h5", 3, seed=4, backend="ray", **kw)
    assert a["recorded"] == b["recorded"] == 3 and b["failed"] == []
    with EpisodeReader(tmp_path / "local.h5") as ra, EpisodeReader(tmp_path / "ray.h5") as rb:
        ea = {e.attrs["unit"]: e for e in ra.episodes()}
        eb = {e.attrs["unit"]: e for e in rb.episodes()}
        assert sorted(ea) == sorted(eb)
        for k in ea:
            np.testing.assert_array_equal(ea[k]["actions"], eb[k]["actions"])
            np.testing.assert_array_equal(ea[k]["observations"], eb[k]["observations"])
    again = collect("scripted", ["open_field"], tmp_path / "ray.h5", 3, seed=4, backend="ray", **kw)
    assert again["recorded"] == 0 and again["skipped"] == 3  # resume: nothing duplicated


def test_sigterm_under_ray_keeps_the_finished_episodes(ray_local, monkeypatch):
    """Ray turns SIGTERM into SystemExit in the driver: the sweep ends as an interruption that
    holds the finished episodes (here task 2 of 3 finished first), not as a silent exit."""
    from cabletow_env import backends

    def two_then_term(fn, items, cpus, retries=1, poll_s=1.0):
        yield 2, {"seed": items[2].seed, "success": True}, None
        raise SystemExit(15)

    monkeypatch.setattr(backends, "ray_as_completed", two_then_term)
    with pytest.raises(backends.SweepInterrupted) as info:
        backends.run_ray(_tasks(seeds=(0, 1, 2)), progress=False)
    assert info.value.indices == [2] and [r["seed"] for r in info.value.rows] == [2]


def test_run_local_builds_a_new_env_when_only_the_env_settings_change():
    """Two random-policy tasks that differ only in env_kwargs (max_cycles 5, then 8) on open_field, which a random
    walk cannot finish in 8 steps: each episode ends at its own cap, 5 then 8 steps; sharing the first task's
    env would cut the second at 5 as well."""
    tasks = [EpisodeTask("random", "open_field", 0, n_robots=2, env_kwargs={"max_cycles": m}) for m in (5, 8)]
    rows = run_local(tasks, progress=False)
    assert [r["steps"] for r in rows] == [5, 8]
    assert [r["success"] for r in rows] == [False, False]


def test_a_failed_episode_is_recorded_under_the_policy_name_before_its_argument():
    """The spec 'ppo:/tmp/a.zip' is the policy 'ppo' with the argument '/tmp/a.zip'; 'scripted' has none."""
    assert failed_episode(EpisodeTask("ppo:/tmp/a.zip", "open_field", 3), "x")["policy"] == "ppo"
    assert failed_episode(EpisodeTask("scripted", "open_field", 3), "x")["policy"] == "scripted"


def test_ray_addresses_are_parsed_with_ports_1_to_65535():
    from cabletow_env.backends import _parse_address

    assert _parse_address("10.0.0.5:6379") == ("10.0.0.5", 6379)
    assert _parse_address("ray://head:65535") == ("head", 65535)
    for bad in ("head:65536", "head:0", "head:", ":6379", "head"):
        with pytest.raises(ValueError, match="is not 'auto' or HOST:PORT"):
            _parse_address(bad)


class _FakeRay:
    """Records ray.init calls; ``initialized`` as the caller sets it."""

    def __init__(self, initialized=False):
        self.initialized = initialized
        self.inits = []

    def is_initialized(self):
        return self.initialized

    def init(self, address=None, **kw):
        self.inits.append(address)
        self.initialized = True


def test_connect_starts_a_local_ray_joins_ray_address_and_leaves_a_connected_one(monkeypatch):
    """No address and no RAY_ADDRESS: a local Ray of its own (init(address='local')), started here (True),
    workers at niceness 0 unless the user set RAY_worker_niceness (5 stays 5).  RAY_ADDRESS=auto: joined
    (init(address='auto')), not started here (False).  Ray already connected: no init, False (the caller
    must not shut down a Ray it did not start)."""
    import cabletow_env.backends as backends

    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    monkeypatch.setenv("RAY_worker_niceness", "5")
    fake = _FakeRay()
    monkeypatch.setattr(backends, "_ray", lambda: fake)
    assert backends.connect() is True and fake.inits == ["local"]
    assert os.environ["RAY_worker_niceness"] == "5"
    monkeypatch.delenv("RAY_worker_niceness")
    fake = _FakeRay()
    assert backends.connect() is True and os.environ["RAY_worker_niceness"] == "0"
    monkeypatch.setenv("RAY_ADDRESS", "auto")
    fake = _FakeRay()
    assert backends.connect() is False and fake.inits == ["auto"]
    fake = _FakeRay(initialized=True)
    assert backends.connect() is False and fake.inits == []

"""The batched training path (BatchedTrainingEnv + BatchedVecEnv) against the one-by-one path
(TrainingEnv copies in ParallelVecEnv): the same transitions, bit for bit; and the batched waypoint
features against the per-robot code shipped checkpoints were trained with."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from agents.batched_training import BatchedTrainingEnv
from agents.observation import BatchWaypointFeatures, WaypointFeatures, pad_paths, waypoint_features_batch
from agents.train import _EnvFactory, resolve_config
from agents.vec_env import BatchedVecEnv, ParallelVecEnv
from baselines.global_planner import path_waypoints
from cabletow_env import cabletow_v0


def _cfg(shield=False, shaping=None, observation=None, **env):
    return resolve_config(data={
        # a wide shield (the gaps here stay above 0.6 m: the loads are 1 m away), so that it filters
        "shield": {"enabled": shield, "margin": 0.6, "activation": 1.2},
        "env": {"scenario": "cluttered", "n_robots": 3, "max_cycles": 40, "lidar": False, **env},
        "shaping": {"path_progress": 1.0, **(shaping or {})},
        # small replan distance: the loads leave their paths and are replanned
        "observation": {"replan_distance": 0.03, **(observation or {})},
        "randomize": {"load_mass": [0.8, 1.2], "cable_length": [0.9, 1.1]},
    })


def _same_transitions(old, new, seed: int, steps: int = 90, record: list | None = None) -> int:
    """Step both VecEnvs with the same random actions (with a sideways drift, so the loads leave their paths)
    and assert the same reset, observations, rewards, dones and terminal infos, bit for bit; the episode ends."""
    np.testing.assert_array_equal(old.reset(), new.reset())
    rng = np.random.default_rng(seed)
    ends = 0
    for t in range(steps):
        a = np.clip(rng.uniform(-1, 1, (old.num_envs, 3)) + [0.7, 0.7, 0.0], -1, 1).astype(np.float32)
        oa, ra, da, ia = old.step(a)
        ob, rb, db, ib = new.step(a)
        np.testing.assert_array_equal(oa, ob, err_msg=f"obs t={t}")
        if record is not None:
            record.append(ob)
        np.testing.assert_array_equal(ra, rb, err_msg=f"reward t={t}")
        np.testing.assert_array_equal(da, db)
        for x, y in zip(ia, ib):
            assert ("terminal_observation" in x) == ("terminal_observation" in y)
            if "terminal_observation" in x:
                ends += 1
                np.testing.assert_array_equal(x["terminal_observation"], y["terminal_observation"])
                assert x["TimeLimit.truncated"] == y["TimeLimit.truncated"]
                assert x["episode"]["r"] == y["episode"]["r"] and x["episode"]["l"] == y["episode"]["l"]
                assert x["env_episode"] == y["env_episode"] and x["is_success"] == y["is_success"]
    return ends


MIX = {"mix": ["cluttered", "random"], "lidar": True}
PER_ROBOT = {"own_contact": 0.3, "own_crossing": 0.2, "own_touching": 0.05, "load_touching": 0.1, "load_near": 0.2}


@pytest.mark.parametrize("env,shield,shaping", [({}, False, None), (MIX, False, None), (MIX, True, None),
                                                (MIX, False, PER_ROBOT)])
def test_batched_training_vec_env_matches_the_one_by_one_path(env, shield, shaping):
    """With the per-robot shaping too (own_contact, own_crossing, own_touching, load_touching: rewards [B, n]
    in the batch)."""
    cfg = _cfg(shield, shaping, **env)
    mix = cfg["env"]["mix"]
    scen = [mix[c % len(mix)] if mix else cfg["env"]["scenario"] for c in range(3)]
    old = ParallelVecEnv([_EnvFactory(cfg, s) for s in scen])
    new = BatchedVecEnv(BatchedTrainingEnv([_EnvFactory(cfg, s)() for s in scen]))
    for v in (old, new):
        v.seed(3)
    ends = _same_transitions(old, new, seed=0)
    assert ends >= 9 * 2  # every slot ended at least two episodes (40-step limit)
    assert new.batch.features.replans > 3  # paths were replanned mid-episode
    # with the shield, both paths filtered the same robot steps, and some were filtered
    assert new.batch.shield_filtered == sum(old.get_attr("shield_filtered")[::3])  # one value per robot slot
    assert (new.batch.shield_filtered > 0) == shield
    old.close()
    new.close()


@pytest.mark.parametrize("extra", [
    {"ppo": {"policy": "ctde"}},
    {"ppo": {"policy": "ctde"}, "env": {"mix": ["cluttered", "random"], "team_sizes": [2, 3], "lidar": True}},
])
def test_build_vec_env_batched_equals_copies_for_ctde_and_team_sizes(extra):
    """cabletow train's own construction (build_vec_env) with train.batched true and false: the same transitions,
    bit for bit, with the critic's global state appended (CTDE) and with two team sizes (one batch of worlds per
    team size behind one ConcatVecEnv, in the copies' slot order)."""
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.ctde import GLOBAL_STATE_DIM
    from agents.train import build_vec_env
    from agents.vec_env import ConcatVecEnv

    def make(batched):
        cfg = _cfg()
        for sec, vals in extra.items():
            cfg[sec].update(vals)
        cfg["train"].update({"batched": batched, "n_copies": 4, "normalize_obs": False, "normalize_reward": False})
        v = build_vec_env(cfg, seed=5)
        assert isinstance(v, VecNormalize)
        return v.venv

    old, new = make(False), make(True)
    assert isinstance(old, ParallelVecEnv) and not isinstance(new, ParallelVecEnv)
    sizes = extra["env"]["team_sizes"] if "env" in extra else [3]
    assert isinstance(new, ConcatVecEnv) == (len(sizes) > 1)
    assert old.num_envs == new.num_envs == (4 * 3 if len(sizes) == 1 else 2 * 2 + 2 * 3)
    # the last GLOBAL_STATE_DIM values are the critic's global state: the same for every robot of a team, and
    # its presence mask counts the team (2 or 3 robots: mask entries 1, the other slots 0)
    old.seed(5)
    g = old.reset()[:, -GLOBAL_STATE_DIM:]
    masks = g[:, 7:7 + 12 * 12].reshape(-1, 12, 12)[:, :, 11].sum(axis=1)
    want = [3] * 12 if len(sizes) == 1 else [2] * 4 + [3] * 6
    np.testing.assert_array_equal(masks, want)
    for v in (old, new):
        v.seed(5)
    ends = _same_transitions(old, new, seed=1)
    assert ends >= old.num_envs * 2  # 40-step episodes: every slot ended at least two
    assert new.env_method("set_scenario", "open_field", indices=[0, old.num_envs - 1]) == [None, None]
    old.close()
    new.close()


def test_env_method_reaches_the_world_of_each_slot():
    cfg = _cfg()
    venv = BatchedVecEnv(BatchedTrainingEnv([_EnvFactory(cfg, "cluttered")() for _ in range(2)]))
    venv.env_method("set_scenario", "open_field", indices=[3])  # slot 3 = world 1, robot 0
    assert venv.get_attr("_pending_scenario") == ["cluttered"] * 3 + ["open_field"] * 3
    venv.close()


def _old_features(f: WaypointFeatures, snap) -> np.ndarray:
    """The per-robot waypoint code the shipped checkpoints were trained with."""
    wps = path_waypoints(f.path, np.array([snap.load.x, snap.load.y]), f.k, f.spacing)
    out = np.empty((snap.n_robots, 2 * f.k), dtype=np.float32)
    for i, r in enumerate(snap.robots):
        c, s = np.cos(r.theta), np.sin(r.theta)
        d = wps - np.array([r.x, r.y])
        local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)
        out[i] = np.clip(local, -f.clip, f.clip).reshape(-1)
    return out


def test_batched_waypoints_equal_the_run_time_features_of_shipped_checkpoints():
    """PPOPolicy computes WaypointFeatures(snapshot) at run time; the batched lookup over 3 worlds with
    different paths gives the same numbers, and both equal the per-robot code of training time."""
    from agents.ppo_policy import PPOPolicy

    meta = PPOPolicy.load("agents/checkpoints/generalist.zip").waypoint_cfg
    # a replan distance of 0.03 m instead of the checkpoint's: the loads leave their paths and are replanned
    kw = dict(k=meta["k"], spacing=meta["spacing"], clip=meta["clip"], replan_distance=0.03)
    envs = [cabletow_v0.parallel_env(scenario=s, n_robots=3) for s in ("cluttered", "random", "diagonal_gap")]
    run_time = [WaypointFeatures(**kw) for _ in envs]
    batch = BatchWaypointFeatures(len(envs), **kw)
    for b, e in enumerate(envs):
        e.reset(seed=b)
        run_time[b].reset(e.snapshot())
        batch.reset_world(b, e.snapshot())
    assert len({len(w.path) for w in batch.items}) > 1  # padding is exercised
    rng = np.random.default_rng(1)
    for _ in range(40):
        for e in envs:
            e.step({a: np.clip(rng.uniform(-1, 1, 3) + [0.7, 0.7, 0.0], -1, 1) for a in e.agents})
        state = np.stack([e._state for e in envs])
        got, _ = batch(state, lambda b: envs[b].snapshot())
        for b, e in enumerate(envs):
            want = run_time[b](e.snapshot())
            np.testing.assert_array_equal(got[b], want)
            np.testing.assert_array_equal(want, _old_features(run_time[b], e.snapshot()))
    assert batch.replans > 0 and sum(w.n_plans for w in batch.items) > len(envs)  # replanned mid-episode


def test_waypoint_lookup_by_hand():
    """An L-shaped path (0,0) -> (2,0) -> (2,2); load at (0.5, 0.1), robot at (0, 0) facing +y.
    Waypoints 1 m apart: arc lengths 1.5, 2.5, 3.5, 4.5 -> (1.5, 0), (2, 0.5), (2, 1.5), (2, 2) (clamped).
    In the robot frame (x forward = +y world, y left = -x world): (dy, -dx)."""
    paths, nseg = pad_paths([np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 2.0, 0.0]])], k_max=5)
    state = np.array([[[0.5, 0.1, 0.0], [0.0, 0.0, np.pi / 2]]])
    f = waypoint_features_batch(paths, nseg, state, 4, 1.0, 6.0)
    want = np.array([[0.0, -1.5], [0.5, -2.0], [1.5, -2.0], [2.0, -2.0]]).ravel()
    np.testing.assert_allclose(f[0, 0], want, atol=1e-6)


def test_a_new_episode_in_the_same_scene_reuses_the_heuristic_and_plans_the_same_path(monkeypatch):
    import baselines.global_planner as gp

    calls = []
    real = gp._grid_distance
    monkeypatch.setattr(gp, "_grid_distance", lambda *a: calls.append(1) or real(*a))
    env = cabletow_v0.parallel_env(scenario="cluttered", n_robots=3)
    f = WaypointFeatures()
    paths = []
    for seed in (0, 1):  # the same obstacles and goal, another start pose
        env.reset(seed=seed)
        f.reset(env.snapshot())
        paths.append(f.path)
    assert len(calls) == 1  # one Dijkstra for both episodes
    fresh = gp.GlobalPlanner(replan_distance=1.0).plan(env.snapshot())  # seed 1's scene, new planner
    np.testing.assert_array_equal(paths[1], fresh)
    assert len(calls) == 2


class _TwoWorlds:
    """A stand-in batch of 2 worlds x 2 robots whose rewards are given per step."""

    B, n, possible_agents = 2, 2, ["robot_0", "robot_1"]

    def __init__(self, rewards):
        from gymnasium import spaces

        self.rewards = list(rewards)
        self.single_observation_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (3,), np.float32)

    def reset(self, seed=None, options=None):
        return np.zeros((2, 2, 1), np.float32), {}

    def step(self, actions):
        r = np.asarray(self.rewards.pop(0), dtype=float)
        done = np.array([not self.rewards, False])  # world 0 ends at the last step
        infos = {}
        if done.any():
            infos = {"final_obs": np.zeros((2, 2, 1), np.float32), "_final_obs": done,
                     "episode": [{"success": True}, None]}
        return np.zeros((2, 2, 1), np.float32), r, done, np.zeros(2, bool), infos


def test_batched_vec_env_gives_team_rewards_to_every_slot_and_per_robot_rewards_slot_by_slot():
    """Slot b * n + k is robot k of world b: a team reward [B] goes to both robots of its world, a [B, n]
    reward robot by robot, and a slot's episode return sums its own robot's rewards (5 + 1 + 10 and 5 + 2 + 20)."""
    v = BatchedVecEnv(_TwoWorlds([[5.0, 6.0], [[1.0, 2.0], [3.0, 4.0]], [[10.0, 20.0], [30.0, 40.0]]]))
    v.reset()
    actions = np.zeros((4, 3), np.float32)
    _, r, _, _ = v.step(actions)
    assert r.tolist() == [5.0, 5.0, 6.0, 6.0]
    _, r, _, _ = v.step(actions)
    assert r.tolist() == [1.0, 2.0, 3.0, 4.0]
    _, r, done, infos = v.step(actions)
    assert r.tolist() == [10.0, 20.0, 30.0, 40.0] and done.tolist() == [True, True, False, False]
    assert [infos[k]["episode"]["r"] for k in (0, 1)] == [5.0 + 1.0 + 10.0, 5.0 + 2.0 + 20.0]


@pytest.mark.parametrize("max_cycles", [1, 5])
def test_an_episode_that_ends_at_the_goal_is_not_a_time_limit_truncation(max_cycles, tmp_path):
    """The load starts 0.1 m from the goal (tolerance 0.3 m): the first step ends the episode with success, a
    termination.  With max_cycles 1 the same step also reaches the time limit; the episode still terminated,
    so PPO must not bootstrap it: TimeLimit.truncated is False for every robot slot, on both VecEnv paths."""
    sc = {"name": "at_goal", "bounds": [-5.0, -5.0, 10.0, 5.0], "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
          "goal": {"x": 0.1, "y": 0.0, "tolerance": 0.3}, "start_noise": {"xy": 0, "theta": 0, "cable": [0.98, 0.98]},
          "obstacles": []}
    path = tmp_path / "at_goal.yaml"
    path.write_text(yaml.safe_dump(sc))
    cfg = _cfg(scenario=str(path), max_cycles=max_cycles)
    make = [_EnvFactory(cfg, str(path)) for _ in range(2)]
    for vec in (ParallelVecEnv([make[0]]), BatchedVecEnv(BatchedTrainingEnv([make[1]()]))):
        vec.seed(0)
        vec.reset()
        _, _, done, infos = vec.step(np.zeros((vec.num_envs, 3), np.float32))
        assert done.all() and len(infos) == 3
        for info in infos:
            assert info["is_success"] is True and info["TimeLimit.truncated"] is False
        vec.close()

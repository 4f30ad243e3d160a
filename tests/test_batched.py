"""Batched worlds: bit-identical to one-by-one parallel_env runs, same-step autoreset, errors that name
the world and the agent, and the Gymnasium VectorEnv view."""

import numpy as np
import pytest

from cabletow_env import cabletow_v0
from cabletow_env.batched import BatchedCableTowEnv, CentralizedVectorEnv

INFO_KEYS = ("cable_length", "cable_angle", "tension", "taut", "cable_crosses_obstacle", "collision", "touching")


def _single_runs(kwargs, seeds, actions):
    """Each world stepped alone through parallel_env, resetting (without a seed) when its episode ends."""
    out = []
    for b, seed in enumerate(seeds):
        env = cabletow_v0.parallel_env(**kwargs)
        obs, _ = env.reset(seed=seed)
        rec = {"obs0": np.stack([obs[a] for a in env.possible_agents]), "steps": []}
        for t in range(actions.shape[0]):
            acts = {a: actions[t, b, i] for i, a in enumerate(env.possible_agents)}
            obs, r, term, trunc, infos = env.step(acts)
            o = np.stack([obs[a] for a in env.possible_agents])
            step = {"obs": o, "r": r["robot_0"], "term": term["robot_0"], "trunc": trunc["robot_0"],
                    "infos": {k: np.array([infos[a][k] for a in env.possible_agents]) for k in INFO_KEYS},
                    "end_reason": infos["robot_0"].get("end_reason", "running")}
            if term["robot_0"] or trunc["robot_0"]:
                step["episode"] = infos["robot_0"]["episode"]
                obs, _ = env.reset()
                step["next_obs"] = np.stack([obs[a] for a in env.possible_agents])
            rec["steps"].append(step)
        out.append(rec)
    return out


CASES = [
    # scenario, n, lidar, extra kwargs
    ("open_field", 1, False, {}),
    ("cluttered", 3, True, {"termination": {"on_collision": True}}),
    ("random", 3, True, {}),
    ("random", 6, False, {}),
]


@pytest.mark.parametrize("scenario,n,lidar,extra", CASES)
def test_batched_worlds_match_parallel_env_one_by_one(scenario, n, lidar, extra):
    kwargs = dict(scenario=scenario, n_robots=n, lidar=lidar, max_cycles=30, **extra)
    B, T, seed = 3, 70, 11
    rng = np.random.default_rng(5)
    actions = rng.uniform(-1.3, 1.3, (T, B, n, 3))  # beyond [-1, 1] too: clipping is part of the step
    ref = _single_runs(kwargs, [seed + b for b in range(B)], actions)
    env = BatchedCableTowEnv(B, **kwargs)
    obs, _ = env.reset(seed=seed)
    if scenario == "random":  # the worlds' scenes differ, so the padded LiDAR/clearance arrays are exercised
        assert len({len(e.scenario.obstacles) for e in env.envs}) > 1
    for b in range(B):
        np.testing.assert_array_equal(obs[b], ref[b]["obs0"])
    ends = 0
    for t in range(T):
        obs, r, term, trunc, infos = env.step(actions[t])
        for b in range(B):
            s = ref[b]["steps"][t]
            assert r[b] == s["r"] and term[b] == s["term"] and trunc[b] == s["trunc"], (t, b)
            assert infos["end_reason"][b] == s["end_reason"], (t, b)
            for k in INFO_KEYS:
                np.testing.assert_array_equal(infos[k][b], s["infos"][k], err_msg=f"{k} t={t} b={b}")
            if "episode" in s:
                ends += 1
                assert infos["_final_obs"][b]
                np.testing.assert_array_equal(infos["final_obs"][b], s["obs"])
                assert infos["episode"][b] == s["episode"]
                np.testing.assert_array_equal(obs[b], s["next_obs"])
            else:
                assert "_final_obs" not in infos or not infos["_final_obs"][b]
                np.testing.assert_array_equal(obs[b], s["obs"], err_msg=f"t={t} b={b}")
    assert ends >= B * 2  # every world finished at least two episodes (max_cycles = 30, 70 steps)


def test_autoreset_at_the_time_limit_by_hand():
    """max_cycles = 3: steps 3 and 6 truncate in every world, with 3-step episodes ending on "max_cycles"."""
    env = BatchedCableTowEnv(2, scenario="open_field", n_robots=3, lidar=False, max_cycles=3)
    env.reset(seed=0)
    zero = np.zeros((2, 3, 3))
    for t in range(1, 7):
        _, _, term, trunc, infos = env.step(zero)
        assert not term.any()
        assert list(trunc) == [t % 3 == 0] * 2
        if t % 3 == 0:
            assert [e["steps"] for e in infos["episode"]] == [3, 3]
            assert list(infos["end_reason"]) == ["max_cycles"] * 2
        else:
            assert "episode" not in infos and list(infos["end_reason"]) == ["running"] * 2


def test_bad_actions_name_the_world_and_agent():
    env = BatchedCableTowEnv(3, scenario="open_field", n_robots=3, lidar=False)
    env.reset(seed=0)
    a = np.zeros((3, 3, 3))
    a[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match=r"world 1 robot_2 contains NaN"):
        env.step(a)
    with pytest.raises(ValueError, match=r"shape \(3, 3, 3\).*got \(3, 3\)"):
        env.step(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="num_worlds must be a positive integer"):
        BatchedCableTowEnv(0, scenario="open_field")


def test_worlds_must_share_the_team():
    fns = [lambda: cabletow_v0.parallel_env(scenario="open_field", n_robots=3),
           lambda: cabletow_v0.parallel_env(scenario="open_field", n_robots=2)]
    with pytest.raises(ValueError, match="world 1: n_robots=2, world 0 has 3"):
        BatchedCableTowEnv(env_fns=fns)



def test_worlds_must_share_the_attachments_the_robots_and_the_reward():
    """The batch's stages read one team for all worlds: a world whose cables are fixed elsewhere on the load
    (the default two-robot layout is (0, -0.25), (0, 0.25); here (0.25, 0.1), (-0.25, 0)), whose robots stall at
    10 N instead of 14 N, or whose reward pays progress 2 per metre instead of 1 is refused, naming world 1 and
    what differs; a world that differs only in its load's mass (a scene property) is accepted."""
    def world(**kw):
        return lambda: cabletow_v0.parallel_env(scenario="open_field", n_robots=2, lidar=False, **kw)

    for kw, what in (({"physics": {"attachments": [[0.25, 0.1], [-0.25, 0.0]]}}, "physics attachments"),
                     ({"physics": {"robot": {"f_stall": 10.0}}}, "physics robot"),
                     ({"reward": {"progress": 2.0}}, "config section 'reward'")):
        with pytest.raises(ValueError, match=f"world 1: {what} differs from world 0's"):
            BatchedCableTowEnv(env_fns=[world(), world(**kw)])
    assert BatchedCableTowEnv(env_fns=[world(), world(load="heavy")]).B == 2

def test_centralized_vector_env_flattens_the_team():
    venv = CentralizedVectorEnv(2, scenario="open_field", n_robots=3, lidar=False, max_cycles=2)
    obs, _ = venv.reset(seed=4)
    d = venv.batch.obs_size
    assert obs.shape == (2, 3 * d) and venv.single_action_space.shape == (9,)
    single = cabletow_v0.parallel_env(scenario="open_field", n_robots=3, lidar=False, max_cycles=2)
    o, _ = single.reset(seed=5)  # world 1 has seed 4 + 1
    np.testing.assert_array_equal(obs[1, d:2 * d], o["robot_1"])
    venv.step(np.zeros((2, 9)))
    _, _, _, trunc, infos = venv.step(np.zeros((2, 9)))
    assert list(trunc) == [True, True] and infos["final_obs"].shape == (2, 3 * d)
    with pytest.raises(ValueError, match=r"shape \(2, 9\)"):
        venv.step(np.zeros((2, 3, 3)))



def test_the_centralized_action_is_three_values_per_robot_robot_0_first():
    """CentralizedVectorEnv's action row is [robot_0 (sagittal, lateral, yaw), robot_1 (...), robot_2 (...)]:
    stepped with distinct commands per world and robot it gives bit for bit the observations and rewards of the
    batch stepped with the same commands as [B, n, 3] (a component-major reading, [all sagittal, all lateral,
    all yaw], would give robot_0 the sagittal commands of robots 0, 1 and 2)."""
    kw = dict(scenario="open_field", n_robots=3, lidar=False, max_cycles=20)
    venv, batch = CentralizedVectorEnv(2, **kw), BatchedCableTowEnv(2, **kw)
    venv.reset(seed=4)
    batch.reset(seed=4)
    cmds = np.array([[[1.0, 0.0, 0.0], [0.0, -1.0, 0.5], [-0.5, 0.5, -1.0]],
                     [[0.0, 1.0, -0.5], [1.0, 0.5, 0.0], [0.0, 0.0, 1.0]]])
    for _ in range(5):
        obs_c, r_c, *_ = venv.step(cmds.reshape(2, 9))
        obs_b, r_b, *_ = batch.step(cmds)
        np.testing.assert_array_equal(obs_c, obs_b.reshape(2, -1))
        np.testing.assert_array_equal(r_c, r_b)

def test_sb3_adapter_on_batched_worlds_seeds_slots_and_flags_time_limits():
    """2 worlds x 3 robots = 6 slots; seed(5) gives slot i seed 5 + i and world 1 the seed of slot 3, i.e. 8.
    With max_cycles = 3 the third step truncates: TimeLimit.truncated and the terminal observation."""
    from agents.vec_env import BatchedVecEnv

    venv = BatchedVecEnv(BatchedCableTowEnv(2, scenario="open_field", n_robots=3, lidar=False, max_cycles=3))
    venv.seed(5)
    obs = venv.reset()
    single = cabletow_v0.parallel_env(scenario="open_field", n_robots=3, lidar=False, max_cycles=3)
    o, _ = single.reset(seed=8)
    np.testing.assert_array_equal(obs[3:6], np.stack([o[a] for a in single.possible_agents]))
    for _ in range(2):
        single.step({a: np.zeros(3) for a in single.possible_agents})
        _, _, done, infos = venv.step(np.zeros((6, 3)))
        assert not done.any() and not any(infos)
    o, *_ = single.step({a: np.zeros(3) for a in single.possible_agents})
    _, rew, done, infos = venv.step(np.zeros((6, 3)))
    assert done.all() and rew.dtype == np.float32
    assert all(i["TimeLimit.truncated"] and i["episode"]["l"] == 3 and i["is_success"] is False for i in infos)
    np.testing.assert_array_equal(infos[4]["terminal_observation"], o["robot_1"])
    assert venv.get_attr("max_cycles", indices=[0, 5]) == [3, 3]

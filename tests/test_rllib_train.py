"""RLlib PPO (agents.rllib_train): a tiny run end to end, its checkpoint through the shared harness, and
the fixes to RLlib's PettingZoo wrapper (episode end flags, render)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from agents import train as T

pytest.importorskip("ray.rllib", reason="the RLlib path is optional: pip install 'cabletow[rllib]'")

TINY = {
    "env": {"scenario": "open_field", "max_cycles": 30},
    "ppo": {"n_steps": 32, "batch_size": 64, "n_epochs": 1, "net_arch": [16, 16]},
    "train": {"total_timesteps": 192, "n_copies": 1, "checkpoint_every": 10_000, "eval_every": 96,
              "eval_episodes": 1, "framework": "rllib"},
}


class _Flags:
    """A two-robot parallel env whose robots end in one step with different flags."""

    possible_agents = ["robot_0", "robot_1"]
    agents = ["robot_0", "robot_1"]

    def reset(self, seed=None, options=None):
        return {a: np.zeros(2, np.float32) for a in self.agents}, {}

    def observation_space(self, agent):
        import gymnasium as gym
        return gym.spaces.Box(-1, 1, (2,), np.float32)

    def action_space(self, agent):
        import gymnasium as gym
        return gym.spaces.Box(-1, 1, (3,), np.float32)

    def step(self, actions):
        obs = {a: np.zeros(2, np.float32) for a in actions}
        return obs, dict.fromkeys(actions, 1.0), {"robot_0": True, "robot_1": False}, \
            {"robot_0": False, "robot_1": True}, {a: {} for a in actions}

    def render(self):
        return "frame"

    def close(self):
        pass


def test_a_team_that_ends_with_mixed_flags_ends_the_episode():
    from agents.rllib_train import CableTowMultiAgentEnv

    env = CableTowMultiAgentEnv(_Flags())
    _, _, term, trunc, _ = env.step({"robot_0": np.zeros(3), "robot_1": np.zeros(3)})
    assert term["__all__"] is False and trunc["__all__"] is True  # RLlib resets: the episode is over
    assert env.render() == "frame"  # render() without arguments (PettingZoo's signature)


def test_a_tiny_run_trains_checkpoints_and_runs_through_the_harness(tmp_path, monkeypatch):
    from agents import rllib_train as R
    from cabletow_env.evaluation import make_env, run_episode
    from cabletow_env.policy import make_policy

    cfg = T.resolve_config(data=TINY)
    s = __import__("agents.rllib_train", fromlist=["train_rllib"]).train_rllib(cfg, tmp_path / "run", progress=False)
    assert s["num_timesteps"] >= 192 and s["num_timesteps"] % 3 == 0  # agent steps: env steps x 3 robots
    assert (tmp_path / "run" / "eval.jsonl").is_file() and s["final_eval"]["open_field"]["episodes"] == 1
    pol = make_policy(f"rllib:{tmp_path / 'run' / 'final'}")
    res = run_episode(make_env("open_field", n_robots=2, max_cycles=10), pol, seed=0)
    assert res.metrics["steps"] == 10 and res.metrics["policy"] == "rllib:final"
    with pytest.raises(ValueError, match="RLlib checkpoint not found"):
        make_policy(f"rllib:{tmp_path}")
    monkeypatch.chdir(tmp_path)  # a path relative to the working directory, as in configs/results.yaml
    rel = make_policy("rllib:run/final")
    res_rel = run_episode(make_env("open_field", n_robots=2, max_cycles=10), rel, seed=0)
    assert res_rel.metrics["total_reward"] == res.metrics["total_reward"]
    # the checkpoint records the env's fingerprint and its waypoints; other physics is an error naming the rule
    meta = json.loads((tmp_path / "run" / "final" / R.META_FILE).read_text())
    assert meta["waypoints"] == T.waypoint_cfg(cfg) and meta["fingerprint"]["physics"]["g"] == 9.81
    shutil.copytree(tmp_path / "run" / "final", tmp_path / "other")
    meta["fingerprint"]["physics"]["g"] = 1.62
    (tmp_path / "other" / R.META_FILE).write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"other physics or observation rules.*physics\.g"):
        run_episode(make_env("open_field", n_robots=2, max_cycles=10), make_policy("rllib:other"), seed=0)
    with pytest.warns(UserWarning, match=r"physics\.g"):
        run_episode(make_env("open_field", n_robots=2, max_cycles=10),
                    make_policy("rllib:other", allow_fingerprint_mismatch=True), seed=0)


def test_a_run_resumes_from_its_latest_checkpoint_with_its_step_count(tmp_path):
    """A 192-step run, then `cabletow train --resume` with total_timesteps 384: the second part starts from the
    first part's step count and iteration (its first checkpoint is iter_<k+1>), the module it starts from is the
    first part's final one, and it trains the remaining steps only."""
    import torch

    from agents import rllib_train as R

    cfg = T.resolve_config(data=TINY)
    run = tmp_path / "run"
    first = R.train_rllib(cfg, run, progress=False)
    latest = json.loads((run / "checkpoints" / "latest.json").read_text())
    assert latest == {"checkpoint": f"iter_{first['iterations']}", "num_timesteps": first["num_timesteps"],
                      "iteration": first["iterations"]}
    saved = R.RLlibPolicy.load(run / "checkpoints" / latest["checkpoint"]).module.state_dict()
    final = R.RLlibPolicy.load(run / "final").module.state_dict()
    assert all(torch.equal(saved[k], final[k]) for k in saved)
    # resumed with nothing left to train, the run's final module is the restored one
    again = R.train_rllib(cfg, run, progress=False, resume=True)
    assert again["resumed_from"] == first["num_timesteps"] and again["iterations"] == first["iterations"]
    restored = R.RLlibPolicy.load(run / "final").module.state_dict()
    assert all(torch.equal(saved[k], restored[k]) for k in saved)
    # a wrong run directory is named
    with pytest.raises(ValueError, match="no readable checkpoints/latest.json"):
        R.train_rllib(cfg, tmp_path / "empty", progress=False, resume=True)
    args = T.argparse.Namespace(resume=str(run), config=None, set=["train.total_timesteps=384"], run_dir=None,
                                no_progress=True)
    assert T.run(args) == 0
    second = json.loads((run / "checkpoints" / "latest.json").read_text())
    assert second["num_timesteps"] >= 384 and second["iteration"] > first["iterations"]
    assert second["num_timesteps"] - first["num_timesteps"] < 384  # only the remaining steps were trained
    assert T.load_yaml(run / "config.yaml")["train"]["total_timesteps"] == 384


@pytest.mark.parametrize("path, policy, normalize_obs", [
    ("agents/checkpoints/generalist.zip", "mlp", False),
    ("agents/checkpoints/generalist.zip", "mlp", True),
    ("agents/checkpoints/generalist_ctde.zip", "ctde", True),
])
def test_init_from_puts_the_sb3_actor_into_the_rllib_module(path, policy, normalize_obs):
    """train.init_from with an SB3 policy zip (the shipped behaviour clone): the RLlib module of the learner and of
    the env runner then act as the SB3 policy does, on the states that policy visits.  Without normalize_obs the
    SB3 observation statistics are folded into the first layer, so the difference is float32 rounding only; with
    it the env runners' filter starts from them (RLlib divides by std + 1e-6 where SB3 takes sqrt(var + 1e-8)).
    An SB3 CTDE actor goes into the RLlib CTDE module (agents.rllib_ctde) with the statistics of all its inputs."""
    import ray

    from agents import rllib_train as R
    from agents.ppo_policy import PPOPolicy
    from cabletow_env import cabletow_v0
    from cabletow_env.backends import connect

    cfg = T.resolve_config(data={**TINY, "ppo": {**TINY["ppo"], "net_arch": [128, 128], "policy": policy},
                                 "train": {**TINY["train"], "init_from": path, "normalize_obs": normalize_obs}})
    started = connect(None) if not ray.is_initialized() else False
    algo = R.build_config(cfg, 3).build_algo()
    try:
        R._init_module_from(algo, path, T.waypoint_cfg(cfg), normalize_obs)
        stats = R.obs_filter_stats(algo)
        sb3 = PPOPolicy.load(path)
        if normalize_obs:  # the filter holds SB3's statistics: std = sqrt(var), the count a long run's
            norm = sb3.meta["normalize"]
            assert np.allclose(stats["mean"], norm["mean"]) and np.allclose(stats["std"], np.sqrt(norm["var"]), rtol=1e-6)
            assert stats["count"] == 1_000_000
        else:
            assert stats is None
        learner = R.RLlibPolicy(algo.get_module(R.MODULE_ID), obs_filter=stats)
        runner = R.RLlibPolicy(algo.env_runner_group.local_env_runner.module[R.MODULE_ID], obs_filter=stats)
        env = cabletow_v0.parallel_env(scenario="cluttered", n_robots=3)
        obs, _ = env.reset(seed=4)
        for pol in (learner, runner, sb3):
            pol.reset(env, seed=4)
        worst = 0.0
        for _ in range(30):
            want = sb3.act(obs)
            for pol in (learner, runner):
                got = pol.act(obs)
                worst = max(worst, max(float(np.abs(got[a] - want[a]).max()) for a in want))
            obs, *_ = env.step(want)
        assert worst < (1e-3 if normalize_obs else 1e-4)
        if normalize_obs:  # the same module without its statistics acts otherwise: the filter is what matches SB3
            bare = R.RLlibPolicy(algo.get_module(R.MODULE_ID))
            bare.reset(env, seed=4)
            raw, want = bare.act(obs), sb3.act(obs)
            assert max(float(np.abs(raw[a] - want[a]).max()) for a in raw) > 0.05
        # the critic is the module's own (fresh), and a network of another size is named
        if policy == "ctde":
            return
        with pytest.raises(ValueError, match=r"actor layer 0 is \(128, 106\), the RLlib module's \(16, 106\)"):
            small = dict(algo.get_module(R.MODULE_ID).state_dict())
            small["encoder.actor_encoder.net.mlp.0.weight"] = small["encoder.actor_encoder.net.mlp.0.weight"][:16]
            R.sb3_actor_to_rllib(path, small)
    finally:
        algo.stop()
        if started:
            ray.shutdown()


def test_rllib_config_errors_are_named():
    with pytest.raises(T.ConfigError, match="train.framework must be 'sb3' or 'rllib'"):
        T.resolve_config(data={"train": {"framework": "jax"}})
    with pytest.raises(T.ConfigError, match="ppo.policy must be 'mlp' or 'ctde'"):
        T.resolve_config(data={"train": {"framework": "rllib"}, "ppo": {"policy": "mappo"}})


@pytest.mark.parametrize("data, key", [
    ({"curriculum": [{"scenario": "open_field", "until_step": 10}, {"scenario": "cluttered"}]}, "a curriculum of several stages"),
])
def test_rllib_rejects_what_it_would_ignore(data, key):
    """Settings the RLlib path cannot honour are errors naming the key and what is allowed, not silently dropped."""
    data = {**data, "train": {**data.get("train", {}), "framework": "rllib"}}
    with pytest.raises(T.ConfigError, match=rf"{key}.*not supported with train.framework 'rllib'.*allowed"):
        T.resolve_config(data=data)
    T.resolve_config(data={**data, "train": {**data["train"], "framework": "sb3"}})  # the SB3 path takes it


@pytest.mark.parametrize("key, val", [("mix", ["open_field", "cluttered", "random"]), ("team_sizes", [1, 2, 3])])
def test_rllib_mix_and_team_sizes_need_as_many_env_copies(key, val):
    """Three entries over 1 runner x 2 env copies: an error naming the key, the count and what is allowed;
    2 runners x 2 copies take them."""
    data = {"env": {key: val}, "train": {"framework": "rllib", "n_copies": 4}}
    with pytest.raises(T.ConfigError, match=rf"env.{key} has 3 entries .* = 2 env copies; allowed: at most 2"):
        T.resolve_config(data={**data, "rllib": {"num_env_runners": 1, "num_envs_per_env_runner": 2}})
    cfg = T.resolve_config(data={**data, "rllib": {"num_env_runners": 2, "num_envs_per_env_runner": 2}})
    assert cfg["env"][key] == val


def test_every_scene_and_team_size_pair_needs_an_env_copy():
    """2 scenes x 2 sizes are 4 pairs: 3 copies (or SB3 copies) leave one size unused, which is an error naming the
    count; 4 take them."""
    env = {"mix": ["open_field", "cluttered"], "team_sizes": [2, 3]}
    with pytest.raises(T.ConfigError, match=r"needs 4 env copies, one per \(scene, team size\).* = 3; allowed"):
        T.resolve_config(data={"env": env, "train": {"framework": "rllib", "n_copies": 4},
                               "rllib": {"num_envs_per_env_runner": 3}})
    with pytest.raises(T.ConfigError, match=r"needs 4 env copies.*train.n_copies = 3; allowed"):
        T.resolve_config(data={"env": env, "train": {"n_copies": 3}})
    T.resolve_config(data={"env": env, "train": {"framework": "rllib", "n_copies": 4},
                           "rllib": {"num_envs_per_env_runner": 4}})
    T.resolve_config(data={"env": env, "train": {"n_copies": 4}})


def test_copy_index_counts_the_vector_copies_of_each_env_runner():
    """RLlib hands every vector copy of a runner the same EnvContext: with 2 copies per runner, runner 2's calls
    are copies 2, 3 (then 2, 3 again when it rebuilds its env), the driver's runner (worker 0) copies 0, 1;
    a plain mapping is copy 0 and is not counted."""
    from ray.rllib.env.env_context import EnvContext

    from agents import rllib_train as R

    cfg = T.resolve_config(data={"train": {"framework": "rllib"}, "rllib": {"num_envs_per_env_runner": 2}})
    R._CALLS.clear()
    w2, w0 = EnvContext(cfg, worker_index=2), EnvContext(cfg, worker_index=0)
    assert [R.copy_index(w2) for _ in range(4)] == [2, 3, 2, 3]
    assert [R.copy_index(cfg), R.copy_index(w0), R.copy_index(cfg), R.copy_index(w0)] == [0, 0, 0, 1]
    R._CALLS.clear()


def test_an_rllib_run_builds_the_scenes_and_team_sizes_of_the_sb3_copies():
    """env.mix [open_field, cluttered] x env.team_sizes [2, 3] on 4 env copies of the driver's runner: copy c
    runs mix[c % 2] with team_sizes[c // 2] (the SB3 order), every copy names the 3 robots' spaces, and one
    PPO iteration samples the mixed teams (one agent step per robot: 2.5 per env step on average)."""
    import ray

    from agents import rllib_train as R
    from cabletow_env.backends import connect

    data = {**TINY, "env": {**TINY["env"], "mix": ["open_field", "cluttered"], "team_sizes": [2, 3]},
            "train": {**TINY["train"], "n_copies": 4}, "rllib": {"num_envs_per_env_runner": 4}}
    cfg = T.resolve_config(data=data)
    assert R.mean_team_size(cfg) == 2.5
    started = connect(None) if not ray.is_initialized() else False
    algo = R.build_config(cfg).build_algo()
    try:
        envs = [e.unwrapped for e in algo.env_runner.env.envs]
        assert [(e.par_env.scenario, len(e.possible_agents)) for e in envs] == \
            [("open_field", 2), ("cluttered", 2), ("open_field", 3), ("cluttered", 3)]
        assert all(sorted(e.observation_spaces) == ["robot_0", "robot_1", "robot_2"] for e in envs)
        res = algo.train()
        assert res["env_runners"]["num_env_steps_sampled"] >= 4 * 32
        # each copy sampled 32 steps of a 30-step episode, so episodes ended: the 3-robot teams took part
        assert sorted(res["env_runners"]["agent_episode_returns_mean"]) == ["robot_0", "robot_1", "robot_2"]
        assert R.team_return(res, 3) is not None
    finally:
        algo.stop()
        if started:
            ray.shutdown()


def test_team_return_is_each_robots_return_whatever_the_team_size():
    """Three robots (two of them in every team, the third in half the episodes) all get the team reward 5: RLlib's
    per-robot means are 5 each, its sum over the robots 12.5; the team return is 5.  Without the per-robot means,
    the sum / n."""
    from agents.rllib_train import team_return

    res = {"env_runners": {"agent_episode_returns_mean": {"robot_0": 5.0, "robot_1": 5.0, "robot_2": 5.0},
                           "episode_return_mean": 12.5}}
    assert team_return(res, 3) == 5.0
    assert team_return({"env_runners": {"episode_return_mean": 12.0}}, 3) == 4.0
    assert team_return({"env_runners": {}}, 3) is None


def _module_state(run_dir):
    from ray.rllib.core.rl_module.rl_module import RLModule

    from agents import rllib_train as R

    m = RLModule.from_checkpoint(str(run_dir / "final" / "learner_group" / "learner" / "rl_module" / R.MODULE_ID))
    return {k: v.detach().clone() for k, v in m.state_dict().items()}


def test_critic_warmup_holds_the_actor_and_trains_the_critic(tmp_path):
    """train.critic_warmup on the RLlib path, from the shipped behaviour clone's actor: a run that stays inside the
    warm-up ends with the actor exactly as put in (every actor weight bit for bit) and a changed critic; the same
    run without the warm-up changes the actor."""
    from agents import rllib_train as R

    path = "agents/checkpoints/generalist.zip"
    data = {**TINY, "ppo": {**TINY["ppo"], "net_arch": [128, 128], "n_epochs": 2},
            "train": {**TINY["train"], "init_from": path, "eval_every": 0, "total_timesteps": 96}}
    states = {}
    for warm in (10_000, 0):
        cfg = T.resolve_config(data={**data, "train": {**data["train"], "critic_warmup": warm}})
        R.train_rllib(cfg, tmp_path / f"w{warm}", progress=False)
        states[warm] = _module_state(tmp_path / f"w{warm}")
    # normalize_obs (the default): the layers are copied as they are, the statistics go to the filter
    want = R.sb3_actor_to_rllib(path, states[0], T.waypoint_cfg(T.resolve_config(data=data)), fold_normalization=False)
    actor = [k for k in want if k.startswith(("encoder.actor_encoder.", "pi."))]
    critic = [k for k in want if k.startswith(("encoder.critic_encoder.", "vf."))]
    assert actor and critic
    for k in actor:
        assert np.array_equal(states[10_000][k].numpy(), want[k].numpy()), k
    assert any(not np.array_equal(states[0][k].numpy(), want[k].numpy()) for k in actor)
    # the critic learned in both runs from the same fresh start (seeded): it differs from the unchanged initial
    # critic of an untrained module of the same config
    import ray

    from cabletow_env.backends import connect

    started = connect(None) if not ray.is_initialized() else False
    algo = R.build_config(T.resolve_config(data=data), 3).build_algo()
    try:
        fresh = {k: v.detach().clone() for k, v in algo.get_module(R.MODULE_ID).state_dict().items()}
    finally:
        algo.stop()
        if started:
            ray.shutdown()
    assert any(not np.array_equal(states[10_000][k].numpy(), fresh[k].numpy()) for k in critic)


def test_observation_filter_arithmetic_by_hand():
    """agents.rllib_filter.normalize: clip((x - mean) / (std + 1e-6), -10, 10), numbers by hand."""
    from agents.rllib_filter import normalize

    stats = {"mean": [1.0, -2.0, 0.0], "std": [0.5, 0.0, 2.0], "clip": 10.0}
    got = normalize(np.array([[2.0, -2.0, -3.0], [100.0, -1.0, 1.0]]), stats)
    assert got.dtype == np.float32
    assert np.allclose(got, [[1.0 / 0.500001, 0.0, -1.5 / 1.000001 * 1.0], [10.0, 10.0, 1.0 / 2.000001]], atol=1e-6)
    with pytest.raises(ValueError, match="observation has 2 entries, the statistics 3"):
        normalize(np.zeros((1, 2)), stats)


def test_the_observation_filter_is_shared_by_every_robot():
    """Two robots, one step, observations [1, 2] and [3, 6]: the robot pushed first maps to 0 (one sample, std 0);
    the second is normalized by the statistics of both: mean [2, 4], unbiased std [sqrt 2, sqrt 8], so
    +-1 / sqrt 2 = +-2 / sqrt 8 = +-0.7071.  A filter per robot (RLlib's multi_agent=True) would map both first
    observations to 0, and would have no statistics for a robot it never saw."""
    import gymnasium as gym
    from ray.rllib.env.multi_agent_episode import MultiAgentEpisode

    from agents.rllib_filter import SharedMeanStdFilter, filter_stats

    box, act = gym.spaces.Box(-100, 100, (2,), np.float32), gym.spaces.Box(-1, 1, (3,), np.float32)
    obs_space = gym.spaces.Dict({"robot_0": box, "robot_1": box})
    f = SharedMeanStdFilter()
    f.input_action_space = gym.spaces.Dict({"robot_0": act, "robot_1": act})
    f.input_observation_space = obs_space
    ep = MultiAgentEpisode(observations=[{"robot_0": np.array([1.0, 2.0], np.float32),
                                          "robot_1": np.array([3.0, 6.0], np.float32)}],
                           observation_space=obs_space, action_space=f.input_action_space)
    f(rl_module=None, batch={}, episodes=[ep])
    out = ep.get_observations(-1)
    raw = {"robot_0": np.array([1.0, 2.0]), "robot_1": np.array([3.0, 6.0])}
    first = [a for a in out if np.allclose(out[a], 0.0)]  # RLlib does not fix the order of the robots
    assert len(first) == 1
    (second,) = set(out) - set(first)
    assert np.allclose(out[second], (raw[second] - [2.0, 4.0]) / [2 ** 0.5, 8 ** 0.5], atol=1e-5)
    assert np.allclose(np.abs(out[second]), 2 ** -0.5, atol=1e-5)
    st = filter_stats(f.get_state())
    assert st["count"] == 2 and np.allclose(st["mean"], [2.0, 4.0]) and np.allclose(st["std"], [2 ** 0.5, 8 ** 0.5])


def test_a_run_records_its_observation_statistics_and_the_policy_uses_them(tmp_path):
    """With train.normalize_obs (the default) the checkpoint's cabletow.json holds the filter's statistics, counted
    over every robot's observations (at least the 3 x 64 sampled), and rllib:PATH acts on the normalized
    observation: dropping the statistics changes its actions.  Without it nothing is recorded."""
    from agents import rllib_train as R
    from cabletow_env import cabletow_v0

    cfg = T.resolve_config(data=TINY)
    R.train_rllib(cfg, tmp_path / "run", progress=False)
    meta = json.loads((tmp_path / "run" / "final" / R.META_FILE).read_text())
    stats = meta["obs_filter"]
    pol = R.RLlibPolicy.load(tmp_path / "run" / "final")
    dim = int(pol.module.observation_space.shape[0])
    assert len(stats["mean"]) == len(stats["std"]) == dim and stats["count"] >= 3 * 64 and stats["clip"] == 10.0
    assert min(stats["std"]) >= 0.0 and max(stats["std"]) > 0.0
    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=3)
    obs, _ = env.reset(seed=1)
    bare = R.RLlibPolicy(pol.module)
    for p in (pol, bare):
        p.reset(env, seed=1)
    a, b = pol.act(obs), bare.act(obs)
    assert pol.obs_filter == stats and max(float(np.abs(a[k] - b[k]).max()) for k in a) > 1e-3
    with pytest.raises(ValueError, match=r"observation statistics have 3 entries, the module takes"):
        R.RLlibPolicy(pol.module, obs_filter={"mean": [0, 0, 0], "std": [1, 1, 1], "clip": 10.0})
    off = T.resolve_config(data={**TINY, "train": {**TINY["train"], "normalize_obs": False, "eval_every": 0}})
    R.train_rllib(off, tmp_path / "off", progress=False)
    assert json.loads((tmp_path / "off" / "final" / R.META_FILE).read_text())["obs_filter"] is None


def test_reward_normalization_is_the_frameworks_default_and_refused_on_rllib():
    assert T.resolve_config(data={})["train"]["normalize_reward"] is True  # SB3: VecNormalize
    assert T.resolve_config(data=TINY)["train"]["normalize_reward"] is False  # RLlib: none on its new stack
    with pytest.raises(T.ConfigError, match=r"train.normalize_reward is not supported with train.framework 'rllib'"
                                            r".*allowed: false"):
        T.resolve_config(data={**TINY, "train": {**TINY["train"], "normalize_reward": True}})
    with pytest.raises(T.ConfigError, match=r"train.normalize_reward must be true, false or null "
                                            r"\(the framework's default\), got 'yes'"):
        T.resolve_config(data={"train": {"normalize_reward": "yes"}})


def test_the_ctde_actor_reads_only_the_robots_own_observation(tmp_path):
    """ppo.policy: ctde on RLlib: the module's input is [own observation | global state] (106 + 152 for the default
    observation); changing only the global part leaves the action distribution bit for bit and changes the value,
    changing the own part changes the action.  rllib:PATH of a CTDE run then acts from the robot's observation
    alone, any team size."""
    import ray
    import torch

    from agents import rllib_train as R
    from agents.ctde import GLOBAL_STATE_DIM
    from cabletow_env.backends import connect
    from cabletow_env.evaluation import make_env, run_episode
    from cabletow_env.policy import make_policy

    cfg = T.resolve_config(data={**TINY, "ppo": {**TINY["ppo"], "policy": "ctde"}})
    started = connect(None) if not ray.is_initialized() else False
    algo = R.build_config(cfg, 3).build_algo()
    try:
        m = algo.get_module(R.MODULE_ID)
        assert m.actor_dim == R.ctde_actor_dim(cfg) == 106 and m.observation_space.shape == (106 + GLOBAL_STATE_DIM,)
        g = torch.Generator().manual_seed(0)
        x = torch.randn(8, 106 + GLOBAL_STATE_DIM, generator=g)
        y = x.clone()
        y[:, 106:] = torch.randn(8, GLOBAL_STATE_DIM, generator=g) * 5
        z = x.clone()
        z[:, :106] += 1.0
        with torch.no_grad():
            a_x, a_y, a_z = (m.forward_inference({"obs": t})["action_dist_inputs"] for t in (x, y, z))
            v_x, v_y = m.compute_values({"obs": x}), m.compute_values({"obs": y})
        assert torch.equal(a_x, a_y) and not torch.allclose(a_x, a_z) and not torch.allclose(v_x, v_y)
    finally:
        algo.stop()
        if started:
            ray.shutdown()
    R.train_rllib({**cfg, "train": {**cfg["train"], "eval_every": 0}}, tmp_path / "run", progress=False)
    pol = make_policy(f"rllib:{tmp_path / 'run' / 'final'}")
    assert (pol.actor_dim, pol.module_dim) == (106, 106 + GLOBAL_STATE_DIM)
    assert len(pol.obs_filter["mean"]) == 106 + GLOBAL_STATE_DIM
    res = run_episode(make_env("open_field", n_robots=2, max_cycles=10), pol, seed=0)
    assert res.metrics["steps"] == 10


def test_a_module_trained_behind_the_shield_acts_through_it(tmp_path):
    """shield.enabled on the RLlib path: the training env filters every command (agents.training_env), so the
    checkpoint records the filter's settings and rllib:PATH applies them: its actions are the bare module's
    actions passed through agents.shield.Shield with those settings.  The robot starts with its nose 0.02 m from
    a wall (inside the 0.03 m margin), so the filter must change every command that does not back away."""
    from placed import box, placed_env

    from agents import rllib_train as R
    from agents.shield import Shield

    data = {**TINY, "shield": {"enabled": True, "brake": 0.7, "rotation": True},
            "train": {**TINY["train"], "eval_every": 0}}
    R.train_rllib(T.resolve_config(data=data), tmp_path / "run", progress=False)
    meta = json.loads((tmp_path / "run" / "final" / R.META_FILE).read_text())
    assert meta["shield"] == {"margin": 0.03, "horizon": 0.3, "activation": 0.3, "brake": 0.7, "rotation": True, "detour": False}
    pol = R.RLlibPolicy.load(tmp_path / "run" / "final")
    bare = R.RLlibPolicy(pol.module, obs_filter=pol.obs_filter)
    ref = Shield(**meta["shield"])
    # one robot at x = 1.23 facing +x, its nose at 1.48; the wall's face at 1.50
    env = placed_env(n=1, obstacles=[box((1.7, 0.0), (0.4, 3.0))], lidar=True)
    obs, _ = env.reset(seed=0)
    for p in (pol, bare):
        p.reset(env, seed=0)
    ref.reset(env.unwrapped)
    got, b = pol.act(obs), bare.act(obs)
    want = ref(b["robot_0"][None], obs["robot_0"][None])[0]
    assert np.array_equal(got["robot_0"], want) and not np.array_equal(got["robot_0"], b["robot_0"])
    # the front ray's closing speed is held at or below (0.02 - 0.03) / 0.3 m/s: the robot backs off
    assert got["robot_0"][0] * 1.0 <= -0.01 / 0.3 + 1e-6


def test_the_ctde_module_names_a_bad_actor_size():
    """actor_dim must leave a global part: 1..D-1 for D inputs; 0 and D are errors naming the allowed range."""
    import dataclasses

    import gymnasium as gym
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    from agents.rllib_ctde import CTDEPPOTorchRLModule

    cfg = dataclasses.asdict(DefaultModelConfig(fcnet_hiddens=[8], fcnet_activation="tanh", vf_share_layers=False))
    obs, act = gym.spaces.Box(-1, 1, (10,), np.float32), gym.spaces.Box(-1, 1, (3,), np.float32)
    m = CTDEPPOTorchRLModule(observation_space=obs, action_space=act, model_config={**cfg, "actor_dim": 4})
    assert m.encoder.actor_encoder.net.mlp[0].in_features == 4 and m.encoder.critic_encoder.net.mlp[0].in_features == 10
    for bad in (0, 10):
        with pytest.raises(ValueError, match=rf"actor_dim must be in 1\.\.9 \(the observation has 10 inputs.*got {bad}"):
            CTDEPPOTorchRLModule(observation_space=obs, action_space=act, model_config={**cfg, "actor_dim": bad})


def test_remote_env_runners_build_their_own_copies():
    """2 remote env runners x 2 copies, env.mix [open_field, cluttered] x env.team_sizes [2, 3]: runner 1 holds copies
    0 and 1 (2 robots), runner 2 copies 2 and 3 (3 robots), each building its copies in its own process; the driver's
    runner builds none."""
    import ray

    from agents import rllib_train as R
    from cabletow_env.backends import connect

    data = {**TINY, "env": {**TINY["env"], "mix": ["open_field", "cluttered"], "team_sizes": [2, 3]},
            "train": {**TINY["train"], "n_copies": 4}, "rllib": {"num_env_runners": 2, "num_envs_per_env_runner": 2}}
    cfg = T.resolve_config(data=data)
    started = connect(None) if not ray.is_initialized() else False
    algo = R.build_config(cfg).build_algo()
    try:
        got = algo.env_runner_group.foreach_env_runner(
            lambda r: (r.worker_index, None if r.env is None else
                       [(e.unwrapped.par_env.scenario, len(e.unwrapped.possible_agents)) for e in r.env.envs]))
        assert sorted(got) == [(0, None), (1, [("open_field", 2), ("cluttered", 2)]),
                               (2, [("open_field", 3), ("cluttered", 3)])]
    finally:
        algo.stop()
        if started:
            ray.shutdown()

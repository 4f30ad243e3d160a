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
    assert (tmp_path / "run" / "eval.jsonl").is_file() and s["final_eval"]["episodes"] == 1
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


def test_init_from_puts_the_sb3_actor_into_the_rllib_module():
    """train.init_from with an SB3 policy zip (the shipped behaviour clone): the RLlib module of the learner and of
    the env runner then act as the SB3 policy does, on the states that policy visits; the SB3 observation
    statistics are folded into the first layer, so the difference is float32 rounding only."""
    import ray

    from agents import rllib_train as R
    from agents.ppo_policy import PPOPolicy
    from cabletow_env import cabletow_v0
    from cabletow_env.backends import connect

    path = "agents/checkpoints/generalist.zip"
    cfg = T.resolve_config(data={**TINY, "ppo": {**TINY["ppo"], "net_arch": [128, 128]},
                                 "train": {**TINY["train"], "init_from": path}})
    started = connect(None) if not ray.is_initialized() else False
    algo = R.build_config(cfg, 3).build_algo()
    try:
        R._init_module_from(algo, path, T.waypoint_cfg(cfg))
        learner = R.RLlibPolicy(algo.get_module(R.MODULE_ID))
        runner = R.RLlibPolicy(algo.env_runner_group.local_env_runner.module[R.MODULE_ID])
        sb3 = PPOPolicy.load(path)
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
        assert worst < 1e-4
        # the critic is the module's own (fresh), and a network of another size is named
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
    with pytest.raises(T.ConfigError, match="ppo.policy must be 'mlp'"):
        T.resolve_config(data={"train": {"framework": "rllib"}, "ppo": {"policy": "ctde"}})


@pytest.mark.parametrize("data, key", [
    ({"env": {"mix": ["open_field", "cluttered"]}}, "env.mix"),
    ({"env": {"team_sizes": [2, 3]}}, "env.team_sizes"),
    ({"curriculum": [{"scenario": "open_field", "until_step": 10}, {"scenario": "cluttered"}]}, "a curriculum of several stages"),
])
def test_rllib_rejects_what_it_would_ignore(data, key):
    """Settings the RLlib path cannot honour are errors naming the key and what is allowed, not silently dropped."""
    data = {**data, "train": {**data.get("train", {}), "framework": "rllib"}}
    with pytest.raises(T.ConfigError, match=rf"{key}.*not supported with train.framework 'rllib'.*allowed"):
        T.resolve_config(data=data)
    T.resolve_config(data={**data, "train": {**data["train"], "framework": "sb3"}})  # the SB3 path takes it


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
    want = R.sb3_actor_to_rllib(path, states[0], T.waypoint_cfg(T.resolve_config(data=data)))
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

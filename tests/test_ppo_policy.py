"""PPOPolicy: loading, bad checkpoints, observation sizes, team-size transfer, and a learning check."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest
import yaml

from agents import train as T
from agents.observation import WaypointFeatures, WaypointObservation
from agents.ppo_policy import PPOPolicy
from cabletow_env import cabletow_v0
from cabletow_env.policy import make_policy

TINY = {
    "env": {"scenario": "open_field", "max_cycles": 30},
    "ppo": {"n_steps": 32, "batch_size": 96, "n_epochs": 1, "net_arch": [16, 16]},
    "train": {"total_timesteps": 192, "n_copies": 1, "checkpoint_every": 10_000, "eval_every": 0},
}


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("ppo") / "run"
    T.train(T.resolve_config(data=TINY), run_dir, progress=False)
    return run_dir / "final.zip"


# ---------------------------------------------------------------- bad input


def test_missing_checkpoint(tmp_path):
    with pytest.raises(ValueError, match="not found"):
        PPOPolicy.load(tmp_path / "nope.zip")
    with pytest.raises(ValueError, match="not found"):
        make_policy(f"ppo:{tmp_path / 'nope.zip'}")


def test_corrupt_checkpoints(tmp_path, checkpoint):
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"this is not a zip archive at all")
    with pytest.raises(ValueError, match="corrupt"):
        PPOPolicy.load(junk)
    # a real zip that lacks SB3's content
    other = tmp_path / "other.zip"
    with zipfile.ZipFile(other, "w") as z:
        z.writestr("hello.txt", "hi")
    with pytest.raises(ValueError, match="corrupt or not an SB3 PPO model"):
        PPOPolicy.load(other)
    # a truncated copy of a good checkpoint
    cut = tmp_path / "cut.zip"
    data = checkpoint.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="corrupt"):
        PPOPolicy.load(cut)


def test_policy_names():
    with pytest.raises(ValueError, match="unknown policy 'ppo_best'"):
        make_policy("ppo_best")
    with pytest.raises(ValueError, match="needs a checkpoint path"):
        make_policy("ppo:")


def test_observation_size_mismatch_names_both_sizes(checkpoint):
    pol = PPOPolicy.load(checkpoint)
    env = cabletow_v0.parallel_env(scenario="open_field", lidar=False)  # 34 values instead of 98
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"env gives 34 values.*expects 106"):
        pol.reset(env)


# ---------------------------------------------------------------- running


def test_acts_on_plain_and_wrapped_env_identically(checkpoint):
    pol = PPOPolicy.load(checkpoint)
    assert pol.meta["normalize"] is not None and pol.obs_dim == 106
    plain = cabletow_v0.parallel_env(scenario="cluttered")
    wrapped = WaypointObservation(cabletow_v0.parallel_env(scenario="cluttered"), **{
        "k": pol.waypoint_cfg["k"], "spacing": pol.waypoint_cfg["spacing"], "clip": pol.waypoint_cfg["clip"]})
    o1, _ = plain.reset(seed=3)
    o2, _ = wrapped.reset(seed=3)
    pol.reset(plain)
    a1 = pol.act(o1)
    pol2 = PPOPolicy.load(checkpoint)
    pol2.reset(wrapped)
    a2 = pol2.act(o2)
    assert set(a1) == {"robot_0", "robot_1", "robot_2"}
    for a in a1:
        assert a1[a].dtype == np.float32 and a1[a].shape == (3,)
        assert np.all(np.abs(a1[a]) <= 1.0)
        np.testing.assert_allclose(a1[a], a2[a], atol=1e-6)
    # deterministic
    pol.reset(plain)
    a3 = pol.act(o1)
    for a in a1:
        np.testing.assert_array_equal(a1[a], a3[a])


@pytest.mark.parametrize("n", [1, 2, 5])
def test_trained_with_three_runs_on_other_team_sizes(checkpoint, n):
    pol = make_policy(f"ppo:{checkpoint}")
    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=n, max_cycles=20)
    obs, _ = env.reset(seed=0)
    pol.reset(env, seed=0)
    while env.agents:
        act = pol.act(obs)
        assert set(act) == set(env.agents)  # one action per robot of this team
        for a in act.values():
            assert a.shape == (3,) and np.isfinite(a).all()
        obs, *_ = env.step(act)
    assert pol.metrics()["global_plans"] >= 1


def test_waypoints_are_relative_to_the_robot():
    """Hand check: load at the origin, goal (6, 0) in the open field, so the A* path runs along +x."""
    import dataclasses
    import math

    from cabletow_env.snapshot import BodyState

    env = cabletow_v0.parallel_env(scenario="open_field")
    env.reset(seed=0)
    snap = env.unwrapped.snapshot()
    robots = (BodyState(0.0, -1.23, -math.pi / 2, 0, 0, 0),  # right, facing -y
              BodyState(1.23, 0.0, 0.0, 0, 0, 0),             # front, facing +x
              BodyState(0.0, 1.23, math.pi / 2, 0, 0, 0))     # left, facing +y
    snap = dataclasses.replace(snap, load=BodyState(0.0, 0.0, 0.0, 0, 0, 0), robots=robots, goal=(6.0, 0.0))
    f = WaypointFeatures(k=2, spacing=1.0, clip=6.0)
    feats = f(snap).reshape(3, 2, 2)  # robot, waypoint, (x forward, y left)
    # waypoints (1, 0) and (2, 0) seen from each robot
    np.testing.assert_allclose(feats[1], [[-0.23, 0.0], [0.77, 0.0]], atol=0.05)
    np.testing.assert_allclose(feats[0], [[-1.23, 1.0], [-1.23, 2.0]], atol=0.05)
    np.testing.assert_allclose(feats[2], [[-1.23, -1.0], [-1.23, -2.0]], atol=0.05)
    # clipping
    g = WaypointFeatures(k=2, spacing=1.0, clip=1.5)
    assert np.all(np.abs(g(snap)) <= 1.5) and g(snap).reshape(3, 2, 2)[0, 1, 1] == pytest.approx(1.5)
    with pytest.raises(ValueError, match="spacing"):
        WaypointFeatures(spacing=0)


def test_wrapper_space_is_exact_float32():
    env = WaypointObservation(cabletow_v0.parallel_env(scenario="narrow_gap"), k=3)
    space = env.observation_space("robot_0")
    assert space.dtype == np.float32 and space.shape == (98 + 6,)
    obs, _ = env.reset(seed=1)
    for _ in range(5):
        for a, o in obs.items():
            assert o.dtype == np.float32 and space.contains(o), a
        obs, *_ = env.step({a: np.array([1.0, 0.3, 0.0], np.float32) for a in env.agents})


# ---------------------------------------------------------------- learning


EASY_SCENARIO = {
    "name": "easy", "description": "open field, goal 1 m ahead", "n_robots": 3, "load": "nominal",
    "max_cycles": 100, "bounds": [-3.0, -4.0, 6.0, 4.0], "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
    "goal": {"x": 1.0, "y": 0.0, "tolerance": 0.3}, "obstacles": [],
}


def test_sampling_mode_is_seeded(checkpoint):
    env = cabletow_v0.parallel_env(scenario="open_field")

    def first_actions(seed):
        pol = PPOPolicy.load(checkpoint, deterministic=False)
        obs, _ = env.reset(seed=seed)
        pol.reset(env, seed=seed)
        return np.stack([pol.act(obs)[a] for a in sorted(obs)])

    np.testing.assert_array_equal(first_actions(1), first_actions(1))
    assert not np.array_equal(first_actions(1), first_actions(2))
    det = PPOPolicy.load(checkpoint)
    obs, _ = env.reset(seed=1)
    det.reset(env, seed=1)
    assert not np.array_equal(np.stack([det.act(obs)[a] for a in sorted(obs)]), first_actions(1))
    with pytest.raises(ValueError, match="unknown argument"):
        PPOPolicy.load(checkpoint, temperature=2)


def test_shipped_checkpoint_resolves_from_any_directory(tmp_path, monkeypatch):
    from agents.ppo_policy import SHIPPED_DIR

    assert (SHIPPED_DIR / "generalist.zip").is_file(), "the shipped generalist checkpoint is missing"
    monkeypatch.chdir(tmp_path)
    for name in ("agents/checkpoints/generalist.zip", "generalist", "generalist.zip"):
        pol = make_policy(f"ppo:{name}")
        assert pol.path == str(SHIPPED_DIR / "generalist.zip")
    with pytest.raises(ValueError, match="not found"):
        make_policy("ppo:agents/checkpoints/no_such_policy.zip")


def _shipped_zips():
    from agents.ppo_policy import SHIPPED_DIR

    return sorted(SHIPPED_DIR.glob("*.zip"))


@pytest.mark.parametrize("path", _shipped_zips(), ids=lambda p: p.stem)
def test_every_shipped_checkpoint_runs_on_the_current_env_and_says_how_it_was_made(path):
    """A shipped checkpoint acts in the env of today's physics and observation (its fingerprint matches:
    a mismatch is an error at reset), and its JSON names the commands that made and evaluated it."""
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta.get("command") and meta.get("eval_command"), sorted(meta)
    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=3)
    obs, _ = env.reset(seed=0)
    pol = make_policy(f"ppo:{path}")
    pol.reset(env, seed=0)
    act = pol.act(obs)
    assert sorted(act) == sorted(env.agents)
    assert all(np.all(np.abs(a) <= 1.0) and np.asarray(a).shape == (3,) for a in act.values())


@pytest.mark.slow
@pytest.mark.paper
def test_brief_ppo_beats_random_on_an_easy_setting(tmp_path):
    """45k agent steps on a 1 m tow: the PPO policy (sampling with a seeded generator, the policy PPO
    optimizes) succeeds far more often than the random policy over the same fixed seeds."""
    from baselines.scripted import RandomPolicy

    scen = tmp_path / "easy.yaml"
    scen.write_text(yaml.safe_dump(EASY_SCENARIO))
    cfg = T.resolve_config(data={
        "env": {"scenario": str(scen), "lidar": False},
        "ppo": {"n_steps": 128, "batch_size": 384, "n_epochs": 5, "net_arch": [64, 64], "learning_rate": 1e-3},
        "train": {"total_timesteps": 45_000, "n_copies": 2, "checkpoint_every": 10**7, "eval_every": 0},
    })
    T.train(cfg, tmp_path / "run", progress=False)
    pol = PPOPolicy.load(tmp_path / "run" / "final.zip", deterministic=False)
    seeds = range(10)
    ppo = T.evaluate_policy(pol, cfg["env"], str(scen), seeds)
    rnd = T.evaluate_policy(RandomPolicy(), cfg["env"], str(scen), seeds)
    assert ppo["success_rate"] > rnd["success_rate"], json.dumps({"ppo": ppo, "random": rnd})
    assert ppo["success_rate"] >= 0.5, json.dumps(ppo)


def test_policy_input_gives_the_training_wrappers_waypoints_at_every_step():
    """The deployed input (PolicyInput, used by the SB3 and the RLlib policies) equals what the training
    wrapper appends, step after step while the team tows; a network of another size is refused with
    both sizes named."""
    from agents.observation import PolicyInput
    from cabletow_env.policy import make_policy

    cfg = {"k": 3, "spacing": 0.75, "clip": 6.0, "replan_distance": 1.0}
    plain = cabletow_v0.parallel_env(scenario="cluttered", max_cycles=60)
    wrapped = WaypointObservation(cabletow_v0.parallel_env(scenario="cluttered", max_cycles=60), k=3)
    o1, _ = plain.reset(seed=4)
    o2, _ = wrapped.reset(seed=4)
    size = o1["robot_0"].size
    inp = PolicyInput(cfg)
    inp.reset(plain, size + 3 * 2, "test net")
    driver = make_policy("scripted")
    driver.reset(plain, seed=4)
    for _ in range(60):
        agents, rows = inp(o1)
        np.testing.assert_allclose(rows, np.stack([o2[a] for a in agents]), atol=1e-5)
        act = driver.act(o1)
        o1, *_ = plain.step(act)
        o2, *_ = wrapped.step(act)
        if not plain.agents:
            break
    with pytest.raises(ValueError, match=rf"gives {size} values per agent \({size + 6} with 3 waypoints appended\) "
                                         r"but test net expects 7"):
        inp.reset(plain, 7, "test net")


def test_the_shipped_generalist_tows_the_load_to_the_goal_in_open_field():
    """The whole deployed path of the shipped checkpoint (its waypoint settings, normalization, numpy
    actor, robot-frame features): 3 robots reach the goal of open_field on seeds 0-2, as in its
    published evaluation (20 of 20 there).  A wrong frame, sign or scaling of any input breaks this."""
    from cabletow_env.evaluation import run_episode

    pol = make_policy("ppo:generalist")
    for seed in (0, 1, 2):
        res = run_episode(cabletow_v0.parallel_env(scenario="open_field", n_robots=3), pol, seed=seed)
        assert res.metrics["success"], (seed, res.metrics["end_reason"])


def test_the_network_sees_the_observation_scaled_by_the_recorded_mean_and_standard_deviation(checkpoint):
    """Recorded statistics mean 1 and variance 4 (epsilon 0): every input reaches the network as (x - 1) / 2,
    clipped to the recorded +-clip_obs (here 3, so the far-away entries show the clip)."""
    src = PPOPolicy.load(checkpoint)
    d = src.obs_dim
    pol = PPOPolicy(src.model, {**src.meta, "normalize": {"mean": [1.0] * d, "var": [4.0] * d, "clip_obs": 3.0,
                                                          "epsilon": 0.0}}, path="stats")
    env = cabletow_v0.parallel_env(scenario="cluttered")
    obs, _ = env.reset(seed=3)
    pol.reset(env)
    _, raw = pol.input(obs)  # the unscaled rows: env observation and waypoints
    pol.reset(env)
    _, seen = pol.observation_batch(obs)
    want = np.clip((raw - 1.0) / 2.0, -3.0, 3.0)
    assert (np.abs(want) == 3.0).any() and (np.abs(want) < 3.0).any()
    np.testing.assert_allclose(seen, want, rtol=1e-6, atol=1e-6)


def test_actions_beyond_the_unit_box_are_clipped_to_it(checkpoint):
    """An actor whose mean is (5, -5, 0.25) whatever it sees (output weights 0, biases set): every robot gets
    (1, -1, 0.25), the action space's bounds on the first two."""
    pol = PPOPolicy.load(checkpoint)
    pol.actor.w_out[:] = 0.0
    pol.actor.b_out[:] = [5.0, -5.0, 0.25]
    env = cabletow_v0.parallel_env(scenario="open_field")
    obs, _ = env.reset(seed=0)
    pol.reset(env, seed=0)
    acts = pol.act(obs)
    for a in env.agents:
        np.testing.assert_array_equal(acts[a], np.array([1.0, -1.0, 0.25], np.float32))

"""cabletow train: config resolution, a short run, checkpoints, resume, curriculum, domain randomization."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest
import torch
import yaml

from agents import train as T
from agents.ppo_policy import PPOPolicy
from agents.training_env import TrainingEnv
from cabletow_env.config import ConfigError

SHORT = {
    "env": {"scenario": "open_field", "max_cycles": 40},
    "ppo": {"n_steps": 64, "batch_size": 192, "n_epochs": 1, "net_arch": [32, 32]},
    "train": {"total_timesteps": 2304, "n_copies": 2, "checkpoint_every": 768, "eval_every": 0,
              "eval_episodes": 1},
}


def _args(**kw):
    ns = argparse.ArgumentParser()
    T.add_arguments(ns)
    a = ns.parse_args([])
    for k, v in kw.items():
        setattr(a, k, v)
    return a


def _write(tmp_path, data, name="cfg.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


# ---------------------------------------------------------------- config


def test_defaults_file_and_set_merge():
    cfg = T.resolve_config(data={"env": {"scenario": "cluttered"}}, sets=["ppo.learning_rate=1e-4", "train.seed=5"])
    assert cfg["env"]["scenario"] == "cluttered"
    assert cfg["ppo"]["learning_rate"] == pytest.approx(1e-4)
    assert cfg["train"]["seed"] == 5
    assert cfg["ppo"]["gamma"] == T.DEFAULTS["ppo"]["gamma"]
    assert cfg["name"] == "cluttered"


def test_unknown_keys_are_named(tmp_path):
    with pytest.raises(ConfigError, match="lerning_rate"):
        T.resolve_config(_write(tmp_path, {"ppo": {"lerning_rate": 1e-3}}))
    with pytest.raises(ConfigError, match="bogus"):
        T.resolve_config(data={"bogus": 1})
    with pytest.raises(ConfigError, match="nsteps"):
        T.resolve_config(sets=["ppo.nsteps=8"])
    with pytest.raises(ConfigError, match="key=value"):
        T.resolve_config(sets=["ppo.n_steps"])


def test_bad_values_are_rejected():
    with pytest.raises(ConfigError, match="n_processes"):
        T.resolve_config(sets=["train.n_processes=3", "train.n_copies=2"])
    with pytest.raises(ConfigError, match="randomize.load_mass"):
        T.resolve_config(sets=["randomize.load_mass=[2.0, 1.0]"])
    with pytest.raises(ConfigError, match="until_step"):
        T.resolve_config(data={"curriculum": [{"scenario": "open_field"}, {"scenario": "cluttered"}]})
    with pytest.raises(ConfigError, match="untill_step"):
        T.resolve_config(data={"curriculum": [{"scenario": "open_field", "untill_step": 5}]})
    with pytest.raises(ConfigError, match="expected a number"):
        T.resolve_config(sets=["ppo.gamma=high"])


def test_config_diff_names_keys():
    a = T.resolve_config()
    b = T.resolve_config(sets=["ppo.gamma=0.9", "train.seed=3"])
    assert T.config_diff(a, b) == ["ppo.gamma", "train.seed"]
    assert T.config_diff(a, a) == []


# ---------------------------------------------------------------- training run


class _Crash(Exception):
    pass


def test_short_run_checkpoints_resumes_and_loads(tmp_path, monkeypatch):
    cfg_path = _write(tmp_path, SHORT)
    run_dir = tmp_path / "run"
    # 1) a run that dies right after its first checkpoint (a crash, not Ctrl-C: nothing saved on the way out)
    original = T.TrainingCallback.save_checkpoint

    def crashing(self):
        original(self)
        raise _Crash()

    monkeypatch.setattr(T.TrainingCallback, "save_checkpoint", crashing)
    with pytest.raises(_Crash):
        T.run(_args(config=str(cfg_path), run_dir=str(run_dir), no_progress=True))
    monkeypatch.setattr(T.TrainingCallback, "save_checkpoint", original)
    state = json.loads((run_dir / "checkpoints" / "latest.json").read_text())
    first = state["num_timesteps"]
    assert 768 <= first < 2304
    assert (run_dir / "checkpoints" / state["model"]).is_file()
    assert (run_dir / "checkpoints" / state["vecnormalize"]).is_file()
    stored = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert stored["train"]["total_timesteps"] == 2304 and stored["env"]["max_cycles"] == 40

    # 2) a fresh start into the same directory is refused; a changed config on resume is refused
    assert T.run(_args(config=str(cfg_path), run_dir=str(run_dir), no_progress=True)) == 2
    assert T.run(_args(resume=str(run_dir), config=str(cfg_path), set=["ppo.gamma=0.9"], no_progress=True)) == 2

    # 3) resume: continues from the checkpoint's step count to the total
    summary = T.train(T.resolve_config(data=stored), run_dir, resume=True, progress=False)
    assert summary["resumed_from"] == first
    assert summary["num_timesteps"] >= 2304
    state = json.loads((run_dir / "checkpoints" / "latest.json").read_text())
    assert state["num_timesteps"] == summary["num_timesteps"]
    assert len(list((run_dir / "checkpoints").glob("step_*.zip"))) <= 2
    assert any((run_dir / "tb").iterdir())

    # 4) the result loads as a deployable policy and plays an episode through the shared harness
    pol = PPOPolicy.load(run_dir / "final.zip")
    assert pol.obs_dim == 98 + 8
    res = T.evaluate_policy(pol, stored["env"], "open_field", seeds=[0])
    assert res["episodes"] == 1 and res["end_reasons"][0] in ("max_cycles", "success")


def test_run_with_curriculum_and_evaluation(tmp_path):
    data = json.loads(json.dumps(SHORT))
    data["curriculum"] = [{"scenario": "open_field", "until_step": 700}, {"scenario": "narrow_gap"}]
    data["train"].update({"total_timesteps": 1536, "eval_every": 768})
    data["randomize"] = {"load_mass": [0.8, 1.2]}
    cfg = T.resolve_config(data=data)
    summary = T.train(cfg, tmp_path / "run", progress=False)
    assert summary["stage"] == 1
    log = (tmp_path / "run" / "curriculum.log").read_text()
    assert "stage 1 (narrow_gap)" in log
    rows = [json.loads(line) for line in (tmp_path / "run" / "eval.jsonl").read_text().splitlines()]
    assert rows and "narrow_gap" in rows[-1] and "open_field" in rows[0]
    ng = rows[-1]["narrow_gap"]
    assert ng["episodes"] == 1 and len(ng["end_reasons"]) == 1  # SHORT: eval_episodes 1
    assert ng["success_rate"] == float(ng["end_reasons"][0] == "success")
    assert (tmp_path / "run" / "best.zip").is_file()


# ---------------------------------------------------------------- training env


def test_training_env_randomizes_physics_reproducibly():
    cfg = T.resolve_config(data={"randomize": {"load_mass": [0.5, 2.0], "cable_length": [0.9, 1.1],
                                               "mu_tan": [0.3, 0.6]}})

    def draws(seed):
        env = TrainingEnv(cfg["env"], cfg["observation"], cfg["randomize"])
        out = []
        env.reset(seed=seed)
        for _ in range(3):
            p = env.unwrapped.snapshot().params
            out.append((p.load.mass, p.cable.length, p.load.mu_tan))
            env.reset()
        return np.array(out)

    a, b = draws(1), draws(1)
    np.testing.assert_array_equal(a, b)
    assert np.all((a[:, 0] >= 0.5) & (a[:, 0] <= 2.0))
    assert np.all((a[:, 1] >= 0.9) & (a[:, 1] <= 1.1))
    assert np.all((a[:, 2] >= 0.3) & (a[:, 2] <= 0.6))
    assert len(set(a[:, 0])) == 3  # a new draw each episode


def test_training_env_switches_scenario_at_next_reset():
    cfg = T.resolve_config()
    env = TrainingEnv(cfg["env"], cfg["observation"], cfg["randomize"])
    env.reset(seed=0)
    assert env.unwrapped.snapshot().scenario == "open_field"
    env.set_scenario("cluttered")
    assert env.unwrapped.snapshot().scenario == "open_field"
    obs, _ = env.reset()
    assert env.unwrapped.snapshot().scenario == "cluttered"
    assert obs["robot_0"].shape == env.observation_space("robot_0").shape
    assert env.observation_space("robot_0").contains(obs["robot_0"])


def test_training_env_rejects_unknown_randomized_quantity():
    cfg = T.resolve_config()
    with pytest.raises(ValueError, match="cannot randomize 'gravity'"):
        TrainingEnv(cfg["env"], cfg["observation"], {"gravity": [1.0, 2.0]})


def test_init_from_copies_the_network_and_statistics(tmp_path):
    from agents.train import _init_from, _make_model, build_vec_env

    src_cfg = T.resolve_config(data=SHORT, sets=["train.total_timesteps=384", "train.checkpoint_every=100000"])
    T.train(src_cfg, tmp_path / "src", progress=False)
    src = PPOPolicy.load(tmp_path / "src" / "final.zip")
    cfg = T.resolve_config(data=SHORT, sets=[f"train.init_from={tmp_path / 'src' / 'final.zip'}", "train.seed=9"])
    venv = build_vec_env(cfg)
    try:
        model = _make_model(cfg, venv, tmp_path / "tb")
        _init_from(model, venv, cfg["train"]["init_from"])
        np.testing.assert_array_equal(venv.obs_rms.mean, np.asarray(src.meta["normalize"]["mean"]))
        x = np.random.default_rng(0).normal(size=(4, src.obs_dim)).astype(np.float32)
        np.testing.assert_allclose(model.predict(x, deterministic=True)[0], src.model.predict(x, deterministic=True)[0])
        bad = T.resolve_config(data=SHORT, sets=["ppo.net_arch=[8]"])
        with pytest.raises(ConfigError, match="network shapes differ"):
            _init_from(_make_model(bad, venv, tmp_path / "tb2"), venv, cfg["train"]["init_from"])
    finally:
        venv.close()


def test_path_length_to_go_by_hand():
    from agents.training_env import path_length_to_go

    path = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 3.0, 0.0]])  # 2 m along x, then 3 m along y
    assert path_length_to_go(path, [1.0, 0.5]) == pytest.approx(4.0)
    assert path_length_to_go(path, [2.5, 1.0]) == pytest.approx(2.0)
    assert path_length_to_go(path, [-1.0, 0.0]) == pytest.approx(5.0)
    assert path_length_to_go(path, [9.0, 9.0]) == pytest.approx(0.0)


def test_path_progress_shaping_adds_weight_times_path_progress():
    cfg = T.resolve_config()
    plain = TrainingEnv(cfg["env"], cfg["observation"])
    shaped = TrainingEnv(cfg["env"], cfg["observation"], path_progress=2.0)
    plain.reset(seed=4)
    shaped.reset(seed=4)
    before = shaped._to_go
    act = {a: np.array([1.0, 0.0, 0.0], np.float32) for a in plain.agents}
    act["robot_0"] = np.array([0.0, 1.0, 0.0], np.float32)  # the right robot faces -y: move left = forward
    act["robot_2"] = np.array([0.0, -1.0, 0.0], np.float32)
    for _ in range(30):
        _, r0, *_ = plain.step(act)
        _, r1, *_ = shaped.step(act)
    _, r0, *_ = plain.step(act)
    prev = shaped._to_go
    _, r1, *_ = shaped.step(act)
    assert shaped._to_go < before  # the load moved along the path
    assert r1["robot_0"] - r0["robot_0"] == pytest.approx(2.0 * (prev - shaped._to_go), abs=1e-9)
    assert r1["robot_0"] != r0["robot_0"]


def test_scenario_mix_assigns_copies_round_robin_and_evaluates_each(tmp_path):
    from agents.train import build_vec_env

    data = json.loads(json.dumps(SHORT))
    data["env"]["mix"] = ["open_field", "cluttered"]
    data["train"].update({"n_copies": 3, "total_timesteps": 1152, "eval_every": 1152})
    cfg = T.resolve_config(data=data)
    venv = build_vec_env(cfg)
    try:
        venv.reset()
        # TrainingEnv.scenario, one entry per slot (3 robots per copy)
        assert venv.get_attr("scenario") == ["open_field"] * 3 + ["cluttered"] * 3 + ["open_field"] * 3
    finally:
        venv.close()
    T.train(cfg, tmp_path / "run", progress=False)
    row = json.loads((tmp_path / "run" / "eval.jsonl").read_text().splitlines()[-1])
    assert "open_field" in row and "cluttered" in row
    with pytest.raises(ConfigError, match="cannot be combined"):
        T.resolve_config(data={"env": {"mix": ["open_field"]}, "curriculum": [{"scenario": "cluttered"}]})
    with pytest.raises(ConfigError, match="env copies"):
        T.resolve_config(data={"env": {"mix": ["open_field", "cluttered"]}, "train": {"n_copies": 1}})


def test_init_from_a_ctde_run_brings_its_critic_and_all_its_statistics(tmp_path):
    """CTDE into CTDE: the critic was trained on the source's scaling of the global state, so the whole
    statistics vector is the source's (a plain clone brings only the actor's prefix)."""
    from agents.train import _init_from, _make_model, build_vec_env

    src_cfg = T.resolve_config(data=SHORT, sets=["train.total_timesteps=384", "train.checkpoint_every=100000",
                                                 "ppo.policy=ctde"])
    T.train(src_cfg, tmp_path / "src", progress=False)
    src = PPOPolicy.load(tmp_path / "src" / "final.zip")
    cfg = T.resolve_config(data=SHORT, sets=[f"train.init_from={tmp_path / 'src' / 'final.zip'}", "ppo.policy=ctde"])
    venv = build_vec_env(cfg)
    try:
        model = _make_model(cfg, venv, tmp_path / "tb")
        _init_from(model, venv, cfg["train"]["init_from"])
        mean = np.asarray(src.meta["normalize"]["mean"])
        assert len(mean) == model.observation_space.shape[0] > src.actor_dim  # actor part + global state
        np.testing.assert_array_equal(venv.obs_rms.mean, mean)
        np.testing.assert_array_equal(venv.obs_rms.var, np.asarray(src.meta["normalize"]["var"]))
        x = torch.as_tensor(np.random.default_rng(0).normal(size=(4, len(mean))).astype(np.float32))
        with torch.no_grad():
            np.testing.assert_allclose(model.policy.predict_values(x).numpy(),
                                       src.model.policy.predict_values(x).numpy(), rtol=1e-6)
    finally:
        venv.close()


def test_team_sizes_give_each_copy_its_own_team(tmp_path):
    """env.team_sizes [1, 2, 4] with a 2-scene mix: scenes vary fastest, copy c runs mix[c % 2] with
    team_sizes[c // 2].  3 copies would run (open_field, 1), (cluttered, 1), (open_field, 2) and never size 4:
    an error naming the 6 copies needed; with 6 copies every pair once, 2 x (1 + 2 + 4) = 14 slots; a short
    CTDE run trains on them."""
    from agents.train import build_vec_env

    data = json.loads(json.dumps(SHORT))
    data["env"].update({"mix": ["open_field", "cluttered"], "team_sizes": [1, 2, 4]})
    data["train"].update({"n_copies": 3, "total_timesteps": 14 * 64 * 2, "eval_every": 0, "batched": False})
    with pytest.raises(ConfigError, match=r"needs 6 env copies, one per \(scene, team size\), but train.n_copies = 3"):
        T.resolve_config(data=data)
    data["train"]["n_copies"] = 6
    venv = build_vec_env(T.resolve_config(data=data))
    try:
        assert venv.num_envs == 14 and [len(a) for a in venv.venv.copy_agents] == [1, 1, 2, 2, 4, 4]
        first_slots = [int(i) for i in venv.venv.starts[:-1]]
        pairs = {(sc, len(a)) for sc, a in zip(venv.get_attr("scenario", first_slots), venv.venv.copy_agents)}
        assert pairs == {(sc, k) for sc in ("open_field", "cluttered") for k in (1, 2, 4)}
    finally:
        venv.close()
    # CTDE on the batched worlds: one batch per team size ([1, 1, 2, 2, 4, 4] -> three batches, 14 slots)
    cfg = T.resolve_config(data=data, sets=["ppo.policy=ctde", "train.batched=true"])
    venv = build_vec_env(cfg)
    try:
        assert [p.B for p in venv.venv.parts] == [2, 2, 2] and venv.num_envs == 14
    finally:
        venv.close()
    summary = T.train(cfg, tmp_path / "run", progress=False)
    assert summary["num_timesteps"] >= 14 * 64 * 2
    meta = PPOPolicy.load(tmp_path / "run" / "final.zip").meta
    assert meta["trained_on"]["team_sizes"] == [1, 2, 4]


@pytest.mark.parametrize("sizes, sets, match", [
    ([0, 3], [], r"env.team_sizes must be a list of team sizes from 1 to 12, got \[0, 3\]"),
    ([3, 13], [], r"from 1 to 12"),
    ([2, 3, 4, 5, 6], ["train.n_copies=4"], r"has 5 sizes but only train.n_copies = 4"),
])
def test_team_sizes_bad_values_are_named(sizes, sets, match):
    data = json.loads(json.dumps(SHORT))
    data["env"]["team_sizes"] = sizes
    with pytest.raises(ConfigError, match=match):
        T.resolve_config(data=data, sets=sets)


def test_own_contact_charges_only_the_robot_that_touched():
    """Robots backing into the load: in each step, a robot whose own body began a contact (the env's
    per-robot collision info) gets exactly own_contact less reward than without the shaping; the others
    get the same reward."""
    cfg = T.resolve_config()
    plain = TrainingEnv(cfg["env"], cfg["observation"])
    shaped = TrainingEnv(cfg["env"], cfg["observation"], own_contact=0.3)
    plain.reset(seed=2)
    shaped.reset(seed=2)
    back = {a: np.array([-1.0, 0.0, 0.0], np.float32) for a in plain.agents}
    touched = 0
    for _ in range(60):
        _, r0, *_ = plain.step(back)
        _, r1, _, _, infos = shaped.step(back)
        for a in plain.agents:
            hit = bool(infos[a]["collision"])
            touched += hit
            assert r0[a] - r1[a] == pytest.approx(0.3 if hit else 0.0, abs=1e-12)
    assert touched >= 1  # the test saw a contact


def test_own_contact_and_own_crossing_are_checked_and_allowed_on_the_batched_worlds():
    for key in ("own_contact", "own_crossing"):
        with pytest.raises(ConfigError, match=f"shaping.{key} must be a number >= 0"):
            T.resolve_config(data=SHORT, sets=[f"shaping.{key}=-1"])
        with pytest.raises(ConfigError, match=f"shaping.{key}: expected a number, got True"):
            T.resolve_config(data=SHORT, sets=[f"shaping.{key}=true"])
        cfg = T.resolve_config(data=SHORT, sets=[f"shaping.{key}=0.2", "ppo.policy=ctde", "train.batched=true"])
        assert cfg["shaping"][key] == 0.2


def _crossing_scene():
    """Two robots 0.98 m out from attachments (0, -0.25) and (0, 0.25), at (0, -1.23) and (0, 1.23); the box
    x -0.1 .. 0.1, y 0.5 .. 0.7 lies across robot 1's cable (the segment x = 0, y 0.25 .. 1.23) and nowhere
    near robot 0's (y -0.25 .. -1.23) or any body (robot 1's body ends 0.3 m from it)."""
    from placed import box

    return {"name": "placed", "bounds": [-5.0, -5.0, 10.0, 5.0], "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
            "goal": {"x": 6.0, "y": 0.0, "tolerance": 0.3},
            "start_noise": {"xy": 0.0, "theta": 0.0, "cable": [0.98, 0.98]},
            "obstacles": [box((0.0, 0.6), (0.2, 0.2))]}


def test_own_crossing_charges_only_the_robot_whose_cable_crosses_an_obstacle():
    """Both robots walk forward for 5 steps (0.5 m/s x 0.25 s: robot 1's cable still crosses the 0.2 m box
    and robot 0's crosses nothing).  Per step robot 1 gets exactly own_crossing = 0.25 less than without the
    shaping, robot 0 the same reward; the batched worlds give the same per-robot rewards, as [B, n]."""
    from agents.batched_training import BatchedTrainingEnv

    cfg = T.resolve_config()
    env_cfg = dict(cfg["env"], scenario=_crossing_scene(), n_robots=2, lidar=False)
    plain = TrainingEnv(env_cfg, cfg["observation"])
    shaped = TrainingEnv(env_cfg, cfg["observation"], own_crossing=0.25)
    batch = BatchedTrainingEnv([TrainingEnv(env_cfg, cfg["observation"], own_crossing=0.25)])
    for e in (plain, shaped, batch):
        e.reset(seed=1)
    fwd = {a: np.array([1.0, 0.0, 0.0], np.float32) for a in plain.possible_agents}
    for _ in range(5):
        _, r0, *_ = plain.step(fwd)
        _, r1, _, _, infos = shaped.step(fwd)
        _, rb, *_ = batch.step(np.stack([fwd[a] for a in plain.possible_agents])[None])
        assert [infos[a]["cable_crosses_obstacle"] for a in ("robot_0", "robot_1")] == [False, True]
        assert r0["robot_0"] - r1["robot_0"] == 0.0
        assert r0["robot_1"] - r1["robot_1"] == pytest.approx(0.25, abs=1e-12)
        assert rb.shape == (1, 2)
        assert rb[0].tolist() == [r1["robot_0"], r1["robot_1"]]


def test_a_run_with_the_shield_saves_it_and_its_policy_acts_through_it(tmp_path):
    """shield.enabled: the checkpoint records the filter's settings and PPOPolicy applies them.  A wide
    filter (margin 0.6 m, activation 1.2 m: the load 1 m behind each robot is inside it) must change the
    commands that point back at the load, and the filtered actions are exactly shield_actions of the
    network's own, including the steps in which the robots, driven back to the load, are inside the margin."""
    from agents.shield import ShieldGeometry, shield_actions
    from cabletow_env.evaluation import make_env

    sets = ["train.total_timesteps=384", "train.checkpoint_every=100000", "shield.enabled=true",
            "shield.margin=0.6", "shield.activation=1.2"]
    T.train(T.resolve_config(data=SHORT, sets=sets), tmp_path / "run", progress=False)
    pol = PPOPolicy.load(tmp_path / "run" / "final.zip")
    assert pol.meta["shield"] == {"margin": 0.6, "horizon": 0.3, "activation": 1.2, "brake": 0.0,
                                  "rotation": False, "detour": False}
    env = make_env("open_field", n_robots=3, max_cycles=40)
    obs, _ = env.reset(seed=0)
    pol.reset(env, 0)
    # the same network without the filter: the raw actions
    raw = PPOPolicy(pol.model, {k: v for k, v in pol.meta.items() if k != "shield"}, path=pol.path)
    raw.reset(env, 0)
    changed = differs = 0
    g = ShieldGeometry(env.unwrapped)
    for _ in range(30):
        # commands straight back at the load, which the filter must cut
        back = {a: np.array([-1.0, 0.0, 0.0], dtype=np.float32) for a in obs}
        a_raw = raw.act(obs)
        a = pol.act(obs)
        agents = list(obs)
        want = shield_actions(np.stack([a_raw[k] for k in agents]), np.stack([obs[k][g.slice] for k in agents]), g,
                              margin=0.6, horizon=0.3, activation=1.2)[0]
        np.testing.assert_allclose(np.stack([a[k] for k in agents]), want, atol=1e-6)
        differs += int(not np.allclose(want, np.stack([a_raw[k] for k in agents]), atol=1e-6))
        cut, ch = shield_actions(np.stack([back[k] for k in agents]), np.stack([obs[k][g.slice] for k in agents]), g,
                                 margin=0.6, horizon=0.3, activation=1.2)
        changed += int(ch.sum())
        obs, *_ = env.step(back)  # drive the robots back to the load, inside the margin
    env.close()
    assert changed > 0 and differs > 0, (changed, differs)
    with pytest.raises(ConfigError, match="shield needs horizon > 0 and activation > margin"):
        T.resolve_config(data=SHORT, sets=["shield.enabled=true", "shield.margin=0.5", "shield.activation=0.4"])
    with pytest.raises(ConfigError, match="set env.lidar = true"):
        T.resolve_config(data=SHORT, sets=["shield.enabled=true", "env.lidar=false"])
    with pytest.raises(ConfigError, match="shield brake is the fraction of the traction envelope.*got 2"):
        T.resolve_config(data=SHORT, sets=["shield.enabled=true", "shield.brake=2"])
    with pytest.raises(ConfigError, match="shield.rotation: expected true or false, got 1"):
        T.resolve_config(data=SHORT, sets=["shield.enabled=true", "shield.rotation=1"])
    assert T.shield_settings(T.resolve_config(data=SHORT, sets=["shield.enabled=true", "shield.brake=0.7",
                                                                 "shield.rotation=true"])) == {
        "margin": 0.03, "horizon": 0.3, "activation": 0.3, "brake": 0.7, "rotation": True, "detour": False}


def test_batched_worlds_charge_own_contact_to_the_robot_that_touched():
    """Robot 1 backs from (0, 1.23) into the box across its cable (y 0.5 .. 0.7), robot 0 stands: the batched
    world's reward row is the one-by-one TrainingEnv's per-robot rewards, bit for bit, and in the steps in
    which robot 1's body began a contact it pays own_contact = 0.3 more than without the shaping."""
    from agents.batched_training import BatchedTrainingEnv

    cfg = T.resolve_config()
    env_cfg = dict(cfg["env"], scenario=_crossing_scene(), n_robots=2, lidar=False)
    kw = {"own_contact": 0.3, "own_crossing": 0.2}
    plain, shaped = TrainingEnv(env_cfg, cfg["observation"]), TrainingEnv(env_cfg, cfg["observation"], **kw)
    batch = BatchedTrainingEnv([TrainingEnv(env_cfg, cfg["observation"], **kw)])
    for e in (plain, shaped, batch):
        e.reset(seed=1)
    act = {"robot_0": np.zeros(3, np.float32), "robot_1": np.array([-1.0, 0.0, 0.0], np.float32)}
    touched = 0
    for _ in range(40):
        _, r0, *_ = plain.step(act)
        _, r1, _, _, infos = shaped.step(act)
        _, rb, *_ = batch.step(np.stack([act["robot_0"], act["robot_1"]])[None])
        assert rb[0].tolist() == [r1["robot_0"], r1["robot_1"]]
        hit, cross = bool(infos["robot_1"]["collision"]), bool(infos["robot_1"]["cable_crosses_obstacle"])
        touched += hit
        assert r0["robot_1"] - r1["robot_1"] == pytest.approx(0.3 * hit + 0.2 * cross, abs=1e-12)
        assert r0["robot_0"] == r1["robot_0"]
    assert touched >= 1  # robot 1 reached the box


def test_a_randomized_load_mass_follows_the_scenario_switched_to():
    """load_mass drawn from [2.5, 2.5] (always 2.5 kg) overrides the mass of the preset the episode's scenario
    uses: open_field's 'nominal' (1.0 kg by default) and, after set_scenario('narrow_gap'), that scenario's
    'heavy' (5.0 kg by default): 2.5 kg in both episodes, not heavy's 5.0 in the second."""
    cfg = T.resolve_config(data={"randomize": {"load_mass": [2.5, 2.5]}})
    env = TrainingEnv(cfg["env"], cfg["observation"], cfg["randomize"])
    env.reset(seed=0)
    assert env.unwrapped.snapshot().params.load.mass == 2.5
    env.set_scenario("narrow_gap")
    env.reset()
    snap = env.unwrapped.snapshot()
    assert snap.scenario == "narrow_gap" and env.unwrapped.spec_.load == "heavy"
    assert snap.params.load.mass == 2.5
    env.close()


def test_the_training_shield_judges_the_clipped_action():
    """filter_actions clips each action to [-1, 1] before the shield, as the env would.  One LiDAR ray, at
    45 degrees, sees a point exactly the 0.03 m margin beyond the robot's edge: bound 0 on v . (1, 1)/sqrt 2.
    Action (2, 2, 0) is the command (1.0, 0.5) m/s after clipping; its excess 1.5 / sqrt 2 comes off along the
    ray: (1 - 0.75, 0.5 - 0.75) = (0.25, -0.25) m/s, i.e. the action (0.25, -0.5, 0).  Unclipped (2.0, 1.0)
    would give (0.5, -0.5) m/s, the action (0.5, -1.0)."""
    cfg = T.resolve_config()
    env = TrainingEnv(cfg["env"], cfg["observation"], shield={"margin": 0.03, "horizon": 0.3, "activation": 0.3})
    obs, _ = env.reset(seed=0)
    g = env.shield.geometry
    rays = len(g.dirs)
    j = rays // 8  # 2 pi j / rays = 45 degrees
    assert np.allclose(g.dirs[j], [np.sqrt(0.5), np.sqrt(0.5)])
    gaps = np.full(rays, 10.0)
    gaps[j] = 0.03
    row = np.zeros_like(obs["robot_0"], dtype=float)
    row[g.slice] = np.minimum((gaps + g.own) / g.max_range, 1.0)
    env._last_obs = {"robot_0": row}
    out = env.filter_actions({"robot_0": np.array([2.0, 2.0, 0.0])})
    np.testing.assert_allclose(out["robot_0"], [0.25, -0.5, 0.0], atol=1e-6)
    env.close()


@pytest.mark.parametrize("sets, match", [
    (["train.total_timesteps=0"], r"train.total_timesteps must be a positive integer, got 0"),
    (["train.checkpoint_every=0"], r"train.checkpoint_every must be a positive integer, got 0"),
    (["train.eval_episodes=0"], r"train.eval_episodes must be >= 1, got 0"),
    (["train.critic_warmup=-1"], r"train.critic_warmup must be an integer >= 0"),
    (["randomize.load_mass=[0.0, 1.0]"], r"randomize.load_mass must be \[\] or \[low, high\] with 0 < low <= high"),
    (["observation.waypoints=0"], r"observation.waypoints must be >= 1, got 0"),
    (["observation.path_margin=-0.1"], r"observation.path_margin must be >= 0 m, got -0.1"),
    (["ppo.n_steps=1"], r"ppo.n_steps must be >= 2, got 1"),
    (["ppo.net_arch=[]"], r"ppo.net_arch must be a list of positive layer widths, got \[\]"),
    (["env.mix=[open_field, cluttered, narrow_gap]", "train.n_copies=2"],
     r"env.mix has 3 scenarios but only train.n_copies = 2 env copies"),
    (["curriculum=[{until_step: 5}, {scenario: open_field}]"], r"curriculum\[0\] must be a mapping with a 'scenario' key"),
])
def test_a_value_just_outside_its_allowed_range_is_refused(sets, match):
    """Each value is one step past the boundary its message names (a count of 0 where >= 1 is asked, a mass range
    starting at 0 where 0 < low, 3 scenes for 2 copies, a stage without its scenario)."""
    with pytest.raises(ConfigError, match=match):
        T.resolve_config(sets=sets)


def test_the_values_on_the_boundaries_are_accepted():
    """eval_every 0 (no periodic evaluation), critic_warmup 0, path_margin 0 m, n_steps 2, eval_episodes 1, a
    degenerate mass range [2.5, 2.5] (low = high) and 2 scenes on 2 copies are all allowed."""
    cfg = T.resolve_config(sets=["train.eval_every=0", "train.critic_warmup=0", "observation.path_margin=0",
                                 "ppo.n_steps=2", "train.eval_episodes=1", "randomize.load_mass=[2.5, 2.5]",
                                 "env.mix=[open_field, cluttered]", "train.n_copies=2"])
    assert cfg["train"]["eval_every"] == 0 and cfg["observation"]["path_margin"] == 0
    assert cfg["randomize"]["load_mass"] == [2.5, 2.5] and cfg["env"]["mix"] == ["open_field", "cluttered"]


def test_near_cost_by_hand():
    """max(0, 1 - d / m) with m = 0.3 m: 1 at contact (d = 0), 0.5 at 0.15 m, 0 at the margin and beyond
    (0.6 m and no obstacle at all, d = inf): never a bonus for keeping far."""
    from agents.training_env import near_cost

    np.testing.assert_allclose(near_cost(np.array([0.0, 0.15, 0.3, 0.6, np.inf]), 0.3), [1.0, 0.5, 0.0, 0.0, 0.0])


def test_the_ctde_training_space_bounds_the_global_state_by_plus_minus_100():
    """With global_state the observation space is the robot's own box followed by GLOBAL_STATE_DIM entries in
    [-100, 100], and the reset observations lie in it."""
    from agents.ctde import GLOBAL_STATE_DIM

    cfg = T.resolve_config()
    env = TrainingEnv(cfg["env"], cfg["observation"], global_state=True)
    obs, _ = env.reset(seed=0)
    space = env.observation_space("robot_0")
    assert np.all(space.low[-GLOBAL_STATE_DIM:] == -100.0) and np.all(space.high[-GLOBAL_STATE_DIM:] == 100.0)
    assert all(space.contains(o) for o in obs.values())
    env.close()

"""Behaviour cloning and DAgger (agents.imitation, agents.collect.LabelledPolicy)."""

from __future__ import annotations

import numpy as np
import pytest

from agents.collect import LabelledPolicy, collect
from agents.dataset import DatasetError, EpisodeReader, load_transitions
from agents.imitation import behaviour_clone, clone_from_files, dagger, make_learner
from agents.ppo_policy import PPOPolicy
from cabletow_env.evaluation import make_env, run_episode
from cabletow_env.policy import Policy


def test_behaviour_clone_fits_a_known_linear_map():
    """Actions a = clip(W x) of random inputs: the clone's mean reaches them (MAE well below the 0.3 of
    predicting zero) and its negative log-likelihood falls from the first epoch to the last."""
    rng = np.random.default_rng(0)
    x = rng.normal(size=(3000, 6)).astype(np.float32)
    W = np.array([[0.5, -0.3, 0, 0, 0.2, 0], [0, 0.4, 0.4, 0, 0, 0], [-0.2, 0, 0, 0.6, 0, 0.1]], np.float32)
    a = np.clip(x @ W.T, -1, 1).astype(np.float32)
    assert np.abs(a).mean() > 0.3
    model = make_learner(6, seed=0)
    res = behaviour_clone(model, x, a, episode=np.arange(3000) // 100, epochs=25, batch_size=256)
    h = res["history"]
    assert h[-1]["train_nll"] < h[0]["train_nll"] - 1.0
    assert h[res["best_epoch"] - 1]["val_mae"] < 0.06
    # the normalization is the data's, as VecNormalize would compute it
    np.testing.assert_allclose(res["normalize"]["mean"], x.mean(0), atol=1e-6)


def test_the_clone_keeps_its_log_std_at_the_floor():
    """Actions a = 0.5 x_0 exactly: the likelihood keeps rising as the Gaussian narrows, so its log standard
    deviation falls until the floor holds it; with min_log_std -1 and a learning rate of 0.05 (a step of about
    0.05 per batch from SB3's initial 0) the first action's reaches -1 within the 80 batches and stays there, and
    none goes below."""
    rng = np.random.default_rng(2)
    x = rng.normal(size=(2000, 2)).astype(np.float32)
    a = np.zeros((2000, 3), np.float32)
    a[:, 0] = 0.5 * x[:, 0]
    model = make_learner(2, seed=0)
    behaviour_clone(model, x, a, epochs=10, batch_size=256, learning_rate=0.05, min_log_std=-1.0, val_fraction=0.0)
    log_std = model.policy.log_std.detach().numpy()
    assert log_std[0] == -1.0 and log_std.min() == -1.0


def test_the_clone_is_the_network_of_its_best_validation_epoch_not_its_last():
    """The validation episodes are labelled -W x where the training ones are W x, so the more the clone fits the
    training rows the worse it does on the validation rows: the best validation epoch comes before the last, and
    the returned network must be that epoch's (its validation NLL, recomputed here, is the history's at
    ``best_epoch``, below the last epoch's)."""
    import torch

    from agents.imitation import _episode_split

    rng = np.random.default_rng(1)
    x = rng.normal(size=(2000, 4)).astype(np.float32)
    W = np.array([[0.6, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 0.4, 0]], np.float32)
    episode = np.arange(2000) // 100
    val = _episode_split(episode, 0.1, np.random.default_rng(0))  # the split behaviour_clone draws with seed 0
    assert 0 < val.sum() < len(val)
    a = np.clip(np.where(val[:, None], -1.0, 1.0) * (x @ W.T), -1, 1).astype(np.float32)
    model = make_learner(4, seed=0)
    res = behaviour_clone(model, x, a, episode=episode, epochs=8, batch_size=256, seed=0)
    h = [row["val_nll"] for row in res["history"]]
    best = res["best_epoch"]
    assert h[best - 1] == min(h) and best < len(h) and h[-1] > h[best - 1] + 0.1
    nrm = res["normalize"]
    xs = np.clip((x - np.asarray(nrm["mean"])) / np.sqrt(np.asarray(nrm["var"]) + nrm["epsilon"]),
                 -nrm["clip_obs"], nrm["clip_obs"]).astype(np.float32)
    with torch.no_grad():
        dist = model.policy.get_distribution(torch.as_tensor(xs[val]))
        nll = -float(dist.log_prob(torch.as_tensor(a[val])).mean())
    assert nll == pytest.approx(h[best - 1], abs=1e-5)


def test_wrong_input_size_is_an_error_naming_both():
    model = make_learner(5)
    with pytest.raises(DatasetError, match="7 observation values per agent, the network takes 5"):
        behaviour_clone(model, np.zeros((10, 7), np.float32), np.zeros((10, 3), np.float32), epochs=1)
    with pytest.raises(DatasetError, match="NaN"):
        behaviour_clone(model, np.full((10, 5), np.nan, np.float32), np.zeros((10, 3), np.float32), epochs=1)


def test_a_clone_of_the_scripted_tow_reproduces_it(tmp_path):
    """Cloned from 12 scripted episodes (seeds 100-111), the clone acts like the scripted tow on seeds
    it never saw: its actions are close to the scripted ones at the scripted states, and it reaches the
    goal of open_field as the scripted tow does (a clone of 6 episodes reached it on 1-2 of seeds 7-9
    only, with either waypoint setting)."""
    data = tmp_path / "scripted.h5"
    collect("scripted", ["open_field"], data, 12, seed=100, progress=False)
    held = tmp_path / "held.h5"
    collect("scripted", ["open_field"], held, 1, seed=7, progress=False)
    ckpt = tmp_path / "clone.zip"
    info = clone_from_files([data], ckpt, {"bc": {"epochs": 30}}, progress=False)
    assert info["episodes"] == 12 and info["transitions"] > 12 * 100 * 3
    clone = PPOPolicy.load(ckpt)
    d = load_transitions(held)
    x = np.clip((d["obs"] - clone._mean) / clone._std, -10, 10).astype(np.float32)
    pred, _ = clone.model.predict(x, deterministic=True)
    assert np.abs(np.clip(pred, -1, 1) - d["actions"]).mean() < 0.08
    for seed in (7, 8, 9):
        res = run_episode(make_env("open_field"), clone, seed=seed)
        assert res.metrics["success"], (seed, res.metrics["end_reason"])
        assert res.metrics["collisions"] == 0


class _Still(Policy):
    """A learner that stands still."""

    name = "still"

    def act(self, obs):
        return {a: np.zeros(3, np.float32) for a in obs}


class _StandInExpert(Policy):
    """Labels every robot with (x / 10, y / 10, 0.5) of its true position, read from the snapshot."""

    name = "standin"

    def act(self, obs):
        snap = self.env.unwrapped.snapshot()
        return {a: np.array([snap.robots[int(a.rsplit("_", 1)[1])].x / 10,
                             snap.robots[int(a.rsplit("_", 1)[1])].y / 10, 0.5], np.float32) for a in obs}


@pytest.mark.parametrize("beta", [0.0, 1.0])
def test_dagger_labels_are_the_experts_answers_at_the_visited_states(tmp_path, beta):
    path = tmp_path / "dagger.h5"
    collect(_Still(), ["open_field"], path, 2, seed=3, max_cycles=20, label_with=_StandInExpert(), beta=beta,
            tag="dagger=1", progress=False)
    with EpisodeReader(path) as r:
        for ep in r.episodes():
            obs, act, lab = ep["observations"], ep["actions"], ep["expert_actions"]
            # observation index 0-1 is each robot's world position at the state the label was asked at
            np.testing.assert_allclose(lab[:, :, 0], obs[:-1, :, 0] / 10, atol=1e-5)
            np.testing.assert_allclose(lab[:, :, 1], obs[:-1, :, 1] / 10, atol=1e-5)
            np.testing.assert_allclose(lab[:, :, 2], 0.5)
            if beta == 0.0:  # the learner drove: it stood still, and so the team barely moved
                np.testing.assert_array_equal(act, 0.0)
            else:  # the expert drove the whole episode
                np.testing.assert_allclose(act, np.clip(lab, -1, 1))
            assert ep.attrs["labeler"] == "standin" and ep.attrs["tag"] == "dagger=1"
    d = load_transitions(path)  # "auto": the expert's labels, not the applied actions
    np.testing.assert_allclose(d["actions"][:, 2], 0.5)


def test_labelled_policy_beta_is_per_episode_and_seeded():
    p = LabelledPolicy(_Still(), _StandInExpert(), beta=0.5)
    env = make_env("open_field", max_cycles=2)
    drives = []
    for s in range(40):
        env.reset(seed=s)
        p.reset(env, seed=s)
        drives.append(p.expert_drives)
    assert 10 < sum(drives) < 30  # about half of the episodes
    again = []
    for s in range(40):
        env.reset(seed=s)
        p.reset(env, seed=s)
        again.append(p.expert_drives)
    assert again == drives
    with pytest.raises(ValueError, match="beta must be in"):
        LabelledPolicy(_Still(), _StandInExpert(), beta=1.5)


def test_dagger_rounds_aggregate_and_retrain(tmp_path):
    data = tmp_path / "demo.h5"
    collect("scripted", ["open_field"], data, 2, seed=100, max_cycles=30, progress=False)
    from baselines.scripted import ScriptedPolicy

    records = dagger(ScriptedPolicy(), ["open_field"], data, tmp_path / "dagger", rounds=2, episodes=1,
                     settings={"bc": {"epochs": 2, "successful_only": False}}, max_cycles=30, progress=False)
    assert [r["round"] for r in records] == [1, 2] and [r["beta"] for r in records] == [0.5, 0.25]
    with EpisodeReader(data) as r:
        tags = sorted(ep.attrs["tag"] for ep in r.episodes())
    assert tags == ["", "", "dagger=1", "dagger=2"]
    with EpisodeReader(data) as r:  # round k's episode j has seed 50,000 (dagger's default) + 1000 k + j
        seeds = {ep.attrs["tag"]: ep.attrs["seed"] for ep in r.episodes() if ep.attrs["tag"]}
    assert seeds == {"dagger=1": 51000, "dagger=2": 52000}
    assert records[1]["transitions"] > records[0]["transitions"]
    assert (tmp_path / "dagger" / "round_2.zip").is_file()


def test_learning_curve_points_and_plot(tmp_path):
    from agents.learning_curve import _mean_success, plot_learning_curve, ppo_points

    bc = {"phase": "bc", "label": "BC", "env_steps": 5000, "scenarios": {"a": {}, "b": {}},
          "episodes": [{"success": s} for s in (True, False, True, True)]}
    dag = {"phase": "dagger", "label": "DAgger 1", "env_steps": 9000, "scenarios": {"a": {}, "b": {}},
           "episodes": [{"success": True}] * 4}
    assert _mean_success(bc)[0] == 0.75 and _mean_success(dag) == (1.0, (1.0, 1.0))
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "eval.jsonl").write_text('{"step": 3000, "stage": 0, "a": {"success_rate": 0.5}}\n')
    pts = ppo_points(tmp_path / "run", n_robots=3, env_steps_offset=9000)
    assert pts[0]["env_steps"] == 10000 and pts[0]["phase"] == "ppo"  # 3000 agent steps / 3 robots + 9000
    assert _mean_success(pts[0])[0] == 0.5
    out = plot_learning_curve([bc, dag] + pts, tmp_path / "curve.png", expert=1.0)
    assert out.stat().st_size > 10_000

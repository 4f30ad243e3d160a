"""cabletow tune (agents.tune_sweep): a two-value, two-seed grid of tiny SB3 runs through Ray Tune."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("ray.tune", reason="the Tune sweep is optional: pip install 'cabletow[rllib]'")

TINY = ["env.scenario=open_field", "env.max_cycles=30", "ppo.n_steps=32", "ppo.batch_size=96", "ppo.n_epochs=1",
        "ppo.net_arch=[8]", "train.total_timesteps=96", "train.n_copies=1", "train.checkpoint_every=10000",
        "train.eval_every=96", "train.eval_episodes=1"]


def test_every_value_and_seed_is_one_trial_with_its_evaluation(tmp_path):
    from agents.tune_sweep import sweep

    rows = sweep(None, "ppo.learning_rate", [1e-4, 3e-4], [0, 1], sets=TINY, out=tmp_path, cpus_per_trial=1)
    assert [(r["value"], r["seed"]) for r in rows] == [(1e-4, 0), (1e-4, 1), (3e-4, 0), (3e-4, 1)]
    for r in rows:
        assert r["error"] is None and 0.0 <= r["success_rate"] <= 1.0 and r["num_timesteps"] >= 96
        stored = (tmp_path / f"ppo.learning_rate={r['value']},seed={r['seed']}" / "config.yaml").read_text()
        assert f"learning_rate: {r['value']}" in stored and f"seed: {r['seed']}" in stored
    assert len(json.loads((tmp_path / "results.json").read_text())["trials"]) == 4


def test_a_bad_sweep_is_refused_before_any_trial(tmp_path):
    from agents.train import ConfigError
    from agents.tune_sweep import sweep

    with pytest.raises(ConfigError, match="learning_rat"):
        sweep(None, "ppo.learning_rat", [1e-4], [0], sets=TINY, out=tmp_path)
    with pytest.raises(ConfigError, match="train.eval_every must be > 0"):
        sweep(None, "ppo.learning_rate", [1e-4], [0], sets=TINY + ["train.eval_every=0"], out=tmp_path)

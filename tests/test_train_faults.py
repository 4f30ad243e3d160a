"""Training runs survive faults: finished, extended, damaged and foreign runs (tiny runs of 768 agent steps)."""

from __future__ import annotations

import argparse
import json
import shutil

import pytest
import yaml

from agents import train as T

TINY = {
    "env": {"scenario": "open_field", "max_cycles": 40},
    "ppo": {"n_steps": 64, "batch_size": 192, "n_epochs": 1, "net_arch": [16, 16]},
    # 2 copies x 3 robots = 6 agent steps per env step; 64 env steps per rollout = 384 agent steps
    "train": {"total_timesteps": 768, "n_copies": 2, "checkpoint_every": 192, "eval_every": 0, "eval_episodes": 1},
}


def _args(**kw):
    p = argparse.ArgumentParser()
    T.add_arguments(p)
    a = p.parse_args([])
    a.no_progress = True
    for k, v in kw.items():
        setattr(a, k, v)
    return a


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    base = tmp_path_factory.mktemp("tiny")
    cfg = base / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(TINY))
    assert T.run(_args(config=str(cfg), run_dir=str(base / "run"))) == 0
    return base / "run"


@pytest.fixture
def run_dir(finished, tmp_path):
    d = tmp_path / "run"
    shutil.copytree(finished, d)
    return d


def ckpts(d):
    return sorted(p.name for p in (d / "checkpoints").iterdir())


def latest(d):
    return json.loads((d / "checkpoints" / "latest.json").read_text())


def test_resuming_a_finished_run_does_nothing_and_does_not_crash(run_dir, capsys):
    before = (ckpts(run_dir), latest(run_dir))
    assert T.run(_args(resume=str(run_dir))) == 0
    assert "already finished" in capsys.readouterr().out
    assert (ckpts(run_dir), latest(run_dir)) == before


def test_extending_a_run_with_set_total_timesteps(run_dir):
    assert latest(run_dir)["num_timesteps"] == 768
    assert T.run(_args(resume=str(run_dir), set=["train.total_timesteps=1152"])) == 0
    assert latest(run_dir)["num_timesteps"] == 1152  # one more rollout of 384
    assert yaml.safe_load((run_dir / "config.yaml").read_text())["train"]["total_timesteps"] == 1152


def test_refusal_lists_only_keys_that_differ_from_the_stored_config(run_dir, capsys):
    assert T.run(_args(resume=str(run_dir), set=["ppo.gamma=0.9"])) == 2
    err = capsys.readouterr().err
    assert "ppo.gamma" in err
    # the stored run differs from the defaults in env.max_cycles, ppo.n_steps, ... : none of them is listed
    assert "max_cycles" not in err and "n_steps" not in err and "net_arch" not in err


@pytest.mark.parametrize("text,match", [("", "empty or incomplete"), ("{{{: [", "not valid YAML"),
                                        ("train: {total_timesteps: 768}\n", "missing name, env")])
def test_empty_or_garbled_stored_config_is_an_error(run_dir, capsys, text, match):
    (run_dir / "config.yaml").write_text(text)
    before = ckpts(run_dir)
    assert T.run(_args(resume=str(run_dir), set=["train.total_timesteps=1152"])) == 2
    assert match in capsys.readouterr().err
    assert ckpts(run_dir) == before  # nothing trained, nothing deleted


def test_damaged_latest_checkpoint_falls_back_to_the_previous_one(run_dir):
    st = latest(run_dir)
    (run_dir / "checkpoints" / st["model"]).write_bytes(b"not a zip file")
    older = [n for n in ckpts(run_dir) if n.endswith(".zip") and n != st["model"]]
    assert older == ["step_576.zip"]  # the keep-two cleanup left 576 and 768
    with pytest.warns(UserWarning, match=r"resuming from step_576.zip .*step_768.zip: cannot be read"):
        summary = T.train(T.resolve_config(data=yaml.safe_load((run_dir / "config.yaml").read_text())),
                          run_dir, resume=True, progress=False)
    assert summary["resumed_from"] == 576


def test_missing_vecnormalize_is_named(run_dir, capsys):
    for p in (run_dir / "checkpoints").glob("*.vecnormalize.pkl"):
        p.unlink()
    assert T.run(_args(resume=str(run_dir), set=["train.total_timesteps=1152"])) == 2
    err = capsys.readouterr().err
    assert "no readable checkpoint" in err
    assert "step_768.zip: missing step_768.vecnormalize.pkl" in err and "step_576.vecnormalize.pkl" in err


def test_missing_model_zip_is_named(run_dir):
    (run_dir / "checkpoints" / "step_768.zip").unlink()
    with pytest.warns(UserWarning, match=r"step_768.zip: missing step_768.zip"):
        summary = T.train(T.resolve_config(data=yaml.safe_load((run_dir / "config.yaml").read_text())),
                          run_dir, resume=True, progress=False)
    assert summary["resumed_from"] == 576


def test_cleanup_never_deletes_checkpoints_of_another_config(run_dir):
    ck = run_dir / "checkpoints"
    shutil.copy(ck / "step_576.zip", ck / "step_100.zip")  # a checkpoint of another config ...
    (ck / "step_100.json").write_text(json.dumps({"num_timesteps": 100, "stage": 0, "config_sha": "other"}))
    shutil.copy(ck / "step_576.zip", ck / "step_50.zip")  # ... and one with no config record at all
    assert T.run(_args(resume=str(run_dir), set=["train.total_timesteps=1152"])) == 0
    names = ckpts(run_dir)
    assert "step_100.zip" in names and "step_50.zip" in names
    own = sorted(n for n in names if n.endswith(".zip") and n not in ("step_100.zip", "step_50.zip"))
    assert own == ["step_1152.zip", "step_960.zip"]  # the run's own: the newest two kept


@pytest.mark.parametrize("keep, expected", [(0, [192, 384, 576, 768]), (3, [384, 576, 768])])
def test_keep_checkpoints_keeps_the_newest_n_or_all(tmp_path, keep, expected):
    # 6 agent steps per env step, a checkpoint each 192: at 192, 384, 576 and 768 agent steps
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump({**TINY, "train": {**TINY["train"], "keep_checkpoints": keep}}))
    assert T.run(_args(config=str(cfg), run_dir=str(tmp_path / "run"))) == 0
    zips = sorted(int(n[5:-4]) for n in ckpts(tmp_path / "run") if n.endswith(".zip"))
    assert zips == expected


@pytest.mark.parametrize("bad", [-1, 1.5, True, "all"])
def test_keep_checkpoints_must_be_a_count(bad):
    with pytest.raises(T.ConfigError, match=r"train\.keep_checkpoints(: expected| must be an integer >= 0 \(0 = keep all\))"):
        T.resolve_config(data={**TINY, "train": {**TINY["train"], "keep_checkpoints": bad}})

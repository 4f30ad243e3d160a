"""cabletow train as a user meets it: configs by name from anywhere, Ctrl-C, log-file output, eval step counts."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import yaml

from agents import train as T

REPO_CONFIGS = Path(__file__).resolve().parent.parent / "configs" / "train"

# 2 env copies x 3 robots = 6 SB3 slots; a rollout is 64 x 6 = 384 agent steps.
SHORT = {
    "env": {"scenario": "open_field", "max_cycles": 40},
    "ppo": {"n_steps": 64, "batch_size": 192, "n_epochs": 1, "net_arch": [32, 32]},
    "train": {"total_timesteps": 1152, "n_copies": 2, "checkpoint_every": 768, "eval_every": 0, "eval_episodes": 1},
}


def _args(**kw):
    parser = argparse.ArgumentParser()
    T.add_arguments(parser)
    a = parser.parse_args([])
    for k, v in kw.items():
        setattr(a, k, v)
    return a


def test_shipped_configs_resolve_by_name_from_another_directory(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    shipped = yaml.safe_load((REPO_CONFIGS / "open_field.yaml").read_text())
    for spec in ("open_field", "open_field.yaml", "configs/train/open_field.yaml", "train/open_field.yaml"):
        cfg = T.resolve_config(spec)
        assert cfg["name"] == "open_field"
        assert cfg["train"]["total_timesteps"] == shipped["train"]["total_timesteps"]
    assert T.run(_args(config="configs/train/no_such.yaml")) == 2
    err = capsys.readouterr().err
    assert "config file not found: configs/train/no_such.yaml" in err and "mixed, narrow_gap" in err


def test_ctrl_c_saves_a_checkpoint_and_exits_with_a_message(tmp_path, monkeypatch, capsys):
    cfg_path = tmp_path / "short.yaml"
    cfg_path.write_text(yaml.safe_dump(SHORT))
    calls = {"n": 0}
    step = T.TrainingCallback._on_step

    def interrupted(self):
        calls["n"] += 1
        if calls["n"] == 3:  # the third env step: 3 x 6 slots = 18 agent steps done
            raise KeyboardInterrupt
        return step(self)

    monkeypatch.setattr(T.TrainingCallback, "_on_step", interrupted)
    run_dir = tmp_path / "run"
    assert T.run(_args(config=str(cfg_path), run_dir=str(run_dir))) == 130
    err = capsys.readouterr().err
    assert "interrupted at step 18" in err and f"cabletow train --resume {run_dir}" in err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert "\r" not in err  # stderr is not a terminal here: plain progress lines, no tqdm redraws
    state = json.loads((run_dir / "checkpoints" / "latest.json").read_text())
    assert state["num_timesteps"] == 18 and (run_dir / "checkpoints" / state["model"]).is_file()


def test_eval_jsonl_steps_are_the_tensorboard_steps(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    data = json.loads(json.dumps(SHORT))
    data["train"]["eval_every"] = 500
    run_dir = tmp_path / "run"
    T.train(T.resolve_config(data=data), run_dir, progress=False)
    rows = [json.loads(line) for line in (run_dir / "eval.jsonl").read_text().splitlines()]
    # rollouts end at 384, 768, 1152: the first with >= 500 steps since the last evaluation is 768,
    # then the final evaluation at 1152
    assert [r["step"] for r in rows] == [768, 1152]
    tb_steps = []
    for events in sorted((run_dir / "tb").rglob("events.out.tfevents.*")):
        acc = EventAccumulator(str(events))
        acc.Reload()
        if "eval/open_field/success_rate" in acc.Tags()["scalars"]:
            tb_steps += [e.step for e in acc.Scalars("eval/open_field/success_rate")]
    assert tb_steps == [768, 1152]

"""Policy labels in tables and JSON tell checkpoints of the same file name apart."""

import json
import shutil

import pytest

from agents.plugins import checkpoint_label
from agents.ppo_policy import SHIPPED_DIR
from cabletow_env.cli import main


def test_checkpoint_labels_by_hand():
    assert checkpoint_label("runs/train/open_field/best.zip") == "ppo:open_field/best"
    assert checkpoint_label("runs/train/mixed/final.zip") == "ppo:mixed/final"
    assert checkpoint_label("runs/train/mixed/checkpoints/step_12288.zip") == "ppo:checkpoints/step_12288"
    assert checkpoint_label("agents/checkpoints/cluttered.zip") == "ppo:cluttered"
    assert checkpoint_label("runs/a/best_of_three.zip") == "ppo:best_of_three"  # only the exact run file names


@pytest.fixture
def shipped():
    path = SHIPPED_DIR / "generalist.zip"
    assert path.is_file(), "the shipped generalist checkpoint is missing"
    return path


def test_two_best_zips_get_distinct_labels_in_eval_json(tmp_path, shipped, capsys):
    for run in ("run_a", "run_b"):
        (tmp_path / run).mkdir()
        shutil.copy(shipped, tmp_path / run / "best.zip")
    js = tmp_path / "eval.json"
    specs = [f"ppo:{tmp_path / 'run_a' / 'best.zip'}", f"ppo:{tmp_path / 'run_b' / 'best.zip'}"]
    assert main(["eval", "--policy", *specs, "--scenario", "open_field", "--episodes", "1", "--json", str(js)]) == 0
    data = json.loads(js.read_text())
    assert [s["policy"] for s in data["summary"]] == ["ppo:run_a/best", "ppo:run_b/best"]
    assert "| ppo:run_a/best |" in capsys.readouterr().out


def test_same_label_from_different_files_falls_back_to_the_names_given(tmp_path, shipped):
    for run in ("x", "y"):
        (tmp_path / run).mkdir()
        shutil.copy(shipped, tmp_path / run / "tow.zip")
    js = tmp_path / "eval.json"
    specs = [f"ppo:{tmp_path / 'x' / 'tow.zip'}", f"ppo:{tmp_path / 'y' / 'tow.zip'}", "scripted"]
    assert main(["eval", "--policy", *specs, "--scenario", "open_field", "--episodes", "1", "--json", str(js)]) == 0
    data = json.loads(js.read_text())
    assert [s["policy"] for s in data["summary"]] == [specs[0], specs[1], "scripted"]
    assert data["runs"][1]["episodes"][0]["policy"] == specs[1]


def test_only_the_driver_is_told_it_acts():
    """LabelledPolicy tells the labeller whether its actions are applied (beta 0: never, 1: always)."""
    import numpy as np

    from agents.collect import LabelledPolicy
    from cabletow_env import cabletow_v0
    from cabletow_env.policy import Policy

    class Recorder(Policy):
        def __init__(self):
            self.acting = []

        def set_acting(self, acting):
            self.acting.append(acting)

        def act(self, obs):
            return {a: np.zeros(3, np.float32) for a in obs}

    env = cabletow_v0.parallel_env(scenario="open_field")
    env.reset(seed=0)
    for beta, labeller_acts in ((0.0, False), (1.0, True)):
        actor, expert = Recorder(), Recorder()
        LabelledPolicy(actor, expert, beta).reset(env, seed=3)
        assert expert.acting == [labeller_acts] and actor.acting == [not labeller_acts]


def test_a_labelling_expert_does_not_call_the_learners_lag_a_stall():
    """The last plan moved the load 1 m by now, the load did not move: a stall when the expert drives,
    none when it only labels (the load follows the learner)."""
    from types import SimpleNamespace

    import numpy as np

    from baselines.expert import ExpertPolicy

    pol = ExpertPolicy()
    pol.plan = SimpleNamespace(start_time=0.0, load=np.array([[0.0, 0.0, 0.0]]),
                               sample=lambda tau, arr: np.array([1.0, 0.0, 0.0]))
    pol._plan_load = np.array([0.0, 0.0])
    snap = SimpleNamespace(time=2.0, load=SimpleNamespace(position=np.array([0.0, 0.0])))
    assert pol._stalled(snap)
    pol.set_acting(False)
    assert not pol._stalled(snap)
    pol._reset_state()  # a new episode acts again until told otherwise
    pol.plan, pol._plan_load = SimpleNamespace(start_time=0.0, load=np.array([[0.0, 0.0, 0.0]]),
                                               sample=lambda tau, arr: np.array([1.0, 0.0, 0.0])), np.zeros(2)
    assert pol._stalled(snap)

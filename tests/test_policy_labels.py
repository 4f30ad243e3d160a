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

"""Output paths are checked before an episode starts; videos are streamed, not held in memory."""

import imageio.v2 as imageio
import numpy as np
import pytest

from cabletow_env import cli, evaluation
from cabletow_env.evaluation import make_env, run_episode
from cabletow_env.policy import make_policy


@pytest.fixture
def no_episode(monkeypatch):
    calls = []
    monkeypatch.setattr(evaluation, "run_episode", lambda *a, **k: calls.append(1))
    return calls


def run(argv, capsys):
    code = cli.main(argv)
    return code, capsys.readouterr().err


def test_directory_as_scenario(tmp_path, capsys, no_episode):
    code, err = run(["run", "--policy", "random", "--scenario", str(tmp_path)], capsys)
    assert code == 2 and "is a directory" in err and not no_episode


@pytest.mark.parametrize("flag,name", [("--json", "m.json"), ("--video", "v.gif"), ("--plot", "p.png")])
def test_output_under_a_file_fails_before_the_episode(tmp_path, capsys, no_episode, flag, name):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    code, err = run(["run", "--policy", "random", "--scenario", "open_field", flag, str(blocker / name)], capsys)
    assert code == 2 and f"{flag} path" in err and "cannot create its directory" in err
    assert not no_episode


@pytest.mark.parametrize("flag", ["--json", "--video", "--plot"])
def test_output_that_is_a_directory_fails_before_the_episode(tmp_path, capsys, no_episode, flag):
    d = tmp_path / {"--json": "m.json", "--video": "v.mp4", "--plot": "p.png"}[flag]
    d.mkdir()
    code, err = run(["run", "--policy", "random", "--scenario", "open_field", flag, str(d)], capsys)
    assert code == 2 and "is a directory" in err and not no_episode


def test_wrong_output_suffix(tmp_path, capsys, no_episode):
    code, err = run(["run", "--policy", "random", "--scenario", "open_field", "--video", str(tmp_path / "v.avi")], capsys)
    assert code == 2 and "--video" in err and ".mp4" in err and not no_episode


def test_eval_checks_outputs_first(tmp_path, capsys, monkeypatch):
    calls = []
    monkeypatch.setattr(evaluation, "evaluate", lambda *a, **k: calls.append(1))
    d = tmp_path / "out.json"
    d.mkdir()
    code, err = run(["eval", "--policy", "random", "--scenario", "open_field", "--episodes", "1", "--json", str(d)], capsys)
    assert code == 2 and "is a directory" in err and not calls


def test_run_episode_streams_frames_to_a_sink():
    env = make_env("open_field", render_mode="rgb_array", max_cycles=4)
    seen = []
    res = run_episode(env, make_policy("random"), seed=0, frame_sink=lambda f: seen.append(f.shape))
    env.close()
    assert res.frames == []  # nothing kept
    assert len(seen) == 5  # the reset frame and one per step
    assert len(set(seen)) == 1 and seen[0][2] == 3


def test_cli_video_is_written_frame_by_frame(tmp_path, capsys):
    out = tmp_path / "v.gif"
    code = cli.main(["run", "--policy", "random", "--scenario", "open_field", "--max-cycles", "3",
                     "--video", str(out)])
    assert code == 0
    frames = imageio.mimread(str(out))
    assert len(frames) == 4
    assert np.asarray(frames[0]).ndim == 3

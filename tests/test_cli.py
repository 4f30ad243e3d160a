"""The cabletow command line, end to end on small budgets."""

import json

from cabletow_env.cli import main


def test_scenarios_lists_all(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in ("open_field", "narrow_gap", "diagonal_gap", "cluttered", "scaling_gap", "random"):
        assert name in out


def test_run_writes_video_plot_and_metrics(tmp_path, capsys):
    video, plot, js = tmp_path / "e.gif", tmp_path / "e.png", tmp_path / "m.json"
    rc = main(["run", "--policy", "scripted", "--scenario", "open_field", "--seed", "0", "--max-cycles", "30",
               "--video", str(video), "--plot", str(plot), "--json", str(js)])
    assert rc == 0
    assert video.stat().st_size > 0 and plot.stat().st_size > 0
    m = json.loads(js.read_text())
    assert m["steps"] == 30 and m["end_reason"] == "max_cycles"
    assert "success" in capsys.readouterr().out


def test_eval_writes_json_table_and_bar_plot(tmp_path, capsys):
    js, plot = tmp_path / "eval.json", tmp_path / "bars.png"
    rc = main(["eval", "--policy", "random", "scripted", "--scenario", "open_field", "--episodes", "2",
               "--episodes-for", "random=3", "--seed", "3", "--json", str(js), "--plot", str(plot)])
    assert rc == 0
    data = json.loads(js.read_text())
    assert [s["policy"] for s in data["summary"]] == ["random", "scripted"]
    assert data["summary"][1]["success_rate"] == 1.0  # the scripted tow reaches the open-field goal
    assert [e["seed"] for e in data["runs"][0]["episodes"]] == [3, 4, 5]  # --episodes-for random=3
    assert [e["seed"] for e in data["runs"][1]["episodes"]] == [3, 4]
    out = capsys.readouterr().out
    assert "| policy |" in out and plot.stat().st_size > 0


def test_bad_input_exits_with_message(capsys):
    assert main(["run", "--policy", "nope", "--scenario", "open_field"]) == 2
    assert "unknown policy 'nope'" in capsys.readouterr().err
    assert main(["eval", "--policy", "scripted", "--scenario", "nowhere", "--episodes", "1"]) == 2
    assert "unknown scenario 'nowhere'" in capsys.readouterr().err


def test_bench_env_prints_table(tmp_path, capsys):
    js = tmp_path / "b.json"
    assert main(["bench", "env", "--n", "1", "--steps", "20", "--rounds", "2", "--json", str(js)]) == 0
    rows = json.loads(js.read_text())["rows"]
    assert {(r["n_robots"], r["lidar"]) for r in rows} == {(1, False), (1, True)}
    assert all(r["env_steps_per_s"] > 0 and r["ratio_median"] > 0 for r in rows)


def test_bench_planner_prints_table_targets_and_decentralized(tmp_path, capsys):
    js = tmp_path / "planner.json"
    assert main(["bench", "planner", "--n", "1", "--replans", "2", "--variants", "sequential",
                 "--decentralized-steps", "5", "--json", str(js)]) == 0
    out = capsys.readouterr().out
    assert "sequential" in out and "decentralized planner: 5 solves" in out
    data = json.loads(js.read_text())
    assert data["results"][0]["n"] == 1 and len(data["results"][0]["variants"]["sequential"]["time_s"]) == 2
    assert data["meta"]["decentralized"]["solves"] == 5

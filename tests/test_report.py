"""cabletow report: README result tables are generated from, and checked against, their JSON."""

import json
from pathlib import Path

import pytest

from cabletow_env.report import PAGES, load_jobs, render_readme, table_for

ROOT = Path(__file__).resolve().parents[1]


def _episode(success, t):
    return {"policy": "p", "scenario": "open_field", "n_robots": 3, "load": "nominal", "success": success,
            "time_to_goal_s": t, "collisions": 1, "min_clearance_m": None, "slack_taut_switches": 2,
            "effort_ns": 10.0, "act_time_s_median": 0.001, "end_reason": "success" if success else "max_cycles"}


def test_tables_are_filled_from_json_and_a_drifted_table_is_detected(tmp_path):
    res = tmp_path / "results"
    res.mkdir()
    (res / "demo.json").write_text(json.dumps({"runs": [{"episodes": [_episode(True, 8.0), _episode(False, None)]}]}))
    text = "intro\n<!-- table:demo -->\nold\n<!-- /table:demo -->\nend\n"
    new, missing = render_readme(text, res)
    assert missing == []
    assert "| p | open_field | 3 | 2 | 50% [0%, 100%] | 8.0 [8.0, 8.0] | 1.00 |" in new
    assert new.startswith("intro\n<!-- table:demo -->\n| policy |") and new.endswith("<!-- /table:demo -->\nend\n")
    assert render_readme(new, res)[0] == new  # idempotent
    drifted = new.replace("50% [0%, 100%]", "60% [0%, 100%]")
    assert render_readme(drifted, res)[0] != drifted
    _, missing = render_readme("<!-- table:nope -->\nx\n<!-- /table:nope -->\n", res)
    assert missing == ["nope"]


@pytest.mark.parametrize("page", PAGES)
def test_published_tables_match_their_json(page):
    text = (ROOT / page).read_text()
    new, missing = render_readme(text, ROOT / "docs" / "results")
    assert not missing, f"{page} tables without JSON: {missing}"
    assert new == text, f"a result table in {page} differs from its JSON; run: cabletow report tables"


def test_every_readme_table_is_a_job():
    jobs = load_jobs()
    import re

    names = [n for page in PAGES for n in re.findall(r"<!-- table:([\w.-]+) -->", (ROOT / page).read_text())]
    assert set(names) <= set(jobs), f"tables with no job in configs/results.yaml: {set(names) - set(jobs)}"
    assert len(names) == len(set(names)), "a table is published twice"
    for name in names:
        assert f"docs/results/{name}.json" in " ".join(jobs[name]), f"job {name} must write docs/results/{name}.json"
    assert table_for  # the same renderer the CLI uses


def test_bench_act_json_becomes_a_table_in_milliseconds(tmp_path):
    p = tmp_path / "bench_act.json"
    p.write_text(json.dumps({"benchmark": "act", "rows": [
        {"policy": "ppo:x", "n_robots": 3, "act_us_median": 450.0, "act_us_p90": 900.0, "act_cpu_us_median": 440.0,
         "torch_act_us_median": 1800.0, "speedup_vs_torch": 4.0},
        {"policy": "expert", "n_robots": 12, "act_us_median": 1.25e6, "act_us_p90": 2.0e6, "act_cpu_us_median": 3.0e5}]}))
    lines = table_for(p).splitlines()
    assert lines[2] == "| ppo:x | 3 | 0.45 | 0.90 | 0.44 | 1.80 | 4.0x |"
    assert lines[3] == "| expert | 12 | 1250.00 | 2000.00 | 300.00 | - | - |"


def _report_args(tmp_path, action, pages, jobs=()):
    import argparse

    from cabletow_env.report import add_arguments

    p = argparse.ArgumentParser()
    add_arguments(p)
    cfg = tmp_path / "results.yaml"
    cfg.write_text("jobs:\n  demo: eval --json x.json\n  other: eval --json y.json\n")
    argv = [action, *jobs, "--results", str(tmp_path / "results"), "--config", str(cfg)]
    for page in pages:
        argv += ["--page", str(page)]
    return p.parse_args(argv)


def _two_pages(tmp_path):
    """A drifted page (its table says 'old', its JSON gives a real table) listed before an up-to-date one."""
    res = tmp_path / "results"
    res.mkdir()
    (res / "demo.json").write_text(json.dumps({"runs": [{"episodes": [_episode(True, 8.0)]}]}))
    drifted = tmp_path / "drifted.md"
    drifted.write_text("<!-- table:demo -->\nold\n<!-- /table:demo -->\n")
    fine = tmp_path / "fine.md"
    fine.write_text("no tables here\n")
    return drifted, fine


def test_report_check_exits_1_when_any_page_drifted_not_only_the_last(tmp_path):
    """check over [drifted, fine]: the drifted page's status 1 must survive the fine page's 0 (the worst status,
    max(1, 0) = 1, not the last page's); and a drifted page alone gives 1, an up-to-date one 0."""
    from cabletow_env.report import run

    drifted, fine = _two_pages(tmp_path)
    assert run(_report_args(tmp_path, "check", [drifted, fine])) == 1
    assert run(_report_args(tmp_path, "check", [fine, drifted])) == 1
    assert run(_report_args(tmp_path, "check", [drifted])) == 1
    assert run(_report_args(tmp_path, "check", [fine])) == 0
    assert drifted.read_text() == "<!-- table:demo -->\nold\n<!-- /table:demo -->\n"  # check never rewrites


def test_report_run_stops_at_the_first_failing_job_with_its_exit_code(tmp_path, monkeypatch):
    """Jobs demo then other; demo's command exits 3: run returns 3, never starts other and fills no table."""
    import cabletow_env.cli as cli
    from cabletow_env.report import run

    drifted, _ = _two_pages(tmp_path)
    calls = []

    def fake_main(argv):
        calls.append(list(argv))
        return 3

    monkeypatch.setattr(cli, "main", fake_main)
    assert run(_report_args(tmp_path, "run", [drifted])) == 3
    assert calls == [["eval", "--json", "x.json"]]
    assert "old" in drifted.read_text()


def test_a_table_whose_job_name_has_a_dot_is_filled(tmp_path):
    """Job names may hold dots (configs/results.yaml keys such as 'expert.v2'): the block
    <!-- table:expert.v2 --> is filled from results/expert.v2.json like any other."""
    res = tmp_path / "results"
    res.mkdir()
    (res / "expert.v2.json").write_text(json.dumps({"runs": [{"episodes": [_episode(True, 8.0), _episode(False, None)]}]}))
    new, missing = render_readme("<!-- table:expert.v2 -->\nold\n<!-- /table:expert.v2 -->\n", res)
    assert missing == []
    assert "| p | open_field | 3 | 2 | 50% [0%, 100%] | 8.0 [8.0, 8.0] | 1.00 |" in new and "old" not in new


@pytest.mark.parametrize("text, match", [
    ("jobs: {}\n", "expected a mapping 'jobs: {name: \"cabletow arguments\"}'"),
    ("jobs:\n  demo: [eval, --json, x.json]\n", "job 'demo' must be a command line string"),
    ("jobs:\n  demo: '  '\n", "job 'demo' must be a command line string"),
])
def test_a_results_yaml_without_jobs_or_with_a_non_string_job_is_refused(tmp_path, text, match):
    from cabletow_env.config import ConfigError

    cfg = tmp_path / "results.yaml"
    cfg.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_jobs(cfg)


def test_report_refuses_unknown_jobs_and_missing_pages_with_status_2(tmp_path, monkeypatch, capsys):
    """'run nope' names the unknown job and runs nothing (status 2); 'check' of a page that does not exist is 2."""
    import cabletow_env.cli as cli
    from cabletow_env.report import run

    monkeypatch.setattr(cli, "main", lambda argv: pytest.fail(f"ran {argv}"))
    assert run(_report_args(tmp_path, "run", [], jobs=["nope"])) == 2
    assert "unknown job(s) nope" in capsys.readouterr().err
    assert run(_report_args(tmp_path, "check", [tmp_path / "absent.md"])) == 2


def test_a_table_whose_json_is_missing_is_left_as_it_is(tmp_path):
    """No results/nope.json: the block keeps its old body (and the text around it), and is reported missing."""
    text = "a\n<!-- table:nope -->\nkept\n<!-- /table:nope -->\nb\n"
    assert render_readme(text, tmp_path) == (text, ["nope"])


def test_a_table_is_recomputed_from_the_episodes_not_a_stored_summary(tmp_path):
    """A JSON whose stored summary claims success 1.0 but whose episodes are one success and one failure: the
    table shows 1 of 2 = 50%, the episodes' number, not the stale summary's."""
    p = tmp_path / "demo.json"
    from cabletow_env.evaluation import summarize

    eps = [_episode(True, 8.0), _episode(False, None)]
    stale = {**summarize(eps), "success_rate": 1.0}  # the layout of a summary, with a success rate the episodes deny
    p.write_text(json.dumps({"runs": [{"summary": stale, "episodes": eps}]}))
    assert "| p | open_field | 3 | 2 | 50% [0%, 100%] |" in table_for(p)


def test_a_json_without_runs_is_not_an_evaluation_result(tmp_path):
    from cabletow_env.config import ConfigError

    for data in ({"runs": []}, {"episodes": []}):
        p = tmp_path / "x.json"
        p.write_text(json.dumps(data))
        with pytest.raises(ConfigError, match="not an evaluation result \\(no 'runs' list\\)"):
            table_for(p)

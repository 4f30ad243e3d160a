"""cabletow curve (agents.learning_curve.run): points from eval files and a PPO run's eval.jsonl."""

from __future__ import annotations

import argparse
import json

import numpy as np

from agents.learning_curve import _mean_success, add_arguments, point_from_eval, run


def _eval_file(path, successes):
    runs = [{"summary": {"scenario": sc, "success_rate": sum(v) / len(v)},
             "episodes": [{"scenario": sc, "seed": k, "success": s} for k, s in enumerate(v)]}
            for sc, v in successes.items()]
    path.write_text(json.dumps({"runs": runs}))
    return path


def _args(argv):
    p = argparse.ArgumentParser()
    add_arguments(p)
    return p.parse_args(argv)


def test_a_point_pools_the_episodes_of_every_scene(tmp_path):
    f = _eval_file(tmp_path / "e.json", {"open_field": [True, False], "narrow_gap": [True, True]})
    pt = point_from_eval(f, "bc", "BC", 100)
    assert pt["env_steps"] == 100 and sorted(pt["scenarios"]) == ["narrow_gap", "open_field"]
    mean, ci = _mean_success(pt)
    assert mean == 0.75 and ci[0] <= 0.75 <= ci[1]


def test_curve_from_points_and_a_ppo_run(tmp_path):
    f = _eval_file(tmp_path / "e.json", {"open_field": [True, True]})
    log = tmp_path / "eval.jsonl"
    log.write_text(json.dumps({"step": 300, "open_field": {"success_rate": 0.5}}) + "\n")
    out = tmp_path / "curve.png"
    assert run(_args(["--point", f"bc:BC:100:{f}", "--ppo-eval", str(log), "--ppo-offset", "100",
                      "--n-robots", "3", "--out", str(out), "--json", str(tmp_path / "c.json")])) == 0
    pts = json.loads((tmp_path / "c.json").read_text())
    assert [(p["phase"], p["env_steps"]) for p in pts] == [("bc", 100), ("ppo", 200)]  # 100 + 300 / 3
    assert out.stat().st_size > 0
    assert run(_args(["--point", "bc:BC:x:nope.json", "--out", str(out)])) == 2


def test_curve_from_two_successive_ppo_runs(tmp_path, capsys):
    """Run 2 started from run 1's checkpoint: its env steps count from run 1's end (given as its offset)."""
    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    a.write_text(json.dumps({"step": 600, "open_field": {"success_rate": 0.5}}) + "\n")
    b.write_text(json.dumps({"step": 300, "open_field": {"success_rate": 1.0}}) + "\n")
    out = tmp_path / "curve.png"
    assert run(_args(["--ppo-eval", str(a), "--ppo-offset", "100", "--ppo-eval", str(b), "--ppo-offset", "300",
                      "--n-robots", "3", "--out", str(out), "--json", str(tmp_path / "c.json")])) == 0
    pts = json.loads((tmp_path / "c.json").read_text())
    assert [p["env_steps"] for p in pts] == [300, 400]  # 100 + 600 / 3 and 300 + 300 / 3
    assert run(_args(["--ppo-eval", str(a), "--ppo-eval", str(b), "--ppo-offset", "1", "--out", str(out)])) == 2
    assert "2 --ppo-eval files but 1 --ppo-offset values" in capsys.readouterr().err


def test_the_curve_runs_in_env_step_order_with_the_phase_boundaries_between_the_phases(tmp_path, monkeypatch):
    """Points given out of order (PPO at 10000, BC at 5000, DAgger at 9000 env steps) are drawn in step order:
    the line's x is 5000, 9000, 10000 with y 0.2, 0.6, 0.9, and a boundary sits at the geometric mean of the
    steps on either side of each phase change (the x axis is logarithmic): sqrt(5000 * 9000) = 6708.2 and
    sqrt(9000 * 10000) = 9486.8."""
    from matplotlib.figure import Figure

    from agents.learning_curve import plot_learning_curve

    figs = []
    real = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: (figs.append(self), real(self, *a, **k))[1])

    def pt(phase, steps, rate):
        return {"phase": phase, "label": phase, "env_steps": steps, "scenarios": {"a": {"success_rate": rate}},
                "episodes": []}

    plot_learning_curve([pt("ppo", 10000, 0.9), pt("bc", 5000, 0.2), pt("dagger", 9000, 0.6)], tmp_path / "c.png")
    ax = figs[0].axes[0]
    curve = [ln for ln in ax.lines if ln.get_linestyle() == "-"]
    assert len(curve) == 1
    np.testing.assert_allclose(curve[0].get_xdata(), [5000, 9000, 10000])
    np.testing.assert_allclose(curve[0].get_ydata(), [0.2, 0.6, 0.9])
    bounds = sorted(float(ln.get_xdata()[0]) for ln in ax.lines if ln.get_linestyle() == ":")
    np.testing.assert_allclose(bounds, [6708.2039, 9486.833], rtol=1e-6)


def test_the_contact_panel_draws_the_mean_contact_events_of_every_episode(tmp_path, monkeypatch):
    """Two eval files: the first's episodes had 0, 2, 4 and 6 contact events (mean 3.0, over all four, also
    those without a contact), the second's 1 and 0 (mean 0.5). The second panel's line is (100, 3.0), (400,
    0.5); a PPO run's own evaluation (no episodes) gets no contact point, and without any episode's contacts
    there is no second panel."""
    from matplotlib.figure import Figure

    from agents.learning_curve import _mean_contacts, plot_learning_curve

    def eval_file(path, contacts):
        eps = [{"scenario": "a", "seed": k, "success": True, "collisions": c} for k, c in enumerate(contacts)]
        path.write_text(json.dumps({"runs": [{"summary": {"scenario": "a", "success_rate": 1.0}, "episodes": eps}]}))
        return path

    first = point_from_eval(eval_file(tmp_path / "a.json", [0, 2, 4, 6]), "bc", "BC", 100)
    second = point_from_eval(eval_file(tmp_path / "b.json", [1, 0]), "ppo", "late", 400)
    mean, (lo, hi) = _mean_contacts(first)
    assert mean == 3.0 and 0.0 <= lo <= 3.0 <= hi <= 6.0
    run_eval = {"phase": "ppo", "label": "run", "env_steps": 200, "scenarios": {"a": {"success_rate": 0.5}},
                "episodes": []}
    assert _mean_contacts(run_eval) is None
    figs = []
    real = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: (figs.append(self), real(self, *a, **k))[1])
    plot_learning_curve([second, run_eval, first], tmp_path / "c.png")
    assert len(figs[0].axes) == 2
    line = [ln for ln in figs[0].axes[1].lines if ln.get_linestyle() == "-"]
    assert len(line) == 1
    np.testing.assert_allclose(line[0].get_xdata(), [100, 400])
    np.testing.assert_allclose(line[0].get_ydata(), [3.0, 0.5])
    plot_learning_curve([run_eval], tmp_path / "d.png")
    assert len(figs[1].axes) == 1

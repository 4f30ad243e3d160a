"""The optional VMAS comparison of ``cabletow bench env --batch``: the switch, its error and the join of rows."""

import argparse
import json
import sys

import pytest

from cabletow_env import bench


def test_vmas_switch_without_vmas(monkeypatch):
    monkeypatch.setitem(sys.modules, "vmas", None)  # import vmas -> ImportError
    assert bench.vmas_available("off") is False
    assert bench.vmas_available("auto") is False
    with pytest.raises(ValueError, match=r"--vmas on needs VMAS.*pip install 'cabletow\[vmas\]'"):
        bench.vmas_available("on")


def test_vmas_rows_join_the_batched_rows(monkeypatch, tmp_path, capsys):
    # a stand-in VMAS at 1000 world-steps/s per world in the batch: each row's vs_vmas is its own rate / (1000 B)
    monkeypatch.setattr(bench, "vmas_available", lambda mode: True)
    monkeypatch.setattr(bench, "bench_vmas", lambda B, n, steps, rounds: 1000.0 * B)
    out = tmp_path / "b.json"
    args = argparse.Namespace(n=[1], lidar="off", batch=[1, 2], scenario="open_field", steps=8, rounds=1,
                              json=str(out), vmas="auto")
    assert bench.run_batched(args) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [r["batch"] for r in rows] == [1, 2]
    for r in rows:
        assert r["vmas_world_steps_per_s"] == 1000.0 * r["batch"]
        assert r["vs_vmas"] == pytest.approx(r["world_steps_per_s"] / (1000.0 * r["batch"]))
    assert "cabletow / VMAS" in capsys.readouterr().out


def test_vmas_on_without_vmas_is_a_clear_cli_error(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "vmas", None)
    args = argparse.Namespace(n=[1], lidar="off", batch=[1], scenario="open_field", steps=8, rounds=1,
                              json=None, vmas="on")
    assert bench.run_batched(args) == 2
    assert "pip install 'cabletow[vmas]'" in capsys.readouterr().out

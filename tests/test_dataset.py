"""The episode dataset (agents.dataset, agents.collect): schema round trip, resume, bad files."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from agents.collect import collect
from agents.dataset import (FORMAT, DatasetError, EpisodeBuffer, EpisodeReader, EpisodeWriter, TransitionDataset,
                            load_transitions, unit_key)
from baselines.scripted import ScriptedPolicy
from cabletow_env import cabletow_v0
from cabletow_env.policy import Policy

CYCLES = 40


def _collect(path, episodes=2, **kw):
    kw.setdefault("max_cycles", CYCLES)
    return collect("scripted", ["open_field"], path, episodes, seed=5, progress=False, **kw)


def test_round_trip_replays_to_the_same_episode(tmp_path):
    """Stored actions, replayed in a fresh env from the stored seed, give back every stored observation,
    reward, flag and cable readout: the file holds the episode, not an approximation of it."""
    path = tmp_path / "d.h5"
    stats = _collect(path, episodes=2)
    assert stats["recorded"] == 2 and stats["steps"] == 2 * CYCLES
    with EpisodeReader(path) as r:
        assert r.total_episodes == 2 and r.total_steps == 2 * CYCLES
        assert r.header["obs_dim"] == 98 and r.header["waypoints"]["k"] == 4
        eps = list(r.episodes())
        seeds = [ep.attrs["seed"] for ep in eps]
        assert seeds == [5, 6]
        for ep in eps:
            a = ep.attrs
            assert a["unit"] == unit_key("open_field", 3, "nominal", a["seed"])
            assert a["policy"] == "scripted" and a["n_robots"] == 3 and a["load"] == "nominal"
            assert a["scenario_spec"]["goal"] == [6.0, 0.0] and a["fingerprint_hash"] == r.header["fingerprint_hash"]
            assert a["metrics"]["steps"] == CYCLES and a["metrics"]["end_reason"] == "max_cycles"
            obs, act = ep["observations"], ep["actions"]
            assert obs.shape == (CYCLES + 1, 3, 98) and act.shape == (CYCLES, 3, 3)
            assert ep["features/waypoints"].shape == (CYCLES + 1, 3, 8)
            assert ep["state"].shape == (CYCLES + 1, 7 + 11 * 3 + 3)
            env = cabletow_v0.parallel_env(scenario="open_field", max_cycles=CYCLES)
            o, info = env.reset(seed=a["seed"])
            np.testing.assert_array_equal(obs[0], np.stack([o[f"robot_{i}"] for i in range(3)]))
            for t in range(CYCLES):
                o, rew, term, trunc, info = env.step({f"robot_{i}": act[t, i] for i in range(3)})
                np.testing.assert_array_equal(obs[t + 1], np.stack([o[f"robot_{i}"] for i in range(3)]))
                assert ep["rewards"][t] == np.float32(rew["robot_0"])
                assert ep["terminations"][t] == term["robot_0"] and ep["truncations"][t] == trunc["robot_0"]
                np.testing.assert_allclose(ep["infos/tension"][t + 1], [info[f"robot_{i}"]["tension"] for i in range(3)],
                                           rtol=1e-6)
                assert list(ep["infos/taut"][t + 1]) == [info[f"robot_{i}"]["taut"] for i in range(3)]
            assert ep["truncations"][-1] and not ep["truncations"][:-1].any()
            np.testing.assert_allclose(ep["rewards"].astype(float).sum(), a["metrics"]["total_reward"], rtol=1e-5)


def test_loader_rows_and_discounted_returns(tmp_path):
    path = tmp_path / "d.h5"
    _collect(path, episodes=2)
    d = load_transitions(path)
    # one row per (step, robot): 2 episodes x 40 steps x 3 robots; env observation (98) + 4 waypoints (8)
    assert d["obs"].shape == (240, 106) and d["actions"].shape == (240, 3)
    with EpisodeReader(path) as r:
        ep = next(r.episodes())
        rew = ep["rewards"].astype(float)
        np.testing.assert_allclose(d["obs"][:3, :98], ep["observations"][0])
        np.testing.assert_allclose(d["obs"][:3, 98:], ep["features/waypoints"][0])
        np.testing.assert_allclose(d["actions"][3:6], ep["actions"][1])
    # the return to go at the last step is its reward; one step before, r_{T-2} + 0.99 r_{T-1}
    np.testing.assert_allclose(d["returns"][117], rew[-1], rtol=1e-5)
    np.testing.assert_allclose(d["returns"][114], rew[-2] + 0.99 * rew[-1], rtol=1e-5)
    assert len(TransitionDataset(path)) == 240
    assert load_transitions(path, with_waypoints=False)["obs"].shape == (240, 98)


def test_rerun_skips_recorded_units_and_appends_new_ones(tmp_path):
    path = tmp_path / "d.h5"
    _collect(path, episodes=2)
    again = _collect(path, episodes=3)
    assert again["skipped"] == 2 and again["recorded"] == 1
    with EpisodeReader(path) as r:
        assert sorted(ep.attrs["seed"] for ep in r.episodes()) == [5, 6, 7]


class _DiesInThirdEpisode(Policy):
    """Scripted, but raises KeyboardInterrupt (as Ctrl-C would) in the middle of its third episode."""

    name = "scripted"

    def __init__(self):
        self.inner, self.episodes = ScriptedPolicy(), 0

    def reset(self, env, seed=None):
        super().reset(env, seed)
        self.inner.reset(env, seed)
        self.episodes += 1
        self.t = 0

    def act(self, obs):
        self.t += 1
        if self.episodes == 3 and self.t == 10:
            raise KeyboardInterrupt
        return self.inner.act(obs)


def test_interrupted_collection_loses_only_the_episode_in_progress(tmp_path):
    path = tmp_path / "d.h5"
    with pytest.raises(KeyboardInterrupt):
        collect(_DiesInThirdEpisode(), ["open_field"], path, 4, seed=0, max_cycles=CYCLES, progress=False)
    with EpisodeReader(path) as r:
        assert [ep.attrs["seed"] for ep in r.episodes()] == [0, 1]
    stats = collect("scripted", ["open_field"], path, 4, seed=0, max_cycles=CYCLES, progress=False)
    assert stats["skipped"] == 2 and stats["recorded"] == 2
    with EpisodeReader(path) as r:
        units = [ep.attrs["unit"] for ep in r.episodes()]
    assert len(units) == len(set(units)) == 4


def test_sigterm_stops_after_a_whole_episode_and_resume_completes(tmp_path):
    path = tmp_path / "d.h5"
    cmd = [sys.executable, "-m", "cabletow_env.cli", "collect", "--policy", "scripted", "--scenario", "open_field",
           "--episodes", "50", "--seed", "0", "--out", str(path), "--no-progress", "--max-cycles", "60"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline and not path.exists():
        time.sleep(0.2)
    time.sleep(3.0)  # let it record a few episodes
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "rerun the same command to resume" in err
    with EpisodeReader(path) as r:
        k = r.total_episodes
        assert 0 < k < 50
        assert sorted(ep.attrs["seed"] for ep in r.episodes()) == list(range(k))
    stats = collect("scripted", ["open_field"], path, k + 1, seed=0, max_cycles=60, progress=False)
    assert stats["recorded"] == 1 and stats["skipped"] == k


def test_an_incomplete_episode_group_is_skipped_and_removed(tmp_path):
    path = tmp_path / "d.h5"
    _collect(path, episodes=1)
    with h5py.File(path, "a") as f:  # what a collector killed during a write leaves behind
        g = f.create_group("episode_1")
        g.create_dataset("actions", data=np.zeros((3, 3, 3)))
    with EpisodeReader(path) as r:
        assert r.total_episodes == 1 and len(list(r.episodes())) == 1
    _collect(path, episodes=2)
    with h5py.File(path, "r") as f:
        # the half-written group is gone; the new episode took its place, whole
        assert sorted(f) == ["episode_0", "episode_1"] and all(f[k].attrs["complete"] for k in f)
        assert f["episode_1"].attrs["seed"] == 6 and f["episode_1/actions"].shape == (CYCLES, 3, 3)


def test_bad_files_give_clear_errors(tmp_path):
    with pytest.raises(DatasetError, match="not found"):
        EpisodeReader(tmp_path / "missing.h5")
    (tmp_path / "text.h5").write_text("hello")
    with pytest.raises(DatasetError, match="not a readable HDF5"):
        EpisodeReader(tmp_path / "text.h5")
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f.attrs["format"] = "minari"
    with pytest.raises(DatasetError, match=f"not a cabletow episode file.*{FORMAT}"):
        EpisodeReader(tmp_path / "other.h5")
    with pytest.raises(DatasetError, match="is a directory"):
        EpisodeReader(tmp_path)
    good = tmp_path / "good.h5"
    _collect(good, episodes=1)
    data = good.read_bytes()
    (tmp_path / "truncated.h5").write_bytes(data[: len(data) // 2])
    with pytest.raises(DatasetError, match="not a readable HDF5|lacks|rows"):
        with EpisodeReader(tmp_path / "truncated.h5") as r:
            list(r.episodes())
    with h5py.File(good, "a") as f:  # an episode without its rewards: wrong schema
        del f["episode_0/rewards"]
    with pytest.raises(DatasetError, match="episode_0 lacks rewards"):
        load_transitions(good)


def test_another_observation_layout_is_refused_when_appending(tmp_path):
    path = tmp_path / "d.h5"
    _collect(path, episodes=1)
    with pytest.raises(DatasetError, match="other settings.*fingerprint"):
        _collect(path, episodes=2, lidar=False)
    with EpisodeReader(path) as r:
        header = r.header
    with pytest.raises(DatasetError, match="needs T >= 1"):
        EpisodeWriter(path, header).append(EpisodeBuffer(), {"unit": "x"})
    with pytest.raises(DatasetError, match="different sizes"):
        other = tmp_path / "nolidar.h5"
        _collect(other, episodes=1, lidar=False)
        load_transitions([path, other])
    assert os.path.getsize(path) > 0


def test_successful_only_keeps_failed_dagger_episodes(tmp_path):
    """40 steps never reach the goal: both files hold failures.  Plain demonstrations that failed are
    dropped; the DAgger-labelled ones are the learner's mistakes with the expert's answers, so they stay."""
    plain, dagger = tmp_path / "plain.h5", tmp_path / "dagger.h5"
    _collect(plain, episodes=2)
    collect("random", ["open_field"], dagger, 1, seed=5, max_cycles=CYCLES, progress=False, label_with="scripted")
    n = 3  # the scenario's team
    with pytest.raises(DatasetError, match="no successful episodes"):
        load_transitions([plain], successful_only=True)
    got = load_transitions([plain, dagger], successful_only=True)
    assert len(got["obs"]) == CYCLES * n and got["env_steps"] == CYCLES  # only the labelled episode
    with EpisodeReader(dagger) as r:
        ep = next(r.episodes())
        np.testing.assert_array_equal(got["actions"], ep["expert_actions"].reshape(-1, 3))
        assert not np.array_equal(ep["expert_actions"], ep["actions"])  # the labels, not what random did
    assert len(load_transitions([plain, dagger])["obs"]) == 3 * CYCLES * n


def test_a_tagged_sweep_records_the_same_seeds_again_under_its_own_units(tmp_path):
    """DAgger rounds replay the same scenes and seeds: the tag is part of each unit key
    ("open_field|n=3|load=nominal|seed=5|round=1"), so round 1 is recorded beside round 0 instead of being
    skipped as already there; rerunning round 1 then skips it."""
    path = tmp_path / "d.h5"
    assert _collect(path, episodes=1, max_cycles=10, tag="round=0")["recorded"] == 1
    again = _collect(path, episodes=1, max_cycles=10, tag="round=1")
    assert again["recorded"] == 1 and again["skipped"] == 0
    assert _collect(path, episodes=1, max_cycles=10, tag="round=1")["skipped"] == 1
    with EpisodeReader(path) as r:
        assert [ep.attrs["unit"] for ep in r.episodes()] == ["open_field|n=3|load=nominal|seed=5|round=0",
                                                              "open_field|n=3|load=nominal|seed=5|round=1"]


class _Overdriven(Policy):
    """Asks every robot for (2, -3, 0.5): beyond the action box in x and y."""

    name = "overdriven"

    def act(self, obs):
        return {a: np.array([2.0, -3.0, 0.5], np.float32) for a in obs}


def test_stored_actions_are_the_clipped_actions_the_env_applied(tmp_path):
    """The env clips each action to [-1, 1]; the file stores what was applied, (1, -1, 0.5), so a replay or a
    clone trained on it sees the commands that moved the robots, not the out-of-range request."""
    path = tmp_path / "d.h5"
    collect(_Overdriven(), ["open_field"], path, 1, seed=0, max_cycles=5, progress=False)
    with EpisodeReader(path) as r:
        act = next(r.episodes())["actions"]
    np.testing.assert_array_equal(act, np.tile([1.0, -1.0, 0.5], (5, 3, 1)).astype(np.float32))


def test_rows_of_another_width_than_the_policy_takes_are_refused(tmp_path):
    """A file of the default observation (98 values) plus 4 waypoints (8): rows of 106 values; a policy taking
    107 or 105 must be refused with both numbers, one taking 106 loads the 10 steps x 3 robots."""
    path = tmp_path / "d.h5"
    _collect(path, episodes=1, max_cycles=10)
    for want in (107, 105):
        with pytest.raises(DatasetError, match=f"observations have 106 values per agent, the policy takes {want}"):
            load_transitions(path, expected_obs_dim=want)
    assert load_transitions(path, expected_obs_dim=106)["obs"].shape == (30, 106)


def test_a_recorder_called_without_infos_reads_each_cables_tension_and_taut_flag_from_the_state():
    """The observer contract lets a caller omit ``infos``; the recorder then reads cable i's tension and taut
    flag from ``state()`` (entries 7 + 7 n + 4 i + 2 and + 3: tension / 200 N and the flag).  On a scripted
    tow whose cables pull 0-14 N, the rows without infos equal the rows with them (float32 of x / 200 x 200)."""
    from agents.collect import EpisodeRecorder

    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=3, max_cycles=60)
    obs, infos = env.reset(seed=3)
    pol = ScriptedPolicy()
    pol.reset(env, seed=3)
    with_infos, without = EpisodeRecorder(), EpisodeRecorder()
    with_infos(env, obs, infos=infos)
    without(env, obs)
    pulled = 0.0
    for _ in range(40):
        act = pol.act(obs)
        obs, rew, term, trunc, infos = env.step(act)
        with_infos(env, obs, act, rew, term, trunc, infos)
        without(env, obs, act, rew, term, trunc)
        pulled = max(pulled, max(infos[a]["tension"] for a in infos))
    assert pulled > 1.0  # the cables did pull, so a wrong slice or scale shows
    np.testing.assert_allclose(np.array(without.buf.tension), np.array(with_infos.buf.tension), rtol=1e-5, atol=1e-4)
    np.testing.assert_array_equal(np.array(without.buf.taut), np.array(with_infos.buf.taut))
    assert np.array(without.buf.taut).any()


@pytest.mark.parametrize("extra", [1, -1])
def test_an_array_with_more_or_fewer_rows_than_the_episode_has_steps_is_refused(tmp_path, extra):
    """An episode of T steps has T rewards; one with T + 1 (or T - 1) is named with both counts."""
    path = tmp_path / "d.h5"
    _collect(path, episodes=1)
    with h5py.File(path, "a") as f:
        T = f["episode_0/actions"].shape[0]
        r = f["episode_0/rewards"][()]
        del f["episode_0/rewards"]
        f["episode_0/rewards"] = np.concatenate([r, r[:1]]) if extra > 0 else r[:-1]
    with pytest.raises(DatasetError, match=f"episode_0/rewards has {T + extra} rows, expected {T}"):
        load_transitions(path)

"""Seeded fuzzing: malformed actions, scenarios and CLI arguments (a few seconds; counts in docs/hardening.md).

Every input here is invalid by construction.  Each must be refused with a ``ValueError`` (``ConfigError``
is one) carrying a message, or, for the CLI, exit code 2 with a message (argparse's own usage errors
exit 2 too); anything else is a traceback.  Accepting one is a failure, and after a refused action the
env's state and step count must be exactly as before.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from cabletow_env import cabletow_v0, cli, evaluation

SEED = 20261215
N_ACTIONS, N_SCENARIOS, N_CLI = 160, 90, 40

JUNK = [None, "abc", "1.0", b"x", True, [], {}, float("nan"), float("inf"), -float("inf"), 1j, object()]


def _bad_action(rng: np.random.Generator):
    """An action that is not 3 finite real numbers."""
    kind = int(rng.integers(11))
    if kind == 0:
        a = rng.uniform(-1, 1, 3)
        a[rng.integers(3)] = [np.nan, np.inf, -np.inf][rng.integers(3)]
        return a
    if kind == 1:
        shape = [(0,), (1,), (2,), (4,), (3, 1), (1, 3), (3, 3), ()][rng.integers(8)]
        return rng.uniform(-1, 1, shape)
    if kind == 2:
        return rng.uniform(-1, 1, 3) + 1j * rng.uniform(0.1, 1, 3)
    if kind == 3:
        return [str(x) for x in rng.uniform(-1, 1, 3)]
    if kind == 4:
        return rng.uniform(-1, 1, 3) > 0
    if kind == 5:
        return np.ma.masked_array(rng.uniform(-1, 1, 3), mask=[True, False, False])
    if kind == 6:
        return None
    if kind == 7:
        return [[0.0, 0.0], [0.0]][: 1 + int(rng.integers(2))] + [[1.0]]
    if kind == 8:
        return np.array([0.0, 0.0, 0.0], dtype=object)
    if kind == 9:
        a = [0.0, 0.0, 0.0]
        a[rng.integers(3)] = JUNK[rng.integers(len(JUNK))] if rng.random() < 0.5 else "0.5"
        if all(isinstance(x, float) and math.isfinite(x) for x in a):
            a[0] = None
        return a
    return ["sagittal", "0 0 0", "nan"][rng.integers(3)]


def _bad_joint(rng: np.random.Generator, agents: list[str]):
    """A joint action that is malformed as a whole (wrong container, wrong agents) or in one agent."""
    kind = int(rng.integers(6))
    good = {a: np.zeros(3, dtype=np.float32) for a in agents}
    if kind == 0:
        return [np.zeros(3)] * len(agents)
    if kind == 1:
        del good[agents[rng.integers(len(agents))]]
        return good
    if kind == 2:
        good[f"robot_{len(agents) + int(rng.integers(5))}"] = np.zeros(3)
        return good
    if kind == 3:
        return JUNK[rng.integers(len(JUNK))]
    good[agents[rng.integers(len(agents))]] = _bad_action(rng)
    return good


def test_fuzz_actions():
    rng = np.random.default_rng(SEED)
    env = cabletow_v0.parallel_env(scenario="cluttered")
    env.reset(seed=0)
    aec = cabletow_v0.env(scenario="open_field")
    aec.reset(seed=0)
    counts = {"refused": 0, "traceback": 0, "accepted": 0, "state_changed": 0}
    for k in range(N_ACTIONS):
        target = "aec" if k % 4 == 3 else "parallel"
        before = (env.state().copy(), env.episode_metrics()["steps"]) if target == "parallel" else \
                 (aec.state().copy(), aec.unwrapped.episode_metrics()["steps"], aec.agent_selection)
        try:
            if target == "parallel":
                env.step(_bad_joint(rng, env.agents))
            else:
                aec.step(_bad_action(rng))
            counts["accepted"] += 1
        except ValueError as e:
            counts["refused" if str(e) else "traceback"] += 1
        except Exception:  # noqa: BLE001 - the count is the point
            counts["traceback"] += 1
        after = (env.state(), env.episode_metrics()["steps"]) if target == "parallel" else \
                (aec.state(), aec.unwrapped.episode_metrics()["steps"], aec.agent_selection)
        if not (np.array_equal(before[0], after[0]) and before[1:] == after[1:]):
            counts["state_changed"] += 1
        if k % 10 == 0:  # valid steps in between: the envs keep working after refusals
            env.step({a: np.zeros(3, dtype=np.float32) for a in env.agents})
            aec.step(np.zeros(3, dtype=np.float32))
    print("actions", counts)
    assert counts == {"refused": N_ACTIONS, "traceback": 0, "accepted": 0, "state_changed": 0}


BASE = {"name": "f", "bounds": [-3, -3, 8, 3], "start": {"x": 0, "y": 0, "theta": 0}, "goal": {"x": 6, "y": 0},
        "obstacles": [{"box": {"center": [3, 1.8], "size": [0.5, 0.5]}}]}


def _bad_scenario(rng: np.random.Generator) -> dict:
    s = copy.deepcopy(BASE)
    kind = int(rng.integers(14))
    junk = JUNK[rng.integers(len(JUNK))]
    if kind == 0:
        del s[["name", "bounds", "start", "goal"][rng.integers(4)]]
    elif kind == 1:
        s["bounds"] = [junk, [0, 0, 1], [1, 1, 0, 0], [-3, -3, 8, float("nan")], "0 0 1 1"][rng.integers(5)]
    elif kind == 2:
        s["start"] = [junk, {"x": float("nan")}, {"x": 50}, {"z": 1}][rng.integers(4)]
        if s["start"] is None or s["start"] == {} or s["start"] == []:
            s["start"] = "here"
    elif kind == 3:
        s["goal"] = [{"x": 6}, {"x": 60, "y": 0}, {"x": 3, "y": 1.8}, {"x": 6, "y": 0, "tolerance": -1},
                     {"x": "6", "y": 0}, "goal"][rng.integers(6)]
    elif kind == 4:
        s["n_robots"] = [0, -1, 13, 2.5, "3", True, None][rng.integers(7)]
    elif kind == 5:
        s["max_cycles"] = [0, -5, 1.5, "100", None][rng.integers(5)]
    elif kind == 6:
        s["obstacles"] = [[{"circle": 1}], [{"box": {"center": [1], "size": [1, 1]}}], [{"polygon": [[0, 0], [1, 1]]}],
                          [{"polygon": [[4, 0], [5, 0], [4, 1], [5, 1]]}], [{"box": {"center": [30, 0], "size": [1, 1]}}],
                          [{"box": {"center": [3, 2], "size": [-1, 1]}}], [junk if junk else 0]][rng.integers(7)]
    elif kind == 7:
        s["colour"] = "red"
    elif kind == 8:
        s["overrides"] = [{"reward": {"progress": float("nan")}}, {"physics": {"cabel": {}}}, {"lidar": {"rays": "many"}},
                          {"termination": {"max_speed": float("inf")}}, "fast"][rng.integers(5)]
    elif kind == 9:
        s["start_noise"] = [{"xy": -1}, {"xy": 5.0}, {"cable": [0.9]}, {"cable": [1.2, 1.3]}, {"spin": 1}][rng.integers(5)]
    elif kind == 10:
        # a wall across the world (x 3.8..4.2) with no gap: the goal cannot be reached
        s["obstacles"] = [{"box": {"center": [4, 0], "size": [0.4, 6]}}]
    elif kind == 11:
        s["random"] = [{"n_obstacles": [1, 2], "bogus": 1}, "yes"][rng.integers(2)]
    elif kind == 12:
        s["load"] = [1, None, ["heavy"]][rng.integers(3)]
    else:
        pent = [[4 + math.cos(4 * math.pi * j / 5), math.sin(4 * math.pi * j / 5)] for j in range(5)]
        s["obstacles"] = [{"polygon": pent}]
    return s


def test_fuzz_scenarios():
    rng = np.random.default_rng(SEED + 1)
    counts = {"refused": 0, "traceback": 0, "accepted": 0}
    accepted = []
    for _ in range(N_SCENARIOS):
        s = _bad_scenario(rng)
        try:
            cabletow_v0.parallel_env(scenario=s).reset(seed=0)
            counts["accepted"] += 1
            accepted.append(s)
        except ValueError as e:
            counts["refused" if str(e) else "traceback"] += 1
        except Exception:  # noqa: BLE001
            counts["traceback"] += 1
    print("scenarios", counts)
    assert counts == {"refused": N_SCENARIOS, "traceback": 0, "accepted": 0}, accepted[:3]


def _bad_argv(rng: np.random.Generator, tmp) -> list[str]:
    run = ["run", "--policy", "random", "--scenario", "open_field"]
    options = [
        run + ["--n-robots", str(int(rng.choice([0, 13, -2])))],
        run + ["--n-robots", "three"],
        run + ["--seed", "x"],
        ["run", "--policy", "greedy", "--scenario", "open_field"],
        ["run", "--policy", "random", "--scenario", "narow_gap"],
        ["run", "--policy", "random", "--scenario", str(tmp)],
        ["run", "--policy", "random", "--scenario", str(tmp / "missing.yaml")],
        run + ["--load", "medium"],
        run + ["--max-cycles", "0"],
        run + ["--json", str(tmp)],
        run + ["--video", str(tmp / "v.avi")],
        run + ["--plot", str(tmp / "blocker" / "p.png")],
        run + ["--bogus"],
        ["eval", "--policy", "random", "--scenario", "open_field", "--episodes", "0"],
        ["eval", "--policy", "random", "--scenario", "open_field", "--episodes-for", "random=x"],
        ["eval", "--policy", "random", "--scenario", "open_field", "--episodes-for", "expert=2"],
        ["frobnicate"],
    ]
    return options[rng.integers(len(options))]


def test_fuzz_cli(tmp_path, monkeypatch, capsys):
    (tmp_path / "blocker").write_text("a file, not a directory")

    def no_episode(*a, **k):
        raise AssertionError("an episode started")

    monkeypatch.setattr(evaluation, "run_episode", no_episode)
    rng = np.random.default_rng(SEED + 2)
    counts = {"refused": 0, "traceback": 0, "accepted": 0}
    for _ in range(N_CLI):
        argv = _bad_argv(rng, tmp_path)
        try:
            code = cli.main(argv)
        except SystemExit as e:  # argparse: usage error, exit 2
            code = e.code
        except Exception:  # noqa: BLE001
            code = "traceback"
        err = capsys.readouterr().err
        if code == 2 and "error" in err:
            counts["refused"] += 1
        elif code == "traceback" or code == 2:
            counts["traceback"] += 1
        else:
            counts["accepted"] += 1
    print("cli", counts)
    assert counts == {"refused": N_CLI, "traceback": 0, "accepted": 0}

"""``cabletow train``: PPO with parameter sharing on the cable-tow env.

    cabletow train --config configs/train/open_field.yaml [--set ppo.learning_rate=1e-4 ...]
    cabletow train --resume runs/train/open_field

Every robot of every env copy is one slot of the SB3 VecEnv
(:mod:`agents.vec_env`), so one network is trained on all robots'
transitions and runs on each robot's own observation at execution time.
SB3 counts *agent* steps: ``train.total_timesteps`` and the ``*_every``
intervals are agent steps (env steps x team size).

The run directory (``--run-dir``, default ``runs/train/<config name>``) holds

* ``config.yaml``: the resolved config (defaults + file + ``--set``);
* ``checkpoints/step_<N>.zip`` (+ ``.vecnormalize.pkl``) every
  ``train.checkpoint_every`` steps and ``checkpoints/latest.json``
  (step count, curriculum stage, file names), written atomically; the
  ``train.keep_checkpoints`` most recent are kept (default 2; 0 = all), so an
  interrupted run loses at most one interval;
* ``tb/``: TensorBoard logs (SB3's losses, ``rollout/*``, and ``eval/*``);
* ``eval.jsonl``: one line per periodic evaluation (success rate, steps, ...),
  run through the shared evaluation harness with the deployable
  :class:`agents.ppo_policy.PPOPolicy`;
* ``final.zip`` and ``best.zip``: deployable policies
  (``cabletow run --policy ppo:RUN_DIR/final.zip``).

``--resume RUN_DIR`` continues from ``latest.json`` with the same step count and
config; a config given with ``--config`` / ``--set`` that differs from the stored
one is refused with the differing keys named, except ``train.total_timesteps``
(``--resume RUN --set train.total_timesteps=N`` extends a run).  The stored
``config.yaml`` must hold every key (an empty or garbled file is an error, never
a run with the defaults).  If the latest checkpoint is missing a file or cannot
be read, the newest readable one is used, with a warning naming what was wrong.
Each checkpoint carries a hash of its config (``step_<N>.json``); the cleanup
deletes only checkpoints of the run's own config.
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import json
import os
import re
import sys
import time
import warnings
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import yaml

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.running_mean_std import RunningMeanStd

from cabletow_env.config import ConfigError, find_config, load_yaml, merge_checked
from cabletow_env.fingerprint import fingerprint_hash

from .shield import DEFAULTS as SHIELD_DEFAULTS

__all__ = ["DEFAULTS", "add_arguments", "run", "resolve_config", "train", "config_diff", "evaluate_policy"]

DEFAULTS: dict[str, Any] = {
    "name": "",
    "env": {
        "scenario": "open_field",
        "n_robots": 3,
        "load": "",  # load preset (nominal, heavy); "": each scenario's own
        "max_cycles": 0,  # 0: the scenario's own episode length
        "lidar": True,
        "overrides": {},  # passed to cabletow_v0.parallel_env as keyword arguments (e.g. reward: {...})
        # Train on several scenarios at once: env copy c runs mix[c % len(mix)] (not with a curriculum);
        # evaluation covers each and "best" uses their mean success. []: env.scenario only.
        "mix": [],
        # Train teams of several sizes at once: env copy c has one of team_sizes (its own
        # VecEnv slots; the observation does not depend on the team size).  []: env.n_robots everywhere.
        # Evaluations use env.n_robots.  With env.mix the scenes vary fastest: copy c runs mix[c % m] with
        # team_sizes[(c // m) % len(team_sizes)] (m = len(mix)): it needs m x len(team_sizes) copies or more, so
        # that every (scene, team size) pair has one.
        "team_sizes": [],
    },
    # past_goal: waypoints past the goal are clamped onto it ("clamp") or continue on the ray from the load
    # through the goal ("extend"; see agents.observation.waypoint_features_batch); crossing: one more input
    # column per robot, 1 while its own cable crosses an obstacle (agents.observation).  train.init_from a
    # checkpoint without it gets a zero-weight column, so the run starts from the same policy.
    # path_margin: the A* path's soft clearance around the load (m; baselines.global_planner's margin)
    "observation": {"waypoints": 4, "spacing": 0.75, "clip": 6.0, "replan_distance": 1.0, "past_goal": "extend",
                    "crossing": False, "path_margin": 0.3},
    # Curriculum: list of stages {scenario, until_step (agent steps) and/or until_success (eval success rate)}.
    # The last stage runs to the end. Empty list: train on env.scenario throughout.
    "curriculum": [],
    # Training-side reward shaping (added to the env's reward during training only):
    # path_progress x decrease of the load's arc length to go along the A* path (potential-based);
    # own_contact: each robot pays this in every step in which its own body began a contact, on top of the
    # team's reward.collision, which every robot pays for any contact (per-robot credit for contacts);
    # own_crossing: each robot pays this in every step in which its own cable's straight segment crosses an
    # obstacle (a robot on the far side of an obstacle from the load, which its cable pulls it into);
    # own_touching: each robot pays this in every step at whose end a contact of its body is in progress (the
    # env's "touching" info: a robot pressed against a wall pays for as long as it stays there, where
    # own_contact and reward.collision charge only the contact's begin);
    # load_touching: every robot pays this in every step at whose end the load touches an obstacle;
    # load_near: every robot pays load_near x (1 - d / m) in every step at whose end the load's box is d < m from
    # an obstacle, m = observation.path_margin (the clearance the waypoints' path keeps): a cost that grows
    # before the contact does.
    "shaping": {"path_progress": 0.0, "own_contact": 0.0, "own_crossing": 0.0, "own_touching": 0.0,
                "load_touching": 0.0, "load_near": 0.0},
    # A LiDAR safety filter on every robot's command (agents.shield), in training and in the saved policy
    # (a checkpoint trained with it applies it when it acts): the policy learns with the filter in the loop.
    "shield": {"enabled": False, **SHIELD_DEFAULTS},
    # Domain randomization: [low, high] uniform ranges, [] = off.
    "randomize": {"load_mass": [], "mu_tan": [], "cable_length": []},
    "ppo": {
        "learning_rate": 3.0e-4,
        "n_steps": 256,  # per slot per rollout
        "batch_size": 1024,
        "n_epochs": 5,
        "gamma": 0.99,
        "gae_lambda": 0.95,
        "clip_range": 0.2,
        "ent_coef": 0.0,
        "vf_coef": 0.5,
        "max_grad_norm": 0.5,
        "net_arch": [128, 128],
        "log_std_init": -0.5,
        # "mlp": actor and critic both see the robot's own observation; "ctde": the critic also sees the
        # global state (agents.ctde), the actor does not (centralized training, decentralized execution)
        "policy": "mlp",
    },
    "train": {
        "total_timesteps": 1_000_000,
        "n_copies": 4,
        "n_processes": 1,
        # Step the env copies as one batch of worlds (agents.batched_training; same transitions as the
        # copy-by-copy path, tests/test_batched_training.py); needs n_processes = 1.
        "batched": True,
        "start_method": "forkserver",
        "seed": 0,
        "checkpoint_every": 50_000,
        # How many of the run's own step_<N> checkpoints to keep, newest first; 0 = all of them (to pick
        # a checkpoint afterwards on validation seeds with `cabletow select`).
        "keep_checkpoints": 2,
        "eval_every": 100_000,
        "eval_episodes": 5,
        "eval_seed": 10_000,
        "normalize_obs": True,
        # null: the framework's default, true with SB3 (VecNormalize), false with RLlib (which has no reward
        # normalization on its new API stack; true there is an error)
        "normalize_reward": None,
        "torch_threads": 1,
        # Fine-tuning a cloned policy: the actor stays frozen for this many agent steps while the critic
        # learns (agents.ctde.CriticWarmup); 0 = off.
        "critic_warmup": 0,
        # Start from the network (and observation statistics) of a policy zip written by
        # `cabletow train` (fine-tuning under a changed config, which --resume refuses); "" = fresh.
        "init_from": "",
        # "sb3": stable-baselines3 PPO (everything above); "rllib": RLlib PPO on its new API stack with one
        # module shared by the robots (agents.rllib_train; needs ray[rllib]; resumable; ppo.policy ctde gives it
        # the global-state critic of agents.rllib_ctde; init_from copies an SB3 policy's actor; critic_warmup
        # holds the actor; normalize_obs is one running filter shared by the robots, agents.rllib_filter;
        # env.mix and env.team_sizes spread over the runners' env copies as over SB3's; normalize_reward and
        # multi-stage curricula are rejected)
        "framework": "sb3",
    },
    # Behaviour-cloning steps on expert demonstrations between PPO updates (agents.bc_regularizer): after
    # every rollout, steps_per_update Adam steps of the expert actions' negative log-likelihood, actor
    # mean only.  Keeps a fine-tuned clone from unlearning the demonstrations.  data: [] = off.
    "bc": {"data": [], "steps_per_update": 0, "batch_size": 512, "learning_rate": 1.0e-4},
    # RLlib-only settings (train.framework: rllib)
    "rllib": {
        "num_env_runners": 0,          # 0: sample in the driver process
        "num_envs_per_env_runner": 1,
    },
}

_OPEN_KEYS = ("overrides",)
# keys a resume may change: the run goes on with the same network, data and schedule
RESUMABLE_KEYS = ("train.total_timesteps",)
_STEP_RE = re.compile(r"^step_(\d+)\.zip$")
_STAGE_KEYS = {"scenario", "until_step", "until_success"}


# ---------------------------------------------------------------------------- config


def _set_to_mapping(item: str) -> dict[str, Any]:
    if "=" not in item:
        raise ConfigError(f"--set expects key=value (dotted key, YAML value), got {item!r}")
    key, raw = item.split("=", 1)
    key = key.strip()
    if not key or any(not p for p in key.split(".")):
        raise ConfigError(f"--set: bad key {key!r} in {item!r}")
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as e:
        raise ConfigError(f"--set {key}: value {raw!r} is not valid YAML: {e}") from e
    value = _numbers(value)
    out: dict[str, Any] = {}
    cur = out
    parts = key.split(".")
    for p in parts[:-1]:
        cur = cur.setdefault(p, {})
    cur[parts[-1]] = value
    return out


_FLOAT_RE = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$")


def _numbers(value: Any) -> Any:
    """YAML 1.1 reads ``1e-4`` (no dot) as a string: read such strings as floats, recursively."""
    if isinstance(value, str) and _FLOAT_RE.match(value.strip()):
        return float(value)
    if isinstance(value, Mapping):
        return {k: _numbers(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_numbers(v) for v in value]
    return value


def resolve_config(path: str | Path | None = None, sets: Sequence[str] = (),
                   data: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Defaults <- YAML file (or ``data``) <- ``--set`` items, validated. Unknown keys raise ConfigError."""
    cfg = copy.deepcopy(DEFAULTS)
    if path is not None:
        path = find_config(path, "train")  # a path, or a shipped config's name from any directory
        file_data = _numbers(load_yaml(path))
        cfg = merge_checked(cfg, file_data, where=str(path), open_keys=_OPEN_KEYS)
        if not cfg["name"]:
            cfg["name"] = Path(path).stem
    if data is not None:
        cfg = merge_checked(cfg, data, where="config", open_keys=_OPEN_KEYS)
    for item in sets:
        cfg = merge_checked(cfg, _set_to_mapping(item), where="--set", open_keys=_OPEN_KEYS)
    _validate(cfg)
    if not cfg["name"]:
        cfg["name"] = cfg["env"]["scenario"]
    return cfg


def _validate(cfg: dict[str, Any]) -> None:
    t, p, o = cfg["train"], cfg["ppo"], cfg["observation"]

    def need(ok: bool, msg: str) -> None:
        if not ok:
            raise ConfigError(msg)

    for key in ("total_timesteps", "n_copies", "n_processes", "checkpoint_every", "eval_every", "torch_threads"):
        need(isinstance(t[key], int) and t[key] >= (0 if key == "eval_every" else 1),
             f"train.{key} must be a positive integer, got {t[key]!r}")
    need(isinstance(t["batched"], bool), f"train.batched must be true or false, got {t['batched']!r}")
    need(not (t["batched"] and t["n_processes"] > 1),
         f"train.batched steps every copy in one process; set train.n_processes = 1 (got {t['n_processes']}) "
         "or train.batched = false")
    need(t["n_processes"] <= t["n_copies"], f"train.n_processes ({t['n_processes']}) must be <= train.n_copies ({t['n_copies']})")
    need(t["eval_episodes"] >= 1, f"train.eval_episodes must be >= 1, got {t['eval_episodes']!r}")
    need(isinstance(t["keep_checkpoints"], int) and not isinstance(t["keep_checkpoints"], bool)
         and t["keep_checkpoints"] >= 0,
         f"train.keep_checkpoints must be an integer >= 0 (0 = keep all), got {t['keep_checkpoints']!r}")
    need(isinstance(t["critic_warmup"], int) and t["critic_warmup"] >= 0,
         f"train.critic_warmup must be an integer >= 0 (agent steps), got {t['critic_warmup']!r}")
    need(t["framework"] in ("sb3", "rllib"), f"train.framework must be 'sb3' or 'rllib', got {t['framework']!r}")
    if t["normalize_reward"] is None:
        t["normalize_reward"] = t["framework"] == "sb3"
    need(isinstance(t["normalize_reward"], bool), "train.normalize_reward must be true, false or null (the "
         f"framework's default), got {t['normalize_reward']!r}")
    if t["framework"] == "rllib":
        r = cfg["rllib"]
        for key in ("num_env_runners", "num_envs_per_env_runner"):
            need(isinstance(r[key], int) and r[key] >= (0 if key == "num_env_runners" else 1),
                 f"rllib.{key} must be an integer >= {0 if key == 'num_env_runners' else 1}, got {r[key]!r}")
        # env.mix and env.team_sizes: copy c of the runners' env copies gets the scene and team size that copy c
        # has on the SB3 path (agents.rllib_train.copy_index), so the copies must cover each entry once
        copies = max(1, r["num_env_runners"]) * r["num_envs_per_env_runner"]
        for key in ("mix", "team_sizes"):
            val = cfg["env"][key]
            need(len(val) <= copies, f"env.{key} has {len(val)} entries but a run with train.framework 'rllib' "
                 f"samples from max(1, rllib.num_env_runners) x rllib.num_envs_per_env_runner = {copies} env copies; "
                 f"allowed: at most {copies} entries, or more env copies")
        pairs = len(cfg["env"]["mix"]) * len(cfg["env"]["team_sizes"])
        need(pairs <= copies, f"env.mix x env.team_sizes needs {pairs} env copies, one per (scene, team size), but "
             f"a run with train.framework 'rllib' samples from max(1, rllib.num_env_runners) x "
             f"rllib.num_envs_per_env_runner = {copies}; allowed: at least {pairs} env copies, or fewer scenes or sizes")
        # RLlib's new API stack has no reward-normalizing connector (observations: agents.rllib_filter)
        need(not t["normalize_reward"], "train.normalize_reward is not supported with train.framework 'rllib' (got "
             f"{t['normalize_reward']!r}; RLlib's new API stack has no reward normalization); allowed: false, "
             "or train.framework 'sb3'")
        need(len(cfg["curriculum"]) <= 1, "a curriculum of several stages is not supported with train.framework "
             f"'rllib' (got {len(cfg['curriculum'])} stages); allowed: at most one stage, or train.framework 'sb3'")
    b = cfg["bc"]
    need(isinstance(b["data"], list) and all(isinstance(x, str) and x for x in b["data"]),
         f"bc.data must be a list of dataset paths (cabletow collect files), got {b['data']!r}")
    missing = [x for x in b["data"] if not Path(x).is_file()]
    need(not missing, f"bc.data: no such file: {', '.join(missing)}")
    need(isinstance(b["steps_per_update"], int) and b["steps_per_update"] >= 0,
         f"bc.steps_per_update must be an integer >= 0, got {b['steps_per_update']!r}")
    need(not (b["steps_per_update"] and not b["data"]), "bc.steps_per_update > 0 needs bc.data")
    need(isinstance(b["batch_size"], int) and b["batch_size"] >= 1,
         f"bc.batch_size must be an integer >= 1, got {b['batch_size']!r}")
    need(isinstance(b["learning_rate"], (int, float)) and b["learning_rate"] > 0,
         f"bc.learning_rate must be > 0, got {b['learning_rate']!r}")
    need(not (b["steps_per_update"] and t["framework"] == "rllib"), "bc.* works with train.framework 'sb3' only")
    need(t["start_method"] in ("forkserver", "fork", "spawn"),
         f"train.start_method must be forkserver, fork or spawn, got {t['start_method']!r}")
    need(isinstance(p["net_arch"], list) and p["net_arch"] and all(isinstance(h, int) and h > 0 for h in p["net_arch"]),
         f"ppo.net_arch must be a list of positive layer widths, got {p['net_arch']!r}")
    need(p["n_steps"] >= 2, f"ppo.n_steps must be >= 2, got {p['n_steps']!r}")
    need(p["policy"] in ("mlp", "ctde"), f"ppo.policy must be 'mlp' or 'ctde', got {p['policy']!r}")
    need(o["waypoints"] >= 1, f"observation.waypoints must be >= 1, got {o['waypoints']!r}")
    from .observation import PAST_GOAL

    need(o["past_goal"] in PAST_GOAL,
         f"observation.past_goal must be one of {', '.join(PAST_GOAL)}, got {o['past_goal']!r}")
    need(o["path_margin"] >= 0, f"observation.path_margin must be >= 0 m, got {o['path_margin']!r}")
    for name, rng in cfg["randomize"].items():
        need(isinstance(rng, (list, tuple)) and (len(rng) == 0 or (len(rng) == 2 and all(isinstance(v, (int, float)) for v in rng)
                                                              and 0 < rng[0] <= rng[1])),
             f"randomize.{name} must be [] or [low, high] with 0 < low <= high, got {rng!r}")
    stages = cfg["curriculum"]
    need(isinstance(stages, list), f"curriculum must be a list of stages, got {stages!r}")
    mix = cfg["env"]["mix"]
    need(all(isinstance(m, str) and m for m in mix), f"env.mix must be a list of scenario names, got {mix!r}")
    need(not (mix and stages), "env.mix and curriculum cannot be combined (the curriculum sets every copy's scenario)")
    need(len(mix) <= t["n_copies"], f"env.mix has {len(mix)} scenarios but only train.n_copies = {t['n_copies']} env copies")
    from .ctde import MAX_ROBOTS

    for key in ("own_contact", "own_crossing", "own_touching", "load_touching", "load_near"):
        own = cfg["shaping"][key]
        need(isinstance(own, (int, float)) and not isinstance(own, bool) and own >= 0,
             f"shaping.{key} must be a number >= 0, got {own!r}")

    sh = cfg["shield"]
    need(isinstance(sh["enabled"], bool), f"shield.enabled must be true or false, got {sh['enabled']!r}")
    if sh["enabled"]:
        from .shield import check_shield_settings

        try:
            check_shield_settings(**{k: sh[k] for k in SHIELD_DEFAULTS})
        except ValueError as e:
            need(False, str(e))
        need(bool(cfg["env"]["lidar"]), "shield.enabled filters with the robots' LiDAR: set env.lidar = true")

    sizes = cfg["env"]["team_sizes"]
    need(isinstance(sizes, list) and all(isinstance(k, int) and not isinstance(k, bool) and 1 <= k <= MAX_ROBOTS
                                         for k in sizes),
         f"env.team_sizes must be a list of team sizes from 1 to {MAX_ROBOTS}, got {sizes!r}")
    need(len(sizes) <= t["n_copies"],
         f"env.team_sizes has {len(sizes)} sizes but only train.n_copies = {t['n_copies']} env copies")
    # copy c runs mix[c % m] with team_sizes[(c // m) % len]: fewer than m x len copies would leave sizes unused
    need(not (mix and sizes) or len(mix) * len(sizes) <= t["n_copies"],
         f"env.mix ({len(mix)} scenes) x env.team_sizes ({len(sizes)} sizes) needs {len(mix) * len(sizes)} env copies, "
         f"one per (scene, team size), but train.n_copies = {t['n_copies']}; allowed: train.n_copies >= "
         f"{len(mix) * len(sizes)}, or fewer scenes or sizes")
    for k, st in enumerate(stages):
        need(isinstance(st, Mapping) and "scenario" in st,
             f"curriculum[{k}] must be a mapping with a 'scenario' key, got {st!r}")
        unknown = sorted(set(st) - _STAGE_KEYS)
        need(not unknown, f"curriculum[{k}]: unknown key(s) {unknown}; allowed: {', '.join(sorted(_STAGE_KEYS))}")
        if k < len(stages) - 1:
            need("until_step" in st or "until_success" in st,
                 f"curriculum[{k}] needs until_step and/or until_success (only the last stage runs to the end)")


def config_diff(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Dotted keys whose values differ between two configs."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        out = []
        for k in sorted(set(a) | set(b), key=str):
            key = f"{prefix}.{k}" if prefix else str(k)
            if k not in a or k not in b:
                out.append(key)
            else:
                out += config_diff(a[k], b[k], key)
        return out
    return [] if a == b else [prefix or "<root>"]


def config_sha(cfg: Mapping[str, Any]) -> str:
    """A hash of the config that identifies a run's checkpoints (``train.total_timesteps`` excluded,
    since extending a run keeps its checkpoints)."""
    c = copy.deepcopy(dict(cfg))
    c["train"] = {k: v for k, v in dict(c.get("train", {})).items() if k != "total_timesteps"}
    return hashlib.sha256(json.dumps(c, sort_keys=True, default=str).encode()).hexdigest()[:16]


def missing_keys(defaults: Mapping[str, Any], data: Any, prefix: str = "") -> list[str]:
    """Dotted keys of ``defaults`` absent from ``data`` (a stored run config must hold them all)."""
    if not isinstance(data, Mapping):
        return [prefix or "<root>"]
    out = []
    for k, v in defaults.items():
        key = f"{prefix}.{k}" if prefix else k
        if k not in data:
            out.append(key)
        elif isinstance(v, Mapping) and k not in _OPEN_KEYS:
            out += missing_keys(v, data[k], key)
    return out


# ---------------------------------------------------------------------------- env / model


def _stage_scenario(cfg: Mapping[str, Any], stage: int) -> str:
    stages = cfg["curriculum"]
    return stages[stage]["scenario"] if stages else cfg["env"]["scenario"]


class _EnvFactory:
    """Picklable factory of one TrainingEnv copy (for worker processes); ``n_robots`` replaces
    ``env.n_robots`` (one entry of ``env.team_sizes``)."""

    def __init__(self, cfg: Mapping[str, Any], scenario: str, n_robots: int | None = None):
        self.cfg, self.scenario, self.n_robots = dict(cfg), scenario, n_robots
        self.env_cfg = dict(cfg["env"], n_robots=int(n_robots)) if n_robots is not None else dict(cfg["env"])

    def __call__(self) -> Any:
        from .training_env import TrainingEnv

        return TrainingEnv(self.env_cfg, self.cfg["observation"], self.cfg["randomize"], scenario=self.scenario,
                           path_progress=self.cfg["shaping"]["path_progress"],
                           own_contact=self.cfg["shaping"]["own_contact"],
                           own_crossing=self.cfg["shaping"]["own_crossing"],
                           own_touching=self.cfg["shaping"]["own_touching"],
                           load_touching=self.cfg["shaping"]["load_touching"],
                           load_near=self.cfg["shaping"]["load_near"],
                           global_state=self.cfg["ppo"]["policy"] == "ctde", shield=shield_settings(self.cfg))


def team_size_of_copy(sizes: Sequence[int], c: int, n_scenes: int = 1) -> int | None:
    """Team size of env copy ``c`` under ``env.team_sizes`` (None: ``env.n_robots``).  The scenes of
    ``env.mix`` vary fastest: copy ``c`` runs scene ``c % n_scenes`` with ``sizes[(c // n_scenes) % len]``,
    so ``n_scenes x len(sizes)`` copies cover every (scene, team size) pair once."""
    return int(sizes[(c // n_scenes) % len(sizes)]) if sizes else None


def steps_batched(cfg: Mapping[str, Any]) -> bool:
    """Whether a run steps its env copies as batches of worlds (``train.batched``, with one process)."""
    return bool(cfg["train"]["batched"])


def copy_factory(cfg: Mapping[str, Any], c: int, stage: int = 0) -> _EnvFactory:
    """The factory of env copy ``c``: scene ``mix[c % m]`` (else the stage's) with the team of
    :func:`team_size_of_copy`; the SB3 copies and RLlib's (``agents.rllib_train.copy_env``) are built from it."""
    mix = cfg["env"]["mix"]
    scene = mix[c % len(mix)] if mix else _stage_scenario(cfg, stage)
    return _EnvFactory(cfg, scene, team_size_of_copy(cfg["env"]["team_sizes"], c, max(1, len(mix))))


def build_vec_env(cfg: Mapping[str, Any], stage: int = 0, seed: int | None = None):
    from stable_baselines3.common.vec_env import VecNormalize

    from .vec_env import ParallelVecEnv

    t = cfg["train"]
    fns = [copy_factory(cfg, c, stage) for c in range(t["n_copies"])]
    team = [f.n_robots for f in fns]
    if steps_batched(cfg):
        import itertools

        from .batched_training import BatchedTrainingEnv
        from .vec_env import BatchedVecEnv, ConcatVecEnv

        # one batch of worlds per run of copies with the same team size, in copy order (ParallelVecEnv's slots)
        parts = [BatchedVecEnv(BatchedTrainingEnv([fns[c]() for c, _ in run]))
                 for _, run in itertools.groupby(enumerate(team), key=lambda ck: ck[1])]
        venv = parts[0] if len(parts) == 1 else ConcatVecEnv(parts)
    else:
        venv = ParallelVecEnv(fns, n_processes=t["n_processes"], start_method=t["start_method"])
    venv = VecNormalize(venv, norm_obs=t["normalize_obs"], norm_reward=t["normalize_reward"],
                        gamma=cfg["ppo"]["gamma"], clip_obs=10.0)
    if seed is not None:
        venv.seed(seed)
    return venv


def waypoint_cfg(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The config's ``observation`` section as waypoint settings (the keys of ``DEFAULT_WAYPOINTS``)."""
    o = cfg["observation"]
    return {"k": o["waypoints"], "spacing": o["spacing"], "clip": o["clip"], "replan_distance": o["replan_distance"],
            "past_goal": o["past_goal"], "crossing": o["crossing"], "path_margin": float(o["path_margin"])}


def shield_settings(cfg: Mapping[str, Any]) -> dict[str, float] | None:
    """The config's shield section as the filter's settings, or None when it is off."""
    sh = cfg["shield"]
    if not sh["enabled"]:
        return None
    return {k: type(default)(sh[k]) for k, default in SHIELD_DEFAULTS.items()}


def policy_meta(cfg: Mapping[str, Any], venv: Any, obs_dim: int) -> dict[str, Any]:
    """What :class:`agents.ppo_policy.PPOPolicy` needs besides the network (stored inside the zip)."""
    meta: dict[str, Any] = {
        "obs_dim": int(obs_dim),
        "waypoints": waypoint_cfg(cfg),
        "normalize": None,
        "trained_on": {"scenario": cfg["env"]["scenario"], "n_robots": cfg["env"]["n_robots"],
                       "team_sizes": list(cfg["env"]["team_sizes"]),
                       "load": cfg["env"]["load"], "curriculum": [s["scenario"] for s in cfg["curriculum"]]},
    }
    if getattr(venv, "norm_obs", False):
        meta["normalize"] = {"mean": venv.obs_rms.mean.tolist(), "var": venv.obs_rms.var.tolist(),
                             "clip_obs": float(venv.clip_obs), "epsilon": float(venv.epsilon)}
    if cfg["ppo"]["policy"] == "ctde":
        from .ctde import GLOBAL_STATE_DIM

        meta["ctde"] = {"actor_dim": int(obs_dim) - GLOBAL_STATE_DIM, "global_dim": GLOBAL_STATE_DIM}
    if (shield := shield_settings(cfg)) is not None:
        meta["shield"] = shield
    meta["fingerprint"] = config_fingerprint(cfg)
    meta["fingerprint_hash"] = fingerprint_hash(meta["fingerprint"])
    return meta


def config_fingerprint(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The physics/observation fingerprint of the config's nominal env (no domain randomization)."""
    from cabletow_env.fingerprint import env_fingerprint

    from .training_env import make_cabletow

    env = make_cabletow(cfg["env"])
    try:
        return env_fingerprint(env)
    finally:
        env.close()


def _make_model(cfg: Mapping[str, Any], venv: Any, tb_dir: Path):
    import torch
    from stable_baselines3 import PPO

    p = cfg["ppo"]
    policy: Any = "MlpPolicy"
    extra: dict[str, Any] = {}
    if p.get("policy", "mlp") == "ctde":
        from .ctde import GLOBAL_STATE_DIM, CTDEPolicy

        policy = CTDEPolicy
        extra["actor_dim"] = int(venv.observation_space.shape[0]) - GLOBAL_STATE_DIM
    return PPO(
        policy, venv, learning_rate=p["learning_rate"], n_steps=p["n_steps"], batch_size=p["batch_size"],
        n_epochs=p["n_epochs"], gamma=p["gamma"], gae_lambda=p["gae_lambda"], clip_range=p["clip_range"],
        ent_coef=p["ent_coef"], vf_coef=p["vf_coef"], max_grad_norm=p["max_grad_norm"],
        policy_kwargs={"net_arch": dict(pi=list(p["net_arch"]), vf=list(p["net_arch"])),
                       "log_std_init": p["log_std_init"], "activation_fn": torch.nn.Tanh, **extra},
        tensorboard_log=str(tb_dir), seed=cfg["train"]["seed"], device="cpu", verbose=0,
    )


class FrozenPrefixRunningMeanStd(RunningMeanStd):
    """SB3's ``RunningMeanStd`` whose first ``frozen`` entries never change (a cloned actor's inputs);
    the rest adapt as usual.  VecNormalize pickles it with the run's checkpoints."""

    def __init__(self, frozen: int, epsilon: float = 1e-4, shape: tuple[int, ...] = ()):
        super().__init__(epsilon=epsilon, shape=shape)
        self.frozen = int(frozen)

    def update(self, arr: np.ndarray) -> None:
        k = self.frozen
        mean, var = self.mean[:k].copy(), self.var[:k].copy()
        super().update(arr)
        self.mean[:k], self.var[:k] = mean, var


def check_init_waypoints(src: Any, path: str, waypoints: Mapping[str, Any] | None) -> None:
    """``train.init_from``'s policy ``src`` must have been trained on the run's waypoint features (both frameworks)."""
    if waypoints is None:
        return
    # path_margin changes where the path runs, not what the features mean: a policy may go on under another one
    diff = {k: (src.waypoint_cfg.get(k), v) for k, v in waypoints.items()
            if k != "path_margin" and src.waypoint_cfg.get(k) != v}
    if diff:
        raise ConfigError(f"train.init_from {str(path)!r} was trained on other waypoint features than this config "
                          "gives: " + ", ".join(f"{k} {a!r} != {b!r}" for k, (a, b) in diff.items())
                          + " (set the config's observation section to match, or clone with those settings)")


def _init_from(model: Any, venv: Any, path: str, waypoints: Mapping[str, Any] | None = None) -> None:
    """Copy a trained (or cloned) policy's network weights and observation statistics into a fresh model.

    Same architecture: every tensor is copied.  A plain policy into a CTDE model (``ppo.policy: ctde``):
    the actor (its MLP, action head and log std) and the statistics of the actor's inputs are copied,
    and the critic, whose input is wider, starts fresh.  A source trained without the cable-crossing
    column into a run with it (``observation.crossing``): the column is added with zero weights
    (:mod:`agents.widen`), so the run starts from the source's policy and value function.
    """
    from .ppo_policy import PPOPolicy

    src = PPOPolicy.load(path)
    widen = bool(waypoints and waypoints.get("crossing") and not src.waypoint_cfg.get("crossing"))
    check_init_waypoints(src, path, {**waypoints, "crossing": False} if widen else waypoints)
    src_actor, src_obs = src.actor_dim, src.obs_dim
    src_state = src.model.policy.state_dict()
    norm = src.meta.get("normalize")
    if widen:
        from .widen import widen_normalize, widen_state

        src_state, norm = widen_state(src_state, src_actor), widen_normalize(norm, src_actor)
        src_actor, src_obs = src_actor + 1, src_obs + 1
    ctde_meta = getattr(model.policy, "actor_dim", None)
    target_actor = int(ctde_meta) if ctde_meta is not None else model.observation_space.shape[0]
    if src_actor != target_actor:
        raise ConfigError(f"train.init_from {path!r}: its actor takes {src_actor} observation values, "
                          f"this config gives {target_actor}")
    dst_state = model.policy.state_dict()
    if src_obs == model.observation_space.shape[0]:
        try:
            model.policy.load_state_dict(src_state)
        except RuntimeError as e:
            raise ConfigError(f"train.init_from {path!r}: network shapes differ from ppo.net_arch ({e})") from e
    else:
        copied = {}
        for k, v in src_state.items():
            if k.startswith(("value_net", "mlp_extractor.value_net")):
                continue  # the critic sees the global state too: start it fresh
            if k not in dst_state or dst_state[k].shape != v.shape:
                raise ConfigError(f"train.init_from {path!r}: actor tensor {k} {tuple(v.shape)} does not fit "
                                  f"this network ({tuple(dst_state[k].shape) if k in dst_state else 'absent'})")
            copied[k] = v
        model.policy.load_state_dict({**dst_state, **copied})
    if norm and getattr(venv, "norm_obs", False):
        mean, var = venv.obs_rms.mean.copy(), venv.obs_rms.var.copy()
        d = src_actor
        src_mean, src_var = (np.asarray(norm[k], dtype=np.float64) for k in ("mean", "var"))
        # A CTDE source into a CTDE model brings its critic's statistics too (its critic was copied);
        # otherwise only the actor's prefix fits.
        m = len(mean) if len(src_mean) == len(mean) else d
        mean[:m], var[:m] = src_mean[:m], src_var[:m]
        # The actor's inputs keep the clone's statistics: the weights were fit to exactly that scaling.
        # Measured with adapting statistics: 150k agent steps into a CTDE fine-tune, with the actor still
        # frozen, their standard deviations differed from the clone's by factors of 0.25 to 4.1 and the
        # frozen actor's success fell from the clone's.  A CTDE critic's global part adapts (from the
        # source's statistics when the source is CTDE too, else from (0, 1)).
        rms = FrozenPrefixRunningMeanStd(frozen=d, shape=mean.shape)
        rms.mean, rms.var, rms.count = mean, var, 1e4
        venv.obs_rms = rms


# ---------------------------------------------------------------------------- evaluation


def evaluate_policy(policy: Any, env_cfg: Mapping[str, Any], scenario: str, seeds: Sequence[int]) -> dict[str, Any]:
    """Success rate and mean figures of ``policy`` over ``seeds`` on ``scenario``."""
    from cabletow_env.evaluation import run_episode

    from .training_env import make_cabletow

    env = make_cabletow(env_cfg, scenario=scenario)
    try:
        eps = []
        for s in seeds:
            eps.append(run_episode(env, policy, seed=int(s)).metrics)
    finally:
        env.close()
    succ = [bool(e["success"]) for e in eps]
    ok_steps = [e["steps"] for e in eps if e["success"]]
    return {
        "scenario": scenario,
        "episodes": len(eps),
        "success_rate": float(np.mean(succ)),
        "mean_steps_success": float(np.mean(ok_steps)) if ok_steps else None,
        "mean_collisions": float(np.mean([e.get("collisions", 0) for e in eps])),
        "end_reasons": [e.get("end_reason") for e in eps],
    }


# ---------------------------------------------------------------------------- callbacks


def _atomic_json(path: Path, data: Any) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2))
    os.replace(tmp, path)


class TrainingCallback(BaseCallback):
    """Progress bar, checkpoints, periodic evaluation and the curriculum, in one callback."""

    def __init__(self, cfg: dict[str, Any], run_dir: Path, stage: int, total: int, progress: bool,
                 best_success: float = -1.0):
        super().__init__()
        self.cfg, self.run_dir, self.stage, self.total = cfg, run_dir, stage, total
        self.progress, self.pbar = progress, None
        t = cfg["train"]
        self.ckpt_every, self.eval_every = t["checkpoint_every"], t["eval_every"]
        self.best_success = best_success
        self.ckpt_dir = run_dir / "checkpoints"
        self.ckpt_dir.mkdir(parents=True, exist_ok=True)
        self._last_ckpt = self._last_eval = self._last_bar = 0
        self._t0 = time.time()
        self._steps0 = 0

    def _on_training_start(self) -> None:
        n = self.model.num_timesteps
        self._last_ckpt = self._last_eval = self._last_bar = self._steps0 = n
        if self.progress:  # a tqdm bar on a terminal, a line a minute in a log file
            from cabletow_env.progress import progress_bar

            self.pbar = progress_bar(self.total, initial=n, unit="step", desc=f"train {self.cfg['name']}",
                                     dynamic_ncols=True, smoothing=0.1)

    def _on_step(self) -> bool:
        n = self.model.num_timesteps
        if self.pbar is not None:
            self.pbar.update(n - self._last_bar)
            self._last_bar = n
        if n - self._last_ckpt >= self.ckpt_every:
            self.save_checkpoint()
        stages = self.cfg["curriculum"]
        if self.stage < len(stages) - 1 and "until_step" in stages[self.stage] \
                and n >= int(stages[self.stage]["until_step"]):
            self.advance_stage(f"step {n} >= {stages[self.stage]['until_step']}")
        return True

    def _on_rollout_end(self) -> None:
        # Evaluations run between rollouts: SB3 writes what is recorded here to TensorBoard at the step
        # count of the rollout's end, which is the step eval.jsonl records, so the two agree. (Inside
        # a rollout, an evaluation would be logged at, e.g., 12000 in eval.jsonl and 12288 in TensorBoard.)
        n = self.model.num_timesteps
        if self.eval_every and n - self._last_eval >= self.eval_every:
            self._last_eval = n
            self.evaluate()

    def _on_training_end(self) -> None:
        if self.pbar is not None:
            self.pbar.close()

    # -- pieces -------------------------------------------------------
    def policy(self):
        from .ppo_policy import PPOPolicy

        venv = self.model.get_env()
        return PPOPolicy(self.model, policy_meta(self.cfg, venv, self.model.observation_space.shape[0]),
                         path="<training>")

    def save_policy(self, path: Path) -> None:
        from .ppo_policy import META_KEY

        venv = self.model.get_env()
        setattr(self.model, META_KEY, policy_meta(self.cfg, venv, self.model.observation_space.shape[0]))
        tmp = path.with_name(path.stem + ".tmp.zip")
        self.model.save(str(tmp))
        os.replace(tmp, path)

    def save_checkpoint(self) -> None:
        n = self.model.num_timesteps
        self._last_ckpt = n
        zip_path = self.ckpt_dir / f"step_{n}.zip"
        norm_path = self.ckpt_dir / f"step_{n}.vecnormalize.pkl"
        self.save_policy(zip_path)
        venv = self.model.get_env()
        tmp = norm_path.with_suffix(".tmp")
        venv.save(str(tmp))
        os.replace(tmp, norm_path)
        sha = config_sha(self.cfg)
        _atomic_json(self.ckpt_dir / f"step_{n}.json", {"num_timesteps": n, "stage": self.stage, "config_sha": sha})
        state = {"num_timesteps": n, "stage": self.stage, "model": zip_path.name,
                 "vecnormalize": norm_path.name, "best_success": self.best_success, "time": time.time(),
                 "config_sha": sha}
        _atomic_json(self.ckpt_dir / "latest.json", state)
        keep = self.cfg["train"]["keep_checkpoints"]
        for old in (_own_checkpoints(self.ckpt_dir, sha)[:-keep] if keep else []):
            old.unlink(missing_ok=True)
            (self.ckpt_dir / f"{old.stem}.vecnormalize.pkl").unlink(missing_ok=True)
            (self.ckpt_dir / f"{old.stem}.json").unlink(missing_ok=True)

    def evaluate(self) -> dict[str, Any]:
        t = self.cfg["train"]
        seeds = range(t["eval_seed"], t["eval_seed"] + t["eval_episodes"])
        scen = _stage_scenario(self.cfg, self.stage)
        targets = [scen] if scen == self.cfg["env"]["scenario"] else [scen, self.cfg["env"]["scenario"]]
        if self.cfg["env"]["mix"]:
            targets = list(dict.fromkeys(self.cfg["env"]["mix"]))
        pol = self.policy()
        row: dict[str, Any] = {"step": int(self.model.num_timesteps), "stage": self.stage,
                               "wall_s": round(time.time() - self._t0, 1)}
        for sc in targets:
            res = evaluate_policy(pol, self.cfg["env"], sc, seeds)
            row[sc] = res
            self.logger.record(f"eval/{sc}/success_rate", res["success_rate"])
            if res["mean_steps_success"] is not None:
                self.logger.record(f"eval/{sc}/mean_steps_success", res["mean_steps_success"])
            self.logger.record(f"eval/{sc}/mean_collisions", res["mean_collisions"])
        with open(self.run_dir / "eval.jsonl", "a") as f:
            f.write(json.dumps(row) + "\n")
        if self.cfg["env"]["mix"]:
            target = float(np.mean([row[sc]["success_rate"] for sc in targets]))
        else:
            target = row[self.cfg["env"]["scenario"]]["success_rate"]
        if target > self.best_success or (target == self.best_success and self.best_success >= 0):
            self.best_success = target
            self.save_policy(self.run_dir / "best.zip")
        if self.pbar is not None:
            self.pbar.set_postfix({f"{sc}": f"{row[sc]['success_rate']:.2f}" for sc in targets})
        stages = self.cfg["curriculum"]
        if self.stage < len(stages) - 1 and "until_success" in stages[self.stage] \
                and row[scen]["success_rate"] >= float(stages[self.stage]["until_success"]):
            self.advance_stage(f"eval success {row[scen]['success_rate']:.2f} on {scen}")
        return row

    def advance_stage(self, why: str) -> None:
        self.stage += 1
        scen = _stage_scenario(self.cfg, self.stage)
        self.model.get_env().env_method("set_scenario", scen)
        with open(self.run_dir / "curriculum.log", "a") as f:
            f.write(f"step {self.model.num_timesteps}: stage {self.stage} ({scen}) because {why}\n")



def _step_of(path: Path) -> int | None:
    m = _STEP_RE.match(path.name)
    return int(m.group(1)) if m else None


def _own_checkpoints(ckpt_dir: Path, sha: str) -> list[Path]:
    """``step_<N>.zip`` files written under the config with hash ``sha``, oldest first (files without a
    readable ``step_<N>.json`` or of another config are not the run's own and are never deleted)."""
    own = []
    for z in ckpt_dir.glob("step_*.zip"):
        n = _step_of(z)
        if n is None:
            continue
        try:
            meta = json.loads((ckpt_dir / f"step_{n}.json").read_text())
        except (OSError, ValueError):
            continue
        if isinstance(meta, dict) and meta.get("config_sha") == sha:
            own.append((n, z))
    return [z for _, z in sorted(own)]


def _checkpoint_candidates(ckpt_dir: Path) -> list[dict[str, Any]]:
    """What to try on resume: the checkpoint named by ``latest.json``, then every ``step_<N>.zip``, newest first."""
    out: list[dict[str, Any]] = []
    latest = ckpt_dir / "latest.json"
    state: dict[str, Any] | None = None
    try:
        state = json.loads(latest.read_text())
        if not isinstance(state, dict) or not {"num_timesteps", "model", "vecnormalize"} <= set(state):
            raise ValueError("it lacks num_timesteps, model or vecnormalize")
        out.append(state)
    except (OSError, ValueError) as e:
        warnings.warn(f"{latest} cannot be read ({e}); trying the step_<N>.zip checkpoints", stacklevel=2)
        state = None
    for z in sorted(ckpt_dir.glob("step_*.zip"), key=lambda p: -(_step_of(p) or -1)):
        n = _step_of(z)
        if n is None or (state is not None and z.name == state["model"]):
            continue
        try:
            stage = int(json.loads((ckpt_dir / f"step_{n}.json").read_text())["stage"])
        except (OSError, ValueError, KeyError, TypeError):
            stage = int(state["stage"]) if state is not None else 0
        out.append({"num_timesteps": n, "stage": stage, "model": z.name,
                    "vecnormalize": f"step_{n}.vecnormalize.pkl",
                    "best_success": state.get("best_success", -1.0) if state is not None else -1.0})
    return out


def _load_checkpoint(ckpt_dir: Path, cfg: Mapping[str, Any]):
    """(state, venv, model) of the newest readable checkpoint; a warning for each one skipped, and a
    ``ConfigError`` naming every missing or unreadable file if none can be read."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    problems = []
    raw = None
    raw_stage = 0
    for state in _checkpoint_candidates(ckpt_dir):
        zip_path, norm_path = ckpt_dir / str(state["model"]), ckpt_dir / str(state["vecnormalize"])
        missing = [p.name for p in (zip_path, norm_path) if not p.is_file()]
        if missing:
            problems.append(f"{zip_path.name}: missing {', '.join(missing)}")
            continue
        if raw is None:
            raw_stage = int(state["stage"])
            raw = build_vec_env(cfg, stage=raw_stage).venv
        try:
            venv = VecNormalize.load(str(norm_path), raw)
            model = PPO.load(str(zip_path), env=venv, device="cpu")
        except Exception as e:  # a damaged file: zipfile, pickle and torch each raise their own kind
            problems.append(f"{zip_path.name}: cannot be read ({type(e).__name__}: {e})")
            continue
        if problems:
            warnings.warn(f"resuming from {zip_path.name} (step {state['num_timesteps']}) because "
                          + "; ".join(problems), stacklevel=2)
        if int(state["stage"]) != raw_stage:
            raw.env_method("set_scenario", _stage_scenario(cfg, int(state["stage"])))
        return state, venv, model
    if raw is not None:
        raw.close()
    raise ConfigError(f"no readable checkpoint in {ckpt_dir}: " + ("; ".join(problems) or "no step_<N>.zip files"))


# ---------------------------------------------------------------------------- train


def train(cfg: dict[str, Any], run_dir: str | Path, resume: bool = False, progress: bool = True) -> dict[str, Any]:
    """Train (or resume) a run in ``run_dir``; returns a summary dict."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    run_dir = Path(run_dir)
    t = cfg["train"]
    torch.set_num_threads(t["torch_threads"])
    stage, best = 0, -1.0
    if resume:
        state, venv, model = _load_checkpoint(run_dir / "checkpoints", cfg)
        stage, best = int(state["stage"]), float(state.get("best_success", -1.0))
        venv.training = True
        # new episodes after a resume: seed from the step count so they differ from the first ones
        venv.seed(t["seed"] + int(state["num_timesteps"]))
    else:
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
        venv = build_vec_env(cfg, stage=0)
        model = _make_model(cfg, venv, run_dir / "tb")
        if t["init_from"]:
            _init_from(model, venv, t["init_from"], waypoint_cfg(cfg))
    model.tensorboard_log = str(run_dir / "tb")
    cb = TrainingCallback(cfg, run_dir, stage, t["total_timesteps"], progress, best_success=best)
    cb.init_callback(model)
    remaining = t["total_timesteps"] - model.num_timesteps
    t0 = time.time()
    steps0 = model.num_timesteps
    if remaining <= 0:  # a finished run: nothing to learn, nothing to overwrite
        try:
            if not (run_dir / "final.zip").is_file():
                cb.save_policy(run_dir / "final.zip")
        finally:
            venv.close()
        return {"run_dir": str(run_dir), "resumed_from": int(steps0) if resume else None,
                "num_timesteps": int(model.num_timesteps), "agent_steps_per_s": None, "wall_s": 0.0,
                "final_eval": None, "stage": cb.stage, "interrupted": False,
                "note": f"already finished: {model.num_timesteps} of train.total_timesteps = {t['total_timesteps']} "
                        "steps; extend it with --set train.total_timesteps=N"}
    final, interrupted = None, False
    try:
        try:
            if remaining > 0:
                from stable_baselines3.common.callbacks import CallbackList

                from .ctde import CriticWarmup

                cbs = [cb, CriticWarmup(t["critic_warmup"]).as_callback()]
                b = cfg["bc"]
                if b["steps_per_update"]:
                    from .bc_regularizer import BCRegularizer

                    cbs.append(BCRegularizer.from_files(b["data"], waypoints=waypoint_cfg(cfg),
                                                        steps=b["steps_per_update"],
                                                        batch_size=b["batch_size"], learning_rate=b["learning_rate"],
                                                        seed=t["seed"]).as_callback())
                callbacks = CallbackList(cbs)
                model.learn(remaining, callback=callbacks, reset_num_timesteps=not resume, tb_log_name="ppo",
                            progress_bar=False)
            cb.save_checkpoint()
            if t["eval_every"]:
                final = cb.evaluate()
                model.logger.dump(model.num_timesteps)  # the final evaluation reaches TensorBoard too
            cb.save_policy(run_dir / "final.zip")
        except KeyboardInterrupt:  # Ctrl-C: keep everything learnt so far, say how to go on, no traceback
            interrupted = True
            if cb.pbar is not None:
                cb.pbar.close()
            cb.save_checkpoint()
            print(f"\ninterrupted at step {model.num_timesteps}: checkpoint saved in {run_dir / 'checkpoints'}; "
                  f"continue with: cabletow train --resume {run_dir}", file=sys.stderr)
    finally:
        venv.close()
    wall = time.time() - t0
    return {"run_dir": str(run_dir), "resumed_from": int(steps0) if resume else None,
            "num_timesteps": int(model.num_timesteps),
            "agent_steps_per_s": (model.num_timesteps - steps0) / max(wall, 1e-9),
            "wall_s": wall, "final_eval": final, "stage": cb.stage, "interrupted": interrupted}


# ---------------------------------------------------------------------------- CLI


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", help="training config YAML (configs/train/*.yaml)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config value, dotted key, YAML value (repeatable)")
    parser.add_argument("--resume", metavar="RUN_DIR", help="continue the run in RUN_DIR from its last checkpoint")
    parser.add_argument("--run-dir", help="where to write the run (default runs/train/<name>)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    try:
        if args.resume:
            run_dir = Path(args.resume)
            stored_path = run_dir / "config.yaml"
            if not (run_dir / "checkpoints" / "latest.json").is_file() or not stored_path.is_file():
                print(f"error: {run_dir} is not a resumable run (needs config.yaml and checkpoints/latest.json)",
                      file=sys.stderr)
                return 2
            raw = load_yaml(stored_path)
            absent = missing_keys(DEFAULTS, raw)
            if absent:
                shown = ", ".join(absent[:8]) + (f" and {len(absent) - 8} more" if len(absent) > 8 else "")
                print(f"error: {stored_path} is empty or incomplete (missing {shown}); it must be the run's full "
                      "resolved config, and a resume never trains with defaults in its place", file=sys.stderr)
                return 2
            stored = resolve_config(data=raw)
            cfg = stored
            if args.config or args.set:
                # compared with the stored config: --set alone changes the stored values, not the defaults
                given = resolve_config(args.config, args.set) if args.config else resolve_config(data=raw, sets=args.set)
                diff = [k for k in config_diff(stored, given) if k not in RESUMABLE_KEYS]
                if diff:
                    print(f"error: refusing to resume {run_dir}: the config differs from the stored one in "
                          f"{', '.join(diff)} (only {', '.join(RESUMABLE_KEYS)} may change on resume)", file=sys.stderr)
                    return 2
                if given["train"]["total_timesteps"] != stored["train"]["total_timesteps"]:
                    cfg = given
                    tmp = stored_path.with_suffix(".yaml.tmp")
                    tmp.write_text(yaml.safe_dump(cfg, sort_keys=False))
                    os.replace(tmp, stored_path)
        else:
            if not args.config:
                print("error: cabletow train needs --config FILE (or --resume RUN_DIR)", file=sys.stderr)
                return 2
            cfg = resolve_config(args.config, args.set)
            run_dir = Path(args.run_dir or Path("runs") / "train" / cfg["name"])
            if (run_dir / "checkpoints" / "latest.json").exists():
                print(f"error: {run_dir} already holds a run; use --resume {run_dir} or another --run-dir",
                      file=sys.stderr)
                return 2
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        if cfg["train"]["framework"] == "rllib":
            from .rllib_train import train_rllib

            summary = train_rllib(cfg, run_dir, progress=not args.no_progress, resume=bool(args.resume))
        else:
            summary = train(cfg, run_dir, resume=bool(args.resume), progress=not args.no_progress)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=2))
    return 130 if summary["interrupted"] else 0  # 130: the shell's code for an end by Ctrl-C


def main(argv: Sequence[str] | None = None) -> int:  # pragma: no cover - `python -m agents.train`
    parser = argparse.ArgumentParser(prog="cabletow train", description=__doc__.split("\n")[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

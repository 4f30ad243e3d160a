"""Behaviour cloning and DAgger into the SB3 network that PPO trains.

The learner is a stable-baselines3 ``PPO`` model built exactly as ``cabletow
train`` builds it (:func:`agents.train._make_model`: same ``ActorCriticPolicy``,
``net_arch``, activation and ``log_std_init``), so a cloned policy is a PPO
starting point with no conversion (``train.init_from: <clone>.zip``) and runs as
``ppo:<clone>.zip`` through the same policy interface and evaluation path.

* :func:`behaviour_clone` fits the policy's Gaussian to the demonstrations by
  maximum likelihood: loss = -log pi(a | s) over (observation, action) rows,
  one row per robot and step (parameter sharing), with observations
  normalized by the data's mean and variance as ``VecNormalize`` would (the
  statistics travel in the checkpoint, and fine-tuning starts from them).
  A validation split of whole episodes reports generalization, and the
  epoch with the best validation loss is kept.
* :func:`dagger` (Ross et al., 2011): round k lets the learner drive (the expert
  drives a whole episode with probability ``beta_k``), the expert labels every
  state the learner visits (it replans from the env's snapshot while the
  learner's actions are applied), the labelled episodes are appended to the
  dataset, and the policy is retrained on the aggregate.

The ``imitation`` library would be the library for this, but its 1.0.1
release pins gymnasium~=0.29 and stable-baselines3~=2.2.1, incompatible with
this project's stack, hence this small implementation against SB3's policy API.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .dataset import DatasetError, EpisodeReader, load_transitions

HELP = "behaviour cloning (and DAgger) from recorded episodes"

__all__ = ["make_learner", "behaviour_clone", "save_clone", "dagger", "add_arguments", "run", "IMITATION_DEFAULTS"]

#: Settings of a cloning run (``cabletow imitate --set bc.epochs=50``).
IMITATION_DEFAULTS: dict[str, Any] = {
    "bc": {"epochs": 40, "batch_size": 512, "learning_rate": 1e-3, "weight_decay": 0.0, "val_fraction": 0.1,
           "seed": 0, "successful_only": True, "min_log_std": -2.0},
    "ppo": {"net_arch": [128, 128], "log_std_init": -0.5},
    # waypoint-feature settings to train under (e.g. {past_goal: extend}); {}: those the data was recorded
    # with.  Other settings than the data's replay its episodes (agents.refeature).
    "waypoints": {},
}


def make_learner(obs_dim: int, ppo: Mapping[str, Any] | None = None, seed: int = 0):
    """A fresh SB3 PPO model with the network ``cabletow train`` builds for ``obs_dim`` inputs."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    from .train import DEFAULTS, _make_model

    class _Env(gym.Env):
        """The smallest env that gives SB3 the learner's spaces (never stepped)."""

        def __init__(self):
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
            self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)

        def reset(self, seed=None, options=None):  # pragma: no cover - never stepped
            super().reset(seed=seed)
            return np.zeros(self.observation_space.shape, np.float32), {}

        def step(self, action):  # pragma: no cover - never stepped
            raise RuntimeError("the imitation learner's placeholder env is not for stepping")

    # n_steps = batch_size: the placeholder is never rolled out; this only keeps SB3's batch-size check quiet
    cfg = {"ppo": {**DEFAULTS["ppo"], **dict(ppo or {}), "n_steps": 256, "batch_size": 256},
           "train": {**DEFAULTS["train"], "seed": int(seed)}}
    return _make_model(cfg, DummyVecEnv([_Env]), tb_dir=Path(os.devnull))


def _episode_split(episode: np.ndarray, val_fraction: float, rng: np.random.Generator) -> np.ndarray:
    """Boolean mask of validation rows: whole episodes, about ``val_fraction`` of them (none if < 2)."""
    ids = np.unique(episode)
    if len(ids) < 2 or val_fraction <= 0:
        return np.zeros(len(episode), bool)
    k = max(1, int(round(val_fraction * len(ids))))
    val_ids = rng.choice(ids, size=min(k, len(ids) - 1), replace=False)
    return np.isin(episode, val_ids)


def behaviour_clone(model: Any, obs: np.ndarray, actions: np.ndarray, episode: np.ndarray | None = None,
                    epochs: int = 40, batch_size: int = 512, learning_rate: float = 1e-3, weight_decay: float = 0.0,
                    val_fraction: float = 0.1, seed: int = 0, min_log_std: float = -2.0,
                    normalize: Mapping[str, Any] | None = None,
                    on_epoch: Callable[[int, dict[str, float]], None] | None = None) -> dict[str, Any]:
    """Fit ``model.policy`` to (obs, action) rows by maximum likelihood; returns the normalization and history.

    ``normalize``: observation statistics to use (``{"mean", "var", "clip_obs", "epsilon"}``), e.g. those
    of an earlier round; default: computed from ``obs``.  ``min_log_std`` floors the Gaussian's log
    standard deviation so the clone keeps some exploration noise for PPO fine-tuning.
    """
    import torch

    obs = np.asarray(obs, np.float32)
    actions = np.asarray(actions, np.float32)
    if obs.ndim != 2 or actions.shape != (len(obs), 3):
        raise ValueError(f"behaviour_clone needs obs [N, D] and actions [N, 3], got {obs.shape} and {actions.shape}")
    D = int(model.observation_space.shape[0])
    if obs.shape[1] != D:
        raise DatasetError(f"the data has {obs.shape[1]} observation values per agent, the network takes {D}")
    if not np.isfinite(obs).all() or not np.isfinite(actions).all():
        raise DatasetError("the data holds NaN or inf")
    if epochs < 1 or batch_size < 1:
        raise ValueError(f"epochs and batch_size must be >= 1, got {epochs} and {batch_size}")
    if normalize is None:
        normalize = {"mean": obs.mean(0).astype(np.float64).tolist(), "var": obs.var(0).astype(np.float64).tolist(),
                     "clip_obs": 10.0, "epsilon": 1e-8}
    mean = np.asarray(normalize["mean"], np.float64)
    std = np.sqrt(np.asarray(normalize["var"], np.float64) + float(normalize["epsilon"]))
    x = np.clip((obs - mean) / std, -normalize["clip_obs"], normalize["clip_obs"]).astype(np.float32)
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    val = _episode_split(episode if episode is not None else np.arange(len(x)), val_fraction, rng)
    xt, at = torch.as_tensor(x), torch.as_tensor(actions)
    tr_idx, va_idx = np.flatnonzero(~val), np.flatnonzero(val)
    policy = model.policy
    policy.set_training_mode(True)
    params = [p for name, p in policy.named_parameters() if not name.startswith(("value_net", "mlp_extractor.value_net"))]
    opt = torch.optim.Adam(params, lr=learning_rate, weight_decay=weight_decay)

    def nll(idx: np.ndarray) -> torch.Tensor:
        dist = policy.get_distribution(xt[idx])
        return -dist.log_prob(at[idx]).mean()

    def mae(idx: np.ndarray) -> float:
        with torch.no_grad():
            mu = policy.get_distribution(xt[idx]).distribution.mean.clamp(-1, 1)
            return float((mu - at[idx]).abs().mean())

    history = []
    best = (np.inf, None, -1)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        for ep in range(int(epochs)):
            perm = rng.permutation(tr_idx)
            losses = []
            for k in range(0, len(perm), batch_size):
                b = perm[k:k + batch_size]
                loss = nll(b)
                opt.zero_grad()
                loss.backward()
                opt.step()
                with torch.no_grad():
                    policy.log_std.clamp_(min=min_log_std)
                losses.append(loss.item())
            with torch.no_grad():
                row = {"epoch": ep + 1, "train_nll": float(np.mean(losses)), "train_mae": mae(tr_idx[:20000])}
                if len(va_idx):
                    row["val_nll"] = float(nll(va_idx))
                    row["val_mae"] = mae(va_idx)
            history.append(row)
            score = row.get("val_nll", row["train_nll"])
            if score < best[0]:
                best = (score, {k: v.detach().clone() for k, v in policy.state_dict().items()}, ep + 1)
            if on_epoch is not None:
                on_epoch(ep + 1, row)
    finally:
        torch.set_num_threads(threads)
    policy.load_state_dict(best[1])
    policy.set_training_mode(False)
    return {"normalize": dict(normalize), "history": history, "best_epoch": best[2],
            "train_rows": int(len(tr_idx)), "val_rows": int(len(va_idx))}


def save_clone(model: Any, path: str | Path, normalize: Mapping[str, Any], header: Mapping[str, Any],
               info: Mapping[str, Any]) -> Path:
    """Save ``model`` as a ``ppo:PATH`` checkpoint with the metadata :class:`~agents.ppo_policy.PPOPolicy` reads.

    ``header``: the dataset header (its fingerprint and waypoint settings become the checkpoint's).
    A JSON file beside the zip records ``info`` (datasets, settings, history, commands).
    """
    from .ppo_policy import META_KEY

    path = Path(path)
    if path.suffix != ".zip":
        path = path.with_suffix(".zip")
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {"obs_dim": int(model.observation_space.shape[0]), "waypoints": header.get("waypoints"),
            "normalize": dict(normalize), "fingerprint": header.get("fingerprint"),
            "fingerprint_hash": header.get("fingerprint_hash"),
            "trained_on": {"imitation": True, **{k: info[k] for k in ("datasets",) if k in info}}}
    setattr(model, META_KEY, meta)
    tmp = path.with_name(path.stem + ".tmp.zip")
    model.save(str(tmp))
    os.replace(tmp, path)
    path.with_suffix(".json").write_text(json.dumps(dict(info), indent=1, default=float))
    return path


def _dataset_header(paths: Sequence[str | Path]) -> dict[str, Any]:
    headers = []
    for p in paths:
        with EpisodeReader(p) as r:
            headers.append(r.header)
    for p, h in zip(paths[1:], headers[1:]):
        if h != headers[0]:
            diff = sorted(k for k in set(h) | set(headers[0]) if h.get(k) != headers[0].get(k))
            raise DatasetError(f"{p} was recorded with other settings than {paths[0]} ({', '.join(diff)})")
    if headers[0].get("waypoints") is None:
        raise DatasetError(f"{paths[0]} has no waypoint features; the learned agents need them "
                           "(collect without --no-waypoints)")
    return headers[0]


def clone_from_files(paths: Sequence[str | Path], out: str | Path, settings: Mapping[str, Any] | None = None,
                     init_from: str | None = None, progress: bool = True,
                     command: str = "") -> dict[str, Any]:
    """Behaviour-clone a policy from dataset files and save it; returns the info dict."""
    s = {k: {**v, **dict((settings or {}).get(k, {}))} for k, v in IMITATION_DEFAULTS.items()}
    bc = s["bc"]
    paths = [str(p) for p in paths]
    header = _dataset_header(paths)
    if s["waypoints"]:
        from .observation import DEFAULT_WAYPOINTS, waypoint_settings

        unknown = sorted(set(s["waypoints"]) - set(DEFAULT_WAYPOINTS))
        if unknown:
            raise ValueError(f"unknown waypoint setting(s) {unknown}; allowed: {', '.join(DEFAULT_WAYPOINTS)}")
        header = {**header, "waypoints": {**waypoint_settings(header["waypoints"]), **s["waypoints"]}}
    data = load_transitions(paths, with_waypoints=True, successful_only=bc["successful_only"],
                            waypoints=s["waypoints"] or None)
    obs_dim = data["obs"].shape[1]
    model = make_learner(obs_dim, s["ppo"], seed=bc["seed"])
    normalize = None
    if init_from:
        from .ppo_policy import PPOPolicy

        src = PPOPolicy.load(init_from)
        model.policy.load_state_dict(src.model.policy.state_dict())
        normalize = src.meta.get("normalize")
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=bc["epochs"], desc="behaviour cloning", unit="epoch", leave=False)

    def on_epoch(k, row):
        if bar is not None:
            bar.update(1)
            bar.set_postfix({k2: f"{v:.3f}" for k2, v in row.items() if k2 != "epoch"})

    t0 = time.perf_counter()
    try:
        res = behaviour_clone(model, data["obs"], data["actions"], data["episode"], epochs=bc["epochs"],
                              batch_size=bc["batch_size"], learning_rate=bc["learning_rate"],
                              weight_decay=bc["weight_decay"], val_fraction=bc["val_fraction"], seed=bc["seed"],
                              min_log_std=bc["min_log_std"], normalize=normalize, on_epoch=on_epoch)
    finally:
        if bar is not None:
            bar.close()
    episodes = len(np.unique(data["episode"]))
    info = {"datasets": paths, "settings": s, "episodes": int(episodes), "transitions": int(len(data["obs"])),
            "env_steps": int(data["env_steps"]),
            "fit_wall_s": time.perf_counter() - t0, "best_epoch": res["best_epoch"], "history": res["history"],
            "fingerprint_hash": header.get("fingerprint_hash"), "init_from": init_from or "", "command": command}
    save_clone(model, out, res["normalize"], header, info)
    return info


def dagger(expert: "str | Any", scenarios: Sequence[str], dataset: str | Path, out_dir: str | Path, rounds: int = 3,
           episodes: int = 4, seed: int = 50_000, betas: Sequence[float] | None = None,
           n_robots: Sequence[int | None] = (None,), settings: Mapping[str, Any] | None = None,
           initial: str | None = None, max_cycles: int | None = None, progress: bool = True,
           on_checkpoint: Callable[[str, str, str, int], None] | None = None) -> list[dict[str, Any]]:
    """DAgger rounds on top of a demonstration file (appended to in place); returns one record per round.

    ``initial``: a cloned checkpoint to start from (default: clone ``dataset`` first).  Round k's
    episodes use seeds ``seed + 1000 k + j`` and the tag ``dagger=<k>``; ``betas[k]`` (default
    ``0.5 ** (k + 1)``) is the chance that the expert drives a whole episode.
    ``on_checkpoint(path, phase, label, env_steps)`` is called for every checkpoint written.
    """
    from .collect import collect
    from .ppo_policy import PPOPolicy

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if initial is None:
        initial = str(out_dir / "round_0.zip")
        info0 = clone_from_files([dataset], initial, settings, progress=progress)
        if on_checkpoint is not None:
            on_checkpoint(initial, "bc", "BC", info0["env_steps"])
    records = []
    current = initial
    for k in range(1, rounds + 1):
        beta = float(betas[k - 1]) if betas is not None else 0.5 ** k
        learner = PPOPolicy.load(current)
        learner.name = f"dagger{k}"
        t0 = time.perf_counter()
        stats = collect(learner, scenarios, dataset, episodes, seed=seed + 1000 * k, n_robots=n_robots,
                        label_with=expert, beta=beta, tag=f"dagger={k}", max_cycles=max_cycles, progress=progress)
        collect_s = time.perf_counter() - t0
        nxt = str(out_dir / f"round_{k}.zip")
        info = clone_from_files([dataset], nxt, settings, init_from=current, progress=progress)
        records.append({"round": k, "beta": beta, "collect": stats, "collect_wall_s": collect_s,
                        "checkpoint": nxt, "transitions": info["transitions"], "env_steps": info["env_steps"],
                        "best_epoch": info["best_epoch"]})
        if on_checkpoint is not None:
            on_checkpoint(nxt, "dagger", f"DAgger {k}", info["env_steps"])
        current = nxt
    return records


# ---------------------------------------------------------------------------- CLI


def _settings_from_sets(sets: Sequence[str]) -> dict[str, Any]:
    import yaml

    from .observation import DEFAULT_WAYPOINTS

    keys = {**IMITATION_DEFAULTS, "waypoints": DEFAULT_WAYPOINTS}
    out: dict[str, Any] = {}
    for item in sets:
        key, eq, value = item.partition("=")
        parts = key.split(".")
        if not eq or len(parts) != 2 or parts[0] not in keys or parts[1] not in keys[parts[0]]:
            allowed = ", ".join(f"{g}.{k}" for g, d in keys.items() for k in d)
            raise ValueError(f"--set expects KEY=VALUE with KEY one of {allowed}; got {item!r}")
        out.setdefault(parts[0], {})[parts[1]] = yaml.safe_load(value)
    return out


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", nargs="+", required=True, help="HDF5 files written by 'cabletow collect'")
    p.add_argument("--out", required=True, help="checkpoint to write (.zip; a .json with the details beside it)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="e.g. bc.epochs=60, bc.learning_rate=5e-4, ppo.net_arch=[256,256] (repeatable)")
    p.add_argument("--init-from", default=None, help="start from this checkpoint's weights and statistics")
    p.add_argument("--dagger-rounds", type=int, default=0, help="DAgger rounds after cloning (needs --scenario)")
    p.add_argument("--dagger-episodes", type=int, default=4, help="episodes per scenario per DAgger round")
    p.add_argument("--scenario", nargs="+", default=None, help="DAgger: scenes the learner drives in")
    p.add_argument("--expert", default="expert", help="DAgger: the labelling policy")
    p.add_argument("--eval-scenario", nargs="+", default=None,
                   help="evaluate every checkpoint written on these scenes (for the learning curve)")
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--eval-seed", type=int, default=0)
    p.add_argument("--curve", default=None, help="learning-curve JSON to append the evaluations to")
    p.add_argument("--plot", default=None, help="write the learning curve as a figure (png/pdf/svg)")
    p.add_argument("--no-progress", action="store_true")


def run(args: argparse.Namespace) -> int:
    from .learning_curve import evaluate_point, load_curve, plot_learning_curve, save_curve

    curve_path = args.curve or (str(Path(args.out).with_suffix("")) + ".curve.json")

    def on_checkpoint(path: str, phase: str, label: str, env_steps: int) -> None:
        if not args.eval_scenario:
            return
        pts = load_curve(curve_path)
        pts.append(evaluate_point(path, phase, label, env_steps, args.eval_scenario, args.eval_episodes,
                                  args.eval_seed, progress=not args.no_progress))
        save_curve(curve_path, pts)
        if args.plot:
            plot_learning_curve(pts, args.plot)

    try:
        settings = _settings_from_sets(args.set)
        cmd = "cabletow imitate " + " ".join(sys.argv[2:]) if len(sys.argv) > 2 else ""
        if args.dagger_rounds:
            if not args.scenario:
                raise ValueError("--dagger-rounds needs --scenario (the scenes the learner drives in)")
            if len(args.data) != 1:
                raise ValueError("DAgger appends to one dataset file; give one --data file")
            out = Path(args.out)
            records = dagger(args.expert, args.scenario, args.data[0], out.with_suffix(""), rounds=args.dagger_rounds,
                             episodes=args.dagger_episodes, settings=settings, initial=args.init_from,
                             progress=not args.no_progress, on_checkpoint=on_checkpoint)
            import shutil

            shutil.copy(records[-1]["checkpoint"], out.with_suffix(".zip"))
            shutil.copy(Path(records[-1]["checkpoint"]).with_suffix(".json"), out.with_suffix(".json"))
            print(json.dumps(records, indent=1, default=float))
        else:
            info = clone_from_files(args.data, args.out, settings, init_from=args.init_from,
                                    progress=not args.no_progress, command=cmd)
            on_checkpoint(str(Path(args.out).with_suffix(".zip")), "bc", "BC", info["env_steps"])
            last = info["history"][info["best_epoch"] - 1]
            print(f"wrote {Path(args.out).with_suffix('.zip')}: {info['episodes']} episodes, {info['transitions']} "
                  f"rows, best epoch {info['best_epoch']} ({', '.join(f'{k} {v:.4f}' for k, v in last.items() if k != 'epoch')})")
    except (DatasetError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0

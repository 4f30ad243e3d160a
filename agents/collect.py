"""``cabletow collect``: record whole episodes of any policy into one HDF5 dataset.

    cabletow collect --policy expert --scenario open_field cluttered --n-robots 3 \\
        --episodes 20 --seed 0 --out runs/data/expert.h5

Work is split into independent units, one episode each: (scenario, team size,
load, seed), with seeds ``seed, seed + 1, ..., seed + episodes - 1`` for every
scenario and team size, as ``cabletow eval`` uses them.  The units already in
the file are skipped, so rerunning the same command resumes where a killed
collector stopped, with nothing lost or duplicated (:mod:`agents.dataset`).
Episodes are played through the shared evaluation path
(:func:`cabletow_env.evaluation.run_episode`), so their stored metrics are the
ones ``cabletow eval`` reports.

Besides the env's own observation, every step stores the learned agents' A*
waypoint features (:class:`agents.observation.WaypointFeatures`, the settings
of :data:`agents.observation.DEFAULT_WAYPOINTS`), so the data feeds behaviour
cloning of the PPO network directly.  ``--label-with POLICY`` (DAgger) also
asks a second policy, usually the expert, for its action at every state the
acting policy visits and stores it as ``expert_actions``.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import signal
import sys
import time
from importlib import metadata
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from cabletow_env.evaluation import make_env, run_episode
from cabletow_env.fingerprint import env_fingerprint, fingerprint_hash
from cabletow_env.policy import Policy, make_policy

from .dataset import DatasetError, EpisodeBuffer, EpisodeWriter, unit_key
from .observation import WaypointFeatures

HELP = "record episodes of a policy into an HDF5 dataset"

__all__ = ["EpisodeRecorder", "LabelledPolicy", "CollectUnit", "collect", "collect_unit", "dataset_header", "add_arguments", "run"]


def package_version() -> str:
    try:
        return metadata.version("cabletow")
    except metadata.PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "unknown"


def default_waypoints() -> dict[str, Any]:
    from .observation import DEFAULT_WAYPOINTS

    return dict(DEFAULT_WAYPOINTS)


def dataset_header(env: Any, waypoints: Mapping[str, Any] | None) -> dict[str, Any]:
    """What every episode of one file shares (checked when a file is appended to)."""
    fp = env_fingerprint(env)
    base = env.unwrapped
    return {"fingerprint": fp, "fingerprint_hash": fingerprint_hash(fp), "obs_dim": int(base.layout.size),
            "obs_names": list(base.layout.names), "waypoints": dict(waypoints) if waypoints else None}


def _spec_dict(spec: Any) -> dict[str, Any]:
    d = dataclasses.asdict(spec)
    d["obstacles"] = [np.asarray(o).tolist() for o in spec.obstacles]
    return d


class EpisodeRecorder:
    """An observer for :func:`run_episode` that fills an :class:`EpisodeBuffer`.

    ``labeler``: a :class:`LabelledPolicy` whose per-step expert labels are stored beside the actions.
    """

    def __init__(self, waypoints: Mapping[str, Any] | None = None, labeler: "LabelledPolicy | None" = None):
        self.wp_cfg = dict(waypoints) if waypoints else None
        self.labeler = labeler
        self.buf = EpisodeBuffer()
        self.features: WaypointFeatures | None = None

    def _observation(self, env: Any, obs: Mapping[str, np.ndarray], infos: Mapping[str, Any] | None) -> None:
        base = env.unwrapped
        agents = base.possible_agents
        o = np.stack([np.asarray(obs[a], np.float32) for a in agents])
        state = base.state()
        n = base.n
        cab = state[7 + 7 * n: 7 + 11 * n].reshape(n, 4)  # length/l0, angle, tension/200, taut (see state())
        tension = np.array([infos[a]["tension"] for a in agents], np.float32) if infos else cab[:, 2] * 200.0
        taut = np.array([infos[a]["taut"] for a in agents], bool) if infos else cab[:, 3] > 0.5
        wp = None
        if self.features is not None:
            wp = self.features(base.snapshot())
        self.buf.add_observation(o, state, tension, taut, wp)

    def __call__(self, env: Any, obs: Mapping[str, np.ndarray], actions: Mapping[str, np.ndarray] | None = None,
                 rewards: Mapping[str, float] | None = None, terminations: Mapping[str, bool] | None = None,
                 truncations: Mapping[str, bool] | None = None, infos: Mapping[str, Any] | None = None) -> None:
        base = env.unwrapped
        agents = base.possible_agents
        if actions is None:  # after reset
            self.buf = EpisodeBuffer()
            if self.wp_cfg is not None:
                self.features = WaypointFeatures(**self.wp_cfg)
                self.features.reset(base.snapshot())
            self._observation(env, obs, infos)
            return
        a = np.stack([np.clip(np.asarray(actions[ag], np.float64), -1.0, 1.0) for ag in agents])
        first = agents[0]
        label = None
        if self.labeler is not None:
            label = np.stack([self.labeler.last_labels[ag] for ag in agents])
        self.buf.add_step(a, float(rewards[first]), bool(terminations[first]), bool(truncations[first]), label)
        self._observation(env, obs, infos)


class LabelledPolicy(Policy):
    """Acts with ``actor`` (with probability ``1 - beta`` per episode, else with ``labeler``) and records
    ``labeler``'s action at every visited state in :attr:`last_labels` (DAgger's data collection).

    Both policies are reset on the same env and asked at every step; the labeler (the expert) replans
    from the env's snapshot, so its labels are its answers at the states the actor leads to.
    """

    def __init__(self, actor: Policy, labeler: Policy, beta: float = 0.0):
        if not 0.0 <= beta <= 1.0:
            raise ValueError(f"beta must be in [0, 1], got {beta!r}")
        self.actor, self.labeler, self.beta = actor, labeler, float(beta)
        self.name = f"{actor.name}+labels:{labeler.name}"
        self.last_labels: dict[str, np.ndarray] = {}
        self.expert_drives = False
        self.label_time_s = 0.0

    def reset(self, env: Any, seed: int | None = None) -> None:
        super().reset(env, seed)
        self.actor.reset(env, seed)
        self.labeler.reset(env, seed)
        rng = np.random.default_rng(None if seed is None else [int(seed), 7919])
        self.expert_drives = bool(rng.random() < self.beta)
        # only the driver's actions reach the env: the other one must not judge its plans by their effect
        self.labeler.set_acting(self.expert_drives)
        self.actor.set_acting(not self.expert_drives)
        self.label_time_s = 0.0

    def act(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        t0 = time.perf_counter()
        labels = self.labeler.act(observations)
        self.label_time_s += time.perf_counter() - t0
        self.last_labels = {a: np.clip(np.asarray(v, np.float32), -1.0, 1.0) for a, v in labels.items()}
        own = self.actor.act(observations)
        return labels if self.expert_drives else own

    def metrics(self) -> dict[str, Any]:
        return {**self.labeler.metrics(), "expert_drives": self.expert_drives, "label_time_s": self.label_time_s}

    def close(self) -> None:
        self.actor.close()
        self.labeler.close()


def _policy_config(policy: Policy) -> dict[str, Any]:
    cfg = getattr(policy, "cfg", None)
    if isinstance(cfg, Mapping):
        return dict(cfg)
    meta = getattr(policy, "meta", None)
    if isinstance(meta, Mapping):
        return {k: v for k, v in meta.items() if k != "normalize"}
    return {}


def _record(env: Any, pol: Policy, actor: Policy, labeler: "LabelledPolicy | None", wp_cfg: Any, key: str, s: int,
            tag: str, fp_hash: str, extra_attrs: Mapping[str, Any] | None) -> tuple[EpisodeBuffer, dict[str, Any], float]:
    """Play unit ``key`` (seed ``s``) on ``env``: its buffer, its attributes and the labelling time."""
    rec = EpisodeRecorder(wp_cfg, labeler)
    res = run_episode(env, pol, seed=s, observer=rec)
    base = env.unwrapped
    attrs = {"unit": key, "scenario": base.spec_.name, "scenario_spec": _spec_dict(base.spec_),
             "n_robots": base.n, "load": base.load_name, "seed": int(s), "policy": pol.name,
             "actor": actor.name, "labeler": labeler.labeler.name if labeler else "",
             "policy_config": _policy_config(actor), "package_version": package_version(),
             "fingerprint_hash": fp_hash, "metrics": res.metrics, "tag": tag, **dict(extra_attrs or {})}
    return rec.buf, attrs, (labeler.label_time_s if labeler is not None else 0.0)


@dataclasses.dataclass(frozen=True)
class CollectUnit:
    """One episode of a collection as plain data, for a worker process (``--backend ray``)."""

    key: str
    policy: str
    label_with: str | None
    beta: float
    scenario: str
    n_robots: int | None
    load: str | None
    max_cycles: int | None
    lidar: bool
    seed: int
    waypoints: Any
    tag: str
    fp_hash: str
    extra_attrs: Mapping[str, Any]
    cpus: int = 1


def collect_unit(u: CollectUnit) -> tuple[EpisodeBuffer, dict[str, Any], float]:
    """Build the env and the policies of ``u`` and record its episode (a Ray task's body)."""
    actor = make_policy(u.policy)
    pol: Policy = actor
    labeler = None
    if u.label_with is not None:
        labeler = LabelledPolicy(actor, make_policy(u.label_with), u.beta)
        pol = labeler
    (labeler.labeler if labeler is not None else actor).set_cpu_budget(u.cpus)
    env = make_env(u.scenario, n_robots=u.n_robots, load=u.load, max_cycles=u.max_cycles, lidar=u.lidar)
    try:
        return _record(env, pol, actor, labeler, u.waypoints, u.key, u.seed, u.tag, u.fp_hash, u.extra_attrs)
    finally:
        pol.close()
        env.close()


def collect(policy: str | Policy, scenarios: Sequence[str], out: str | Path, episodes: int, seed: int = 0,
            n_robots: Sequence[int | None] = (None,), load: str | None = None, lidar: bool = True,
            waypoints: Mapping[str, Any] | None | bool = True, max_cycles: int | None = None,
            label_with: str | Policy | None = None, beta: float = 0.0, tag: str = "",
            progress: bool = True, extra_attrs: Mapping[str, Any] | None = None, backend: str = "local",
            address: str | None = None, cpus: int = 1) -> dict[str, Any]:
    """Record the missing units of the sweep into ``out``; returns counts and timings.

    ``tag`` distinguishes sweeps of the same scenes and seeds in one file (DAgger rounds use
    ``round=<k>``); it is part of every unit key.

    ``backend="ray"`` plays every missing unit as one Ray task (``cpus`` CPUs each, the budget of
    the expert's mode pool) at ``address`` (see :mod:`cabletow_env.backends`), and this process
    writes each episode as its task finishes (file order is completion order; the unit keys are what
    resume uses).  A unit whose task fails twice is not written: ``stats["failed"]`` lists it with
    its reason, and rerunning the command retries it.  Policies must then be spec strings.
    """
    if backend not in ("local", "ray"):
        raise ValueError(f"unknown backend {backend!r}; allowed: local, ray")
    if backend == "ray" and not (isinstance(policy, str) and (label_with is None or isinstance(label_with, str))):
        raise ValueError("backend 'ray' needs the policies as spec strings (e.g. 'expert', 'ppo:PATH')")
    if not isinstance(cpus, int) or cpus < 1:
        raise ValueError(f"cpus must be a positive integer, got {cpus!r}")
    if not isinstance(episodes, int) or isinstance(episodes, bool) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    if not scenarios:
        raise ValueError("collect needs at least one scenario")
    wp_cfg = default_waypoints() if waypoints is True else (dict(waypoints) if waypoints else None)
    actor = make_policy(policy) if isinstance(policy, str) else policy
    pol: Policy = actor
    labeler = None
    if label_with is not None:
        labeler = LabelledPolicy(actor, make_policy(label_with) if isinstance(label_with, str) else label_with, beta)
        pol = labeler
    envs: dict[tuple[str, Any], Any] = {}
    units = []
    for sc in scenarios:
        for n in n_robots:
            env = make_env(sc, n_robots=n, load=load, max_cycles=max_cycles, lidar=lidar)
            envs[(sc, n)] = env
            base = env.unwrapped
            for k in range(episodes):
                key = unit_key(base.spec_.name, base.n, base.load_name, seed + k) + (f"|{tag}" if tag else "")
                units.append((key, sc, n, seed + k))
    first_env = next(iter(envs.values()))
    writer = EpisodeWriter(out, dataset_header(first_env, wp_cfg))
    for env in envs.values():
        h = dataset_header(env, wp_cfg)
        if h != writer.header:
            raise DatasetError(f"scenario {env.unwrapped.spec_.name!r} has other physics or observation settings "
                               "than the first scenario; collect it into another file")
    done = writer.units()
    todo = [u for u in units if u[0] not in done]
    stats = {"out": str(out), "units": len(units), "skipped": len(units) - len(todo), "recorded": 0,
             "steps": 0, "wall_s": 0.0, "label_time_s": 0.0, "successes": 0, "failed": []}
    bar = None
    if progress and todo:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(todo), desc=f"collect {pol.name}", unit="ep", leave=False,
                   mininterval=1.0 if sys.stderr.isatty() else 30.0)
    stop = {"flag": False, "writing": False}
    main_pid = os.getpid()

    def _on_signal(signum, frame):  # finish a write in progress, then stop
        if os.getpid() != main_pid:  # a forked worker (the expert's mode pool) inherited this handler
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        if stop["writing"]:
            stop["flag"] = True
        else:
            raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, _on_signal) if _main_thread() else None
    t_start = time.perf_counter()
    try:
        def write(buf: EpisodeBuffer, attrs: dict[str, Any], label_s: float) -> None:
            stop["writing"] = True
            writer.append(buf, attrs)
            stop["writing"] = False
            stats["recorded"] += 1
            stats["steps"] += len(buf.actions)
            stats["successes"] += int(bool(attrs["metrics"].get("success")))
            stats["label_time_s"] += label_s
            if bar is not None:
                bar.update(1)
                bar.set_postfix(steps=stats["steps"], success=f"{stats['successes']}/{stats['recorded']}")
            if stop["flag"]:
                raise KeyboardInterrupt

        fp_hash = writer.header["fingerprint_hash"]
        if backend == "ray":
            jobs = [CollectUnit(key, policy, label_with, float(beta), sc, n, load, max_cycles, lidar, s, wp_cfg, tag,
                                fp_hash, dict(extra_attrs or {}), cpus) for key, sc, n, s in todo]
            _collect_ray(jobs, address, write, stats)
        else:
            for key, sc, n, s in todo:
                write(*_record(envs[(sc, n)], pol, actor, labeler, wp_cfg, key, s, tag, fp_hash, extra_attrs))
    finally:
        stats["wall_s"] = time.perf_counter() - t_start
        if bar is not None:
            bar.close()
        if old is not None:
            signal.signal(signal.SIGTERM, old)
        pol.close()
        for env in envs.values():
            env.close()
    return stats


def _collect_ray(jobs: Sequence[CollectUnit], address: str | None, write: Any, stats: dict[str, Any]) -> None:
    """Run ``jobs`` as Ray tasks (retried once), handing each finished episode to ``write``."""
    from cabletow_env.backends import _ray, connect, ray_as_completed

    started = connect(address)
    results = ray_as_completed(collect_unit, jobs, [j.cpus for j in jobs])
    try:
        for i, out, reason in results:
            if reason is not None:  # recorded, retried by a rerun
                stats["failed"].append({"unit": jobs[i].key, "reason": reason})
            else:
                write(*out)
    finally:
        results.close()  # cancels whatever is still pending
        if started:
            _ray().shutdown()


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--policy", required=True, help="the acting policy (random, scripted, expert, ppo:PATH, ...)")
    p.add_argument("--scenario", nargs="+", required=True)
    p.add_argument("--n-robots", type=int, nargs="+", default=None)
    p.add_argument("--load", default=None, help="nominal or heavy (default: each scenario's)")
    p.add_argument("--episodes", type=int, required=True, help="episodes per scenario and team size")
    p.add_argument("--seed", type=int, default=0, help="first seed; episode k uses seed + k")
    p.add_argument("--out", required=True, help="HDF5 file to create or append to")
    p.add_argument("--max-cycles", type=int, default=None)
    p.add_argument("--no-lidar", action="store_true", help="record observations without the LiDAR block")
    p.add_argument("--no-waypoints", action="store_true", help="do not store the A* waypoint features")
    p.add_argument("--label-with", default=None, metavar="POLICY",
                   help="also store this policy's action at every visited state (DAgger labels)")
    p.add_argument("--beta", type=float, default=0.0,
                   help="with --label-with: probability that the labeler drives an episode")
    p.add_argument("--tag", default="", help="a name for this sweep, part of every unit key")
    p.add_argument("--backend", default="local", choices=["local", "ray"],
                   help="play the episodes here one by one (local) or as one Ray task each (ray)")
    p.add_argument("--address", default=None,
                   help="with --backend ray: 'auto' (a running cluster) or HOST:PORT; default: start a local Ray")
    p.add_argument("--task-cpus", type=int, default=1,
                   help="with --backend ray: CPUs per episode (the expert's mode-solving pool)")
    p.add_argument("--no-progress", action="store_true")


def run(args: argparse.Namespace) -> int:
    try:
        stats = collect(args.policy, args.scenario, args.out, args.episodes, seed=args.seed,
                        n_robots=args.n_robots or [None], load=args.load, lidar=not args.no_lidar,
                        waypoints=not args.no_waypoints, max_cycles=args.max_cycles, label_with=args.label_with,
                        beta=args.beta, tag=args.tag, progress=not args.no_progress, backend=args.backend,
                        address=args.address, cpus=args.task_cpus)
    except KeyboardInterrupt:
        print(f"interrupted: the finished episodes are in {args.out}; rerun the same command to resume",
              file=sys.stderr)
        return 130
    except DatasetError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"{args.out}: recorded {stats['recorded']} episodes ({stats['steps']} steps, "
          f"{stats['successes']} successes) in {stats['wall_s']:.1f} s; {stats['skipped']} already there")
    for f in stats["failed"]:
        print(f"failed (not written; rerun the command to retry): {f['unit']}: {f['reason']}", file=sys.stderr)
    return 1 if stats["failed"] else 0

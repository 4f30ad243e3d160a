"""One evaluation path for every policy: same seeds, same metrics.

``run_episode`` plays one seeded episode of any :class:`~cabletow_env.policy.Policy`
and returns the environment's episode metrics, the policy's own figures
(replan times ...) and the policy's compute time per step.  ``evaluate``
repeats it over seeds ``seed, seed + 1, ...`` with a progress bar and
summarizes; ``markdown_table`` renders summaries.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from .policy import Policy, make_policy

__all__ = ["EpisodeResult", "run_episode", "EvalGroup", "evaluate", "evaluate_sweep", "summarize", "markdown_table", "make_env", "bootstrap_ci",
           "is_compute_time", "without_compute_times"]


def make_env(scenario: str, n_robots: int | None = None, load: str | None = None, render_mode: str | None = None,
             max_cycles: int | None = None, **kwargs: Any):
    from . import cabletow_v0

    return cabletow_v0.parallel_env(scenario=scenario, n_robots=n_robots, load=load, render_mode=render_mode,
                                    max_cycles=max_cycles, **kwargs)


@dataclass
class EpisodeResult:
    metrics: dict[str, Any]
    snapshots: list = field(default_factory=list)
    frames: list = field(default_factory=list)
    total_reward: float = 0.0


def run_episode(env, policy: Policy, seed: int, record: bool = False, render: bool = False,
                on_step: Callable[[int], None] | None = None,
                observer: Callable[..., None] | None = None,
                frame_sink: Callable[[np.ndarray], None] | None = None) -> EpisodeResult:
    """Play one episode; ``record`` keeps a snapshot per step, ``render`` keeps rgb frames.

    During the episode the env draws the policy's :meth:`~cabletow_env.policy.Policy.overlay` in
    every frame (``env.unwrapped.set_overlays(policy.overlay)``: ``"rgb_array"`` frames and a
    ``"human"`` window alike); the episode's end clears it.

    ``observer(env, obs, actions=None, rewards=None, terminations=None, truncations=None, infos=None)``
    is called once after the reset (with the first observations only) and after every step with
    that step's actions and results, so recorders (``cabletow collect``) see exactly the episode that
    is evaluated.

    With ``frame_sink`` each rendered frame goes to ``frame_sink(frame)`` as soon as it exists (e.g.
    :meth:`cabletow_env.video.VideoWriter.append`) and ``frames`` stays empty, so an episode's memory
    does not grow with its length (``render`` is implied).
    """
    render = render or frame_sink is not None
    obs, infos = env.reset(seed=seed)
    policy.reset(env, seed=seed)
    if observer is not None:
        observer(env, obs, infos=infos)
    base = env.unwrapped
    base.set_overlays(policy.overlay)
    snaps = [base.snapshot()] if record else []
    frames = []
    sink = frame_sink if frame_sink is not None else frames.append
    if render:
        sink(base.render())
    act_times = []
    total = 0.0
    info_end: dict[str, Any] = {}
    while env.agents:
        t0 = time.perf_counter()
        actions = policy.act(obs)
        act_times.append(time.perf_counter() - t0)
        obs, rewards, terms, truncs, infos = env.step(actions)
        if observer is not None:
            observer(env, obs, actions, rewards, terms, truncs, infos)
        total += float(next(iter(rewards.values()))) if rewards else 0.0
        if record:
            snaps.append(base.snapshot())
        if render:
            sink(base.render())
        if on_step is not None:
            on_step(len(act_times))
        if infos:
            info_end = next(iter(infos.values()))
    base.set_overlays(None)
    metrics = dict(info_end.get("episode") or base.episode_metrics())
    metrics["seed"] = seed
    metrics["policy"] = policy.name
    metrics["scenario"] = base.scenario.name
    metrics["n_robots"] = base.n
    metrics["load"] = base.load_name
    metrics["total_reward"] = total
    metrics["act_time_s_median"] = statistics.median(act_times) if act_times else None
    metrics["act_time_s_max"] = max(act_times) if act_times else None
    metrics.update(policy.metrics())
    return EpisodeResult(metrics, snaps, frames, total)


#: Episode metrics named with "time" that are simulated time, hence outcomes the same on every machine.
SIMULATED_TIMES = frozenset({"time_to_goal_s", "contact_time_s"})


def is_compute_time(key: str) -> bool:
    """Whether an episode metric measures this machine's speed rather than the episode: the compute
    times of acting, planning and labelling (``act_time_s_median``, ``global_plan_time_s``, ...); the
    simulated ``time_to_goal_s`` and ``contact_time_s`` (:data:`SIMULATED_TIMES`) are outcomes."""
    return key not in SIMULATED_TIMES and "time" in key


def without_compute_times(metrics: dict[str, Any]) -> dict[str, Any]:
    """An episode's metrics without its compute times: what must be identical when the same seeded
    episode runs again, in another process or on another machine."""
    return {k: v for k, v in metrics.items() if not is_compute_time(k)}


@dataclass(frozen=True)
class EvalGroup:
    """One row of an evaluation table: ``episodes`` seeded episodes (seeds ``seed``, ``seed + 1``, ...)
    of the policy spec ``policy`` on ``scenario``; ``cpus``: CPUs per episode (the policy's budget)."""

    policy: str
    scenario: str
    episodes: int
    seed: int = 0
    n_robots: int | None = None
    load: str | None = None
    cpus: int | None = None
    env_kwargs: dict = field(default_factory=dict)
    policy_kwargs: dict = field(default_factory=dict)

    def tasks(self) -> list:
        from .backends import EpisodeTask

        if not isinstance(self.episodes, int) or self.episodes < 1:
            raise ValueError(f"episodes must be a positive integer, got {self.episodes!r}")
        if self.cpus is not None and (not isinstance(self.cpus, int) or self.cpus < 1):
            raise ValueError(f"cpus must be a positive integer or None, got {self.cpus!r}")
        return [EpisodeTask(self.policy, self.scenario, self.seed + k, self.n_robots, self.load,
                            dict(self.policy_kwargs), dict(self.env_kwargs), self.cpus) for k in range(self.episodes)]


def evaluate_sweep(groups: Sequence[EvalGroup], backend: str = "local", address: str | None = None,
                   progress: bool = True) -> list[dict[str, Any]]:
    """Every group's episodes as one list of tasks on one backend: ``[{"episodes", "summary"}]`` per group.

    On Ray the sweep connects once and all its episodes are in flight together, so workers do not
    wait for the slowest episode of one scene before the next scene starts.  Interrupted
    (:class:`~cabletow_env.backends.SweepInterrupted`), the exception's ``runs`` holds the groups'
    finished episodes (groups with none are left out) in the same form.
    """
    from .backends import SweepInterrupted, run_tasks

    groups = list(groups)
    if not groups:
        raise ValueError("no evaluation groups given")
    tasks, owner = [], []
    for g_i, g in enumerate(groups):
        t = g.tasks()
        tasks += t
        owner += [g_i] * len(t)
    desc = (f"{groups[0].policy} on {groups[0].scenario}" if len(groups) == 1
            else f"{len(groups)} groups, {len(tasks)} episodes")

    def split(rows, indices):
        per: dict[int, list] = {}
        for i, r in zip(indices, rows):
            per.setdefault(owner[i], []).append(r)
        return [{"episodes": per[g], "summary": summarize(per[g])} for g in sorted(per)]

    try:
        rows = run_tasks(tasks, backend, address, progress, desc=desc)
    except SweepInterrupted as stop:
        stop.runs = split(stop.rows, stop.indices)
        raise
    return split(rows, range(len(rows)))


def evaluate(policy: str | Policy, scenario: str, episodes: int, seed: int = 0, n_robots: int | None = None,
             load: str | None = None, progress: bool = True, env_kwargs: dict | None = None,
             policy_kwargs: dict | None = None, backend: str = "local", address: str | None = None,
             cpus: int | None = None) -> dict[str, Any]:
    """Run ``episodes`` seeded episodes (seeds ``seed``, ``seed + 1``, ...); returns {"episodes": [...],
    "summary": {...}}.

    ``backend``: ``local`` (this process) or ``ray`` (one Ray task per episode at ``address``; see
    :mod:`cabletow_env.backends`); ``cpus``: CPUs per episode (the policy's budget).  A policy given
    as an object runs locally only: Ray tasks build theirs from the spec string.  Several groups in
    one sweep: :func:`evaluate_sweep`.
    """
    from .backends import BACKENDS

    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; allowed: {', '.join(BACKENDS)}")
    if cpus is not None and (not isinstance(cpus, int) or cpus < 1):
        raise ValueError(f"cpus must be a positive integer or None, got {cpus!r}")
    if isinstance(policy, str):
        group = EvalGroup(policy, scenario, episodes, seed, n_robots, load, cpus, dict(env_kwargs or {}),
                          dict(policy_kwargs or {}))
        return evaluate_sweep([group], backend, address, progress)[0]
    if backend != "local":
        raise ValueError(f"backend {backend!r} needs the policy as a spec string (e.g. 'expert', 'ppo:PATH'), "
                         f"got a {type(policy).__name__} object")
    pol = policy
    if cpus is not None:
        pol.set_cpu_budget(cpus)
    env = make_env(scenario, n_robots=n_robots, load=load, **(env_kwargs or {}))
    rows = []
    bar = None
    if progress:
        from .progress import progress_bar

        bar = progress_bar(episodes, desc=f"{pol.name} on {scenario}", unit="ep", leave=False)
    try:
        for k in range(episodes):
            rows.append(run_episode(env, pol, seed + k).metrics)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(success=f"{np.mean([r['success'] for r in rows]):.2f}")
    finally:
        if bar is not None:
            bar.close()
        pol.close()
        env.close()
    return {"episodes": rows, "summary": summarize(rows)}


def _mean(xs: Iterable[Any]) -> float | None:
    v = [float(x) for x in xs if x is not None]
    return float(np.mean(v)) if v else None


def bootstrap_ci(values: Sequence[float], stat: Callable[[np.ndarray], float] = np.mean, level: float = 0.95,
                 resamples: int = 2000, seed: int = 0) -> tuple[float, float] | None:
    """Percentile bootstrap confidence interval of ``stat`` over ``values`` (None for no values).

    Seeded, so a table regenerated from the same episodes shows the same interval.  With every value
    equal (all successes, say) the interval is that value: the bootstrap cannot see beyond the sample.
    """
    v = np.asarray([float(x) for x in values if x is not None], dtype=float)
    if v.size == 0:
        return None
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, v.size, size=(resamples, v.size))
    stats = np.apply_along_axis(stat, 1, v[idx])
    a = (1.0 - level) / 2.0
    return float(np.quantile(stats, a)), float(np.quantile(stats, 1.0 - a))


def summarize(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Aggregate per-episode metrics: rates, means (over successes for time to goal) and medians,
    with 95 % bootstrap intervals for the success rate and the mean time to goal."""
    if not rows:
        raise ValueError("no episodes to summarize")
    first = rows[0]
    s = {
        "policy": first["policy"], "scenario": first["scenario"], "n_robots": first["n_robots"],
        "load": first["load"], "episodes": len(rows),
        "success_rate": float(np.mean([r["success"] for r in rows])),
        "time_to_goal_mean_s": _mean(r["time_to_goal_s"] for r in rows),
        "collisions_mean": _mean(r["collisions"] for r in rows),
        "collision_free_rate": float(np.mean([r["collisions"] == 0 for r in rows])),
        # episodes recorded before the metric existed have no contact_time_s: the mean is over those that do
        "contact_time_mean_s": _mean(r.get("contact_time_s") for r in rows),
        "min_clearance_m": min((r["min_clearance_m"] for r in rows if r["min_clearance_m"] is not None), default=None),
        "slack_taut_switches_mean": _mean(r["slack_taut_switches"] for r in rows),
        "effort_ns_mean": _mean(r["effort_ns"] for r in rows),
        "act_time_s_median": statistics.median([r["act_time_s_median"] for r in rows if r["act_time_s_median"] is not None] or [0.0]),
        "blowups": int(sum(str(r["end_reason"]).startswith("blowup") for r in rows)),
        "success_ci95": bootstrap_ci([float(bool(r["success"])) for r in rows]),
        "time_to_goal_ci95_s": bootstrap_ci([r["time_to_goal_s"] for r in rows]),
    }
    return s


_COLUMNS = [("policy", "policy", "{}"), ("scenario", "scenario", "{}"), ("n_robots", "n", "{}"),
            ("episodes", "episodes", "{}"), ("success_rate", "success [95% CI]", "{:.0%}"),
            ("time_to_goal_mean_s", "time to goal (s) [95% CI]", "{:.1f}"), ("collisions_mean", "collisions/ep", "{:.2f}"),
            ("min_clearance_m", "min clearance (m)", "{:.2f}"), ("slack_taut_switches_mean", "switches/ep", "{:.1f}"),
            ("effort_ns_mean", "effort (N s)", "{:.0f}"), ("act_time_s_median", "compute/step (ms)", "ms")]


def markdown_table(summaries: Sequence[dict[str, Any]]) -> str:
    head = "| " + " | ".join(c[1] for c in _COLUMNS) + " |"
    sep = "|" + "|".join("---" for _ in _COLUMNS) + "|"
    lines = [head, sep]
    for s in summaries:
        cells = []
        for key, _, fmt in _COLUMNS:
            v = s.get(key)
            if v is None:
                cells.append("-")
            elif fmt == "ms":
                cells.append(f"{1000 * v:.2f}")
            elif key == "success_rate" and s.get("success_ci95"):
                lo, hi = s["success_ci95"]
                cells.append(f"{v:.0%} [{lo:.0%}, {hi:.0%}]")
            elif key == "time_to_goal_mean_s" and s.get("time_to_goal_ci95_s"):
                lo, hi = s["time_to_goal_ci95_s"]
                cells.append(f"{v:.1f} [{lo:.1f}, {hi:.1f}]")
            else:
                cells.append(fmt.format(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)

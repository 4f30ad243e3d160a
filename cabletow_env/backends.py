"""Where evaluation episodes run: in this process (``local``) or as Ray tasks (``ray``).

An evaluation sweep is a list of :class:`EpisodeTask`: one episode of one policy on one scenario
and team size with its own seed.  A task builds its env and its policy from plain data (a policy
spec such as ``expert`` or ``ppo:PATH``), so it can run in any process, and its result depends on
nothing but the task: the metrics of one task are the same whether it runs here, after other
episodes, or in a Ray worker (``tests/test_backends.py`` compares them).

``local``
    :func:`run_local` runs the tasks one after another in this process, one policy per
    (policy, scenario, team size) group, as ``cabletow eval`` always did.
``ray``
    :func:`run_ray` submits one Ray task per episode to a cluster (``address="auto"`` joins a
    running one, ``HOST:PORT`` a remote one; None joins ``RAY_ADDRESS`` when that is set, as Ray's
    own tools do, and otherwise starts a local Ray of its own with this machine's CPUs and stops it
    afterwards: never a cluster that another process left running, see :func:`connect`).  A progress bar advances as tasks finish, in any order; results
    come back in task order.  A task that raises, or whose worker process dies, is retried once
    (Ray's ``max_retries=1, retry_exceptions=True``); if it fails again it becomes a failed
    episode (``success: False``, ``end_reason: "error: <reason>"``) and the sweep goes on.
    Each task asks for ``cpus`` CPUs (per policy name, e.g. ``{"expert": 2}``, default 1), and the
    policy is told its budget through :meth:`cabletow_env.policy.Policy.set_cpu_budget`, so the
    expert sizes its mode-solving pool to what the task was given.

Ray is an optional dependency (``pip install cabletow[ray]``); without it ``backend="ray"``
raises an error that says how to install it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Iterator, Mapping, Sequence

__all__ = ["BackendUnavailable", "SweepInterrupted", "connect", "EpisodeTask", "run_task", "run_local", "run_ray", "ray_as_completed", "run_tasks", "failed_episode", "BACKENDS",
           "RAY_INSTALL_HINT"]

BACKENDS = ("local", "ray")
RAY_INSTALL_HINT = "install Ray with: pip install 'cabletow[ray]' (or pip install 'ray[default]>=2.61,<3')"


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C (SIGINT), or SIGTERM while Ray is connected (Ray turns it into ``SystemExit``), during a
    sweep: the pending tasks were cancelled; ``rows`` holds the episodes that had finished, in task
    order, and ``indices`` their positions in the task list."""

    def __init__(self, rows: list[dict[str, Any]], indices: Sequence[int] | None = None):
        super().__init__(f"interrupted after {len(rows)} finished episodes")
        self.rows = rows
        self.indices = list(range(len(rows)) if indices is None else indices)


class BackendUnavailable(ValueError):
    """The chosen backend cannot run here (its library is not installed); the message says how to fix it."""


@dataclass(frozen=True)
class EpisodeTask:
    """One seeded episode: everything a worker needs, as plain data."""

    policy: str
    scenario: str
    seed: int
    n_robots: int | None = None
    load: str | None = None
    policy_kwargs: Mapping[str, Any] = field(default_factory=dict)
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    #: CPUs for the task (Ray's ``num_cpus``, and the policy's :meth:`~cabletow_env.policy.Policy.set_cpu_budget`);
    #: None: 1 on Ray, and the policy's own configuration locally
    cpus: int | None = None

    def describe(self) -> str:
        n = "" if self.n_robots is None else f", n={self.n_robots}"
        return f"{self.policy} on {self.scenario}{n}, seed {self.seed}"


def failed_episode(task: EpisodeTask, reason: str) -> dict[str, Any]:
    """The record of an episode that could not be run: a failure with its reason, never a gap."""
    return {"success": False, "failed": True, "end_reason": f"error: {reason}", "seed": task.seed,
            "policy": task.policy.split(":")[0] if ":" in task.policy else task.policy,
            "scenario": task.scenario, "n_robots": task.n_robots, "load": task.load, "time_to_goal_s": None,
            "steps": 0, "collisions": None, "min_clearance_m": None, "slack_taut_switches": None,
            "effort_ns": None, "act_time_s_median": None}


def _build(task: EpisodeTask):
    from .evaluation import make_env
    from .policy import make_policy

    policy = make_policy(task.policy, **dict(task.policy_kwargs))
    if task.cpus is not None:
        policy.set_cpu_budget(int(task.cpus))
    env = make_env(task.scenario, n_robots=task.n_robots, load=task.load, **dict(task.env_kwargs))
    return policy, env


def run_task(task: EpisodeTask) -> dict[str, Any]:
    """Run one task in this process with a policy and env of its own; the episode's metrics."""
    from .evaluation import run_episode

    policy, env = _build(task)
    try:
        return run_episode(env, policy, task.seed).metrics
    finally:
        policy.close()
        env.close()


def _bar(total: int, desc: str, progress: bool):
    if not progress:
        return None
    from .progress import progress_bar

    return progress_bar(total, desc=desc, unit="ep", leave=False)


def run_local(tasks: Sequence[EpisodeTask], progress: bool = True, desc: str = "episodes") -> list[dict[str, Any]]:
    """Run ``tasks`` one after another here; consecutive tasks of one (policy, scenario, team size,
    load) share a policy and an env (episodes are independent: each starts from ``reset(seed)``)."""
    from .evaluation import run_episode

    rows: list[dict[str, Any]] = []
    bar = _bar(len(tasks), desc, progress)
    policy = env = key = None
    try:
        for t in tasks:
            k = (t.policy, t.scenario, t.n_robots, t.load, repr(sorted(t.policy_kwargs.items())),
                 repr(sorted(t.env_kwargs.items())), t.cpus)
            if k != key:
                if policy is not None:
                    policy.close()
                    env.close()
                policy, env = _build(t)
                key = k
            try:
                rows.append(run_episode(env, policy, t.seed).metrics)
            except KeyboardInterrupt:
                raise SweepInterrupted(rows) from None
            if bar is not None:
                bar.update(1)
                bar.set_postfix(success=f"{sum(bool(r['success']) for r in rows) / len(rows):.2f}")
    finally:
        if bar is not None:
            bar.close()
        if policy is not None:
            policy.close()
            env.close()
    return rows


def _ray():
    try:
        import ray
    except ImportError as e:  # pragma: no cover - depends on the installation
        raise BackendUnavailable(f"backend 'ray' needs Ray, which is not installed; {RAY_INSTALL_HINT}") from e
    return ray


def _parse_address(address: str) -> tuple[str, int]:
    """``HOST:PORT`` (optionally ``ray://HOST:PORT``) as (host, port); ValueError naming the format."""
    rest = address[len("ray://"):] if address.startswith("ray://") else address
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"Ray address {address!r} is not 'auto' or HOST:PORT (e.g. 10.0.0.5:6379)")
    return host, int(port)


def connect(address: str | None = None, timeout_s: float = 3.0) -> bool:
    """Join or start Ray; True when this call started a local Ray (the caller then shuts it down).

    ``None`` joins ``RAY_ADDRESS`` if it is set and otherwise starts a local Ray of its own with this
    machine's CPUs.  Plain ``ray.init()`` would instead join whatever cluster another process last
    started on this machine (``/tmp/ray/ray_current_cluster``), so a sweep's episodes would run on, and
    fail with, a cluster it does not own; hence ``ray.init(address="local")``.  ``"auto"`` joins the cluster ``ray start``
    left on this machine; ``HOST:PORT`` is checked with a TCP connection first (``timeout_s``), so an
    unreachable address is an error within seconds instead of Ray's minute-long retries.
    """
    ray = _ray()
    if ray.is_initialized():
        return False
    opts = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)
    if address is None:
        # Ray starts its workers at niceness 15 by default; beside any other busy process they starve
        # (measured on this 2-core machine under load: a 250-step scripted episode took 21 s of wall
        # time for 0.85 s of CPU in a worker, 0.8 s at niceness 0).  A sweep is the job the user asked
        # for, so its workers run at the command's priority.  RAY_worker_niceness set by the user wins.
        os.environ.setdefault("RAY_worker_niceness", "0")
        address = os.environ.get("RAY_ADDRESS", "")
        if address in ("", "local"):
            ray.init(address="local", **opts)
            return True
    if address != "auto":
        import socket

        host, port = _parse_address(address)
        try:
            socket.create_connection((host, port), timeout=timeout_s).close()
        except OSError as e:
            raise BackendUnavailable(f"cannot reach a Ray cluster at {address}: {e}; start one there with "
                                     "'ray start --head', or leave --address out to start a local Ray") from e
    try:
        ray.init(address=address, **opts)
    except ConnectionError as e:
        raise BackendUnavailable(f"no Ray cluster at address {address!r} ({e}); start one with 'ray start --head', "
                                 "or leave --address out to start a local Ray") from e
    return False


def run_ray(tasks: Sequence[EpisodeTask], address: str | None = None, progress: bool = True,
            desc: str = "episodes", retries: int = 1, task_fn: Callable[[EpisodeTask], dict] | None = None,
            poll_s: float = 1.0) -> list[dict[str, Any]]:
    """Run ``tasks`` as Ray tasks (see module docs); results in task order, failures as failed episodes.

    ``task_fn`` replaces :func:`run_task` (tests inject faults with it); it must be importable by
    the workers (a module-level function).
    """
    started = connect(address)
    bar = _bar(len(tasks), desc, progress)
    tasks = [t if t.cpus is not None else replace(t, cpus=1) for t in tasks]
    rows: list[dict[str, Any] | None] = [None] * len(tasks)
    try:
        results = ray_as_completed(task_fn or run_task, tasks, [int(t.cpus) for t in tasks], retries=retries,
                                   poll_s=poll_s)
        try:
            for i, row, reason in results:
                rows[i] = row if reason is None else failed_episode(tasks[i], reason)
                if bar is not None:
                    bar.update(1)
                    got = [r for r in rows if r is not None]
                    bar.set_postfix(success=f"{sum(bool(r['success']) for r in got) / len(got):.2f}",
                                    failed=sum(bool(r.get("failed")) for r in got))
        except (KeyboardInterrupt, SystemExit):
            raise SweepInterrupted([r for r in rows if r is not None],
                                   [i for i, r in enumerate(rows) if r is not None]) from None
        finally:
            results.close()  # cancels whatever is still pending
        return [r for r in rows if r is not None]
    finally:
        if bar is not None:
            bar.close()
        if started:
            _ray().shutdown()


def ray_as_completed(fn: Callable[[Any], Any], items: Sequence[Any], cpus: Sequence[int], retries: int = 1,
                     poll_s: float = 1.0) -> Iterator[tuple[int, Any, str | None]]:
    """Run ``fn(item)`` as one Ray task per item (``cpus[i]`` CPUs, retried ``retries`` times on an
    exception or a dead worker) on the connected cluster; yield ``(index, result, None)`` or
    ``(index, None, reason)`` in the order the tasks finish.  Ctrl-C, or closing the generator early,
    cancels every task still pending.  ``fn`` must be importable by the workers (module level)."""
    ray = _ray()
    remote = ray.remote(max_retries=int(retries), retry_exceptions=True)(fn)
    pending = [remote.options(num_cpus=int(c)).remote(x) for x, c in zip(items, cpus)]
    index = {r.hex(): i for i, r in enumerate(pending)}
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1, timeout=poll_s)
            for ref in done:
                try:
                    out = ray.get(ref)
                except Exception as e:  # noqa: BLE001 - a task's failure becomes its record
                    yield index[ref.hex()], None, _reason(e)
                else:
                    yield index[ref.hex()], out, None
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)


def _reason(e: BaseException) -> str:
    cause = getattr(e, "cause", None)
    if cause is not None and not isinstance(cause, type(e)):
        return f"{type(cause).__name__}: {cause}"
    first = str(e).strip().splitlines()
    return f"{type(e).__name__}: {first[-1] if first else ''}"[:500]


def run_tasks(tasks: Sequence[EpisodeTask], backend: str = "local", address: str | None = None,
              progress: bool = True, desc: str = "episodes") -> list[dict[str, Any]]:
    """Run ``tasks`` on ``backend`` (``local`` or ``ray``)."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; allowed: {', '.join(BACKENDS)}")
    if address is not None and backend != "ray":
        raise ValueError(f"address {address!r} is for backend 'ray', not {backend!r}")
    from .policy import make_policy

    checked = set()
    for t in tasks:  # a misspelt policy or a missing checkpoint fails here, not in every remote task
        key = (t.policy, repr(sorted(t.policy_kwargs.items())))
        if key not in checked:
            make_policy(t.policy, **dict(t.policy_kwargs)).close()
            checked.add(key)
    if backend == "ray":
        return run_ray(tasks, address, progress, desc)
    return run_local(tasks, progress, desc)

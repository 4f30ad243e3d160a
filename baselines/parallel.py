"""Solving the centralized NLP for several modes: one solve, and a forked process pool.

Measured on the 2-core development machine: IPOPT/MUMPS is not thread-parallel
and CasADi ``map`` with threads gave ~1.2x on 2 cores, a forked process pool
~1.7x; so the modes are spread over processes FORKED AFTER the solver is built
(the children inherit the built ``nlpsol``; nothing is pickled but numbers).
Workers are stopped by :meth:`SolverPool.close`, and the pool is rebuilt when a
worker dies or a task times out (the affected solves are reported as failed).

Faults: each task has its own deadline, ``task_timeout`` (default: 3 x IPOPT's
``max_cpu_time`` + 5 s, i.e. 95 s for the default 30 s; IPOPT counts CPU time,
and wall time on a loaded 2-core machine runs up to about 3x it) times its
place in the queue (task i of a batch waits for ``i // workers`` rounds).  A
task past its deadline (a stopped, SIGSTOP, or stuck worker) is a failed mode
and the workers are replaced.  Stopping workers sends SIGTERM, waits
``TERM_GRACE`` seconds, then sends SIGKILL: a stopped process does not act on
SIGTERM until it is continued, and would otherwise keep the interpreter from
exiting.

Caveat measured with ``cabletow bench planner``: on the shared 2-core machine
under a load average of 3-6 (other jobs running) the pool gave no speed-up
over solving the modes one after another (the summed worker CPU time equalled
the wall time): the pool only helps when cores are free.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import multiprocessing as mp
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["SolveTask", "solve_task", "SolverPool", "CONVERGED"]

#: IPOPT return statuses counted as converged.
CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass
class SolveTask:
    """One NLP solve: starting point (primal, optional duals), parameters and bounds."""

    mode: tuple[int, ...] | None
    w0: np.ndarray
    lam_x0: np.ndarray | None
    lam_g0: np.ndarray | None
    p: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    warm: bool = False


def solve_task(nlp: Any, task: SolveTask) -> dict[str, Any]:
    """Solve one task with ``nlp``'s warm or cold solver; never raises because IPOPT failed."""
    t0, c0 = time.perf_counter(), time.process_time()
    warm = task.warm and task.lam_x0 is not None and task.lam_g0 is not None
    solver = nlp.solver
    args = dict(x0=task.w0, p=task.p, lbx=task.lbx, ubx=task.ubx, lbg=task.lbg, ubg=task.ubg)
    if warm:
        args.update(lam_x0=task.lam_x0, lam_g0=task.lam_g0)
    try:
        sol = solver(**args)
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        iters = int(stats.get("iter_count", -1))
        x = np.asarray(sol["x"]).ravel()
        lam_x = np.asarray(sol["lam_x"]).ravel()
        lam_g = np.asarray(sol["lam_g"]).ravel()
        converged = status in CONVERGED
    except Exception as exc:  # a CasADi/IPOPT error is a failed solve, not a crash of the planner
        status, iters, converged = f"exception: {exc}", 0, False
        x, lam_x, lam_g = np.asarray(task.w0, float), np.zeros_like(task.w0), np.zeros_like(task.lbg)
    if not np.all(np.isfinite(x)):
        x, converged, status = np.asarray(task.w0, float), False, status + " (non-finite solution)"
    viol, cost, metric = nlp.violation(x, task.p, task.lbx, task.ubx, task.lbg, task.ubg)
    return {"x": x, "lam_x": lam_x, "lam_g": lam_g, "status": status, "iters": iters, "converged": converged,
            "violation": viol, "cost": cost, "metric": metric, "time": time.perf_counter() - t0,
            "cpu": time.process_time() - c0, "warm": warm}


# The NLPs the forked children inherit, by key.
_NLPS: dict[int, Any] = {}


def _worker(key: int, task: SolveTask) -> dict[str, Any]:
    return solve_task(_NLPS[key], task)


def _noop() -> int:
    return 0


class SolverPool:
    """A pool of processes forked after ``nlp`` (a ``CentralNLP``) was built."""

    TERM_GRACE = 2.0  # s between SIGTERM and SIGKILL

    def __init__(self, nlp: Any, workers: int, batch_timeout: float | None = None,
                 task_timeout: float | None = None):
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        for name, v in (("batch_timeout", batch_timeout), ("task_timeout", task_timeout)):
            if v is not None and not v > 0:
                raise ValueError(f"{name} must be a positive number of seconds or None, got {v!r}")
        self.nlp, self.workers = nlp, workers
        self.key = id(nlp)
        self.batch_timeout = batch_timeout
        self.task_timeout = task_timeout
        self.replaced = 0  # how many times the workers were replaced after a fault
        _NLPS[self.key] = nlp
        self._ex: cf.ProcessPoolExecutor | None = None
        self._start()

    def _start(self) -> None:
        self._ex = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=mp.get_context("fork"))
        # fork every worker now, while the built solver is in memory
        for f in [self._ex.submit(_noop) for _ in range(self.workers)]:
            f.result()

    def _kill(self) -> None:
        ex, self._ex = self._ex, None
        if ex is None:
            return
        procs = list(getattr(ex, "_processes", {}).values())
        ex.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            if p.is_alive():
                p.terminate()
        grace = time.monotonic() + self.TERM_GRACE
        for p in procs:
            p.join(timeout=max(0.0, grace - time.monotonic()))
        for p in procs:
            if p.is_alive():  # stopped or ignoring SIGTERM
                p.kill()
        for p in procs:
            p.join(timeout=5)
        # The executor's manager thread may reap a worker concurrently with our join; is_alive() is then
        # stale until that thread records the exit code, so wait (briefly) until every worker reads dead.
        deadline = time.monotonic() + 5.0
        for p in procs:
            while p.is_alive() and time.monotonic() < deadline:
                time.sleep(0.005)

    def map(self, tasks: list[SolveTask]) -> list[dict[str, Any]]:
        """Solve the tasks in the workers, in order; a task that fails in its worker or misses its
        deadline is reported as a failed solve (its status says which), and the workers are replaced."""
        cpu = float(self.nlp.cfg.max_cpu_time)
        per_task = self.task_timeout or (3.0 * cpu + 5.0)
        try:
            futs = self._submit(tasks)
        except Exception:  # the pool broke since the last batch (a worker died): fork new workers
            self._kill()
            self._start()
            futs = self._submit(tasks)
        out: list[dict[str, Any]] = []
        t0 = time.perf_counter()
        batch_end = t0 + self.batch_timeout if self.batch_timeout else math.inf
        broken = False
        for i, (t, f) in enumerate(zip(tasks, futs)):
            deadline = min(t0 + per_task * (i // self.workers + 1), batch_end)
            try:
                out.append(f.result(timeout=max(0.0, deadline - time.perf_counter())))
            except cf.TimeoutError:
                broken = True
                f.cancel()
                out.append(_failed(self.nlp, t, f"timeout: no result within {deadline - t0:.1f} s "
                                                "(worker stopped or stuck; workers replaced)"))
            except Exception as exc:
                broken = True
                out.append(_failed(self.nlp, t, f"worker error: {type(exc).__name__}: {exc}"))
        if broken:
            self.replaced += 1
            self._kill()
            self._start()
        return out

    def _submit(self, tasks: list[SolveTask]) -> list[cf.Future]:
        if self._ex is None:
            self._start()
        return [self._ex.submit(_worker, self.key, t) for t in tasks]

    def close(self) -> None:
        self._kill()
        _NLPS.pop(self.key, None)

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass


def _failed(nlp: Any, task: SolveTask, status: str) -> dict[str, Any]:
    x = np.asarray(task.w0, float)
    viol, cost, metric = nlp.violation(x, task.p, task.lbx, task.ubx, task.lbg, task.ubg)
    return {"x": x, "lam_x": np.zeros_like(x), "lam_g": np.zeros_like(task.lbg), "status": status, "iters": 0,
            "converged": False, "violation": viol, "cost": cost, "metric": metric, "time": 0.0, "cpu": 0.0, "warm": False}

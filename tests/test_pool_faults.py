"""The mode pool survives a stopped or stuck worker: the task fails with a reason, the workers are
replaced, and closing kills a worker that ignores SIGTERM (a fake NLP; no IPOPT)."""

from __future__ import annotations

import os
import signal
import time
from types import SimpleNamespace

import numpy as np
import pytest

from baselines.parallel import SolverPool, SolveTask


class _Solver:
    """p[0] selects the behaviour: 0 solve (x = x0 + 1), 1 the worker stops itself, 2 it hangs."""

    def __call__(self, x0, p, **kw):
        if p[0] == 1:
            os.kill(os.getpid(), signal.SIGSTOP)
        elif p[0] == 2:
            time.sleep(600)
        return {"x": np.asarray(x0) + 1.0, "lam_x": np.zeros(2), "lam_g": np.zeros(1)}

    def stats(self):
        return {"return_status": "Solve_Succeeded", "iter_count": 1}


class _FakeNLP:
    solver = _Solver()
    cfg = SimpleNamespace(max_cpu_time=0.1)

    def violation(self, x, p, lbx, ubx, lbg, ubg):
        return 0.0, 0.0, 0.0


def task(kind: int) -> SolveTask:
    z = np.zeros(2)
    return SolveTask(None, z, None, None, np.array([float(kind)]), z - 1, z + 1, np.zeros(1), np.zeros(1))


@pytest.mark.parametrize("kind,what", [(1, "stopped"), (2, "stuck")])
def test_a_stopped_or_stuck_worker_is_a_failed_mode_and_is_replaced(kind, what):
    pool = SolverPool(_FakeNLP(), workers=2, task_timeout=1.0)
    try:
        old = list(pool._ex._processes.values())
        t0 = time.perf_counter()
        out = pool.map([task(0), task(kind), task(0)])
        took = time.perf_counter() - t0
        assert [r["converged"] for r in out] == [True, False, True]
        np.testing.assert_array_equal(out[0]["x"], [1.0, 1.0])
        assert out[1]["status"].startswith("timeout: no result within 1.0 s")
        # a hang guard, not a speed target: task 1's deadline is 1 s, the replacement takes the SIGTERM grace
        assert took < 1.0 + SolverPool.TERM_GRACE + 8.0, what
        assert pool.replaced == 1
        assert all(not p.is_alive() for p in old)
        assert [r["converged"] for r in pool.map([task(0), task(0)])] == [True, True]  # new workers work
    finally:
        pool.close()


def test_close_escalates_to_sigkill_for_a_stopped_worker():
    pool = SolverPool(_FakeNLP(), workers=1, task_timeout=30.0)
    procs = list(pool._ex._processes.values())
    fut = pool._ex.submit(__import__("baselines.parallel", fromlist=["_worker"])._worker, pool.key, task(1))
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:  # wait until the worker has stopped itself
        with open(f"/proc/{procs[0].pid}/stat") as f:
            if f.read().split(")")[1].split()[0] == "T":
                break
        time.sleep(0.02)
    pool.close()
    assert not procs[0].is_alive()
    assert procs[0].exitcode == -signal.SIGKILL
    del fut


class _SlowSolver(_Solver):
    """p[0] == 3: a healthy solve that takes 0.4 s."""

    def __call__(self, x0, p, **kw):
        if p[0] == 3:
            time.sleep(0.4)
        return super().__call__(x0, p, **kw)


class _SlowNLP(_FakeNLP):
    solver = _SlowSolver()


def test_a_task_waiting_in_the_queue_gets_one_task_timeout_per_round_ahead_of_it():
    """One worker, task_timeout 1 s, four healthy 0.4 s solves: they end at about 0.4, 0.8, 1.2 and 1.6 s,
    and task i's deadline is (i + 1) x 1 s (it waits i rounds), so all four converge with >= 0.6 s to spare.
    A deadline of 1 s from the batch start for every task would fail the last two (1.2 and 1.6 s > 1 s)."""
    pool = SolverPool(_SlowNLP(), workers=1, task_timeout=1.0)
    try:
        out = pool.map([task(3) for _ in range(4)])
        assert [r["converged"] for r in out] == [True] * 4, [r["status"] for r in out]
        assert pool.replaced == 0
    finally:
        pool.close()


class _RecordingSolver(_Solver):
    def __init__(self):
        self.kwargs = []

    def __call__(self, x0, p, **kw):
        self.kwargs.append(sorted(kw))
        return super().__call__(x0, p, **kw)


def test_a_warm_start_without_duals_runs_cold():
    """warm=True asks for a warm start, which needs both dual vectors: with them the solver gets lam_x0 and
    lam_g0 (warm), without them (a mode never solved before) it is called without them (cold)."""
    from baselines.parallel import solve_task

    nlp = _FakeNLP()
    nlp.solver = _RecordingSolver()
    z = np.zeros(2)
    cold = SolveTask(None, z, None, None, np.array([0.0]), z - 1, z + 1, np.zeros(1), np.zeros(1), warm=True)
    out = solve_task(nlp, cold)
    assert out["converged"] and not out["warm"]
    assert nlp.solver.kwargs[-1] == ["lbg", "lbx", "ubg", "ubx"]
    warm = SolveTask(None, z, np.zeros(2), np.zeros(1), np.array([0.0]), z - 1, z + 1, np.zeros(1), np.zeros(1),
                     warm=True)
    assert solve_task(nlp, warm)["warm"]
    assert nlp.solver.kwargs[-1] == ["lam_g0", "lam_x0", "lbg", "lbx", "ubg", "ubx"]

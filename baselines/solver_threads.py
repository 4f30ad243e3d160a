"""One BLAS thread for the solvers: CasADi's IPOPT and MUMPS run their dense kernels in the OpenBLAS that CasADi
bundles (``libcasadi-tp-openblas``), which starts one thread per core unless ``OPENBLAS_NUM_THREADS`` or
``OMP_NUM_THREADS`` says otherwise.  Its threaded kernels sum in another order than the single-threaded ones,
and an episode of the expert amplifies the last-digit differences: 9 robots on ``scaling_gap`` seed 1
(``python -m baselines.expert --scenario scaling_gap --n-robots 9 --seed 1``) reached the goal in 23.65 s with
20 contacts with the default two threads on the 2-core development machine and in 22.0 s with 27 with
``OMP_NUM_THREADS=1``, the setting Ray gives a task with one CPU.  So the planners call
:func:`single_threaded_blas` before they build a solver, and an episode is the same in a script, in a test
and on Ray.  The modes are solved in parallel by processes (:mod:`baselines.parallel`), not by BLAS threads.
The setting holds for the whole process, so also for any other CasADi solver in it.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

__all__ = ["single_threaded_blas", "solver_blas_threads"]

_LIB: ctypes.CDLL | None = None


def _openblas() -> ctypes.CDLL | None:
    global _LIB
    if _LIB is None:
        import casadi

        found = sorted(Path(casadi.__file__).parent.glob("libcasadi-tp-openblas*"))
        try:
            lib = ctypes.CDLL(str(found[0])) if found else None
        except OSError:
            lib = None
        calls = ("openblas_set_num_threads", "openblas_get_num_threads")
        # another build of CasADi: leave its BLAS as it is
        _LIB = lib if lib is not None and all(hasattr(lib, c) for c in calls) else None
    return _LIB


def single_threaded_blas() -> None:
    """Run CasADi's OpenBLAS on one thread in this process (and the processes forked from it); a CasADi
    build without its own OpenBLAS is left as it is."""
    lib = _openblas()
    if lib is not None:
        lib.openblas_set_num_threads(1)


def solver_blas_threads() -> int | None:
    """The number of threads CasADi's OpenBLAS runs on, None when CasADi has no OpenBLAS of its own."""
    lib = _openblas()
    return None if lib is None else int(lib.openblas_get_num_threads())

"""IPOPT solvers whose NLP functions run as compiled C, cached on disk.

CasADi evaluates an SX function (the objective, the constraints, their derivatives and the Lagrangian's Hessian
that IPOPT asks for at every iteration) in its virtual machine. :func:`ipopt_solver` writes the same functions
as C (``Function.generate_dependencies``), compiles them once with the system's C compiler into a shared
library and builds the solver from that library (``nlpsol(name, "ipopt", "lib.so", opts)``, CasADi's documented
route for generated NLPs). The C code performs the virtual machine's operations in the same order, and it is
compiled without floating-point contraction (``-ffp-contract=off``) and without fast-math, so a solve gives
the same iterates to the last bit: the expert's plans do not depend on whether the functions were compiled.

Measured (``cabletow bench planner --n 3 --variants sequential parallel --decentralized-steps 0``, the 10
replans through ``scaling_gap``, the 2-core development machine): the same IPOPT iterations, the same plans,
and 14-21 % less CPU per replan in three back-to-back pairs (the function evaluations were 16 % of IPOPT's time,
its MUMPS factorizations most of the rest). Compiling takes the C compiler 10 s (1 robot), 14 s (3), 38 s (6) and
106 s (12) at ``-O1``, once per
machine and problem: the library's name is the SHA-256 of the C source, the compiler command and the CasADi
version, so any change of the problem, its parameters or the tools gives a new library. Beside it, a small
``.ref`` file keyed on the SHA-256 of the serialized NLP expressions, the options and the tools names that
library, so building an unchanged problem again loads it in a few milliseconds without building the
uncompiled solver or writing its C (0.35 s of a 0.5 s ``CentralNLP`` build for 3 robots, 1.8 of 2.3 s for 12).

The cache directory is ``$CABLETOW_CACHE_DIR/casadi``, else ``$XDG_CACHE_HOME/cabletow/casadi``, else
``~/.cache/cabletow/casadi``. A library is compiled into a temporary file and renamed into place, under a
lock file, so processes that build the same problem at once (Ray workers) compile it once. Where there is no
C compiler, the compiler fails or nothing can be written, the solver runs the virtual machine, with the same
results, and :func:`ipopt_solver` warns once per process. ``CABLETOW_NLP_JIT=0`` turns compilation off for
every solver of the process (the test suite does, to spare the compile times; ``tests/test_nlp_compile.py``
checks the compiled path). A compile is announced on the ``cabletow.nlp_compile`` logger (INFO), which the
``cabletow`` command line shows.
"""

from __future__ import annotations

import fcntl
import functools
import hashlib
import json
import logging
import os
import shutil
import subprocess
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

import casadi as ca

__all__ = ["ipopt_solver", "cache_dir", "jit_enabled", "COMPILE_FLAGS"]

#: The compiler flags. -O1: -O2 compiled 2x longer for no faster solve in one run; -ffp-contract=off keeps
#: a*b+c as two roundings (as the virtual machine computes it) where the target has fused multiply-add.
COMPILE_FLAGS = ("-O1", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math")

_WARNED: set[str] = set()
_LOG = logging.getLogger("cabletow.nlp_compile")


def cache_dir() -> Path:
    """Where the compiled libraries are kept (module docs)."""
    root = os.environ.get("CABLETOW_CACHE_DIR")
    if root:
        return Path(root) / "casadi"
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "cabletow" / "casadi"


def jit_enabled(requested: bool) -> bool:
    """Whether a solver asked to compile (``requested``) does: not when ``CABLETOW_NLP_JIT=0``."""
    flag = os.environ.get("CABLETOW_NLP_JIT", "").strip().lower()
    if flag not in ("", "0", "1", "false", "true", "off", "on", "no", "yes"):
        raise ValueError(f"CABLETOW_NLP_JIT={flag!r}: allowed are 0/1, false/true, off/on, no/yes (or unset)")
    return bool(requested) and flag not in ("0", "false", "off", "no")


def _warn_once(key: str, msg: str) -> None:
    if key not in _WARNED:
        _WARNED.add(key)
        warnings.warn(msg, RuntimeWarning, stacklevel=3)


def ipopt_solver(name: str, nlp: dict, opts: dict, jit: bool = True) -> Any:
    """``casadi.nlpsol(name, "ipopt", nlp, opts)``, its functions compiled (module docs) when ``jit`` is true
    and ``CABLETOW_NLP_JIT`` does not say 0; the virtual machine otherwise or when compiling is impossible."""
    if not jit_enabled(jit):
        return ca.nlpsol(name, "ipopt", nlp, opts)
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None:
        _warn_once("cc", "no C compiler (cc, gcc or $CC) found: the NLP functions run in CasADi's virtual machine "
                         "(same results, about 15 % slower solves); set CABLETOW_NLP_JIT=0 to silence this")
        return ca.nlpsol(name, "ipopt", nlp, opts)
    ref = _reference(name, nlp, opts, cc)
    known = _known(ref)
    if known is not None:  # the problem was compiled before: load its library, no expression solver, no C
        try:
            return ca.nlpsol(name, "ipopt", str(known), opts)
        except RuntimeError:
            pass  # damaged: the C is written again below, and the library rebuilt if it still does not load
    solver = ca.nlpsol(name, "ipopt", nlp, opts)
    for rebuild in (False, True):  # a library that does not load (a damaged file) is compiled once more
        try:
            lib = _compiled(solver, name, cc, rebuild=rebuild)
        except (OSError, subprocess.SubprocessError) as err:
            _warn_once("compile", f"compiling the NLP functions failed ({err}): they run in CasADi's virtual "
                                  "machine (same results, slower solves)")
            return solver
        try:
            compiled = ca.nlpsol(name, "ipopt", str(lib), opts)
        except RuntimeError as err:
            failure = err
            continue
        _remember(ref, lib)
        return compiled
    _warn_once("load", f"loading the compiled NLP functions {lib} failed ({failure}): they run in CasADi's "
                       "virtual machine (same results, slower solves)")
    return solver


def _reference(name: str, nlp: dict, opts: dict, cc: str) -> Path:
    """The file that names the library of this problem (expressions, options, flags, tools), so that a second
    build skips the expression solver and the C generation: 0.35 s of a 0.5 s build for 3 robots, 1.8 of 2.3 s
    for 12 (``CentralNLP``, measured). The library itself stays named by its C source (module docs)."""
    ins = [nlp["x"]] + ([nlp["p"]] if "p" in nlp else [])
    outs = [nlp.get("f", 0)] + ([nlp["g"]] if "g" in nlp else [])
    graph = ca.Function("nlp", ins, outs).serialize()  # deterministic for the same expression graph
    meta = json.dumps([opts, COMPILE_FLAGS, ca.__version__, _cc_version(cc)], sort_keys=True, default=str)
    key = hashlib.sha256((graph + "\0" + meta).encode()).hexdigest()
    return cache_dir() / f"{name}_{key[:32]}.ref"


def _known(ref: Path) -> Path | None:
    """The library ``ref`` names, if both exist."""
    try:
        lib = ref.parent / ref.read_text().strip()
    except OSError:
        return None
    return lib if lib.name and lib.suffix == ".so" and lib.exists() else None


def _remember(ref: Path, lib: Path) -> None:
    """Write ``ref`` (atomically); a cache that cannot be written only costs the next build its C generation."""
    if lib.parent != ref.parent:
        return  # a library for this process only
    part = ref.parent / f".{ref.name}.{os.getpid()}.part"
    try:
        part.write_text(lib.name + "\n")
        os.replace(part, ref)
    except OSError:
        part.unlink(missing_ok=True)


def _compiled(solver: Any, name: str, cc: str, rebuild: bool = False) -> Path:
    """The library of ``solver``'s functions, compiled now unless the cache has it (or ``rebuild``)."""
    with tempfile.TemporaryDirectory(prefix="cabletow_nlp_") as tmp:
        src = Path(tmp) / f"{name}.c"
        cwd = os.getcwd()
        os.chdir(tmp)  # generate_dependencies writes into the working directory (it refuses a path)
        try:
            solver.generate_dependencies(src.name)
        finally:
            os.chdir(cwd)
        code = src.read_bytes()
        cmd = [cc, *COMPILE_FLAGS]
        key = hashlib.sha256(code + "\0".join([*cmd[1:], ca.__version__, _cc_version(cc)]).encode()).hexdigest()
        out_dir = cache_dir()
        lib = out_dir / f"{name}_{key[:32]}.so"
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
            lock = open(out_dir / f".{lib.name}.lock", "w")
        except OSError:  # a cache that cannot be written: its library if it has one, else one for this process
            if lib.exists() and not rebuild:
                return lib
            out_dir = Path(tmp)
            lib = out_dir / lib.name
            lock = open(out_dir / f".{lib.name}.lock", "w")
        with lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # another process compiling the same library: wait for it
            part = out_dir / f".{lib.name}.{os.getpid()}.part"
            try:
                if lib.exists() and not rebuild:
                    return lib
                _LOG.info("compiling the %s NLP's functions (%.1f MB of C, %s %s), once per machine and problem",
                          name, len(code) / 1e6, Path(cc).name, " ".join(COMPILE_FLAGS[:1]))
                t0 = time.monotonic()
                subprocess.run([*cmd, str(src), "-o", str(part), "-lm"], check=True, capture_output=True,
                               timeout=1800)
                os.replace(part, lib)
                _LOG.info("compiled %s in %.0f s", lib, time.monotonic() - t0)
            finally:
                part.unlink(missing_ok=True)
                fcntl.flock(lock, fcntl.LOCK_UN)
        if out_dir == Path(tmp):  # the temporary directory goes away: keep the library beside it
            keep = Path(tempfile.mkdtemp(prefix="cabletow_nlp_lib_")) / lib.name
            shutil.copy(lib, keep)
            lib = keep
        return lib


@functools.lru_cache(maxsize=None)
def _cc_version(cc: str) -> str:
    try:
        return subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30).stdout.split("\n")[0]
    except (OSError, subprocess.SubprocessError):
        return "unknown"

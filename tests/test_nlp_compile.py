"""The NLP functions compiled to C (baselines.nlp_compile): the same solutions, a content-addressed cache, and a
solver that still works where compiling cannot."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from baselines import nlp_compile
from baselines.nlp_compile import ipopt_solver

OPTS = {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-10}}


def _qp(c0: float, c1: float) -> dict:
    """min (x0 - c0)^2 + (x1 - c1)^2  s.t.  x0 + x1 = p."""
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p")
    return {"x": x, "p": p, "f": (x[0] - c0) ** 2 + (x[1] - c1) ** 2, "g": x[0] + x[1] - p}


def _solve(solver, p: float) -> np.ndarray:
    return np.asarray(solver(x0=[0.0, 0.0], p=p, lbg=0.0, ubg=0.0)["x"]).ravel()


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("CABLETOW_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("CABLETOW_NLP_JIT", raising=False)
    return tmp_path / "casadi"


def test_compiled_solver_finds_the_hand_solution_and_is_cached(cache):
    # Lagrange: 2 (x0 - 2) = 2 (x1 + 1) = lambda and x0 + x1 = 3 give x = (3, 0)
    s = ipopt_solver("qp_a", _qp(2.0, -1.0), OPTS)
    libs = sorted(cache.glob("qp_a_*.so"))
    assert len(libs) == 1
    np.testing.assert_allclose(_solve(s, 3.0), [3.0, 0.0], atol=1e-8)
    stamp = libs[0].stat().st_mtime_ns
    s2 = ipopt_solver("qp_a", _qp(2.0, -1.0), OPTS)  # the same problem: loaded, not compiled again
    assert sorted(cache.glob("qp_a_*.so")) == libs and libs[0].stat().st_mtime_ns == stamp
    np.testing.assert_allclose(_solve(s2, 3.0), [3.0, 0.0], atol=1e-8)
    # another tolerance: another .ref file (the options are in its key), but the same C, so the same library
    s3 = ipopt_solver("qp_a", _qp(2.0, -1.0), {**OPTS, "ipopt": {**OPTS["ipopt"], "tol": 1e-9}})
    assert sorted(cache.glob("qp_a_*.so")) == libs and libs[0].stat().st_mtime_ns == stamp
    assert len(list(cache.glob("qp_a_*.ref"))) == 2
    np.testing.assert_allclose(_solve(s3, 3.0), [3.0, 0.0], atol=1e-8)


def test_another_problem_or_other_flags_get_another_library(cache, monkeypatch):
    ipopt_solver("qp_b", _qp(2.0, -1.0), OPTS)
    # x0 - 4 = x1 - 0 and x0 + x1 = 3 give x = (3.5, -0.5): a library keyed on the name alone would give (3, 0)
    s = ipopt_solver("qp_b", _qp(4.0, 0.0), OPTS)
    np.testing.assert_allclose(_solve(s, 3.0), [3.5, -0.5], atol=1e-8)
    assert len(list(cache.glob("qp_b_*.so"))) == 2
    monkeypatch.setattr(nlp_compile, "COMPILE_FLAGS", ("-O0", "-fPIC", "-shared", "-ffp-contract=off"))
    ipopt_solver("qp_b", _qp(4.0, 0.0), OPTS)
    assert len(list(cache.glob("qp_b_*.so"))) == 3


def test_jit_off_compiles_nothing_and_a_bad_flag_is_refused(cache, monkeypatch):
    s = ipopt_solver("qp_c", _qp(2.0, -1.0), OPTS, jit=False)
    np.testing.assert_allclose(_solve(s, 3.0), [3.0, 0.0], atol=1e-8)
    monkeypatch.setenv("CABLETOW_NLP_JIT", "0")
    ipopt_solver("qp_c", _qp(2.0, -1.0), OPTS, jit=True)
    assert not cache.exists() or not list(cache.glob("*.so"))
    monkeypatch.setenv("CABLETOW_NLP_JIT", "maybe")
    with pytest.raises(ValueError, match=r"CABLETOW_NLP_JIT='maybe'.*0/1"):
        ipopt_solver("qp_c", _qp(2.0, -1.0), OPTS)


def test_without_a_working_compiler_the_solver_runs_uncompiled_with_a_warning(cache, monkeypatch):
    monkeypatch.setattr(nlp_compile, "_WARNED", set())
    monkeypatch.setenv("CC", "false")  # a "compiler" that fails
    with pytest.warns(RuntimeWarning, match="compiling the NLP functions failed"):
        s = ipopt_solver("qp_d", _qp(2.0, -1.0), OPTS)
    np.testing.assert_allclose(_solve(s, 3.0), [3.0, 0.0], atol=1e-8)
    assert not list(cache.glob("qp_d_*.so"))
    monkeypatch.setattr(nlp_compile.shutil, "which", lambda *_: None)
    with pytest.warns(RuntimeWarning, match="no C compiler"):
        s = ipopt_solver("qp_d", _qp(2.0, -1.0), OPTS)
    np.testing.assert_allclose(_solve(s, 3.0), [3.0, 0.0], atol=1e-8)


def test_unwritable_cache_compiles_for_the_process(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("CABLETOW_CACHE_DIR", str(blocker))  # mkdir of file/casadi fails
    monkeypatch.delenv("CABLETOW_NLP_JIT", raising=False)
    s = ipopt_solver("qp_e", _qp(2.0, -1.0), OPTS)
    np.testing.assert_allclose(_solve(s, 3.0), [3.0, 0.0], atol=1e-8)


def test_cache_dir_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("CABLETOW_CACHE_DIR", str(tmp_path / "a"))
    assert nlp_compile.cache_dir() == tmp_path / "a" / "casadi"
    monkeypatch.delenv("CABLETOW_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "x"))
    assert nlp_compile.cache_dir() == tmp_path / "x" / "cabletow" / "casadi"


def test_the_compiled_central_nlp_solves_to_the_same_bits(cache):
    """One centralized solve (1 robot, 3 knots) from its cold guess, compiled and in the virtual machine."""
    from baselines.central_config import CentralizedConfig
    from baselines.central_nlp import CentralNLP
    from cabletow_env.params import PhysicalParams

    params = PhysicalParams(n_robots=1)
    out = []
    for jit in (False, True):
        nlp = CentralNLP(params, CentralizedConfig(horizon=3, jit=jit, parallel=False))
        x_init = nlp.pack_state([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [[-1.6, 0.0]], [[0.0, 0.0]])
        far = np.array([[50.0, 50.0], [51.0, 50.0], [51.0, 51.0], [50.0, 51.0]])
        A, b = [], []
        for _ in range(nlp.M):
            from baselines.duality import halfspaces_from_vertices
            Am, bm = halfspaces_from_vertices(far)
            A.append(Am), b.append(bm)
        p = nlp.params_vector(x_init, np.array([-1.0, 0.0, 0.0]), 0.0, np.vstack(A), np.concatenate(b))
        lbx, ubx = nlp.lbx0.ravel(), nlp.ubx0.ravel()
        w0 = nlp.static_guess(np.tile(np.concatenate([x_init, np.zeros(nlp.nk - nlp.nx)]), nlp.N))
        sol = nlp.solver(x0=w0, p=p, lbx=lbx, ubx=ubx, lbg=nlp.lbg0, ubg=nlp.ubg0)
        out.append((np.asarray(sol["x"]).ravel(), nlp.solver.stats()["iter_count"]))
    assert list(cache.glob("central_*.so"))
    assert out[0][1] == out[1][1] > 0
    assert np.array_equal(out[0][0], out[1][0])


def test_a_compile_is_announced_once_and_the_command_line_shows_it(cache, caplog):
    import logging

    from cabletow_env import cli

    with caplog.at_level(logging.INFO, logger="cabletow.nlp_compile"):
        ipopt_solver("qp_f", _qp(2.0, -1.0), OPTS)
        ipopt_solver("qp_f", _qp(2.0, -1.0), OPTS)
    msgs = [r.getMessage() for r in caplog.records if r.name == "cabletow.nlp_compile"]
    assert len([m for m in msgs if m.startswith("compiling the qp_f NLP's functions")]) == 1
    assert len([m for m in msgs if m.startswith("compiled ")]) == 1
    log = logging.getLogger("cabletow")
    before, level = list(log.handlers), log.level
    for h in before:  # an earlier cli.main() in this process (test_cli.py) installed one already
        log.removeHandler(h)
    log.setLevel(logging.NOTSET)
    try:
        cli._show_info_logs()
        cli._show_info_logs()
        assert len(log.handlers) == 1 and log.level == logging.INFO
    finally:
        for h in log.handlers[:]:
            log.removeHandler(h)
        for h in before:
            log.addHandler(h)
        log.setLevel(level)


def test_a_damaged_library_in_the_cache_is_compiled_again(cache, monkeypatch):
    ipopt_solver("qp_g", _qp(2.0, -1.0), OPTS)
    (lib,) = cache.glob("qp_g_*.so")
    lib.write_bytes(b"not a shared library")
    s = ipopt_solver("qp_g", _qp(2.0, -1.0), OPTS)
    np.testing.assert_allclose(_solve(s, 3.0), [3.0, 0.0], atol=1e-8)
    assert lib.read_bytes()[:4] == b"\x7fELF"  # replaced by a working library
    # a library that never loads: the virtual machine, with a warning
    monkeypatch.setattr(nlp_compile, "_WARNED", set())
    real = nlp_compile.ca.nlpsol

    def refuse_files(name, plugin, problem, opts):
        if isinstance(problem, str):
            raise RuntimeError("cannot load")
        return real(name, plugin, problem, opts)

    monkeypatch.setattr(nlp_compile.ca, "nlpsol", refuse_files)
    with pytest.warns(RuntimeWarning, match="loading the compiled NLP functions"):
        s = ipopt_solver("qp_g", _qp(2.0, -1.0), OPTS)
    np.testing.assert_allclose(_solve(s, 3.0), [3.0, 0.0], atol=1e-8)


def test_a_second_build_of_the_same_problem_loads_its_library_without_writing_c(cache, monkeypatch):
    s1 = ipopt_solver("qp_h", _qp(2.0, -1.0), OPTS)
    calls = []
    real = nlp_compile.ca.nlpsol

    def record(name, plugin, problem, opts):
        calls.append("library" if isinstance(problem, str) else "expressions")
        return real(name, plugin, problem, opts)

    monkeypatch.setattr(nlp_compile.ca, "nlpsol", record)
    s2 = ipopt_solver("qp_h", _qp(2.0, -1.0), OPTS)
    assert calls == ["library"]  # no uncompiled solver built, so no C written
    np.testing.assert_allclose(_solve(s2, 3.0), _solve(s1, 3.0), atol=0)
    calls.clear()  # other expressions (x = (3.5, -0.5)) do not reuse it
    s3 = ipopt_solver("qp_h", _qp(4.0, 0.0), OPTS)
    assert calls[0] == "expressions"
    np.testing.assert_allclose(_solve(s3, 3.0), [3.5, -0.5], atol=1e-8)


def test_a_library_deleted_behind_its_ref_file_is_compiled_again(cache):
    ipopt_solver("qp_i", _qp(2.0, -1.0), OPTS)
    (lib,) = cache.glob("qp_i_*.so")
    lib.unlink()
    s = ipopt_solver("qp_i", _qp(2.0, -1.0), OPTS)
    np.testing.assert_allclose(_solve(s, 3.0), [3.0, 0.0], atol=1e-8)
    assert lib.exists()

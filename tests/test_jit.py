"""cabletow_env.jit: compiled loops keep working where numba cannot write its cache."""

from __future__ import annotations

import pytest


def test_njit_compiles_without_the_cache_when_numba_cannot_keep_one(monkeypatch):
    """numba refuses cache=True at decoration when no cache directory is writable; the loop is then compiled
    without it (2 + 3 = 5), and any other error still surfaces."""
    import numba

    from cabletow_env import jit

    real, asked = numba.njit, []

    def no_locator(*args, **kwargs):
        asked.append(kwargs.get("cache", False))
        if kwargs.get("cache"):
            def decorate(fn):
                raise RuntimeError(f"cannot cache function {fn.__name__!r}: no locator available for file 'x.py'")
            return decorate
        return real(*args, **kwargs)

    monkeypatch.setattr(numba, "njit", no_locator)

    @jit.njit()
    def add(a, b):
        return a + b

    assert add(2, 3) == 5
    assert asked[:2] == [True, False]  # (numba itself calls njit while it compiles)

    def broken(*args, **kwargs):
        def decorate(fn):
            raise RuntimeError("something else")
        return decorate

    monkeypatch.setattr(numba, "njit", broken)
    with pytest.raises(RuntimeError, match="something else"):
        jit.njit()(lambda a: a)

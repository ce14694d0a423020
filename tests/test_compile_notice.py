"""The one-line notice before a run that has kernels to compile (issue 22)."""

from types import SimpleNamespace

from tumblerstudy.scenes.base import get_output
from tumblerstudy.study import compile_notice as cn


def _plan(kind="exact", n=10_000):
    """An escape_rate plan of ``n`` points of 20 tracers x 1000 periods (10,000 points: beyond
    the numpy path's size, so the kernels are called)."""
    knobs, method = {"tracers": 20, "periods": 1000}, {"kind": kind}
    return SimpleNamespace(outputs=[SimpleNamespace(output=get_output("escape_rate"),
                                                    method=method, n=n, n_param=n, knobs=knobs,
                                                    combos=lambda: [(knobs, method)])])


def test_small_exact_study_is_silent_cold(tmp_path, monkeypatch):
    """A small exact escape_rate study runs the numpy lanes (scenes/escape_numpy): nothing
    to compile, nothing announced; the same study with exact32 compiles."""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert cn.notice(_plan("exact", n=24)) is None
    assert cn.notice(_plan("exact", n=10_000)) is not None
    assert cn.notice(_plan("exact32", n=24)) is not None


def test_cold_cache_dir_gives_one_line(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    line = cn.notice(_plan("exact32"))
    assert line is not None and "\n" not in line
    assert "escape_rate (exact32)" in line and "16 s" in line


def _warm(tmp_path, src, func):
    import hashlib, os
    p = os.path.dirname(os.path.abspath(src))
    d = tmp_path / f"{os.path.basename(p)}_{hashlib.sha1(p.encode()).hexdigest()}"
    d.mkdir(exist_ok=True)
    (d / f"{src.stem}.{func}-1.py311.nbi").write_bytes(b"")


def test_warm_cache_dir_is_silent(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    src = [f for f in cn._kernel_files(get_output("escape_rate")) if f.name == "escape_kernels.py"]
    assert src, cn._kernel_files(get_output("escape_rate"))
    _warm(tmp_path, src[0], "escape_run")
    assert cn.notice(_plan()) is None


def test_outputs_with_their_kernels_in_dynamics(tmp_path, monkeypatch):
    """lyapunov and mixing keep their kernels in dynamics/: cold there, warm once they are
    cached (their scenes modules hold no kernel, which used to announce a compile every run)."""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    for name, kernel in (("lyapunov", "lyapunov_kernel"), ("mixing", "mixing_run")):
        plan = SimpleNamespace(outputs=[SimpleNamespace(output=get_output(name),
                                                        method={"kind": "exact"})])
        files = cn._kernel_files(get_output(name))
        home = [f for f in files if f.parent.name == "dynamics" and f.stem == name]
        assert home, (name, files)
        assert cn.notice(plan) is not None
        _warm(tmp_path, home[0], kernel)
        assert cn.notice(plan) is None


# --- the public API: ts.lyapunov, ts.manifold, ... and ts.iterate/ts.orbit when compiled ------
import ast  # noqa: E402
import math  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

import tumblerstudy as ts  # noqa: E402
from tumblerstudy import compile_cache  # noqa: E402


def test_announce_says_it_once_and_only_when_cold(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(compile_cache, "_said", set())
    files = [("model/exact.py", "iterate_kernel")]
    assert compile_cache.announce("ts.thing", files, 4)
    assert not compile_cache.announce("ts.thing", files, 4)          # once per process
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "ts.thing" in err and "about 4 s" in err
    # a warm index of that function: nothing said
    _warm(tmp_path, compile_cache.PACKAGE / "model" / "exact.py", "iterate_kernel")
    assert compile_cache.is_cold(compile_cache.PACKAGE / "model" / "exact.py", "streamline_kernel")
    assert not compile_cache.is_cold(compile_cache.PACKAGE / "model" / "exact.py", "iterate_kernel")
    assert not compile_cache.announce("ts.other", files, 4)
    assert capsys.readouterr().err == ""


def test_the_facades_compiling_functions_name_real_kernels():
    """Every file (and function) compile_cache.API_COLD names exists and holds a cached Numba
    kernel, so the notice cannot go stale silently when kernels move; every function the
    facade announces has its entry."""
    assert ts._ANNOUNCED <= set(compile_cache.API_COLD)
    for name, (files, secs) in compile_cache.API_COLD.items():
        assert 1 <= secs <= 60 and name in ts._LAZY
        for f in files:
            path, func = (f, None) if isinstance(f, str) else f
            src = (compile_cache.PACKAGE / path).read_text(encoding="utf-8")
            assert "numba" in src and "cache" in src, path
            if func:
                defs = {n.name for n in ast.walk(ast.parse(src)) if isinstance(n, ast.FunctionDef)}
                assert func in defs, (path, func)


def test_first_call_of_a_compiling_function_says_so_once(tmp_path, monkeypatch, capsys):
    """On a cold cache (an empty NUMBA_CACHE_DIR as far as the notice can tell; Numba itself
    keeps the cache it started with, so nothing compiles here) the first call says so, once;
    the wrapper keeps the function's name and docstring and is the same object every time."""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(compile_cache, "_said", set())
    monkeypatch.delitem(vars(ts), "period_one_curves", raising=False)
    f = ts.period_one_curves
    assert f is ts.period_one_curves and f.__name__ == "period_one_curves" and f.__doc__
    q = ts.Protocol(0.15, 0.15, math.pi, math.pi)
    f(q)
    f(q)
    err = capsys.readouterr().err
    assert err.count("compiling Numba kernels for ts.period_one_curves") == 1
    import inspect
    import pickle
    assert pickle.loads(pickle.dumps(f)) is f
    assert "protocol" in inspect.signature(f).parameters


@pytest.mark.parametrize("fn", ["iterate", "orbit"])
def test_iterate_and_orbit_say_it_when_they_go_to_the_kernels(fn, tmp_path, monkeypatch, capsys):
    from tumblerstudy import api_numpy

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(compile_cache, "_said", set())
    p = ts.Protocol(0.15, 0.165, math.pi, math.pi)
    getattr(ts, fn)([[-0.25, -0.5, -0.1]], p, 3)              # budget 0 (conftest): compiled
    getattr(ts, fn)([[-0.25, -0.5, -0.1]], p, 3)
    assert api_numpy.BUDGET_S == 0.0 and api_numpy.NATIVE is False
    assert capsys.readouterr().err.count(f"compiling Numba kernels for ts.{fn}") == 1
    # the numpy path says nothing: it compiles nothing
    monkeypatch.setattr(api_numpy, "BUDGET_S", 1.0)
    monkeypatch.setattr(api_numpy, "NATIVE", True)
    monkeypatch.setattr(api_numpy, "_state", {"spent": 0.0, "compiled": False})
    monkeypatch.setattr(api_numpy, "_loaded", lambda name: False)
    monkeypatch.setattr(compile_cache, "_said", set())
    getattr(ts, fn)([[-0.25, -0.5, -0.1]], p, 3)
    assert capsys.readouterr().err == ""

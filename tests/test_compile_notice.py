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

"""The one-line notice before a run that has kernels to compile (issue 22)."""

from types import SimpleNamespace

from tumblerstudy.scenes.base import get_output
from tumblerstudy.study import compile_notice as cn


def _plan(kind="exact"):
    return SimpleNamespace(outputs=[SimpleNamespace(output=get_output("escape_rate"),
                                                    method={"kind": kind})])


def test_cold_cache_dir_gives_one_line(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    line = cn.notice(_plan("exact32"))
    assert line is not None and "\n" not in line
    assert "escape_rate (exact32)" in line and "16 s" in line


def test_warm_cache_dir_is_silent(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    src = cn._module_file(get_output("escape_rate"))
    import hashlib, os
    p = os.path.dirname(os.path.abspath(src))
    d = tmp_path / f"{os.path.basename(p)}_{hashlib.sha1(p.encode()).hexdigest()}"
    d.mkdir()
    (d / f"{src.stem}.escape_run-1.py311.nbi").write_bytes(b"")
    assert cn.notice(_plan()) is None

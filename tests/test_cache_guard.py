"""The stale-cache guard: numba caches are dropped exactly when kernel source changes."""

from __future__ import annotations

from tumblerstudy.model import cache_guard


def _pkg(tmp_path):
    root = tmp_path / "pkg"
    (root / "sub" / "__pycache__").mkdir(parents=True)
    (root / "__pycache__").mkdir()
    (root / "kern.py").write_text("import numba\n@numba.njit(cache=True)\ndef f(x):\n    return x\n")
    (root / "sub" / "user.py").write_text("from numba import njit\n")
    (root / "plain.py").write_text("x = 1\n")
    return root


def _fake_cache(root):
    files = [root / "sub" / "__pycache__" / "user.g-3.py311.nbi",
             root / "sub" / "__pycache__" / "user.g-3.py311.1.nbc",
             root / "__pycache__" / "kern.f-2.py311.nbi"]
    for f in files:
        f.write_bytes(b"x")
    return files


def test_guard_drops_caches_when_kernel_source_changes(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.delenv("TUMBLERSTUDY_CACHE_GUARD", raising=False)
    root = _pkg(tmp_path)
    files = _fake_cache(root)
    assert cache_guard.guard(root)                       # no stamp: provenance unknown
    assert not any(f.exists() for f in files)
    assert (root / "__pycache__" / cache_guard.STAMP).is_file()
    files = _fake_cache(root)
    assert not cache_guard.guard(root)                   # unchanged: caches kept
    assert all(f.exists() for f in files)
    (root / "plain.py").write_text("x = 2\n")            # no numba in it: not kernel source
    assert not cache_guard.guard(root)
    assert all(f.exists() for f in files)
    (root / "kern.py").write_text("import numba\n@numba.njit(cache=True)\ndef f(x):\n    return -x\n")
    assert cache_guard.guard(root)                       # a callee changed: every cache goes
    assert not any(f.exists() for f in files)
    assert not cache_guard.guard(root)


def test_guard_can_be_switched_off(tmp_path, monkeypatch):
    root = _pkg(tmp_path)
    files = _fake_cache(root)
    monkeypatch.setenv("TUMBLERSTUDY_CACHE_GUARD", "0")
    assert not cache_guard.guard(root)
    assert all(f.exists() for f in files)


def test_guard_covers_numba_cache_dir(tmp_path, monkeypatch):
    root = _pkg(tmp_path)
    user = tmp_path / "nbcache"
    mirror = user / tmp_path.resolve().relative_to(tmp_path.resolve().anchor) / "pkg" / "sub"
    mirror.mkdir(parents=True)
    f = mirror / "user.g-3.py311.nbi"
    f.write_bytes(b"x")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(user))
    monkeypatch.delenv("TUMBLERSTUDY_CACHE_GUARD", raising=False)
    assert cache_guard.guard(root)
    assert not f.exists()


def test_guard_drops_flat_numba_cache_dir_folders(tmp_path, monkeypatch):
    """Under NUMBA_CACHE_DIR numba keeps one flat folder per source folder,
    ``<name>_<sha1 of its absolute path>``: the guard drops those files too."""
    import hashlib
    import os

    from tumblerstudy.model.cache_guard import guard

    root = tmp_path / "pkg"
    (root / "sub").mkdir(parents=True)
    (root / "sub" / "k.py").write_text("import numba\n")
    cache = tmp_path / "cache"
    d = os.path.abspath(root / "sub")
    flat = cache / f"sub_{hashlib.sha1(d.encode()).hexdigest()}"
    flat.mkdir(parents=True)
    (flat / "k.f-1.py311.nbi").write_bytes(b"")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(cache))
    monkeypatch.setenv("TUMBLERSTUDY_CACHE_GUARD", "1")
    assert guard(root) is True
    assert not list(flat.glob("*.nbi"))

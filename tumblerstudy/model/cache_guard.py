"""Stale-cache guard for the numba kernels: the on-disk cache is dropped when kernel source changes.

numba's ``cache=True`` keys each compiled function on the contents of *its own* source
file.  A kernel that calls (and so statically links) a function of another file -- the
output kernels of ``scenes/`` call the lanes of :mod:`.lanes`, which inline
:mod:`.exact` and :mod:`.fastmath`; ``integrators.generic_period_map`` links
:mod:`.exact32` -- keeps running the *old* callee after that file is edited, silently.

:func:`guard` runs once when :mod:`tumblerstudy.model` is imported: it hashes the source
of every module of the package that uses numba and compares the hash with the stamp
stored beside the caches (``__pycache__/tumblerstudy_kernels.sha256`` of the package
root).  On a mismatch (or no stamp) it deletes the package's numba cache files
(``*.nbi``, ``*.nbc`` in its ``__pycache__`` folders and, if ``NUMBA_CACHE_DIR`` is set,
in the mirror of the package there) and writes the new stamp, so the next call
recompiles from the present source.  An unchanged installation pays one hash of ~20
files (about a millisecond).  Set ``TUMBLERSTUDY_CACHE_GUARD=0`` to skip it.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

STAMP = "tumblerstudy_kernels.sha256"


def kernel_sources(root: Path) -> list[Path]:
    """The package's modules that use numba (their edits can stale other files' caches)."""
    out = []
    for p in sorted(root.rglob("*.py")):
        try:
            if "numba" in p.read_text(encoding="utf-8", errors="replace"):
                out.append(p)
        except OSError:
            continue
    return out


def fingerprint(root: Path) -> str:
    h = hashlib.sha256()
    for p in kernel_sources(root):
        h.update(str(p.relative_to(root)).encode())
        h.update(b"\0")
        h.update(p.read_bytes())
    return h.hexdigest()


def _cache_dirs(root: Path) -> list[Path]:
    dirs = [d for d in root.rglob("__pycache__") if d.is_dir()]
    user = os.environ.get("NUMBA_CACHE_DIR")
    if user:
        # numba mirrors the source tree (without its drive/anchor) under NUMBA_CACHE_DIR
        mirror = Path(user) / Path(*root.resolve().parts[1:])
        if mirror.is_dir():
            dirs += [d for d in mirror.rglob("*") if d.is_dir()] + [mirror]
        # numba >= 0.5x: one flat folder per source folder, "<name>_<sha1 of its absolute path>"
        for src in {p.parent for p in kernel_sources(root)}:
            d = os.path.abspath(src)
            flat = Path(user) / f"{os.path.basename(d)}_{hashlib.sha1(d.encode()).hexdigest()}"
            if flat.is_dir():
                dirs.append(flat)
    return dirs


def guard(root: Path | None = None) -> bool:
    """Drop the numba caches of the package at ``root`` if its kernel source changed.

    Returns ``True`` when caches were dropped.  Never raises for file-system problems
    (a read-only installation keeps numba's own behaviour).
    """
    if os.environ.get("TUMBLERSTUDY_CACHE_GUARD", "1") == "0":
        return False
    root = Path(root) if root is not None else Path(__file__).resolve().parents[1]
    try:
        fp = fingerprint(root)
        stamp = root / "__pycache__" / STAMP
        if stamp.is_file() and stamp.read_text().strip() == fp:
            return False
        for d in _cache_dirs(root):
            for f in list(d.glob("*.nbi")) + list(d.glob("*.nbc")):
                try:
                    f.unlink()
                except OSError:
                    pass
        stamp.parent.mkdir(exist_ok=True)
        tmp = stamp.with_name(f"{STAMP}.{os.getpid()}")
        tmp.write_text(fp + "\n")
        os.replace(tmp, stamp)
        return True
    except OSError:
        return False

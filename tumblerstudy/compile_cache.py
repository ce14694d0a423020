"""Whether Numba has cached a module's kernels yet (read from its cache folders, without
importing Numba), and the one line said before a cold compile.

Numba compiles a kernel on its first call and keeps it in its on-disk cache: an index file
(``*.nbi``) per cached function, beside the source's ``__pycache__`` or under
``NUMBA_CACHE_DIR``.  A module none of whose functions has an index file yet (a fresh
install, or caches the cache guard just dropped after an edit) is *cold*: its first call
compiles.  :mod:`tumblerstudy.study.compile_notice` says so before a study runs; the facade
(``ts.lyapunov``, ``ts.manifold``, ...) and :mod:`tumblerstudy.api_numpy` say so before the
first call of a public function that will compile (:func:`announce`).  A heuristic: a warm
index may lack the one specialisation a call needs (another method), and then nothing is said.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

#: the package's root folder (the kernels' source files are named relative to it)
PACKAGE = Path(__file__).resolve().parent

_said: set = set()

#: public functions whose first call compiles Numba kernels for several seconds: name ->
#: (the kernels' source files, relative to the package, or (file, function); the CPU seconds
#: of that first call on an empty Numba cache less a warm call's, measured alone in a fresh
#: process on the shared 2-core machine, issue 22).  The facade (``tumblerstudy.__init__``)
#: announces the first five before their first call; :mod:`tumblerstudy.api_numpy` announces
#: ``iterate`` and ``orbit`` when a call goes to the kernels.
API_COLD = {
    "trajectory": (("model/trajectory.py",), 4),
    "lyapunov": (("dynamics/lyapunov.py",), 9),
    "manifold": (("dynamics/grow.py", "dynamics/surface.py"), 12),
    "kam_tube": (("dynamics/islands.py",), 11),
    "period_one_curves": ((("model/exact.py", "iterate_kernel"),), 4),
    "iterate": ((("model/driver.py", "iterate_records"),), 7),
    "orbit": ((("model/driver.py", "orbit_records"),), 7),
}


def cache_dirs(src: Path):
    """The folders where Numba keeps the cache of the source file ``src``."""
    user = os.environ.get("NUMBA_CACHE_DIR")
    if user:               # Numba caches there only: a folder per source folder
        root = Path(user)  # (``<name>_<hash of its path>`` in Numba 0.6x, else a mirror)
        yield from root.glob(f"{src.parent.name}_*")
        yield root / Path(*src.resolve().parent.parts[1:])
    else:
        yield src.parent / "__pycache__"


def is_cold(src: Path, func: str | None = None) -> bool:
    """Whether no Numba index file of the module ``src`` (of its function ``func`` only, when
    given) exists in any cache folder."""
    stem = src.stem + "." + (f"{func}-" if func else "")
    for d in cache_dirs(src):
        try:
            if any(p.name.startswith(stem) for p in d.glob("*.nbi")):
                return False
        except OSError:
            continue
    return True


def announce_first_call(name: str, files=None) -> bool:
    """:func:`announce` for the public function ``ts.<name>`` of :data:`API_COLD` (``files``:
    others than its entry's, e.g. the parallel driver)."""
    entry_files, secs = API_COLD[name]
    return announce(f"ts.{name}", entry_files if files is None else files, secs)


def announce(what: str, files, seconds: float, stream=None) -> bool:
    """Say once per process, on ``stream`` (stderr), that ``what`` compiles its Numba kernels
    now and about how long it takes, if every one of ``files`` is cold (each a path relative
    to the package, or ``(path, function)``); return whether it said so."""
    if what in _said:
        return False
    _said.add(what)
    keys = [(f, None) if isinstance(f, str) else tuple(f) for f in files]
    if not keys or not all(is_cold(PACKAGE / f, fn) for f, fn in keys):
        return False
    print(f"tumblerstudy: compiling Numba kernels for {what} on first use: about {seconds:.0f} s "
          "of CPU, once (cached for later calls)", file=stream or sys.stderr, flush=True)
    return True

"""The exact map's lane loop as a C function, compiled ahead of time into the objects that
:mod:`tumblerstudy.native` loads (issue 22: compiled speed for a small study, no Numba in the
process, nothing to compile on the first run).

What is compiled
----------------
:func:`lanes` advances ``n`` lanes (arrays ``x, y, z`` in place) by ``periods`` periods of the
exact map, each rotation :func:`.closed_form.advance_rb` -- the very function that the Numba
kernels of method ``exact`` inline, so the object gives their bits (no FMA contraction, no
fastmath: elementwise IEEE arithmetic rounds the same in any vector width).  ``p`` holds the
rotations in the order they are applied, ``(4, n)``: the layer depths of the first and second
rotation, then their angles.  ``flags``:

* :data:`INVERSE` -- the first rotation is about x, the second about z (the inverse map,
  with the caller's negated angles: ``stepper._closed_plain``'s order); otherwise z then x;
* :data:`RECORD_BR` -- ``br[k, j]`` (``(periods, n)``) is the bulk radius of lane ``j`` before
  period ``k + 1`` (the first rotation's ``rb``: forward only, as the driver's ``block.br``);
* :data:`RECORD_PATH` -- ``path[k, c, j]`` (``(periods, 3, n)``) the positions after period
  ``k + 1``.

A pointer whose flag is off is never read or written.

How the shipped objects are made
--------------------------------
``python -m tumblerstudy.model.native_lanes`` compiles :func:`lanes` with ``numba.cfunc`` for
each of :data:`TARGETS` (a fresh process per target with ``NUMBA_CPU_NAME`` set and
``NUMBA_CPU_FEATURES`` empty, so the code uses that CPU level's instructions and no more,
whatever machine builds it; an empty ``NUMBA_CACHE_DIR``, so nothing compiled for the
building machine is linked in), writes ``tumblerstudy/native_objects/exact_lanes-<target>.o``
and the manifest: each object's symbol, SHA-256, undefined symbols (none but the C library's
``floor`` of the baseline, which has no rounding instruction: the build fails otherwise) and
the CPU features it needs, the Numba and llvmlite versions, and the SHA-256 of
the source files :data:`tumblerstudy.native.SOURCES` it was compiled from.  ``--check``
rebuilds into a temporary folder and compares byte for byte (``tests/test_native.py`` runs it
when the installed Numba and llvmlite are the manifest's).  Rebuild after an edit of any of
those files: the loader refuses an object whose source digest is not the present one (and the
test suite fails until it is rebuilt).

The object is read through Numba internals (``cfunc._library._final_module`` and its code
generator's target machine): a build-time tool only, never run on a user's machine.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numba
from numba import types

from .. import native
from ..native import INVERSE, RECORD_BR, RECORD_PATH
from .closed_form import advance_rb

#: ``{target: LLVM features it needs from the host}``, best first: LLVM's x86-64 levels
#: (``x86-64-v3``: AVX2 and its companions; ``x86-64``: SSE2, every x86-64 CPU)
TARGETS = {
    "x86-64-v3": ("avx", "avx2", "bmi", "bmi2", "f16c", "fma", "lzcnt", "movbe", "xsave",
                  "cx16", "popcnt", "sahf", "sse3", "ssse3", "sse4.1", "sse4.2"),
    "x86-64": (),
}
_F64P = types.CPointer(types.float64)
SIGNATURE = types.void(_F64P, _F64P, _F64P, _F64P, _F64P, _F64P, types.int64, types.int64,
                       types.int64)


@numba.njit(error_model="numpy", inline="always")
def _period(ap, yp, bp, pp, n, j):
    """Lane ``j``: the first rotation about the axis ``b`` (``a, y`` in its section), then
    the second about the axis ``a``; returns the bulk radius before.  With ``(a, b) = (x, z)``
    that is about z then x (the forward map), with ``(z, x)`` about x then z (the inverse)."""
    a1, y1, r = advance_rb(ap[j], yp[j], bp[j], pp[j], pp[2 * n + j])
    b1, y2, _ = advance_rb(bp[j], y1, a1, pp[n + j], pp[3 * n + j])
    ap[j] = a1
    yp[j] = y2
    bp[j] = b1
    return r


@numba.njit(error_model="numpy", inline="always")
def _store(xp, yp, zp, pathp, q, n, j):
    pathp[q + j] = xp[j]
    pathp[q + n + j] = yp[j]
    pathp[q + 2 * n + j] = zp[j]


def lanes(xp, yp, zp, pp, brp, pathp, n, periods, flags):
    """See the module docstring (compiled by :func:`compile_object`, not jitted on import).
    The inner loops hold no test of a flag (with one, LLVM does not vectorise them): the map
    in one of three, the path's copy in a fourth."""
    inverse = (flags & INVERSE) != 0
    rec_br = (flags & RECORD_BR) != 0
    rec_path = (flags & RECORD_PATH) != 0
    for k in range(periods):
        o = k * n
        q = 3 * k * n
        if inverse:
            for j in range(n):
                _period(zp, yp, xp, pp, n, j)
        elif rec_br:
            for j in range(n):
                brp[o + j] = _period(xp, yp, zp, pp, n, j)
        else:
            for j in range(n):
                _period(xp, yp, zp, pp, n, j)
        if rec_path:
            for j in range(n):
                _store(xp, yp, zp, pathp, q, n, j)


def compile_object():
    """``(object bytes, symbol, undefined symbols)`` of :func:`lanes` for the CPU that Numba is
    configured for in this process."""
    cf = numba.cfunc(SIGNATURE, nopython=True, error_model="numpy", nogil=True)(lanes)
    lib = cf._library
    obj = lib._codegen._tm.emit_object(lib._final_module)
    return obj, cf.native_name, native.undefined_symbols(obj)


def _emit(path):
    """Child process of :func:`build`: write the object and its facts beside ``path``."""
    import llvmlite

    obj, symbol, undefined = compile_object()
    Path(path).write_bytes(obj)
    Path(path + ".json").write_text(json.dumps({
        "symbol": symbol, "undefined": undefined, "numba": numba.__version__,
        "llvmlite": llvmlite.__version__}))


def build(out_dir: Path) -> dict:
    """Compile every target into ``out_dir`` (a process each): the manifest, also written there."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    entries = {}
    facts = {}
    with tempfile.TemporaryDirectory() as cache:
        for target, needs in TARGETS.items():
            name = f"exact_lanes-{target}.o"
            env = dict(os.environ, NUMBA_CPU_NAME=target, NUMBA_CPU_FEATURES="",
                       NUMBA_CACHE_DIR=os.path.join(cache, target))
            code = ("import sys; from tumblerstudy.model.native_lanes import _emit; "
                    "_emit(sys.argv[1])")
            subprocess.run([sys.executable, "-c", code, str(out_dir / name)], env=env, check=True)
            facts = json.loads((out_dir / (name + ".json")).read_text())
            (out_dir / (name + ".json")).unlink()
            extra = set(facts["undefined"]) - set(native.ALLOWED_UNDEFINED)
            if extra:
                raise RuntimeError(f"{name}: undefined symbols {sorted(extra)} (the loader "
                                   f"resolves only {native.ALLOWED_UNDEFINED})")
            entries[target] = {"file": name, "symbol": facts["symbol"],
                               "sha256": hashlib.sha256((out_dir / name).read_bytes()).hexdigest(),
                               "undefined": facts["undefined"], "needs": list(needs)}
    import llvmlite.binding as llvm

    manifest = {"format": native.FORMAT, "triple": llvm.get_process_triple(),
                "numba": facts["numba"], "llvmlite": facts["llvmlite"],
                "sources": list(native.SOURCES), "source_sha256": native.source_digest(),
                "targets": entries}
    (out_dir / native.MANIFEST_NAME).write_text(json.dumps(manifest, indent=1) + "\n")
    return manifest


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description="Build the exact map's shipped lane objects "
                                             "(tumblerstudy/native_objects).")
    ap.add_argument("--check", action="store_true",
                    help="rebuild into a temporary folder and compare with the shipped objects")
    args = ap.parse_args(argv)
    if not args.check:
        m = build(native.OBJECTS)
        print(f"wrote {len(m['targets'])} objects and {native.MANIFEST_NAME} "
              f"(numba {m['numba']}, llvmlite {m['llvmlite']})")
        return 0
    shipped = json.loads((native.OBJECTS / native.MANIFEST_NAME).read_text())
    with tempfile.TemporaryDirectory() as tmp:
        m = build(Path(tmp))
    bad = [t for t in shipped["targets"]
           if m["targets"].get(t, {}).get("sha256") != shipped["targets"][t]["sha256"]]
    same = {k: m[k] == shipped[k] for k in ("source_sha256", "numba", "llvmlite", "triple")}
    print(json.dumps({"differ": bad, "same": same}))
    return 1 if bad or not same["source_sha256"] else 0


if __name__ == "__main__":
    sys.exit(main())

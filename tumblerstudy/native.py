"""The exact map at compiled speed without Numba: the shipped object code of its lane loop.

A small study (the README's quickstart, a Poincare section of notebook 05, a ``ts.iterate``
call) runs the exact map in numpy (:mod:`.closed_form_numpy`) rather than compile the Numba
kernels for milliseconds of work; numpy's per-call overhead makes that ~0.75 us a
tracer-period, about ten times the compiled kernel.  This module runs the same lanes from
machine code compiled ahead of time from the Numba source (:mod:`.model.native_lanes`:
``numba.cfunc`` of the very ``advance_rb`` the kernels inline) and shipped in
``tumblerstudy/native_objects``: llvmlite (installed with Numba) loads the object into memory
(~0.08 s of CPU: no Numba import, no compile) and ctypes calls it.

The same bits
-------------
The object is compiled without FMA contraction or fastmath, for the x86-64 baseline and for
the x86-64-v3 level (AVX2), the better one the processor has is used.  Elementwise IEEE
arithmetic rounds the same in any vector width, so both give the kernels' and the numpy
lanes' numbers bit for bit (``tests/test_native.py`` runs each object the machine can run
against the Numba kernels, at the seams of the closed form).

When it is not used (the numpy lanes run instead, same numbers)
----------------------------------------------------------------
Not Linux on x86-64 (the objects are ELF x86-64, System V calls); llvmlite missing; the
environment variable :data:`ENV_SWITCH` is ``"0"`` (it may also name a target to force, e.g.
``x86-64``); the objects were compiled from other source than the present one (the SHA-256
of :data:`SOURCES` in the manifest: an edited kernel is never run from a stale object);
an object's bytes are not the manifest's.  :func:`status` says which and why.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import sys
import threading
from pathlib import Path

import numpy as np

#: "0": never load the objects; a target name (``x86-64``, ``x86-64-v3``): that one or none
ENV_SWITCH = "TUMBLERSTUDY_NATIVE"
HERE = Path(__file__).resolve().parent
OBJECTS = HERE / "native_objects"
MANIFEST_NAME = "manifest.json"
#: the files (relative to the package) whose text the objects are compiled from
SOURCES = ("model/native_lanes.py", "model/closed_form.py", "model/geometry.py",
           "model/fastmath.py", "model/fastmath32.py", "model/precision.py")
#: the flags of the compiled function (model.native_lanes)
INVERSE, RECORD_BR, RECORD_PATH = 1, 2, 4
#: the object format this loader reads: bump when the signature or the flags change
FORMAT = 1
#: the C library functions an object may call (the x86-64 baseline has no rounding
#: instruction: ``floor`` is a call there), each exactly specified (the same result from any
#: C library), resolved from the process at load
ALLOWED_UNDEFINED = ("floor",)

_lock = threading.Lock()
#: the state before the first load attempt (a copy is the process's :data:`_state`; tests and
#: benchmarks put a fresh copy in place to load again under another ``ENV_SWITCH``)
FRESH = {"tried": False, "fn": None, "target": None, "why": None, "engine": None}
_state: dict = dict(FRESH)


def source_digest(root: Path = HERE) -> str:
    """SHA-256 of :data:`SOURCES` (each file's relative path, a NUL, its bytes)."""
    h = hashlib.sha256()
    for rel in SOURCES:
        h.update(rel.encode())
        h.update(b"\0")
        h.update((root / rel).read_bytes())
    return h.hexdigest()


def undefined_symbols(obj: bytes) -> list:
    """The undefined symbols of an ELF64 little-endian object (its ``.symtab``): what the
    loader must resolve.  The shipped objects have none but :data:`ALLOWED_UNDEFINED`; the
    loader refuses an object with others (MCJIT aborts the process on a symbol it cannot
    resolve)."""
    import struct

    if obj[:4] != b"\x7fELF" or obj[4] != 2 or obj[5] != 1:
        raise ValueError("not an ELF64 little-endian object")
    shoff, = struct.unpack_from("<Q", obj, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", obj, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", obj, shoff + k * shentsize)
                for k in range(shnum)]
    out = []
    for sh in sections:
        if sh[1] != 2:                                  # SHT_SYMTAB
            continue
        strtab = sections[sh[6]]                        # sh_link: its string table
        for off in range(sh[4], sh[4] + sh[5], sh[9]):  # sh_offset, sh_size, sh_entsize
            name, info, other, shndx, value, size = struct.unpack_from("<IBBHQQ", obj, off)
            if shndx == 0 and name:                     # SHN_UNDEF, named
                start = strtab[4] + name
                out.append(obj[start:obj.index(b"\0", start)].decode())
    return sorted(out)


def _choose(manifest, want):
    """The target to load: ``want`` if it names one, else the first whose CPU features the host
    has (a named one the host cannot run is refused: its instructions would fault)."""
    import llvmlite.binding as llvm

    targets = manifest["targets"]
    have = llvm.get_host_cpu_features()
    runs = [name for name, entry in targets.items()
            if all(have.get(f, False) for f in entry["needs"])]
    if want in ("", "1", "auto"):
        if not runs:
            raise LookupError("no shipped object runs on this processor")
        return runs[0]
    if want not in targets:
        raise LookupError(f"{ENV_SWITCH}={want}: not one of {sorted(targets)} or 0")
    if want not in runs:
        raise LookupError(f"{ENV_SWITCH}={want}: this processor lacks "
                          f"{[f for f in targets[want]['needs'] if not have.get(f, False)]}")
    return want


def _load():
    want = os.environ.get(ENV_SWITCH, "auto")
    if want == "0":
        return None, None, f"switched off ({ENV_SWITCH}=0)"
    if not sys.platform.startswith("linux") or platform.machine().lower() not in ("x86_64",
                                                                                    "amd64"):
        return None, None, f"objects are for Linux x86-64, not {sys.platform} {platform.machine()}"
    manifest = json.loads((OBJECTS / MANIFEST_NAME).read_text())
    if manifest.get("format") != FORMAT:
        return None, None, f"object format {manifest.get('format')}, this loader reads {FORMAT}"
    if manifest["source_sha256"] != source_digest():
        return None, None, ("objects compiled from other source (rebuild: python -m "
                            "tumblerstudy.model.native_lanes)")
    try:
        import llvmlite.binding as llvm
    except ImportError as exc:
        return None, None, f"llvmlite not importable ({exc})"
    if llvm.get_process_triple() != manifest["triple"]:
        return None, None, f"objects are for {manifest['triple']}, not {llvm.get_process_triple()}"
    target = _choose(manifest, want)
    entry = manifest["targets"][target]
    data = (OBJECTS / entry["file"]).read_bytes()
    if hashlib.sha256(data).hexdigest() != entry["sha256"]:
        return None, None, f"{entry['file']}: not the manifest's object"
    undefined = undefined_symbols(data)
    if set(undefined) - set(ALLOWED_UNDEFINED):
        return None, None, f"{entry['file']}: undefined symbols {undefined}"
    import ctypes

    libc = ctypes.CDLL(None)                     # the process's global symbols (libm among them)
    for name in undefined:
        llvm.add_symbol(name, ctypes.cast(getattr(libc, name), ctypes.c_void_p).value)
    llvm.initialize_native_target()
    llvm.initialize_native_asmprinter()
    tm = llvm.Target.from_default_triple().create_target_machine()
    engine = llvm.create_mcjit_compiler(llvm.parse_assembly(""), tm)
    engine.add_object_file(llvm.ObjectFileRef.from_data(data))
    engine.finalize_object()
    addr = engine.get_function_address(entry["symbol"])
    if not addr:
        return None, None, f"{entry['file']}: no symbol {entry['symbol']}"
    p, i = ctypes.c_void_p, ctypes.c_int64
    fn = ctypes.CFUNCTYPE(None, p, p, p, p, p, p, i, i, i)(addr)
    _state["engine"] = engine                   # the code lives as long as its engine
    return fn, target, None


def _function():
    if not _state["tried"]:
        with _lock:
            if not _state["tried"]:
                try:
                    fn, target, why = _load()
                except Exception as exc:               # any failure: the numpy lanes run
                    fn, target, why = None, None, f"{type(exc).__name__}: {exc}"
                _state.update(fn=fn, target=target, why=why, tried=True)
                want = os.environ.get(ENV_SWITCH, "auto")
                if fn is None and want not in ("0", "", "1", "auto"):
                    # the user asked for an object by name: say why it is not used, once
                    print(f"tumblerstudy: {why}; the numpy lanes run instead (same numbers)",
                          file=sys.stderr)
    return _state["fn"]


def status() -> dict:
    """``{"target": the loaded object's target or None, "why": why none is loaded}`` (loads
    the object if that was not tried yet in this process)."""
    _function()
    return {"target": _state["target"], "why": _state["why"]}


def available() -> bool:
    """Whether the lanes run from the shipped object in this process."""
    return _function() is not None


def advance(x, y, z, eps1, eps2, theta1, theta2, periods, inverse=False, br=None, path=None):
    """Advance the lanes ``x, y, z`` (float64, C-contiguous, ``(n,)``) in place by ``periods``
    periods: rotations ``(eps1, theta1)`` then ``(eps2, theta2)`` (arrays ``(n,)`` or
    scalars), about z then x, or with ``inverse`` about x then z (the caller negates the
    angles).  ``br`` ``(periods, n)``: the bulk radius before each period (forward only);
    ``path`` ``(periods, 3, n)``: the positions after each.  Returns ``False`` (nothing done)
    when the object is not loaded (:func:`status`)."""
    fn = _function()
    if fn is None:
        return False
    n = x.shape[0]
    for a in (x, y, z):
        if a.dtype != np.float64 or a.shape != (n,) or not a.flags.c_contiguous \
                or not a.flags.writeable:
            raise ValueError("native.advance: lanes must be writeable contiguous float64 (n,)")
    periods = int(periods)
    p = np.empty((4, n))
    p[0], p[1], p[2], p[3] = eps1, eps2, theta1, theta2
    flags = INVERSE if inverse else 0
    addr = x.ctypes.data
    br_addr = path_addr = addr
    if br is not None:
        if inverse or br.dtype != np.float64 or br.shape != (periods, n) \
                or not br.flags.c_contiguous:
            raise ValueError("native.advance: br must be contiguous float64 (periods, n), forward")
        flags |= RECORD_BR
        br_addr = br.ctypes.data
    if path is not None:
        if path.dtype != np.float64 or path.shape != (periods, 3, n) \
                or not path.flags.c_contiguous:
            raise ValueError("native.advance: path must be contiguous float64 (periods, 3, n)")
        flags |= RECORD_PATH
        path_addr = path.ctypes.data
    if n and periods > 0:
        fn(addr, y.ctypes.data, z.ctypes.data, p.ctypes.data, br_addr, path_addr, n, periods,
           flags)
    return True

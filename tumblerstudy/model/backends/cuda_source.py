"""The CPU kernels' own source as CUDA device code (:func:`device`).

The closed form (:mod:`..closed_form`), the shape (:mod:`..geometry`), the polynomials
(:mod:`..fastmath`, :mod:`..fastmath32`) and the outputs' per-tracer science are numba CPU
functions (``@njit``).  :func:`device` turns one of them into a CUDA device function *from
its own Python source*: it takes ``f.py_func`` -- the function numba compiled for the CPU --
and rebuilds it with the same code object and a copy of its globals in which every numba
function it calls is itself rebuilt (recursively).  Only three kinds of name differ by
target; they are rebound here and nowhere else:

* ``select`` (an ``@intrinsic``: one LLVM ``select``) -- target-generic, so the real CUDA
  compiler uses it as is; the simulator runs Python, where it is ``a if c else b``;
  likewise :func:`..closed_form.quot` / ``is_fast`` (``x / d`` or ``x * r`` by the type of
  ``fast``), which the simulator runs as their Python meaning;
* ``consts``, ``sincos``, ``atan2_xpos`` of :mod:`..precision` (stubs that numba resolves by
  the argument's type with ``@overload``) -- for CUDA their overloads are registered once more
  with ``target="cuda"`` (:func:`_register_cuda_overloads`, the same implementations); the
  simulator picks the same Python bodies by the type of the value (``np.float32`` or not).

So under the simulator (``NUMBA_ENABLE_CUDASIM=1``) the device code *is* the CPU source,
executed by Python on numpy scalars (IEEE float64 / float32, no FMA): that is why its
results equal the CPU lanes bit for bit (``tests/test_cuda_sim.py``).  On a device, NVVM
compiles the same source; it contracts ``a * b + c`` into FMA (numba's ``cuda.jit`` has no
switch to turn that off), so the last bits may differ there (``docs/gpu.md``).
"""

from __future__ import annotations

import types as pytypes

import numpy as np
from numba import config
from numba.core.registry import CPUDispatcher

from .. import closed_form
from .. import fastmath as _f64
from .. import fastmath32 as _f32
from .. import precision

#: True when numba runs CUDA code on its Python simulator.
SIMULATOR = bool(config.ENABLE_CUDASIM)

_BUILT = {}


def _py_select(cond, a, b):
    """The simulator's ``select``: ``a if cond else b``."""
    return a if cond else b


def _py_consts(x):
    return precision._c32(x) if isinstance(x, np.float32) else precision._c64(x)


def _py_sincos(x):
    f = device(_f32.sincos32) if isinstance(x, np.float32) else device(_f64.sincos)
    return f(x)


def _py_atan2(y, x):
    f = device(_f32.atan2_xpos32) if isinstance(x, np.float32) else device(_f64.atan2_xpos)
    return f(y, x)


def _py_quot(fast, x, d, r):
    """The simulator's :func:`..closed_form.quot`: ``x / d``, or ``x * r`` for a ``fast`` form."""
    return x / d if fast is None else x * r


def _py_is_fast(fast):
    return fast is not None


#: What the simulator runs in place of the target-specific names (see the module doc).
_SIM_NAMES = {id(_f64.select): _py_select, id(precision.consts): _py_consts,
              id(precision.sincos): _py_sincos, id(precision.atan2_xpos): _py_atan2,
              id(closed_form.quot): _py_quot, id(closed_form.is_fast): _py_is_fast}

def _min2(a, b):
    return b if b < a else a


def _max2(a, b):
    return b if b > a else a


#: Builtins numba 0.68's CUDA target fails to type for two integers ("Signature mismatch"):
#: the device code gets these, with Python's semantics (the first argument on a tie).
_CUDA_BUILTINS = {"min": _min2, "max": _max2}

_registered = []


def _pick(x, f32, f64):
    from numba import types

    return f32 if x == types.float32 else f64 if x == types.float64 else None


def _by_float(f32, f64):
    """An overload body choosing ``f32`` / ``f64`` by the argument's float type."""
    return lambda x: _pick(x, f32, f64)


def _by_float2(f32, f64):
    """:func:`_by_float` for two arguments of one type."""
    return lambda x, y: _pick(x, f32, f64) if x == y else None


def _register_cuda_overloads():
    """The names the CUDA target lacks or resolves otherwise, registered for ``target="cuda"``
    only (the CPU target is untouched):

    * ``consts``/``sincos``/``atan2_xpos``: precision's own overloads, once more;
    * the scalar ``np.sqrt``, ``np.floor``, ``np.abs``, ``np.copysign`` of the CPU source, which
      numba's CUDA target does not type: libdevice's IEEE functions (``__nv_sqrt`` is the
      correctly rounded ``sqrt.rn``, ``floor``/``fabs``/``copysign`` are exact), so each is the
      same operation as on the CPU.
    """
    if _registered or SIMULATOR:
        return
    from numba.cuda import libdevice as ld
    from numba.extending import overload

    for stub, impl in ((precision.consts, precision._ov_consts),
                       (precision.sincos, precision._ov_sincos),
                       (precision.atan2_xpos, precision._ov_atan2)):
        overload(stub, target="cuda", inline="always")(impl)
    overload(np.sqrt, target="cuda")(_by_float(lambda x: ld.sqrtf(x), lambda x: ld.sqrt(x)))
    overload(np.floor, target="cuda")(_by_float(lambda x: ld.floorf(x), lambda x: ld.floor(x)))
    overload(np.abs, target="cuda")(_by_float(lambda x: ld.fabsf(x), lambda x: ld.fabs(x)))
    overload(np.copysign, target="cuda")(_by_float2(lambda x, y: ld.copysignf(x, y),
                                                   lambda x, y: ld.copysign(x, y)))
    _registered.append(True)


def rebuilt(f):
    """``f``'s Python function with its globals rebound (module doc), not yet compiled."""
    py = f.py_func if isinstance(f, CPUDispatcher) else f
    g = dict(py.__globals__)
    for name in py.__code__.co_names:
        v = g.get(name)
        if isinstance(v, CPUDispatcher):
            g[name] = device(v)
        elif SIMULATOR and id(v) in _SIM_NAMES:
            g[name] = _SIM_NAMES[id(v)]
        elif not SIMULATOR and v is None and name in _CUDA_BUILTINS:
            g[name] = device(_CUDA_BUILTINS[name])
    return pytypes.FunctionType(py.__code__, g, py.__name__, py.__defaults__, py.__closure__)


def device(f):
    """``f`` (an ``@njit`` function, or a plain Python one written for numba) as a CUDA device
    function compiled from the same source; one object per ``f``.  Under the simulator it is
    the rebuilt Python function itself (no per-call wrapper: the simulator is slow enough),
    unless it uses ``cuda.*`` (atomics), which only the simulator's wrapper provides."""
    key = id(f)
    if key not in _BUILT:
        _register_cuda_overloads()
        fn = rebuilt(f)
        if not SIMULATOR or "cuda" in fn.__code__.co_names:
            from numba import cuda          # (the simulator's wrapper provides cuda.atomic)

            fn = cuda.jit(device=True)(fn)
        _BUILT[key] = (f, fn)          # f kept alive: its id stays unique
    return _BUILT[key][1]

"""The same bits on every x86-64 CPU (issue 22; docs/reproducibility.md).

A child process computes the seedings (escape transect and uniform, mixing surface and
volume), a short orbit of each, one escape statistic of each seeding, finite-time Lyapunov
exponents of the uniform seeds and one mixing curve with its fit, and prints the exact bytes (hex of float64).  It runs once as is and once
under each CPU override, and every value must agree bit for bit:

* ``zen3``: numpy without its AVX-512 loops (``NPY_DISABLE_CPU_FEATURES``: the AVX-512
  targets this numpy build dispatches to) and OpenBLAS with its Haswell kernels (the ones
  it picks on AMD Zen), i.e. what an AVX2-only machine runs;
* ``baseline``: numpy with no dispatched loop at all (its build baseline), OpenBLAS's
  oldest x86-64 kernels and the C library's non-FMA variants (``GLIBC_TUNABLES``);
* ``generic``: numba compiling for a generic x86-64 (``NUMBA_CPU_NAME=generic``), with its
  own ``NUMBA_CACHE_DIR`` so that the package's cache is left alone.

Plus: the detmath functions the seedings use are within a few ulps of mpmath (a test of
accuracy, independent of the code under test).
"""

import json
import math
import os
import subprocess
import sys

import mpmath
import numpy as np
import pytest

from tumblerstudy.model import detmath

CHILD = r"""
import json, math
import numpy as np
import tumblerstudy as ts
from tumblerstudy import api_numpy
from tumblerstudy.model import api
from tumblerstudy.dynamics import mixing as mx
from tumblerstudy.dynamics import seeds
from tumblerstudy.scenes import escape, escape_numpy

def hx(a):
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64)).tobytes().hex()

out = {}
proto = ts.Protocol(0.15, 0.165, math.pi, math.pi)
P = np.array([[0.15, 0.165, math.pi, math.pi, 0.9]])
for mode, name in enumerate(seeds.SEEDINGS):
    s = np.empty((24, 3))
    seeds.seed_points(0.9, 0.165, 24, mode, s)
    out["seed_" + name] = hx(s)
    out["orbit_" + name] = hx(api.iterate(s, proto, 25))           # the compiled kernel
    # and the numpy path of a small ts.iterate (tumblerstudy/api_numpy.py)
    out["orbit_numpy_" + name] = hx(api_numpy.lanes(api.as_points(s)[0], proto.record, 25))
    out["escape_" + name] = hx(escape.tracer_statistics(P, 16, 60, seeding=name))
    # the uncompiled path of small studies (numpy ufuncs, which numpy dispatches by CPU)
    r = escape_numpy.chunk_statistics(P, 16, 60, name, 10, 0.01, 50, 1e-6)
    out["escape_numpy_" + name] = hx(np.concatenate([r["escape_slope"].ravel(),
                                                     r["escape_window_rate"]]))
lya = ts.lyapunov(s, ts.Protocol(0.15, 0.15, math.pi, math.pi), periods=80)
out["lyapunov"] = hx(lya.history)
for dom, rbar in (("surface", 0.8), ("volume", None)):
    rng = np.random.default_rng(0)
    if dom == "surface":
        out["seed_mixing_surface"] = hx(mx.seed_surface(300, 0.8, 0.15, rng))
    else:
        out["seed_mixing_volume"] = hx(mx.seed_volume(300, mx.make_layout(40, radial=3), rng))
    r = mx.segregation_curve(0.15, 0.15, math.pi / 3, 2 * math.pi / 3, rbar, tracers=600,
                             bins=40, periods=30, domain=dom, radial=3, return_points=True)
    fit = mx.fit_curve(r["I"])
    out["mixing_" + dom] = hx(np.concatenate([r["points"].ravel(), r["I"], r["floor"]]))
    out["mixing_fit_" + dom] = hx([fit[k] for k in ("tau", "bias", "amplitude", "residual",
                                                    "tau_stderr", "bias_stderr")])
print("RESULT " + json.dumps(out))
"""


_OVERRIDE_VARS = ("NPY_DISABLE_CPU_FEATURES", "NPY_ENABLE_CPU_FEATURES", "OPENBLAS_CORETYPE",
                  "GLIBC_TUNABLES", "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES", "TUMBLERSTUDY_NATIVE")


def _dispatch_features(pred):
    """The dispatch targets of this numpy build that this CPU runs and ``pred`` selects
    (only those can be disabled)."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    return " ".join(f for f in __cpu_dispatch__ if pred(f) and __cpu_features__.get(f))


def _run(env_extra):
    env = {k: v for k, v in os.environ.items() if k not in _OVERRIDE_VARS}
    env.update(env_extra)
    p = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    line = [x for x in p.stdout.splitlines() if x.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


@pytest.fixture(scope="module")
def reference():
    return _run({})


def _overrides(tmp_path_factory):
    no512 = _dispatch_features(lambda f: "512" in f or f == "X86_V4")
    every = _dispatch_features(lambda f: True)
    return {
        "zen3": {"NPY_DISABLE_CPU_FEATURES": no512, "OPENBLAS_CORETYPE": "Haswell"},
        "baseline": {"NPY_DISABLE_CPU_FEATURES": every, "OPENBLAS_CORETYPE": "Prescott",
                     "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX512F"},
        "generic": {"NUMBA_CPU_NAME": "generic", "NUMBA_CPU_FEATURES": "",
                    "NUMBA_CACHE_DIR": str(tmp_path_factory.mktemp("numba-generic"))},
        # the small-study lanes from the x86-64 baseline object, and from numpy
        # (tumblerstudy/native.py: the default picks the best object this CPU runs)
        "object-x86-64": {"TUMBLERSTUDY_NATIVE": "x86-64"},
        "no-object": {"TUMBLERSTUDY_NATIVE": "0"},
    }


@pytest.mark.parametrize("case", ["zen3", "baseline", "generic", "object-x86-64", "no-object"])
def test_bit_identical_under_cpu_overrides(case, reference, tmp_path_factory):
    env = _overrides(tmp_path_factory)[case]
    if "NPY_DISABLE_CPU_FEATURES" in env and not env["NPY_DISABLE_CPU_FEATURES"]:
        pytest.skip("this numpy build dispatches to no such CPU feature")
    got = _run(env)
    assert set(got) == set(reference)
    bad = sorted(k for k in reference if got[k] != reference[k])
    assert not bad, f"under {case} ({env}) these differ in the last bits: {bad}"


def test_the_overrides_take_effect():
    """The check is not vacuous: under the numpy override a dispatched ufunc does change."""
    feats = _dispatch_features(lambda f: "512" in f or f == "X86_V4")
    if not feats:
        pytest.skip("no AVX-512 loops in this numpy build, or no AVX-512 on this CPU")
    code = ("import hashlib, numpy as np; x = np.linspace(-20, 20, 100001); "
            "print(hashlib.sha256(np.arctan2(x, 1.3).tobytes() + np.exp(x).tobytes()).hexdigest())")
    clean = {k: v for k, v in os.environ.items() if k not in _OVERRIDE_VARS}
    a = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env=clean).stdout
    b = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env=dict(clean, NPY_DISABLE_CPU_FEATURES=feats)).stdout
    assert a and b and a != b


def _ulps(got, exact):
    e = float(exact)
    return abs(got - e) / math.ulp(e) if e != 0.0 else abs(got)


def test_detmath_accuracy_against_mpmath():
    mpmath.mp.prec = 113
    rng = np.random.default_rng(7)
    for u in np.concatenate([rng.uniform(-3e3, 3e3, 400), rng.uniform(-1, 1, 400)]):
        s, c = detmath.sincos_turn(float(u))
        a = 2 * mpmath.pi * mpmath.mpf(float(u))
        assert abs(s - float(mpmath.sin(a))) <= 2.3e-16 and abs(c - float(mpmath.cos(a))) <= 2.3e-16
    assert detmath.sincos_turn(0.25)[0] == 1.0 and detmath.sincos_turn(0.5)[1] == -1.0
    for v in np.concatenate([10.0 ** rng.uniform(-300, 300, 400), rng.uniform(0, 1, 400),
                             -rng.uniform(0, 8, 50)]):
        exact = mpmath.cbrt(abs(mpmath.mpf(float(v))))
        assert _ulps(detmath.cbrt(float(v)), math.copysign(float(exact), v)) <= 1
    for x in np.concatenate([rng.uniform(-700, 700, 400), rng.uniform(-3, 3, 400)]):
        assert _ulps(detmath.exp(float(x)), mpmath.exp(mpmath.mpf(float(x)))) <= 1
    for x in np.concatenate([10.0 ** rng.uniform(-300, 300, 400), rng.uniform(0.5, 2, 400)]):
        if x != 1.0:
            assert _ulps(detmath.log(float(x)), mpmath.log(mpmath.mpf(float(x)))) <= 2
    assert detmath.exp(0.0) == 1.0 and detmath.log(1.0) == 0.0 and detmath.cbrt(-8.0) == -2.0
    assert detmath.exp(-800.0) == 0.0 and detmath.exp(800.0) == math.inf
    y = detmath.atan2_xpos_array(np.array([0.0, 1.0, 3.0]), 2.0)
    assert np.allclose(y, np.arctan2([0.0, 1.0, 3.0], 2.0), rtol=3e-16, atol=0)

"""The shipped object code of the exact map's lanes (``tumblerstudy/native.py``, built by
``python -m tumblerstudy.model.native_lanes``): built from the present source, loadable with
nothing to resolve but ``floor``, and the Numba kernels' numbers bit for bit for every object
this processor can run.

Every comparison of numbers is against the Numba kernels (``tumblerstudy.model.api``, the
driver's ``escape_rate`` and ``poincare``), forward, inverse and with the path, at the seams of
the closed form; ``tests/test_numpy_lanes.py`` and ``tests/test_api_numpy.py`` run their
bit-for-bit tests both with the object and with the numpy lanes.
"""

import hashlib
import json
import math
import os
import platform
import subprocess
import sys

import numpy as np
import pytest

import numba
import llvmlite

from conftest import fresh_native
from test_numpy_lanes import CASES, POINCARE_CASES, _ball, _seams
from tumblerstudy import native
from tumblerstudy.model import api as compiled
from tumblerstudy.model import native_lanes
from tumblerstudy.model.closed_form import bulk_radius_bf
from tumblerstudy.scenes import escape, escape_numpy, poincare

MANIFEST = json.loads((native.OBJECTS / native.MANIFEST_NAME).read_text())
LINUX_X86_64 = sys.platform.startswith("linux") and platform.machine().lower() in ("x86_64",
                                                                                   "amd64")


def _runnable():
    import llvmlite.binding as llvm

    have = llvm.get_host_cpu_features()
    return [t for t, e in MANIFEST["targets"].items() if all(have.get(f, False) for f in e["needs"])]


def _bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.int64)


def test_the_objects_are_built_from_the_present_source():
    """An edit of the kernels' source without a rebuild fails here (and the loader refuses the
    stale objects: the numpy lanes run)."""
    assert MANIFEST["source_sha256"] == native.source_digest(), (
        "rebuild the objects: python -m tumblerstudy.model.native_lanes")
    assert tuple(MANIFEST["sources"]) == native.SOURCES
    # every module the compiled loop reaches is in SOURCES (the closed form's imports)
    import ast

    reached = set()
    for rel in native.SOURCES:
        tree = ast.parse((native.HERE / rel).read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                for mod in ([node.module] if node.module else [a.name for a in node.names]):
                    reached.add(f"model/{mod}.py")
    assert reached <= set(native.SOURCES), reached - set(native.SOURCES)
    for target, entry in MANIFEST["targets"].items():
        data = (native.OBJECTS / entry["file"]).read_bytes()
        assert hashlib.sha256(data).hexdigest() == entry["sha256"], target
        assert native.undefined_symbols(data) == entry["undefined"], target
        assert set(entry["undefined"]) <= set(native.ALLOWED_UNDEFINED), target
        assert tuple(entry["needs"]) == native_lanes.TARGETS[target]


def test_undefined_symbols_reads_elf():
    """The ELF reader on objects of known content, compiled here from LLVM IR: one that calls
    the C library's ``cbrt`` (an external ``declare``) and one that calls nothing."""
    import llvmlite.binding as llvm

    calls = ("declare double @cbrt(double)\n"
             "define double @f(double %x) {\n  %y = call double @cbrt(double %x)\n"
             "  ret double %y\n}\n")
    pure = "define double @g(double %x) {\n  %y = fmul double %x, %x\n  ret double %y\n}\n"
    llvm.initialize_native_target()
    llvm.initialize_native_asmprinter()
    tm = llvm.Target.from_default_triple().create_target_machine()
    assert native.undefined_symbols(tm.emit_object(llvm.parse_assembly(calls))) == ["cbrt"]
    assert native.undefined_symbols(tm.emit_object(llvm.parse_assembly(pure))) == []
    with pytest.raises(ValueError):
        native.undefined_symbols(b"not an object")


@pytest.mark.skipif(not LINUX_X86_64, reason="the objects are for Linux x86-64")
def test_it_loads_here(monkeypatch):
    fresh_native(monkeypatch)
    st = native.status()
    assert st["why"] is None and st["target"] == _runnable()[0], st


def _check_target_against_the_kernels():
    pts, _ = compiled.as_points(np.vstack([_ball(np.random.default_rng(21), 800), _seams()]))
    for prot in [(0.15, 0.165, math.pi, math.pi), (0.1, 0.3, 0.0, 2.0),
                 (0.2, 0.2, 2 * math.pi, 0.2 * math.pi), (0.3, 0.12, 7.5, 0.0)]:
        ez, ex, tz, tx = prot
        for n in (1, 60):
            x, y, z = (np.ascontiguousarray(pts[:, c]) for c in range(3))
            path = np.empty((n, 3, len(x)))
            br = np.empty((n, len(x)))
            assert native.advance(x, y, z, ez, ex, tz, tx, n, br=br, path=path)
            ref = compiled.orbit(pts, prot, n)
            np.testing.assert_array_equal(_bits(path.transpose(2, 0, 1)), _bits(ref[:, 1:]))
            np.testing.assert_array_equal(_bits(np.column_stack([x, y, z])), _bits(ref[:, -1]))
            if n == 1:
                # br: the z rotation's bulk radius of the point before the period (the
                # kernels' closed_form.bulk_radius_bf, the driver's block radius)
                rb = [bulk_radius_bf(a, y_, b, ez) for a, y_, b in ref[:, 0]]
                np.testing.assert_array_equal(_bits(br[0]), _bits(rb), err_msg=str(prot))
        x, y, z = (np.ascontiguousarray(pts[:, c]) for c in range(3))
        assert native.advance(x, y, z, ex, ez, -tx, -tz, 60, inverse=True)
        np.testing.assert_array_equal(_bits(np.column_stack([x, y, z])),
                                      _bits(compiled.iterate(pts, prot, -60)))
    for case in (0, 1, 4):
        P, nt, periods, seeding, window, band, lags, tol = CASES[case]
        got = escape_numpy.chunk_statistics(P, nt, periods, seeding, min(window, periods), band,
                                            lags, tol)
        ref = escape.chunk_statistics(P, nt, periods, seeding, min(window, periods), band, lags,
                                      tol, method={"kind": "exact"}, lanes="numba")
        for k in ref:
            np.testing.assert_array_equal(got[k], ref[k], err_msg=k)
    for rows, knobs, part in POINCARE_CASES:
        P = np.array(rows)
        got = poincare.poincare_points(P, knobs, {"kind": "exact"}, part, lanes="auto")
        ref = poincare.poincare_points(P, knobs, {"kind": "exact"}, part, lanes="numba")
        for g, r in zip(got, ref):
            np.testing.assert_array_equal(g, r)


@pytest.mark.skipif(not LINUX_X86_64, reason="the objects are for Linux x86-64")
@pytest.mark.parametrize("target", list(MANIFEST["targets"]))
def test_each_object_is_the_kernels_bit_for_bit(target, monkeypatch):
    """Each object this processor can run (forced by name), against the Numba kernels: the map
    forward with its path and bulk radii, the inverse, escape_rate and poincare chunks."""
    if target not in _runnable():
        pytest.skip(f"this processor cannot run {target}")
    fresh_native(monkeypatch, target)
    assert native.status() == {"target": target, "why": None}
    _check_target_against_the_kernels()


@pytest.mark.skipif(MANIFEST["numba"] != numba.__version__
                    or MANIFEST["llvmlite"] != llvmlite.__version__ or not LINUX_X86_64,
                    reason=f"the objects were built with numba {MANIFEST['numba']}, llvmlite "
                           f"{MANIFEST['llvmlite']}: another compiler gives other bytes")
def test_rebuilding_gives_the_shipped_bytes():
    """The shipped objects are what their source compiles to: rebuilt here, byte for byte."""
    res = subprocess.run([sys.executable, "-m", "tumblerstudy.model.native_lanes", "--check"],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    assert json.loads(res.stdout.strip().splitlines()[-1])["differ"] == []


def test_stale_objects_are_not_loaded(monkeypatch):
    """Objects of other source than the present one never run: the numpy lanes do, with the
    kernels' numbers."""
    fresh_native(monkeypatch)
    monkeypatch.setattr(native, "source_digest", lambda root=None: "0" * 64)
    assert not native.available()
    assert "other source" in native.status()["why"]
    from tumblerstudy import closed_form_numpy as cfn

    pts, _ = compiled.as_points(_ball(np.random.default_rng(5), 50))
    e = [np.full(50, v) for v in (0.15, 0.165, math.pi, math.pi)]
    np.testing.assert_array_equal(cfn.iterate(pts, *e, 20),
                                  compiled.iterate(pts, (0.15, 0.165, math.pi, math.pi), 20))


def test_the_switch_and_bad_names(monkeypatch, capsys):
    fresh_native(monkeypatch, "0")
    assert not native.available() and "switched off" in native.status()["why"]
    assert capsys.readouterr().err == ""
    fresh_native(monkeypatch, "x86-64-v9")
    assert not native.available()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "TUMBLERSTUDY_NATIVE=x86-64-v9: not one of" in err
    x = np.zeros(3)
    assert native.advance(x, x.copy(), x.copy(), 0.1, 0.1, 1.0, 1.0, 2) is False


@pytest.mark.skipif(not LINUX_X86_64, reason="the objects are for Linux x86-64")
def test_advance_checks_its_arrays(monkeypatch):
    fresh_native(monkeypatch)
    x = np.full(4, -0.1)
    with pytest.raises(ValueError, match="contiguous float64"):
        native.advance(x.astype(np.float32), x.copy(), x.copy(), 0.1, 0.1, 1.0, 1.0, 2)
    with pytest.raises(ValueError, match="contiguous float64"):
        native.advance(np.full(8, -0.1)[::2], x.copy(), x.copy(), 0.1, 0.1, 1.0, 1.0, 2)
    with pytest.raises(ValueError, match=r"br must be .*\(periods, n\)"):
        native.advance(x, x.copy(), x.copy(), 0.1, 0.1, 1.0, 1.0, 2, br=np.empty((3, 4)))
    with pytest.raises(ValueError, match=r"path must be .*\(periods, 3, n\)"):
        native.advance(x, x.copy(), x.copy(), 0.1, 0.1, 1.0, 1.0, 2, path=np.empty((2, 4, 3)))


@pytest.mark.skipif(not LINUX_X86_64, reason="the objects are for Linux x86-64")
def test_a_process_that_runs_it_imports_no_numba():
    code = ("import sys, numpy as np; from tumblerstudy import native;"
            "x = np.array([-0.25]); y = np.array([-0.5]); z = np.array([-0.1]);"
            "assert native.advance(x, y, z, 0.15, 0.165, 3.14, 3.14, 100);"
            "print('numba' in sys.modules, 'llvmlite' in sys.modules)")
    env = {k: v for k, v in os.environ.items() if k != native.ENV_SWITCH}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["False", "True"]

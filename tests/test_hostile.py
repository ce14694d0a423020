"""Hostile-input suite: every command on broken study files, broken archives, output
paths that must not be written, hostile options, signals, a full disk and schedulers
that are not there.

Each case asserts: no traceback (no exception escapes ``cli.main``; no "Traceback" on
stderr), bounded time, the documented exit status (2 bad input, 1 environment fault,
130/143 interrupt), one line on stderr, and every file that existed before is
byte-identical afterwards (no file lost or replaced).

CI runs a sample (about a minute).  The whole suite::

    TUMBLERSTUDY_HOSTILE=full pytest tests/test_hostile.py -m "hostile_full or not hostile_full"

``TUMBLERSTUDY_HOSTILE_REPORT=FILE`` writes the case counts per category (and any
problems) as JSON when the module finishes.
"""

from __future__ import annotations

import errno
import hashlib
import json
import math
import os
import random
import shutil
import signal
import socket
import stat
import subprocess
import sys
import threading
import time
import warnings
from collections import Counter, defaultdict

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from tumblerstudy import cli  # noqa: E402

FULL = os.environ.get("TUMBLERSTUDY_HOSTILE", "") == "full"
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PY = sys.executable
CASES: Counter = Counter()
EXITS: Counter = Counter()  # (category, exit status) -> cases
PROBLEMS: dict = defaultdict(list)
IN_PROCESS_LIMIT = 30.0     # seconds per in-process case
SUBPROCESS_LIMIT = 120.0    # seconds per subprocess case

STUDY = """
[study]
name = "hostile"
[grid]
eps_z = 0.15
eps_x = 0.2
theta_z = "pi"
theta_x = "pi/2"
rbar = [0.6, 0.8]
[outputs]
escape_rate = {tracers = 2, periods = 3}
"""


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    path = os.environ.get("TUMBLERSTUDY_HOSTILE_REPORT")
    summary = {"full": FULL, "cases": dict(CASES), "total": sum(CASES.values()), "exits": dict(EXITS),
               "problems": {k: v for k, v in PROBLEMS.items()}}
    if path:
        with open(path, "w") as fh:
            json.dump(summary, fh, indent=1, sort_keys=True)


# --------------------------------------------------------------------------- helpers

def snapshot(root):
    """{relative path: sha256 or file type} of everything under ``root`` (FIFOs not opened)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = os.path.join(dirpath, name)
            rel = os.path.relpath(p, root)
            st_ = os.lstat(p)
            if stat.S_ISLNK(st_.st_mode):
                out[rel] = "link:" + os.readlink(p)
            elif stat.S_ISREG(st_.st_mode):
                with open(p, "rb") as fh:
                    out[rel] = hashlib.sha256(fh.read()).hexdigest()
            elif stat.S_ISDIR(st_.st_mode):
                out[rel] = "dir"
            else:
                out[rel] = f"special:{stat.S_IFMT(st_.st_mode)}"
    return out


def _err_lines(err):
    """The message lines of stderr (warnings, the dashboard address and an argparse
    ``usage:`` line in front of a usage error do not count)."""
    return [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("tumblerstudy: warning:")
            and "dask dashboard at" not in ln and not ln.startswith("usage:")]


def call(category, argv, capsys, *, expect=(2,), root=None, unchanged=True, allow_new=False):
    """Run ``cli.main(argv)`` in this process and check the hostile-input guarantees."""
    CASES[category] += 1
    before = snapshot(root) if root else None
    t0 = time.monotonic()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rc = cli.main(list(argv))
    except SystemExit as exc:  # argparse's own exit (usage errors)
        rc = exc.code if isinstance(exc.code, int) else 2
    except BaseException as exc:  # noqa: BLE001 - a traceback is the defect under test
        PROBLEMS["tracebacks"].append(f"{category}: {argv}: {type(exc).__name__}: {exc}")
        raise AssertionError(f"traceback for {argv}: {type(exc).__name__}: {exc}") from exc
    dt = time.monotonic() - t0
    out, err = capsys.readouterr()
    if dt > IN_PROCESS_LIMIT:
        PROBLEMS["hangs"].append(f"{category}: {argv}: {dt:.1f} s")
    assert dt <= IN_PROCESS_LIMIT, f"{argv} took {dt:.1f} s"
    assert "Traceback" not in err, err
    EXITS[f"{category}: exit {rc}"] += 1
    assert rc in expect, f"{argv}: exit {rc}, expected {expect}; stderr: {err}"
    if rc != 0:
        lines = _err_lines(err)
        assert len(lines) == 1, f"{argv}: expected one line on stderr, got {err!r}"
    if root is not None and unchanged:
        after = snapshot(root)
        lost = {k: v for k, v in before.items() if after.get(k) != v}
        if lost:
            PROBLEMS["files_lost"].append(f"{category}: {argv}: {sorted(lost)}")
        assert not lost, f"{argv} changed or removed {sorted(lost)}"
        if not allow_new and rc != 0:
            new = sorted(set(after) - set(before))
            assert not new, f"{argv} left new files {new}"
    return rc, out, err


def run_sub(category, argv, *, timeout=SUBPROCESS_LIMIT, cwd=None, **popen):
    CASES[category] += 1
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("TUMBLERSTUDY_DEBUG", None)
    t0 = time.monotonic()
    try:
        r = subprocess.run([PY, "-m", "tumblerstudy", *argv], capture_output=True, text=True,
                           timeout=timeout, env=env, cwd=cwd, **popen)
    except subprocess.TimeoutExpired:
        PROBLEMS["hangs"].append(f"{category}: {argv}")
        raise
    if "Traceback" in r.stderr:
        PROBLEMS["tracebacks"].append(f"{category}: {argv}")
    return r, time.monotonic() - t0


@pytest.fixture(scope="module")
def archives(tmp_path_factory):
    """A real archive of STUDY, one of another study, a foreign netCDF4 and NETCDF3 file."""
    import xarray as xr

    from tumblerstudy.study import run_study

    d = tmp_path_factory.mktemp("archives")
    (d / "study.toml").write_text(STUDY)
    run_study(str(d / "study.toml"), output=str(d / "A.nc"), client="inline", quiet=True)
    (d / "other.toml").write_text(STUDY.replace('"hostile"', '"other"'))
    run_study(str(d / "other.toml"), output=str(d / "other.nc"), client="inline", quiet=True)
    xr.Dataset({"v": ("x", np.arange(3.0))}).to_netcdf(d / "foreign.nc", engine="netcdf4")
    xr.Dataset({"v": ("x", np.arange(3.0))}).to_netcdf(d / "foreign3.nc", format="NETCDF3_CLASSIC",
                                                      engine="netcdf4")
    for p in d.glob("*.parts"):
        shutil.rmtree(p)
    return d


@pytest.fixture
def work(tmp_path, archives):
    """A directory of every kind of file an output path or an input can meet."""
    for f in ("study.toml", "other.toml", "A.nc", "other.nc", "foreign.nc", "foreign3.nc"):
        shutil.copy(archives / f, tmp_path / f)
    (tmp_path / "img.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 64)
    (tmp_path / "text.txt").write_text("my notes\n")
    os.mkfifo(tmp_path / "fifo")
    os.symlink("text.txt", tmp_path / "link.nc")
    os.symlink("nowhere.nc", tmp_path / "dangling.nc")
    os.symlink("loop2", tmp_path / "loop1")
    os.symlink("loop1", tmp_path / "loop2")
    (tmp_path / "dir.nc").mkdir()
    a = (archives / "A.nc").read_bytes()
    (tmp_path / "truncated.nc").write_bytes(a[: len(a) // 2])
    (tmp_path / "empty.nc").write_bytes(b"")
    (tmp_path / "hdf5head.nc").write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 100)
    (tmp_path / "random.nc").write_bytes(random.Random(1).randbytes(4096))
    (tmp_path / "huge.toml").write_bytes(b"#" * (2 << 20))
    return tmp_path


# --------------------------------------------------------------------------- output paths

OUTPUT_KINDS = {  # name -> path (relative to work) ; every one must be refused by every writer
    "study file": "study.toml", "text file": "text.txt", "FIFO": "fifo", "device": "/dev/null",
    "symlink to a file": "link.nc", "dangling symlink": "dangling.nc", "directory": "dir.nc",
    "missing directory": "no/such/dir/x.nc", "foreign netCDF4": "foreign.nc",
    "foreign NETCDF3": "foreign3.nc", "PNG": "img.png", "over-long name": "x" * 240 + ".nc",
    "symlink loop": "loop1",
}


def _writers(kind):
    """(command argv builder, kinds that command may legitimately write) per writer."""
    return {
        "run": (lambda out: ["run", "study.toml", "-o", out, "--quiet", "--executor", "inline"],
                set()),
        "compare": (lambda out: ["compare", "A.nc", "-o", out], set()),
        "figure": (lambda out: ["figure", "escape_rates", "--archive", "A.nc", "-o", out], {"PNG"}),
        "tradeoff": (lambda out: ["tradeoff", "--quick", "-o", out], set()),
    }[kind]


@pytest.mark.parametrize("writer", ["run", "compare", "figure", "tradeoff"])
@pytest.mark.parametrize("kind", list(OUTPUT_KINDS))
def test_output_paths_are_refused(work, capsys, monkeypatch, writer, kind):
    build, allowed = _writers(writer)
    if kind in allowed:
        pytest.skip("a legitimate target of this command")
    monkeypatch.chdir(work)
    call("output paths", build(OUTPUT_KINDS[kind]), capsys, root=work)


@pytest.mark.parametrize("argv", [
    ["run", "study.toml", "-o", "study.toml"],
    ["run", "study.toml", "-o", "other.nc"],
    ["figure", "escape_rates", "--archive", "A.nc", "-o", "A.nc"],
    ["compare", "A.nc", "-o", "A.nc"],
    ["compare", "A.nc", "-o", "other.nc"],
    ["compare", "foreign3.nc", "--in-place"],
    ["compare", "foreign.nc", "--in-place"],
    ["tradeoff", "--study", "study.toml", "-o", "study.toml"],
    ["tradeoff", "-o", "A.nc"],
])
def test_inputs_and_other_archives_are_never_overwritten(work, capsys, monkeypatch, argv):
    monkeypatch.chdir(work)
    call("inputs and other archives", argv, capsys, root=work)


def test_same_name_study_files_do_not_share_a_default_archive(work, capsys, monkeypatch):
    monkeypatch.chdir(work)
    # study.toml wrote hostile.nc; copy.toml has the same [study] name and no -o
    call("inputs and other archives", ["run", "study.toml", "--quiet", "--executor", "inline"],
         capsys, expect=(0,), root=work, unchanged=True)
    (work / "copy.toml").write_text(STUDY.replace("periods = 3", "periods = 4"))
    call("inputs and other archives", ["run", "copy.toml", "--quiet", "--executor", "inline"],
         capsys, root=work)


# --------------------------------------------------------------------------- broken inputs

BROKEN_INPUTS = ["empty.nc", "text.txt", "random.nc", "truncated.nc", "hdf5head.nc", "foreign.nc",
                 "foreign3.nc", "dir.nc", "fifo", "missing.nc", "loop1", "img.png", "study.toml",
                 "huge.toml", "link.nc", "dangling.nc", "/dev/null"]


def _readers():
    return {
        "info": lambda f: ["info", f],
        "compare": lambda f: ["compare", f, "-o", "cmp_out.nc"],
        "figure": lambda f: ["figure", "escape_rates", "--archive", f, "-o", "fig.png"],
        "run": lambda f: ["run", f, "-o", "run_out.nc", "--quiet", "--executor", "inline"],
        "plan": lambda f: ["plan", f, "--no-pilot"],
    }


@pytest.mark.parametrize("command", list(_readers()))
@pytest.mark.parametrize("bad", BROKEN_INPUTS)
def test_broken_inputs_give_one_line(work, capsys, monkeypatch, command, bad):
    monkeypatch.chdir(work)
    if command in ("run", "plan") and bad == "study.toml":
        pytest.skip("a valid study file")
    expect = (2,)
    if command == "compare" and bad in ("foreign.nc", "foreign3.nc"):
        expect = (0, 2)  # compare reads any netCDF; it writes only cmp_out.nc
    if command == "info" and bad == "link.nc":
        expect = (2,)
    call("broken inputs", _readers()[command](bad), capsys, expect=expect, root=work,
         allow_new=True)
    assert not (work / "run_out.nc").exists() and not (work / "fig.png").exists()


# --------------------------------------------------------------------------- hostile options

BAD_OPTIONS = [
    ["run", "study.toml", "--workers", "-1"], ["run", "study.toml", "--workers", "0"],
    ["run", "study.toml", "--workers", "1000000"], ["run", "study.toml", "--workers", "two"],
    ["plan", "study.toml", "--workers", "-1"], ["plan", "study.toml", "--workers", "10**9"],
    ["run", "study.toml", "--connect-timeout", "-1", "--scheduler", "tcp://127.0.0.1:9"],
    ["run", "study.toml", "--connect-timeout", "nan", "--scheduler", "tcp://127.0.0.1:9"],
    ["run", "study.toml", "--connect-timeout", "inf", "--scheduler", "tcp://127.0.0.1:9"],
    ["run", "study.toml", "--connect-timeout", "0", "--scheduler", "tcp://127.0.0.1:9"],
    ["run", "study.toml", "--connect-timeout", "1e9", "--scheduler", "tcp://127.0.0.1:9"],
    ["run", "study.toml", "--max-points", "-5"], ["run", "study.toml", "--max-points", "0"],
    ["plan", "study.toml", "--max-points", "x"], ["run", "study.toml", "--bogus"],
    ["run", "study.toml", "--plugin", "no_such_module_xyz"],
    ["run", "study.toml", "--plugin", "os/path.py"],
    ["run", "study.toml", "--scheduler", "tcp://127.0.0.1:9", "--executor", "threads"],
    ["demo", "--tracers", "-1"], ["demo", "--tracers", "10**9"], ["demo", "--eps", "2"],
    ["demo", "--eps", "nan"], ["demo", "--theta", "foo"], ["demo", "--theta", "1e300"],
    ["demo", "--periods", "0"], ["compare", "A.nc", "--bowl-tol", "nan"],
    ["compare", "A.nc", "--escape-tol", "-1"], ["compare", "A.nc", "-o", "x.nc", "--in-place"],
    ["figure", "no_such_figure"], ["figure"], ["info"], ["nonsense-command"],
]


@pytest.mark.parametrize("argv", BAD_OPTIONS, ids=[" ".join(a)[:50] for a in BAD_OPTIONS])
def test_hostile_options(work, capsys, monkeypatch, argv):
    monkeypatch.chdir(work)
    call("options", argv, capsys, root=work)


# --------------------------------------------------------------------------- fuzzed study files

PARAM_KEYS = ["eps_z", "eps_x", "theta_z", "theta_x", "rbar"]


def _scalars():
    hostile = st.one_of(
        st.integers(min_value=-(10 ** 400), max_value=10 ** 400),
        st.floats(allow_nan=True, allow_infinity=True), st.booleans(), st.text(max_size=12),
        st.sampled_from(["pi/0", "2**1000", "1e400", "__import__('os')", "pi*" * 80, "nan", "inf",
                         "-0.0", "0.0", "(" * 50 + "1" + ")" * 50, "pi ** pi ** pi", "1/3", "10**400",
                         "", " ", "pi pi"]))
    nice = st.one_of(st.floats(min_value=0.01, max_value=0.99),
                     st.sampled_from(["pi", "pi/2", "5*pi/12", "2*pi", 180, 0, 1, 0.15, -0.0]))
    return st.one_of(nice, nice, hostile)


def _values():
    s = _scalars()
    rng = st.fixed_dictionaries({}, optional={"start": s, "stop": s,
                                              "num": st.one_of(st.integers(-3, 40), s),
                                              "step": s})
    return st.one_of(s, st.lists(s, max_size=4), rng, st.lists(st.lists(s, max_size=2), max_size=2),
                     st.dictionaries(st.text(max_size=4), s, max_size=2))


def _docs():
    s = _scalars()
    v = _values()
    key = st.one_of(st.sampled_from(PARAM_KEYS), st.sampled_from(PARAM_KEYS), st.text(max_size=6))
    grid = st.dictionaries(key, v, max_size=6)
    knob = st.dictionaries(st.sampled_from(["tracers", "periods", "kmax", "seeding", "tolerance",
                                            "bogus", "max_fixed_points", "resolution"]),
                           st.one_of(s, st.integers(-5, 10 ** 9)), max_size=3)
    outputs = st.dictionaries(st.sampled_from(["escape_rate", "bowl_depth", "fixed_points",
                                               "poincare", "period_one_curves", "nope"]),
                              st.one_of(knob, knob, s), max_size=2)
    method = st.fixed_dictionaries({}, optional={
        "kind": st.sampled_from(["exact", "rk4", "dopri5", "exact32", "bogus", 3]),
        "dt": s, "rtol": s, "max_steps": st.one_of(s, st.integers(-3, 10 ** 13)),
        "interface": st.sampled_from(["locate", "ignore", "x", True])})
    run = st.fixed_dictionaries({}, optional={"max_points": st.one_of(st.integers(-2, 10 ** 7), s),
                                              "chunk_size": st.one_of(st.integers(-2, 100), s),
                                              "max_task_seconds": s, "max_memory_gb": s,
                                              "junk": s})
    study = st.fixed_dictionaries({}, optional={"name": st.one_of(st.text(max_size=300), s,
                                                                  st.just("n" * 400)),
                                                "description": st.one_of(st.text(max_size=20), s)})
    cases = st.lists(st.dictionaries(key, s, max_size=5), max_size=3)
    return st.fixed_dictionaries({}, optional={"study": study, "grid": grid, "outputs": outputs,
                                               "method": method, "run": run, "cases": cases,
                                               "extra": s})


BASE_DOC = {"study": {"name": "fuzz"},
            "grid": {"eps_z": 0.15, "eps_x": 0.2, "theta_z": "pi", "theta_x": "pi/2", "rbar": [0.6, 0.8]},
            "outputs": {"escape_rate": {"tracers": 2, "periods": 3}}}
PATHS = [("grid", k) for k in PARAM_KEYS] + [
    ("study", "name"), ("study", "description"), ("outputs", "escape_rate"), ("outputs", "bowl_depth"),
    ("outputs", "fixed_points"), ("outputs", "poincare"), ("outputs", "period_one_curves"),
    ("method", "kind"), ("method", "dt"), ("method", "rtol"), ("method", "max_steps"),
    ("run", "max_points"), ("run", "chunk_size"), ("run", "max_task_seconds"), ("run", "max_memory_gb"),
    ("grid", "junk"), ("junk", "x")]


def _perturbed():
    """The valid BASE_DOC with one to three entries replaced, added or deleted."""
    knobs = st.dictionaries(st.sampled_from(["tracers", "periods", "kmax", "seeding", "resolution",
                                             "max_fixed_points", "tolerance"]),
                            st.one_of(st.integers(-3, 10 ** 9), _scalars()), max_size=2)
    val = st.one_of(_values(), knobs, st.sampled_from(["rk4", "dopri5", "exact32", "bogus"]), st.none())
    edits = st.lists(st.tuples(st.sampled_from(PATHS), val), min_size=1, max_size=3)

    def apply(ed):
        doc = json.loads(json.dumps(BASE_DOC))
        for (sec, key), v in ed:
            if v is None:
                doc.get(sec, {}).pop(key, None)
            else:
                doc.setdefault(sec, {})[key] = v
        return doc
    return edits.map(apply)


def _tv(v):
    """TOML text of a value (the test's own writer, independent of the package's)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_tv(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_tv(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def _toml(doc):
    top, tables = [], []
    for k, v in doc.items():
        if k == "cases" and isinstance(v, list):
            for c in v:
                tables.append("[[cases]]\n" + "\n".join(f"{json.dumps(a)} = {_tv(b)}" for a, b in c.items()))
        elif isinstance(v, dict):
            tables.append(f"[{k}]\n" + "\n".join(f"{json.dumps(a)} = {_tv(b)}" for a, b in v.items()))
        else:
            top.append(f"{k} = {_tv(v)}")
    return "\n".join(top) + "\n\n" + "\n\n".join(tables) + "\n"


_MUTATE_BASE = STUDY + "[method]\nkind = \"exact\"\n[run]\nmax_points = 100\n"


def _mutated():
    alphabet = st.sampled_from(list("[]{}=\"',.#\n -+*/pi0123456789e_ az") + ["\x00", "\u00e9", "\t"])
    edit = st.tuples(st.integers(0, len(_MUTATE_BASE)), st.integers(0, 20), st.text(alphabet, max_size=8))
    return st.lists(edit, min_size=1, max_size=4).map(_apply_edits)


def _apply_edits(edits):
    s = _MUTATE_BASE
    for pos, cut, ins in edits:
        pos = min(pos, len(s))
        s = s[:pos] + ins + s[pos + cut:]
    return s


N_FUZZ = 300 if FULL else 20
N_MUT = 100 if FULL else 10
N_DICT = 100 if FULL else 10
FUZZ_SETTINGS = dict(deadline=None, database=None, derandomize=not FULL,
                     suppress_health_check=list(HealthCheck))


@settings(max_examples=N_FUZZ, **FUZZ_SETTINGS)
@given(doc=st.one_of(_docs(), _perturbed(), _perturbed()))
def test_fuzzed_study_files(tmp_path_factory, doc):
    tmp = tmp_path_factory.mktemp("fuzz")
    _fuzz_in_process(_toml(doc), tmp, "fuzzed study files")


@settings(max_examples=N_MUT, **FUZZ_SETTINGS)
@given(text=_mutated())
def test_mutated_study_files(tmp_path_factory, text):
    tmp = tmp_path_factory.mktemp("mut")
    _fuzz_in_process(text, tmp, "mutated study files")


class _Cap:
    """capsys is function-scoped; hypothesis tests capture stderr themselves."""

    def __init__(self):
        import io

        self.out, self.err = io.StringIO(), io.StringIO()

    def readouterr(self):
        o, e = self.out.getvalue(), self.err.getvalue()
        self.out.seek(0), self.out.truncate(), self.err.seek(0), self.err.truncate()
        return o, e


def _fuzz_in_process(text, tmp, category):
    import contextlib

    cap = _Cap()
    with contextlib.redirect_stdout(cap.out), contextlib.redirect_stderr(cap.err):
        f = tmp / "fuzz.toml"
        f.write_bytes(text.encode("utf-8", "surrogatepass"))
        try:
            call(category, ["plan", str(f), "--no-pilot"], cap, expect=(0, 2), root=tmp)
        except AssertionError:
            raise


@settings(max_examples=N_DICT, **FUZZ_SETTINGS)
@given(doc=st.one_of(_docs(), _perturbed()))
def test_fuzzed_python_dicts(doc):
    """The Python entry points take the same documents and raise only StudyError."""
    from tumblerstudy.study.spec import Study, StudyError, spec_from_dict

    CASES["Python dicts and Study()"] += 1
    t0 = time.monotonic()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for fn in (lambda: spec_from_dict(doc),
                   lambda: Study(**{k: v for k, v in doc.items() if k in
                                    ("grid", "cases", "outputs", "method", "run")})):
            try:
                fn()
            except StudyError as exc:
                assert "\n" not in str(exc)
            except TypeError:
                pass  # Study() called with a non-dict where a keyword wants a table is Python's own
    assert time.monotonic() - t0 < IN_PROCESS_LIMIT


# --------------------------------------------------------------------------- the "let through" list

LET_THROUGH = {
    "dt = true": "[method]\nkind = \"rk4\"\ndt = true\n",
    "max_steps = true": "[method]\nkind = \"dopri5\"\nmax_steps = true\n",
    "400-digit number": "[run]\nmax_task_seconds = " + "9" * 400 + "\n",
    "5000-digit number": "[run]\nmax_points = " + "9" * 5000 + "\n",
    "huge theta": None,
    "duplicate 0.0 / -0.0 cases": None,
    "long name": None,
    "21.8 TiB Poincare": None,
    "rk4 at theta = 1e12": None,
}


def _let_through_text(name):
    if name == "huge theta":
        return STUDY.replace('theta_z = "pi"', "theta_z = 1e308")
    if name == "duplicate 0.0 / -0.0 cases":
        return ('[[cases]]\neps_z = 0.15\neps_x = 0.2\ntheta_z = 0.0\ntheta_x = 1.0\nrbar = 0.7\n'
                '[[cases]]\neps_z = 0.15\neps_x = 0.2\ntheta_z = -0.0\ntheta_x = 1.0\nrbar = 0.7\n'
                '[outputs]\nescape_rate = {tracers = 2, periods = 3}\n')
    if name == "long name":
        return STUDY.replace('"hostile"', '"' + "n" * 300 + '"')
    if name == "21.8 TiB Poincare":
        return STUDY.replace("escape_rate = {tracers = 2, periods = 3}",
                             "poincare = {tracers = 100000, periods = 10000000}")
    if name == "rk4 at theta = 1e12":
        return (STUDY.replace('theta_z = "pi"', "theta_z = 1e12")
                + '[method]\nkind = "rk4"\ndt = 0.001\n')
    return STUDY + LET_THROUGH[name]


@pytest.mark.parametrize("name", list(LET_THROUGH))
def test_bad_input_formerly_let_through(tmp_path, capsys, name):
    f = tmp_path / "s.toml"
    f.write_text(_let_through_text(name))
    expect = {"plan": (2,), "run": (2,)}
    if name == "21.8 TiB Poincare":
        # since big points are split (here into parts of one tracer, 320 MB each), a
        # worker can hold a task; plan and run share one verdict: both refuse it, before
        # anything runs (no pilot), for the disk (an environment fault: exit 1, one line)
        import shutil

        if shutil.disk_usage(tmp_path).free > 2**46:
            pytest.skip("more than 64 TiB free: run would start")
        expect = {"plan": (1,), "run": (1,)}
    for cmd in (["plan", str(f), "--no-pilot"], ["run", str(f), "-o", str(tmp_path / "o.nc"),
                                                "--executor", "inline", "--quiet"]):
        call("bad input formerly let through", cmd, capsys, root=tmp_path, expect=expect[cmd[0]])


def test_theta_that_looks_like_degrees_warns(tmp_path, capsys):
    from tumblerstudy.study.spec import StudyWarning, spec_from_text

    with pytest.warns(StudyWarning, match=r'"1\*pi"'):
        spec_from_text(STUDY.replace('theta_z = "pi"', "theta_z = 180"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        spec_from_text(STUDY.replace('theta_z = "pi"', "theta_z = 3.0"))  # radians, no warning
    CASES["bad input formerly let through"] += 1


def test_python_entry_points_raise_one_line_errors(tmp_path):
    import tumblerstudy as ts
    from tumblerstudy.study.spec import StudyError

    bad = [lambda: ts.run_study(42),
           lambda: ts.run_study({"grid": {"eps_z": "x"}}),
           lambda: ts.run_study(str(tmp_path / "missing.toml")),
           lambda: ts.run_study(ts.Study("s", grid={"eps_z": 0.15, "theta_z": "pi", "eps_x": 0.2,
                                                    "theta_x": 1.0, "rbar": 0.7},
                                         outputs={"escape_rate": {"tracers": 2, "periods": 3}}),
                                output=str(tmp_path), client="inline"),
           lambda: ts.run_study({"grid": {"eps_z": 0.15, "theta_z": "pi", "eps_x": 0.2, "theta_x": 1.0,
                                          "rbar": 0.7},
                                 "outputs": {"escape_rate": {}}}, workers=-1, client="inline",
                                output=str(tmp_path / "w.nc")),
           lambda: ts.Study("s", grid={"eps_z": object()}),
           lambda: ts.Study("s", grid={"eps_z": [0.1, 0.1]}, outputs={"bowl_depth": {}}),
           lambda: ts.Study("", grid={"eps_z": 0.1}),
           lambda: ts.Study("s", grid={"eps_z": 0.1}, outputs={"escape_rate": {"tracers": True}}),
           lambda: ts.Study("s", grid={"theta_z": np.float64(np.inf)}, outputs={}),
           lambda: ts.Study("s", grid={"eps_z": np.array([0.1, 0.2]), "theta_z": "pi"},
                            outputs={"bowl_depth": {"kmax": 10 ** 400}})]
    for fn in bad:
        CASES["Python entry points"] += 1
        with pytest.raises(StudyError) as ei:
            fn()
        assert "\n" not in str(ei.value)
    CASES["Python entry points"] += 1
    with pytest.raises(ValueError, match="complex"):
        ts.iterate(np.array([[0.1, -0.2, 0.1 + 1e-3j]]), ts.Protocol(0.15, 0.15, np.pi, np.pi), 1)


# --------------------------------------------------------------------------- environment faults

def test_full_disk_simulated(work, archives, capsys, monkeypatch):
    from tumblerstudy.study.archive import ArchiveWriter

    monkeypatch.chdir(work)

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    # the engine streams each finished task into the work file: the disk fills there
    monkeypatch.setattr(ArchiveWriter, "write_task", full)
    (work / "study.toml").write_text(STUDY.replace("periods = 3", "periods = 4"))
    rc, _, err = call("full disk", ["run", "study.toml", "-o", "A.nc", "--quiet", "--executor", "inline"],
                      capsys, expect=(1,), root=work, allow_new=True, unchanged=False)
    assert (work / "A.nc").read_bytes() == (archives / "A.nc").read_bytes()
    assert not [p for p in os.listdir(work) if p.startswith(".")]
    assert "No space left" in err


def _tmpfs(path, size):
    if os.geteuid() != 0 or not shutil.which("mount"):
        return False
    path.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                       capture_output=True)
    return r.returncode == 0


def test_full_tmpfs(tmp_path, archives, capsys, monkeypatch):
    disk = tmp_path / "disk"
    if not _tmpfs(disk, "1m"):
        pytest.skip("cannot mount a tmpfs here (needs root); the simulated full disk covers it")
    try:
        shutil.copy(archives / "A.nc", disk / "A.nc")
        (disk / "study.toml").write_text(STUDY.replace("rbar = [0.6, 0.8]", "rbar = [0.6, 0.7, 0.8]")
                                         .replace("tracers = 2", "tracers = 200"))
        try:  # fill the disk
            with open(disk / "filler", "wb") as fh:
                while True:
                    fh.write(b"\0" * 4096)
                    fh.flush()
        except OSError:
            pass
        monkeypatch.chdir(disk)
        before = (disk / "A.nc").read_bytes()
        rc, _, err = call("full disk", ["run", "study.toml", "-o", "A.nc", "--quiet", "--executor",
                                        "inline"], capsys, expect=(1,), root=None)
        assert (disk / "A.nc").read_bytes() == before
        leftovers = [p for p in os.listdir(disk) if p.startswith(".")]
        assert not leftovers, leftovers
    finally:
        os.chdir(tmp_path)                  # a cwd inside the mount keeps it busy
        r = subprocess.run(["umount", str(disk)], capture_output=True)
        assert r.returncode == 0, r.stderr


class _Listener:
    """A TCP listener that is not dask: ``mode="http"`` answers HTTP, ``"hole"`` never answers."""

    def __init__(self, mode):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.port = self.sock.getsockname()[1]
        self.mode, self.conns = mode, []
        threading.Thread(target=self._loop, daemon=True).start()

    def _loop(self):
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(c)
            if self.mode == "http":
                try:
                    c.sendall(b"HTTP/1.1 200 OK\r\nContent-Length: 5\r\n\r\nhello")
                except OSError:
                    pass

    def close(self):
        for c in self.conns:
            c.close()
        self.sock.close()


@pytest.mark.timeout(120)
@pytest.mark.parametrize("mode", ["http", "hole"])
def test_scheduler_that_is_not_dask(tmp_path, mode):
    (tmp_path / "s.toml").write_text(STUDY)
    lis = _Listener(mode)
    try:
        r, dt = run_sub("not-dask listener / black hole",
                        ["run", "s.toml", "-o", "x.nc", "--scheduler", f"tcp://127.0.0.1:{lis.port}",
                         "--connect-timeout", "1"], cwd=tmp_path, timeout=90)
    finally:
        lis.close()
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and len(_err_lines(r.stderr)) == 1, r.stderr
    assert "--scheduler" in r.stderr
    assert dt < 40, dt
    assert not (tmp_path / "x.nc").exists()


# --------------------------------------------------------------------------- signals

SIG_STUDY = STUDY.replace("rbar = [0.6, 0.8]", 'rbar = {start = 0.3, stop = 0.9, num = 4}') \
    .replace("tracers = 2, periods = 3", "tracers = 300, periods = 60000") + "[run]\nchunk_size = 1\n"
# ~1.2 s of kernel a point (4 points on 2 workers, ~2.5 s of work after the dashboard line):
# the run outlasts test_sigint_sample's random delay of < 0.6 s after that line (with 300
# periods it ended before the signal about one time in five once escape_rate's statistics
# moved into numba; with 20000 periods and a delay of < 1 s it still did now and then, on a
# warm cache: seen once in a CI run)


def _as_from_a_shell():
    """In the child before exec: SIGINT and SIGTERM at their defaults and not blocked, as a
    command typed in a shell starts -- not as the test runner's process happens to be.  (In
    the full suite under xdist the run ignored the SIGINT three clean-clone CI runs in a row,
    never alone.  A watch of every xdist worker's SIGINT handler and mask after each test saw
    no test change them, so the cause is not found; with this the fourth run passed.  Note
    that a ``preexec_fn`` also makes CPython fork the child rather than vfork it.)"""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})


def _signal_case(tmp_path, sig, delay, executor, after_start=False):
    """Send ``sig`` to a run's process group ``delay`` s after it started (``after_start``:
    after the cluster announced its dashboard, i.e. mid-run); check the exit and the resume."""
    (tmp_path / "s.toml").write_text(SIG_STUDY)
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    CASES["signals"] += 1
    p = subprocess.Popen([PY, "-m", "tumblerstudy", "run", "s.toml", "-o", "s.nc", "--workers", "2",
                          "--executor", executor], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True,
                         preexec_fn=_as_from_a_shell)
    first = ""
    if after_start:  # up to "tumblerstudy: dask dashboard at ..." (a cold cache announces
        while True:  # its compile first)
            line = p.stderr.readline()
            first += line
            if not line or "dashboard" in line:
                break
    time.sleep(delay)
    try:
        os.killpg(p.pid, sig)  # like Ctrl-C in a terminal: the whole process group
    except ProcessLookupError:
        pass
    try:
        out, err = p.communicate(timeout=90)
        err = first + err
    except subprocess.TimeoutExpired:
        PROBLEMS["hangs"].append(f"signals: {sig} after {delay} s")
        os.killpg(p.pid, signal.SIGKILL)
        raise
    if "Traceback" in err:
        PROBLEMS["tracebacks"].append(f"signals: {sig} after {delay:.1f} s: {err[-300:]}")
    want = {signal.SIGINT: 130, signal.SIGTERM: 143}[sig]
    EXITS[f"signals ({executor}): exit {p.returncode}"] += 1
    if p.returncode == -sig:  # the signal came before Python had started: nothing ran or was written
        assert not err.strip() and not (tmp_path / "s.nc").exists(), err
    else:
        assert p.returncode in (0, want), (p.returncode, err)
    assert "Traceback" not in err, err
    assert len(_err_lines(err)) <= 1, err
    # resumable: the rerun completes and equals a clean run point for point
    r = subprocess.run([PY, "-m", "tumblerstudy", "run", "s.toml", "-o", "s.nc", "--quiet",
                        "--executor", "inline"], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return p.returncode, err


@pytest.mark.timeout(300)
def test_sigint_sample(tmp_path):
    import xarray as xr

    from tumblerstudy.study import run_study

    rc, err = _signal_case(tmp_path, signal.SIGINT, 0.6 * random.random(), "cluster",
                           after_start=True)
    assert rc == 130, (err, "the test process: SIGINT handler", signal.getsignal(signal.SIGINT),
                       "blocked", signal.pthread_sigmask(signal.SIG_BLOCK, []))
    clean = run_study(SIG_STUDY and _clean_study(tmp_path), output=str(tmp_path / "clean.nc"),
                      client="inline", quiet=True)
    with xr.open_dataset(tmp_path / "s.nc") as got:
        np.testing.assert_array_equal(got["escape_rate"].values, clean["escape_rate"].values)


def _clean_study(tmp_path):
    (tmp_path / "clean.toml").write_text(SIG_STUDY)
    return str(tmp_path / "clean.toml")


@pytest.mark.hostile_full
@pytest.mark.skipif(not FULL, reason="TUMBLERSTUDY_HOSTILE=full runs the whole suite")
@pytest.mark.timeout(3000)
@pytest.mark.parametrize("i", range(10))
def test_signals_at_random_moments(tmp_path, i):
    rnd = random.Random(i)
    sig = [signal.SIGINT, signal.SIGTERM][i % 2]
    executor = ["cluster", "threads", "inline"][i % 3]
    _signal_case(tmp_path, sig, rnd.uniform(1.5, 8.0), executor)

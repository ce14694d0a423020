"""Hostile cases of the second independent round (issue 24): archives and work files of
another study, planted links, plugins that misbehave, the public API, edges.

Same guarantees as :mod:`test_hostile` (its ``call`` helper): no traceback, bounded time,
the documented exit status, one line on stderr, no file lost or replaced.
"""

from __future__ import annotations

import os
import shutil

import pytest

from test_hostile import STUDY, archives, call, snapshot, work  # noqa: F401 - fixtures


def _run(out, study="study.toml"):
    return ["run", study, "-o", out, "--quiet", "--executor", "inline"]


# --------------------------------------------------------------------------- item 2: compare

def test_compare_in_place_leaves_no_parts_or_lock(work, capsys, monkeypatch):
    monkeypatch.chdir(work)
    call("compare", ["compare", "A.nc", "--in-place"], capsys, expect=(0,))
    assert not (work / "A.nc.parts").exists()
    assert not any(p.name.startswith(".A.nc") for p in work.iterdir())


def test_compare_never_replaces_a_study_archive_compared_in_place(work, capsys, monkeypatch):
    monkeypatch.chdir(work)
    call("compare", ["compare", "A.nc", "--in-place"], capsys, expect=(0,))
    call("compare", ["compare", "other.nc", "-o", "A.nc"], capsys, root=work)
    call("compare", ["compare", "A.nc", "-o", "other.nc"], capsys, root=work)


def test_compare_replaces_its_own_earlier_output(work, capsys, monkeypatch):
    monkeypatch.chdir(work)
    call("compare", ["compare", "A.nc", "-o", "B.nc"], capsys, expect=(0,))
    call("compare", ["compare", "other.nc", "-o", "B.nc"], capsys, expect=(0,))
    # a run of the same study on a compare copy makes it a study archive again
    call("compare", _run("B.nc", "other.toml"), capsys, expect=(0,))
    call("compare", ["compare", "A.nc", "-o", "B.nc"], capsys, root=work)


# --------------------------------------------------------------------------- item 3: work files

def _plant_work_file(work, target, source="A.nc"):
    parts = work / (target + ".parts")
    parts.mkdir()
    shutil.copy(work / source, parts / "work.nc")
    return parts


@pytest.mark.parametrize("study", ["other.toml", "grown.toml"])
def test_another_studys_work_file_is_never_discarded(work, capsys, monkeypatch, study):
    monkeypatch.chdir(work)
    (work / "grown.toml").write_text(STUDY.replace('"hostile"', '"grown"')
                                     .replace("[0.6, 0.8]", "[0.5, 0.6, 0.8]"))
    _plant_work_file(work, "new.nc")            # an interrupted run of study "hostile"
    rc, _, err = call("work files", _run("new.nc", study), capsys, root=work)
    assert "interrupted run of study 'hostile'" in err
    assert not (work / "new.nc").exists()


def test_the_owner_of_a_work_file_resumes_it(work, capsys, monkeypatch):
    monkeypatch.chdir(work)
    _plant_work_file(work, "new.nc")
    call("work files", _run("new.nc"), capsys, expect=(0,))
    assert (work / "new.nc").exists() and not (work / "new.nc.parts").exists()


def test_lock_file_removed_only_while_held(tmp_path):
    from tumblerstudy.study.lock import ArchiveLock, LockHeld

    path = str(tmp_path / ".lock")
    a, b = ArchiveLock(path), ArchiveLock(path)
    a.acquire()
    with pytest.raises(LockHeld):
        b.acquire()
    a.release(remove=True)
    assert not os.path.exists(path)
    b.acquire()                     # a new lock file; the removed one is not "the" lock
    with pytest.raises(LockHeld):
        ArchiveLock(path).acquire()
    b.release()
    assert os.path.exists(path)


def test_a_taker_of_a_removed_lock_file_starts_over(tmp_path, monkeypatch):
    """A process that opened the lock file just before its holder removed it must not
    count the removed file as the lock (inode check)."""
    import fcntl

    from tumblerstudy.study import lock as lockmod

    path = str(tmp_path / ".lock")
    holder = lockmod.ArchiveLock(path)
    holder.acquire()
    stale = os.open(path, os.O_RDWR)        # opened before the removal
    holder.release(remove=True)
    other = lockmod.ArchiveLock(path)
    other.acquire()                         # the new file
    real_open = os.open
    calls = []

    def open_stale_first(p, *a, **k):
        if p == path and not calls:
            calls.append(1)
            return os.dup(stale)
        return real_open(p, *a, **k)

    monkeypatch.setattr(lockmod.os, "open", open_stale_first)
    with pytest.raises(lockmod.LockHeld):   # not fooled by the free stale file
        lockmod.ArchiveLock(path).acquire()
    assert calls
    fcntl.flock(stale, fcntl.LOCK_UN)
    os.close(stale)
    other.release()


# --------------------------------------------------------------------------- item 4: links

@pytest.mark.parametrize("name,target", [("work.nc", "other.nc"), ("work.nc", "text.txt"),
                                         ("progress.json", "text.txt"), (".lock", "text.txt"),
                                         ("work.nc", "dangling.nc")])
def test_links_planted_in_parts_are_never_followed(work, capsys, monkeypatch, name, target):
    monkeypatch.chdir(work)
    parts = work / "A.nc.parts"
    parts.mkdir()
    os.symlink(os.path.join("..", target), parts / name)
    rc, _, err = call("planted links", _run("A.nc"), capsys, root=work)
    assert "link" in err


def test_hard_link_planted_as_work_file(work, capsys, monkeypatch):
    monkeypatch.chdir(work)
    parts = work / "A.nc.parts"
    parts.mkdir()
    os.link(work / "other.nc", parts / "work.nc")
    call("planted links", _run("A.nc"), capsys, root=work)


def test_compare_in_place_refuses_a_planted_lock_link(work, capsys, monkeypatch):
    monkeypatch.chdir(work)
    parts = work / "A.nc.parts"
    parts.mkdir()
    os.symlink("../text.txt", parts / ".lock")
    call("planted links", ["compare", "A.nc", "--in-place"], capsys, root=work)


# --------------------------------------------------------------------------- item 6: --strict

SYMMETRIC = """
[study]
name = "sym"
[grid]
eps_z = [0.15, 0.2]
eps_x = 0.15
theta_z = "pi"
theta_x = "pi/2"
rbar = 0.6
[outputs]
escape_rate = {tracers = 2, periods = 3}
"""


def test_compare_strict_counts_a_failed_symmetric_point(tmp_path, capsys, monkeypatch):
    import netCDF4
    import numpy as np

    monkeypatch.chdir(tmp_path)
    (tmp_path / "sym.toml").write_text(SYMMETRIC)
    call("compare", _run("sym.nc", "sym.toml"), capsys, expect=(0,))
    with netCDF4.Dataset(tmp_path / "sym.nc", "a") as nc:   # the symmetric point failed
        nc.set_auto_maskandscale(False)
        er = nc["escape_rate"]
        ez = nc["eps_z"][:]
        sel = [slice(None)] * er.ndim
        sel[list(er.dimensions).index("eps_z")] = int(np.flatnonzero(ez == 0.15)[0])
        er[tuple(sel)] = np.nan
    rc, out, _ = call("compare", ["compare", "sym.nc", "--strict", "-o", "c.nc"], capsys,
                      expect=(1,), allow_new=True)
    assert "FAILED: symmetric" in out and "holds no" not in out


# --------------------------------------------------------------------------- item 9: shadowing

def test_a_plugin_cannot_shadow_a_builtin_output(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "shadow_plugin.py").write_text(
        "from tumblerstudy.scenes.base import Output, Variable, register_output\n"
        "def chunk(columns, knobs, method):\n"
        "    import numpy as np\n"
        "    return {'escape_rate': np.zeros(len(columns['rbar']))}\n"
        "register_output(Output(name='escape_rate', description='fake', depends_on=('rbar',), "
        "variables=(Variable('fake_v', 'x', '1', 'fake'),), compute_chunk=chunk))\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import warnings

    from tumblerstudy.scenes.base import get_output
    from tumblerstudy.study.plugins import load_plugin

    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        load_plugin("shadow_plugin")
    assert any("shadow_plugin" in str(x.message) and "built-in" in str(x.message) for x in w)
    out = get_output("escape_rate")
    assert out.compute_chunk.__module__.startswith("tumblerstudy.")
    get_output("poincare")        # the other built-ins stay


# --------------------------------------------------------------------------- item 8: plugins

PLUGIN = '''
import sys
import numpy as np
from tumblerstudy.scenes.base import Output, Variable, register_output

def _make(name, body):
    def chunk(columns, knobs, method):
        return body(len(columns["rbar"]))
    chunk.__module__ = __name__
    register_output(Output(name=name, description=name, depends_on=("rbar",),
                           variables=(Variable(name + "_v", name, "1", name),),
                           kernel="bad", compute_chunk=chunk))

def _exit(m):
    sys.exit(0)

def _kbint(m):
    raise KeyboardInterrupt

def _printing(m):
    print("PLUGIN-NOISE")
    return {"printing_v": np.zeros(m)}

_make("bad_exit", _exit)
_make("bad_kbint", _kbint)
_make("bad_shape", lambda m: {"bad_shape_v": np.zeros((m, 3))})
_make("bad_string", lambda m: {"bad_string_v": np.array(["x"] * m)})
_make("bad_complex", lambda m: {"bad_complex_v": np.ones(m) * 1j})
_make("printing", _printing)
'''

PLUGIN_STUDY = """
[study]
name = "plug"
[grid]
eps_z = 0.15
eps_x = 0.2
theta_z = "pi"
theta_x = "pi/2"
rbar = [0.6, 0.8]
[outputs]
{out} = {{}}
"""


@pytest.mark.parametrize("output", ["bad_exit", "bad_kbint", "bad_shape", "bad_string",
                                    "bad_complex"])
@pytest.mark.parametrize("executor", ["threads", "inline"])
def test_misbehaving_plugin_kernels_fail_their_points(tmp_path, capsys, monkeypatch, output,
                                                      executor):
    import netCDF4

    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "bad_plugin.py").write_text(PLUGIN)
    (tmp_path / "s.toml").write_text(PLUGIN_STUDY.format(out=output))
    argv = ["run", "s.toml", "-o", "s.nc", "--quiet", "--executor", executor,
            "--plugin", "bad_plugin"]
    if output == "bad_kbint" and executor == "inline":
        # a KeyboardInterrupt in the main thread is an interrupt (exit 130), one line
        call("plugins", argv, capsys, expect=(130,), allow_new=True)
        return
    rc, _, err = call("plugins", argv, capsys, expect=(3,), allow_new=True)
    with netCDF4.Dataset(tmp_path / "s.nc") as nc:
        assert (nc[f"{output}_status"][:] == 1).all()
        table = nc[f"{output}_error"].getncattr("error_table")
    assert "plugin bad_plugin" in table


def test_a_plugins_prints_do_not_reach_stdout(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "bad_plugin.py").write_text(PLUGIN)
    (tmp_path / "s.toml").write_text(PLUGIN_STUDY.format(out="printing"))
    rc, out, _ = call("plugins", ["run", "s.toml", "-o", "s.nc", "--executor", "threads",
                                  "--plugin", "bad_plugin"], capsys, expect=(0,))
    assert "PLUGIN-NOISE" not in out and "wrote s.nc" in out


# --------------------------------------------------------------------------- item 11: edges

def test_info_with_closed_stdout_gives_one_line(work):
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    r = subprocess.run(f"{sys.executable} -m tumblerstudy info A.nc >&-", shell=True, cwd=work,
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert len([ln for ln in r.stderr.splitlines() if ln.strip()]) == 1, r.stderr


def test_info_refuses_an_archive_claiming_huge_dims(tmp_path, capsys, monkeypatch):
    import netCDF4

    monkeypatch.chdir(tmp_path)
    with netCDF4.Dataset(tmp_path / "crafted.nc", "w") as nc:
        nc.createDimension("rbar", 3_000_000_000)
        v = nc.createVariable("rbar", "f8", ("rbar",), chunksizes=(1024,))
        v[:4] = [0.1, 0.2, 0.3, 0.4]
        nc.createVariable("escape_rate_status", "i1", ("rbar",), chunksizes=(1024,))
        nc.setncatts({"study_fingerprint": "x", "title": "crafted"})
    assert os.path.getsize(tmp_path / "crafted.nc") < 100_000
    rc, _, err = call("edges", ["info", "crafted.nc"], capsys, root=tmp_path)
    assert "GiB" in err


@pytest.mark.parametrize("text", ['"0x10"', '"0o7"', '"0b1"', '"1_0"', '"2j"'])
def test_non_decimal_angles_are_refused(tmp_path, capsys, monkeypatch, text):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(STUDY.replace('theta_z = "pi"', f"theta_z = {text}"))
    rc, _, err = call("edges", ["plan", "s.toml", "--no-pilot"], capsys, root=tmp_path)
    assert "decimal" in err


def test_name_length_message_counts_bytes(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(STUDY.replace('"hostile"', '"' + "\U0001F600" * 60 + '"'))
    rc, _, err = call("edges", ["plan", "s.toml", "--no-pilot"], capsys, root=tmp_path)
    assert "240 bytes" in err


def test_work_directory_removed_mid_run_is_an_environment_fault(work, capsys, monkeypatch):
    from tumblerstudy.study import store

    monkeypatch.chdir(work)
    real = store.WorkDir.complete

    def vanish(self, check=None):
        shutil.rmtree(self.dir)
        return real(self, check)

    monkeypatch.setattr(store.WorkDir, "complete", vanish)
    call("edges", _run("new.nc"), capsys, expect=(1,), root=work)


# --------------------------------------------------------------------------- item 5: exact32

@pytest.mark.parametrize("theta", ["1e3", "100", "1e6"])
def test_exact32_outside_its_accurate_range_is_refused(tmp_path, capsys, monkeypatch, theta):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(STUDY.replace('theta_z = "pi"', f"theta_z = {theta}")
                                     + '[method]\nkind = "exact32"\n')
    rc, _, err = call("method range", ["plan", "s.toml", "--no-pilot"], capsys, root=tmp_path)
    assert "grid.theta_z" in err and "[-30, 30]" in err and "s.toml" in err


def test_exact32_range_matches_a_measurement():
    """The declared range is where exact32 stays within 1e-4 of exact after one period
    (and 1e3, outside it, is far off): measured here, not taken from the registry."""
    import numpy as np

    import tumblerstudy as ts
    from tumblerstudy.model.integrators import METHODS

    lo, hi = METHODS["exact32"].accurate["theta_z"]
    rng = np.random.default_rng(0)
    X = rng.normal(size=(100, 3))
    X *= 0.9 * rng.random((100, 1)) ** (1 / 3) / np.linalg.norm(X, axis=1, keepdims=True)
    X[:, 1] = -np.abs(X[:, 1])

    def err(th):
        P = ts.Protocol(0.15, 0.2, th, th / 2)
        return np.max(np.abs(ts.iterate(X, P, 1, method="exact32").astype(float) - ts.iterate(X, P, 1)))

    assert err(hi) < 1e-4 and err(1e3) > 1e-2


def test_exact32_inside_its_range_is_accepted(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(STUDY + '[method]\nkind = "exact32"\n')
    call("method range", ["plan", "s.toml", "--no-pilot"], capsys, expect=(0,))


# --------------------------------------------------------------------------- item 10: the API

def test_api_validation_helpers_give_one_sentence():
    import numpy as np

    from tumblerstudy.validate import period_count, plain_array, real_number

    for fn, arg, exc in [(real_number, 10**400, ValueError), (real_number, "a", TypeError),
                         (real_number, 1j, TypeError), (real_number, float("nan"), ValueError),
                         (period_count, float("inf"), ValueError), (period_count, None, TypeError),
                         (period_count, 2**63, ValueError),
                         (plain_array, np.ma.array([1.0], mask=[True]), TypeError)]:
        with pytest.raises(exc) as e:
            fn("arg", arg)
        assert "arg" in str(e.value) and "\n" not in str(e.value)
    assert period_count("n", np.int64(3)) == 3 and real_number("t", np.float32(1.5)) == 1.5


@pytest.mark.parametrize("call", ["lyapunov(periods=2**63)", "lyapunov(periods='a')",
                                  "lyapunov(periods=0)", "kam_tube(Protocol)",
                                  "kam_tube(rbar=1.5)", "kam_tube(periods=-3)"])
def test_lyapunov_and_kam_tube_arguments_give_one_sentence(call):
    """Issue 24 item 10: refused before any kernel runs (kam_tube would otherwise start a
    search of minutes on a wrong argument)."""
    import math

    import tumblerstudy as ts

    p = ts.Protocol(0.15, 0.15, math.pi, math.pi)
    calls = {"lyapunov(periods=2**63)": lambda: ts.lyapunov([[-0.25, -0.5, -0.1]], p, periods=2**63),
             "lyapunov(periods='a')": lambda: ts.lyapunov([[-0.25, -0.5, -0.1]], p, periods="a"),
             "lyapunov(periods=0)": lambda: ts.lyapunov([[-0.25, -0.5, -0.1]], p, periods=0),
             "kam_tube(Protocol)": lambda: ts.kam_tube(ts.Protocol),
             "kam_tube(rbar=1.5)": lambda: ts.kam_tube(0.15, rbar=[1.5]),
             "kam_tube(periods=-3)": lambda: ts.kam_tube(0.15, periods=-3)}
    with pytest.raises((TypeError, ValueError)) as e:
        calls[call]()
    msg = str(e.value)
    assert "\n" not in msg and any(k in msg for k in ("periods", "eps", "rbar"))


@pytest.mark.parametrize("args", [("a", 1.0), (-0.1, 1.0), (0.0, 1.0), (1.0, 1.0), (0.15, -1.0),
                                  (0.15, float("nan"))])
def test_bowl_depth_refuses_bad_arguments(args):
    from tumblerstudy.analytic.bowls import bowl_depth

    with pytest.raises(ValueError) as e:
        bowl_depth(*args)
    assert "bowl_depth:" in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("arc", [float("nan"), float("inf"), -1.0, 0.0])
def test_curve_arc_length_is_checked(arc):
    from tumblerstudy.dynamics.grow import check_curve_args

    with pytest.raises(ValueError, match="arc_length"):
        check_curve_args("manifold", "unstable", 5, 1e-6, arc)


def test_run_study_argument_types(tmp_path):
    from tumblerstudy.study import run_study

    (tmp_path / "s.toml").write_text(STUDY)
    with pytest.raises(TypeError, match="output must be a path"):
        run_study(str(tmp_path / "s.toml"), output=3)
    with pytest.raises(TypeError, match="client must be"):
        run_study(str(tmp_path / "s.toml"), output=str(tmp_path / "o.nc"), client=object())
    assert not os.listdir(tmp_path) == ["s.toml", "o.nc"]


def test_numba_num_threads_zero_gives_one_line(tmp_path):
    import subprocess
    import sys

    (tmp_path / "s.toml").write_text(STUDY)
    env = dict(os.environ, NUMBA_NUM_THREADS="0",
               PYTHONPATH=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    r = subprocess.run([sys.executable, "-m", "tumblerstudy", "plan", "s.toml", "--no-pilot"],
                       cwd=tmp_path, capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0 and "Traceback" not in r.stderr
    assert r.stderr.count("\n") == 1 and "NUMBA_NUM_THREADS" in r.stderr


# --------------------------------------------------------------------------- item 8: task_timeout

SLOW_PLUGIN = '''
import time
import numpy as np
from tumblerstudy.scenes.base import Output, Variable, register_output

def chunk(columns, knobs, method):
    rb = np.asarray(columns["rbar"])
    if (rb > 0.7).any():
        time.sleep(20)          # "never" returns, as far as the run is concerned
    return {"slow_v": rb * 2}

register_output(Output(name="slow", description="slow", depends_on=("rbar",),
                       variables=(Variable("slow_v", "slow", "1", "slow"),),
                       kernel="slow", compute_chunk=chunk))
'''


def test_task_timeout_on_threads_fails_the_slow_points_only(tmp_path, capsys, monkeypatch):
    import time

    import netCDF4

    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "slow_plugin.py").write_text(SLOW_PLUGIN)
    (tmp_path / "s.toml").write_text(PLUGIN_STUDY.format(out="slow")
                                     + "[run]\ntask_timeout = 1\nchunk_size = 1\n")
    t0 = time.monotonic()
    call("plugins", ["run", "s.toml", "-o", "s.nc", "--quiet", "--executor", "threads",
                     "--plugin", "slow_plugin"], capsys, expect=(3,), allow_new=True)
    assert time.monotonic() - t0 < 15
    with netCDF4.Dataset(tmp_path / "s.nc") as nc:
        assert nc["slow_status"][:].ravel().tolist() == [0, 1]
        assert "task_timeout" in nc["slow_error"].getncattr("error_table")


def test_cluster_deadlines_yield_overdue_tasks():
    """The cluster's time limit (unit test of the loop, with stand-in futures)."""
    import time

    from tumblerstudy.study.executors.cluster import _Deadlines

    class F:
        def __init__(self, at):
            self.at = at

        def done(self):
            return time.monotonic() >= self.at

    now = time.monotonic()
    quick, stuck = F(now + 0.1), F(now + 1e9)
    futs = {stuck: "stuck", quick: "quick"}
    got = [(futs.get(f) or futs.get(getattr(f, "f", None)), getattr(f, "overdue", False))
           for f in _Deadlines(futs, 0.5, workers=2)]
    assert got == [("quick", False), ("stuck", True)]


def test_task_timeout_is_validated(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(STUDY + "[run]\ntask_timeout = -1\n")
    rc, _, err = call("plugins", ["plan", "s.toml", "--no-pilot"], capsys, root=tmp_path)
    assert "run.task_timeout" in err


# --------------------------------------------------------------------------- item 7: budget

RK4 = """
[study]
name = "rk"
[grid]
eps_z = 0.15
eps_x = 0.2
theta_z = {theta}
theta_x = {half}
rbar = 0.6
[outputs]
escape_rate = {{tracers = {tracers}, periods = {periods}}}
[method]
kind = "rk4"
[run]
max_task_seconds = 3600
"""


def test_rk4_budget_scales_with_theta_and_is_enforced(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(RK4.format(theta=1e4, half=5e3, tracers=100, periods=1000))
    rc, _, err = call("budget", ["plan", "s.toml", "--no-pilot"], capsys, root=tmp_path)
    assert "max_task_seconds" in err
    call("budget", ["plan", "s.toml"], capsys, root=tmp_path)      # no pilot is spent on it


def test_rk4_cost_model_matches_a_measurement_at_large_theta():
    """Estimate vs CPU time of one rk4 escape_rate point at theta = 1e3 (within 3x)."""
    import time

    from tumblerstudy.study import load_spec, make_plan

    spec = load_spec({"study": {"name": "rk"},
                      "grid": {"eps_z": 0.15, "eps_x": 0.2, "theta_z": 1e3, "theta_x": 500.0,
                               "rbar": 0.6},
                      "outputs": {"escape_rate": {"tracers": 2, "periods": 2}},
                      "method": {"kind": "rk4"}})
    est = make_plan(spec, 1, pilot=False).outputs[0].spp[0]
    from tumblerstudy.scenes.base import get_output

    out = get_output("escape_rate")
    cols = {"eps_z": [0.15], "eps_x": [0.2], "theta_z": [1e3], "theta_x": [500.0], "rbar": [0.6]}
    cols = {k: __import__("numpy").asarray(v) for k, v in cols.items()}
    knobs, method = spec.outputs["escape_rate"], dict(spec.method)
    out.run_chunk(cols, out.validate_knobs(dict(knobs)), method)        # compile
    t0 = time.process_time()
    out.run_chunk(cols, out.validate_knobs(dict(knobs)), method)
    cpu = time.process_time() - t0
    assert cpu / 3 < est < cpu * 3, (est, cpu)


@pytest.mark.timeout(240)
def test_misbehaving_plugins_on_the_cluster_neither_hang_nor_exit_0(tmp_path):
    """sys.exit and KeyboardInterrupt in a plugin's kernel hung the cluster (the warm-up
    ran the kernel in the worker's event loop); an endless task is cut by task_timeout."""
    import subprocess
    import sys
    import time

    import netCDF4

    (tmp_path / "bad_plugin.py").write_text(PLUGIN + SLOW_PLUGIN.replace("import time\n", "import time\n", 1))
    (tmp_path / "s.toml").write_text(
        PLUGIN_STUDY.format(out="bad_exit").replace("bad_exit = {}", "bad_exit = {}\nbad_kbint = {}\n"
                                                    "bad_complex = {}\nslow = {}")
        + "[run]\ntask_timeout = 3\nchunk_size = 1\n")
    env = dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "tumblerstudy", "run", "s.toml", "-o", "s.nc",
                        "--executor", "cluster", "--workers", "2", "--plugin", "bad_plugin"],
                       cwd=tmp_path, capture_output=True, text=True, env=env, timeout=200)
    assert r.returncode == 3 and "Traceback" not in r.stderr, r.stderr
    assert time.monotonic() - t0 < 120
    with netCDF4.Dataset(tmp_path / "s.nc") as nc:
        for o in ("bad_exit", "bad_kbint", "bad_complex"):
            assert (nc[f"{o}_status"][:] == 1).all()
            assert "plugin bad_plugin" in nc[f"{o}_error"].getncattr("error_table")
        assert nc["slow_status"][:].ravel().tolist() == [0, 1]

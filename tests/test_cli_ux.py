"""Python-first studies, user outputs on process workers, progress lines, exit statuses."""

from __future__ import annotations

import io
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import xarray as xr

import tumblerstudy as ts
from tumblerstudy import cli
from tumblerstudy.study.spec import StudyError, spec_from_dict, spec_from_text

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

GRID = {"eps_z": 0.15, "eps_x": 0.2, "theta_z": "pi", "theta_x": "pi/2", "rbar": [0.6, 0.8]}
TOML = """
[study]
name = "py"
[grid]
eps_z = 0.15
eps_x = 0.2
theta_z = "pi"
theta_x = "pi/2"
rbar = [0.6, 0.8]
[outputs]
escape_rate = {tracers = 3, periods = 4}
"""

# A user output: the share of a z rotation spent in the layer, eps_z*pi/theta_z
# (Appendix A of the paper: the layer is crossed at angular speed 1/eps_z); it fails
# on purpose where theta_z > 3 so that a study can have failed points.
PLUGIN = '''
import multiprocessing
import os

import numpy as np
from tumblerstudy.scenes.base import Output, Variable, register_output

if os.environ.get("PLUGIN_ONLY_ON_CLIENT") and multiprocessing.current_process().name != "MainProcess":
    raise ImportError("this plugin is not installed on the workers")


def _compute(params, knobs, method):
    if params["theta_z"] > 3.0:
        raise ValueError("theta_z > 3 is refused by this test output")
    return {"layer_share": params["eps_z"] * np.pi / params["theta_z"],
            "worker_pid": float(os.getpid())}


register_output(Output(
    name="layer_share", description="eps_z*pi/theta_z", depends_on=("eps_z", "theta_z"),
    variables=(Variable("layer_share", long_name="layer time over theta_z", units="1",
                        description="eps_z*pi/theta_z"),
               Variable("worker_pid", long_name="process id", units="1", description="where it ran")),
    compute=_compute, kernel="test_plugin", cost=lambda knobs, method: 1.0))
'''

PLUGIN_STUDY = """
[study]
name = "plugged"
[grid]
eps_z = [0.1, 0.2]
theta_z = [1.0, 2.0, 4.0]
[outputs]
layer_share = {}
"""


def _env(**extra):
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.update(extra)
    return env


def test_dict_and_study_validate_like_toml(tmp_path):
    doc = {"study": {"name": "py"}, "grid": GRID, "outputs": {"escape_rate": {"tracers": 3, "periods": 4}}}
    a, b = spec_from_dict(doc), spec_from_text(TOML)
    s = ts.Study("py", grid=GRID, outputs={"escape_rate": {"tracers": 3, "periods": 4}})
    for x in (a, s.spec):
        assert x.outputs == b.outputs and x.params == b.params and x.name == b.name
        for k in b.points:
            np.testing.assert_array_equal(x.points[k], b.points[k])
    # the same one-line error, key and message, from TOML and from a dict
    bad_toml = TOML.replace("rbar = [0.6, 0.8]", "rbar = [0.6, 1.5]")
    bad_doc = {**doc, "grid": {**GRID, "rbar": [0.6, 1.5]}}
    with pytest.raises(StudyError) as e1:
        spec_from_text(bad_toml, "x")
    with pytest.raises(StudyError) as e2:
        spec_from_dict(bad_doc, "x")
    assert (e1.value.key, e1.value.message) == (e2.value.key, e2.value.message) == \
        ("grid.rbar", "1.5 is out of range (allowed range [max(eps_z, eps_x), 1])")
    with pytest.raises(StudyError, match=r"grid.eps_z: got <object"):
        ts.Study("x", grid={"eps_z": object()}, outputs={"bowl_depth": {}})


def test_study_object_runs_and_matches_the_toml_run(tmp_path):
    s = ts.Study("py", grid=GRID, outputs={"escape_rate": {"tracers": 3, "periods": 4}})
    ds1 = ts.run_study(s, output=tmp_path / "a.nc", client="inline")
    f = tmp_path / "py.toml"
    f.write_text(TOML)
    ds2 = ts.run_study(str(f), output=tmp_path / "b.nc", client="inline")
    np.testing.assert_array_equal(ds1["escape_rate"].values, ds2["escape_rate"].values)
    assert "escape_rate" in ds1.attrs["study_text"]
    s.write(tmp_path / "written.toml")
    np.testing.assert_array_equal(ts.run_study(str(tmp_path / "written.toml"), output=tmp_path / "c.nc",
                                               client="inline")["escape_rate"].values,
                                  ds2["escape_rate"].values)


@pytest.mark.timeout(240)
def test_plain_script_without_main_guard(tmp_path):
    """The README's script, as a user writes it: no ``if __name__ == "__main__":``."""
    (tmp_path / "analysis.py").write_text(textwrap.dedent(f"""
        import tumblerstudy as ts
        ds = ts.run_study(ts.Study("script", grid={GRID!r},
                                   outputs={{"escape_rate": {{"tracers": 3, "periods": 4}}}}),
                          output="script.nc")
        print("SCHEDULER", ds.attrs["scheduler"], ds.attrs["points_failed"])
    """))
    r = subprocess.run([sys.executable, "analysis.py"], cwd=tmp_path, env=_env(), capture_output=True,
                       text=True, timeout=200)
    assert r.returncode == 0, r.stderr
    assert "SCHEDULER thread pool" in r.stdout and r.stdout.strip().endswith(" 0")
    assert "Traceback" not in r.stderr and "another run" not in r.stderr
    assert (tmp_path / "script.nc").is_file()


@pytest.mark.timeout(300)
def test_plugin_output_on_process_workers(tmp_path):
    (tmp_path / "my_outputs.py").write_text(PLUGIN)
    (tmp_path / "s.toml").write_text(PLUGIN_STUDY)
    base = [sys.executable, "-m", "tumblerstudy", "run", "s.toml", "--plugin", "my_outputs",
            "--workers", "2", "--executor", "cluster"]     # process workers, not the auto thread pool
    # theta_z = 4 fails on purpose: exit 3 (partial), then 0 with --allow-partial
    r = subprocess.run(base, cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=240)
    assert r.returncode == 3, r.stderr
    assert "2 of 6 grid points failed" in r.stderr and "--allow-partial" in r.stderr
    assert "dask dashboard at http://" in r.stderr
    with xr.open_dataset(tmp_path / "plugged.nc") as ds:
        share = ds["layer_share"].transpose("eps_z", "theta_z").values
        eps, th = np.meshgrid(ds.eps_z.values, ds.theta_z.values, indexing="ij")
        ok = th < 3
        np.testing.assert_allclose(share[ok], eps[ok] * np.pi / th[ok], rtol=0, atol=0)
        assert np.isnan(share[~ok]).all()
        pids = set(ds["worker_pid"].values[ok].ravel().tolist())
    r2 = subprocess.run(base + ["--allow-partial", "-o", "p2.nc"], cwd=tmp_path, env=_env(),
                        capture_output=True, text=True, timeout=240)
    assert r2.returncode == 0, r2.stderr
    assert pids and all(p > 0 for p in pids)  # computed (the worker's pid is recorded)


@pytest.mark.timeout(300)
def test_output_missing_on_a_worker_fails_the_run(tmp_path):
    (tmp_path / "my_outputs.py").write_text(PLUGIN)
    (tmp_path / "s.toml").write_text(PLUGIN_STUDY)
    r = subprocess.run([sys.executable, "-m", "tumblerstudy", "run", "s.toml", "--plugin", "my_outputs",
                        "--workers", "1", "--allow-partial", "--executor", "cluster"], cwd=tmp_path,
                       env=_env(PLUGIN_ONLY_ON_CLIENT="1"), capture_output=True, text=True, timeout=240)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert "is not registered on worker" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "plugged.nc").exists()


def test_unknown_plugin_and_output_name_the_fix(tmp_path, capsys):
    (tmp_path / "s.toml").write_text(PLUGIN_STUDY)
    assert cli.main(["run", str(tmp_path / "s.toml")]) == 2
    assert "--plugin MODULE" in capsys.readouterr().err


def test_progress_lines_in_a_log(monkeypatch):
    from tumblerstudy.study import progress

    log = io.StringIO()
    bar = progress.Progress(10, enabled=True, stream=log)
    assert bar.mode == "log"
    bar.every = 0.0
    bar.update(3)
    bar.update(7)
    bar.close()
    lines = log.getvalue().splitlines()
    assert lines[0].startswith("tumblerstudy: 3/10 points (30%)") and "ETA" in lines[0]
    assert lines[1].startswith("tumblerstudy: 10/10 points (100%)")
    quiet = progress.Progress(10, enabled=True, stream=io.StringIO(), auto=True)
    assert quiet.mode == "off"  # a library call in someone's script stays silent off a terminal


def test_compare_writes_a_new_file_and_respects_the_run_lock(tmp_path, capsys):
    from tumblerstudy.study.store import PartStore

    f = tmp_path / "s.toml"
    f.write_text(TOML)
    a = tmp_path / "a.nc"
    ts.run_study(str(f), output=a, client="inline")
    before = a.read_bytes()
    assert cli.main(["compare", str(a)]) == 0
    assert a.read_bytes() == before and (tmp_path / "a_compared.nc").is_file()
    with xr.open_dataset(tmp_path / "a_compared.nc") as ds:
        assert "escape_rate_agree" in ds
    assert cli.main(["compare", str(a)]) == 0  # the earlier compare output may be replaced
    lock = PartStore(str(a), "test")
    lock.lock()
    try:
        assert cli.main(["compare", str(a), "--in-place"]) == 2
        assert "another run is writing" in capsys.readouterr().err
    finally:
        lock.unlock()
    assert a.read_bytes() == before
    assert cli.main(["compare", str(a), "--in-place"]) == 0
    with xr.open_dataset(a) as ds:
        assert "escape_rate_agree" in ds


def test_degree_like_angle_warns_once_and_runs(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(TOML.replace('theta_z = "pi"', "theta_z = 180"))
    assert cli.main(["plan", str(f), "--no-pilot"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    line = TOML.splitlines().index('theta_z = "pi"') + 1
    assert err == [f'tumblerstudy: warning: {f}:{line}: grid.theta_z: 180 is read as radians (it looks '
                   'like degrees); for 180 degrees write "1*pi"']


def test_debug_shows_the_traceback(tmp_path, monkeypatch, capsys):
    from tumblerstudy.study import runner

    def boom(*a, **k):
        raise RuntimeError("kaboom")

    f = tmp_path / "s.toml"
    f.write_text(TOML)
    monkeypatch.setattr(runner, "make_plan", boom)
    assert cli.main(["run", str(f), "-o", str(tmp_path / "x.nc"), "--executor", "inline"]) == 1
    assert capsys.readouterr().err.strip() == ("tumblerstudy: internal error: RuntimeError: kaboom "
                                               "(rerun with --debug for the traceback and please "
                                               "report it)")
    with pytest.raises(RuntimeError, match="kaboom"):
        cli.main(["run", str(f), "-o", str(tmp_path / "x.nc"), "--executor", "inline", "--debug"])


def test_docs_plugin_example_runs(tmp_path, monkeypatch):
    """The worked example of docs/plugins.md, as printed there."""
    import re

    from tumblerstudy.scenes.base import unregister_output

    text = open(os.path.join(ROOT, "docs", "plugins.md")).read()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    toml = re.search(r"```toml\n(\[study\].*?)```", text, re.S).group(1)
    (tmp_path / "docs_example_outputs.py").write_text(code)
    (tmp_path / "share.toml").write_text(toml)
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        ds = ts.run_study("share.toml", plugins=["docs_example_outputs"], client="inline")
        eps, th = np.meshgrid(ds.eps_z.values, ds.theta_z.values, indexing="ij")
        np.testing.assert_allclose(ds["layer_share"].transpose("eps_z", "theta_z").values,
                                   np.minimum(eps * np.pi / th, 0.5), rtol=1e-15)
    finally:
        unregister_output("layer_share")
        sys.modules.pop("docs_example_outputs", None)


def test_plan_pilot_is_bounded(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(TOML.replace("tracers = 3, periods = 4", "tracers = 500, periods = 5000"))
    assert cli.main(["plan", str(f), "--pilot-timeout", "0.01"]) == 0
    out, err = capsys.readouterr()
    assert "calibrated model" in out
    assert err.strip().startswith("tumblerstudy: warning: the pilot ran over 0.01 s")


@pytest.mark.timeout(120)
def test_entry_point_plugin_loaded_when_a_study_names_it(tmp_path):
    """An installed package's ``tumblerstudy.outputs`` entry point (a distribution's metadata on
    the import path) provides an output: a study naming it runs; a study of built-in outputs
    alone does not import the plugin (nor read the installed packages' metadata)."""
    site = tmp_path / "site"
    (site / "entry_plug").mkdir(parents=True)
    (site / "entry_plug" / "__init__.py").write_text(
        "import os\nopen(os.environ['PLUG_MARK'], 'a').write('imported\\n')\n" + PLUGIN)
    info = site / "entry_plug-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: entry-plug\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[tumblerstudy.outputs]\nlayer_share = entry_plug\n")
    mark = tmp_path / "mark.txt"
    env = _env(PYTHONPATH=os.pathsep.join([str(site), ROOT]), PLUG_MARK=str(mark))
    (tmp_path / "b.toml").write_text(TOML)
    r = subprocess.run([sys.executable, "-m", "tumblerstudy", "run", "b.toml", "--quiet"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=100)
    assert r.returncode == 0, r.stderr
    assert not mark.exists()                                  # built-ins only: not imported
    (tmp_path / "s.toml").write_text(PLUGIN_STUDY)
    r = subprocess.run([sys.executable, "-m", "tumblerstudy", "run", "s.toml", "--quiet",
                        "--executor", "inline", "--allow-partial"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=100)
    assert r.returncode == 0, r.stderr
    assert mark.read_text() == "imported\n"
    with xr.open_dataset(tmp_path / "plugged.nc") as ds:
        share = ds["layer_share"].transpose("eps_z", "theta_z").values
        eps, th = np.meshgrid(ds.eps_z.values, ds.theta_z.values, indexing="ij")
        ok = th < 3
        np.testing.assert_array_equal(share[ok], eps[ok] * np.pi / th[ok])

"""Workers that do not share the client's filesystem: they never open the client's files.

Two ``dask worker`` processes are started by the test with a preload that records every
file the worker opens (a Python audit hook for ``open``, and a wrapper around
``netCDF4.Dataset``, whose HDF5 opens happen in C) under the directory that holds the
study file and the archive.  A run through them must leave that record empty, and
the archive must equal an in-process run.  A positive control shows that the recorder
does see a worker opening such a file, so the test can fail.
"""

import os
import sys
import textwrap

import pytest
import xarray as xr

import tumblerstudy
from engine_helpers import dask_processes

pytestmark = pytest.mark.timeout(180)

STUDY = """
[study]
name = "nofs"
[grid]
eps_z = 0.15
eps_x = [0.15, 0.16]
theta_z = "pi"
theta_x = ["pi", 3.0]
rbar = 0.9
[outputs]
escape_rate = {tracers = 4, periods = 300}
poincare = {tracers = 4, periods = 20}
[run]
chunk_size = 1
"""

RECORDER = textwrap.dedent('''
    """Worker preload: record opens of files under TS_CLIENT_ONLY in TS_OPEN_LOG."""
    import os, sys

    ROOT = os.path.realpath(os.environ["TS_CLIENT_ONLY"])
    LOG = os.environ["TS_OPEN_LOG"]

    def _record(path):
        try:
            p = os.path.realpath(os.fsdecode(path))
        except Exception:
            return
        if p == ROOT or p.startswith(ROOT + os.sep):
            with open(LOG, "a") as fh:          # the log itself lives elsewhere
                fh.write(p + "\\n")

    def _hook(event, args):
        if event == "open" and args and isinstance(args[0], (str, bytes, os.PathLike)):
            _record(args[0])

    sys.addaudithook(_hook)
    import netCDF4
    _Dataset = netCDF4.Dataset

    class Dataset(_Dataset):
        def __init__(self, filename, *a, **k):
            _record(filename)
            super().__init__(filename, *a, **k)

    netCDF4.Dataset = Dataset

    def dask_setup(worker):
        pass
''')


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    client_only = tmp_path_factory.mktemp("client_only")      # the study and the archive
    side = tmp_path_factory.mktemp("workers")                  # the workers' own directory
    (side / "ts_open_recorder.py").write_text(RECORDER)
    log = side / "opens.log"
    pp = os.pathsep.join([str(side)] + sys.path)
    env = dict(os.environ, PYTHONPATH=pp, TS_CLIENT_ONLY=str(client_only), TS_OPEN_LOG=str(log))
    with dask_processes(side, env=env, worker_args=("--preload", "ts_open_recorder"),
                        cwd=str(side)) as (addr, _):
        yield addr, client_only, log


def test_recorder_sees_a_worker_open_a_client_file(cluster):
    """Positive control: the preload does record such an open."""
    addr, client_only, log = cluster
    probe = client_only / "probe.txt"
    probe.write_text("x")
    from distributed import Client

    with Client(addr, timeout=30) as c:
        c.run(lambda p=str(probe): open(p).read())
    assert log.exists() and str(os.path.realpath(probe)) in log.read_text()
    log.unlink()


def test_workers_never_touch_the_clients_files(cluster):
    addr, client_only, log = cluster
    study = client_only / "s.toml"
    study.write_text(STUDY)
    if log.exists():
        log.unlink()
    ds = tumblerstudy.run_study(study, client_only / "a.nc", scheduler=addr, quiet=True)
    assert ds.attrs["scheduler"] == f"dask scheduler {addr}"
    assert ds.attrs["points_computed"] == 2 * 4 and ds.attrs["points_failed"] == 0
    opened = log.read_text().split() if log.exists() else []
    assert opened == [], f"workers opened the client's files: {opened}"
    ref = tumblerstudy.run_study(study, client_only / "inline.nc", client="inline", quiet=True)
    xr.testing.assert_identical(ds.drop_attrs(), ref.drop_attrs())

"""Provenance: the global attributes of an archive -- CF conventions, the references,
the versions of the package and its dependencies, the package's commit, the study text
and its fingerprints, the method, the outputs, sweeps and ties."""

from __future__ import annotations

import json
import os
import platform
import socket
import subprocess

import numpy as np

from ... import __commit__, __version__
from ..spec.values import canonical

REFERENCES = ("M. F. Christov, R. M. Lueptow, J. M. Ottino, R. Sturman, A study in three-dimensional "
              "chaotic dynamics: granular flow and transport in a bi-axial spherical tumbler, "
              "SIAM J. Appl. Dyn. Syst. 13 (2014)")


class _DistInfo:
    """What this module reads of an installed distribution, from its ``NAME-VERSION.dist-info``
    directory: ``version`` (METADATA's ``Version:``), ``read_text`` and ``locate_file`` (the
    interface of :class:`importlib.metadata.Distribution` used here).  Reading two small
    files costs well under a millisecond; importing :mod:`importlib.metadata` (and the
    ``email`` parser it reads METADATA with) costs ~0.025 s, a twentieth of a small study's
    run (issue 22)."""

    def __init__(self, path):
        self._path = path

    @property
    def version(self):
        text = self.read_text("METADATA") or ""
        for line in text.splitlines():
            if not line.strip():
                break                                   # the end of the headers
            if line.startswith("Version:"):
                return line[len("Version:"):].strip()
        return None

    def read_text(self, name):
        try:
            with open(os.path.join(self._path, name), encoding="utf-8") as fh:
                return fh.read()
        except OSError:
            return None

    def locate_file(self, path):
        return os.path.join(os.path.dirname(self._path), path)


def _norm(name: str) -> str:
    return name.replace("-", "_").replace(".", "_").lower()


def _find_dist(name):
    """The ``.dist-info`` directory of distribution ``name`` that :func:`importlib.metadata.
    distribution` would read (the first ``.dist-info`` or ``.egg-info`` of that name along
    ``sys.path``), else ``None``: not found, or an ``.egg-info`` comes first (the callers then
    ask :mod:`importlib.metadata`, which reads those too)."""
    import sys

    want = _norm(name)
    for entry in sys.path:
        where = entry or "."
        try:
            names = os.listdir(where)
        except (OSError, TypeError, ValueError):
            continue
        found = None
        for fn in names:
            for suffix in (".dist-info", ".egg-info"):
                if fn.endswith(suffix) and _norm(fn[:-len(suffix)].split("-")[0]) == want:
                    if suffix == ".egg-info":
                        return None
                    found = found or fn
        if found:
            return _DistInfo(os.path.join(where, found))
    return None


def _dist_version(name) -> str:
    """Installed version of ``name`` from its metadata (no import: dask and distributed
    cost ~0.5 s to import, and a small study on threads never needs them)."""
    d = _find_dist(name)
    v = d.version if d is not None else None
    if v:
        return v
    try:
        from importlib import metadata

        return metadata.version(name)
    except Exception:
        return ""


def versions() -> dict:
    import sys

    import netCDF4

    # numba's own __version__ where it is loaded; else its distribution's (the same string),
    # so that a study that ran no compiled kernel does not import it to write the archive
    nb = sys.modules.get("numba")
    return {"tumblerstudy_version": package_version(), "numpy_version": np.__version__,
            "numba_version": nb.__version__ if nb is not None else _dist_version("numba"), "xarray_version": _dist_version("xarray"),
            "dask_version": _dist_version("dask"), "distributed_version": _dist_version("distributed"),
            "netCDF4_version": netCDF4.__version__, "python_version": platform.python_version()}


def _package_dir() -> str:
    """The directory of the ``tumblerstudy`` package (this file is tumblerstudy/study/archive/)."""
    return os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _distribution():
    """The installed distribution whose files contain this package, else ``None``."""
    dist = _find_dist("tumblerstudy")
    if dist is None or not dist.version:
        try:
            from importlib import metadata

            dist = metadata.distribution("tumblerstudy")
        except Exception:
            return None
    here = _package_dir()
    try:
        direct = json.loads(dist.read_text("direct_url.json") or "{}")
    except Exception:
        direct = {}
    if direct.get("dir_info", {}).get("editable"):
        url = direct.get("url", "")
        src = url[7:] if url.startswith("file://") else ""
        if src and os.path.abspath(os.path.join(src, "tumblerstudy")) != here:
            return None                 # an editable install of another checkout
        return dist, direct
    try:
        loc = os.path.abspath(str(dist.locate_file("tumblerstudy")))
    except Exception:
        return None
    return (dist, direct) if loc == here else None


def package_version() -> str:
    d = _distribution()
    return d[0].version if d else __version__


def package_commit() -> str:
    """The commit this package was built from: the install's ``direct_url.json`` (pip
    records it for VCS installs); for a source checkout of tumblerstudy itself
    (``pyproject.toml`` naming it beside the package, e.g. an editable install) the
    checkout's ``git rev-parse HEAD`` now; else the commit recorded at build time
    (``tumblerstudy.__commit__``: ``pip install .`` from a checkout).  Never the commit of a
    repository that merely surrounds the install."""
    d = _distribution()
    if d and d[1].get("vcs_info", {}).get("commit_id"):
        return str(d[1]["vcs_info"]["commit_id"])
    live = _checkout_commit()
    return live if live is not None else __commit__


def _checkout_commit():
    """HEAD of the source checkout this package lives in, ``None`` if it is not one."""
    pkg = _package_dir()
    root = os.path.dirname(pkg)
    try:
        with open(os.path.join(root, "pyproject.toml"), encoding="utf-8") as fh:
            if 'name = "tumblerstudy"' not in fh.read():
                return None
        r = subprocess.run(["git", "rev-parse", "--show-toplevel", "HEAD"], cwd=root,
                           capture_output=True, text=True, timeout=5)
        if r.returncode != 0:
            return None
        top, head = r.stdout.split()[:2]
        return head if os.path.realpath(top) == os.path.realpath(root) else None
    except (OSError, ValueError, subprocess.SubprocessError):
        return None


def global_attrs(spec, study_fp: str) -> dict:
    a = {"Conventions": "CF-1.8", "title": spec.name,
         "description": spec.description or spec.name,
         "source": "tumblerstudy (blinking spherical tumbler parameter study)",
         "references": REFERENCES}
    a.update(versions())
    a["tumblerstudy_commit"] = package_commit()
    a.update(study_file=os.path.basename(spec.label), study_text=spec.text,
             study_sha256=spec.sha256, study_fingerprint=study_fp,
             method=json.dumps(canonical(spec.method)), method_kind=spec.method["kind"],
             method_device=spec.method.get("device", "cpu"),
             outputs=json.dumps(canonical(spec.outputs)), host=socket.gethostname())
    sweeps = {"method": spec.sweeps.method, "knobs": spec.sweeps.knobs}
    if sweeps["method"] or sweeps["knobs"]:
        a["sweeps"] = json.dumps(canonical(sweeps))
    ties = spec.ties
    if ties and spec.is_product:
        # e.g. "eps_x = eps_z": eps_x is a coordinate along the eps_z dimension
        a["tied_parameters"] = "; ".join(f"{f} = {lead}" for f, lead in sorted(ties.items()))
    return a


"""Fingerprints: what identifies a stored result, so that it is reused only when it
would be computed the same way today.

* :func:`output_fingerprint` -- the sha256 of an output's name, its ``version``, its
  validated knobs (with the sweep lists), the method settings it honours, the
  parameters it depends on (and their ties), the package version and the archive
  format.  The archive records it per output (``NAME_status:output_fingerprint``).
* :func:`study_fingerprint` -- the outputs' fingerprints and the grid: a complete result.
* :func:`layout_fingerprint` -- every dimension, coordinate and variable of an archive
  layout and each output's fingerprint (the ``tumblerstudy_layout`` attribute a work
  file or archive is reopened by).

A module of its own below both the plan and the archive (each imports it; neither
imports the other for it).
"""

from __future__ import annotations

import hashlib
import json

import numpy as np

from .. import __version__
from ..scenes.base import Output, get_output
from .spec.values import canonical

ARCHIVE_FORMAT = "tumblerstudy-archive-2"


def output_method(out: Output, method: dict) -> dict:
    """The method settings ``out`` honours (kind plus its ``method_keys``), and the
    ``device`` where it is not the CPU.

    The device is part of the fingerprint: on a GPU, NVVM contracts ``a * b + c`` into
    fused multiply-adds, so float64 positions may differ from the CPU lanes' in the last
    bits, growing with the map's stretching (docs/gpu.md); the values are close, not
    interchangeable, and a changed method must never reuse old results.  A CPU method has
    no ``device`` key, so CPU fingerprints are those of archives written before the key."""
    om = {"kind": method["kind"], **{k: method[k] for k in out.method_keys if k in method}}
    if method.get("device", "cpu") != "cpu":
        om["device"] = method["device"]
    return om


def output_at_fill(out: Output, spec) -> Output:
    """``out`` as a study computes it: an output computed at any fill (``any_fill``) depends on
    ``fill`` as well where the study names a fill other than 1/2.  A study that does not name
    fill, or names only 1/2, keeps ``out`` itself (the same dims and fingerprints as before fill
    existed)."""
    if not out.any_fill or "fill" in out.depends_on or "fill" not in spec.params:
        return out
    vals = spec.axes["fill"] if spec.is_product else spec.points["fill"]
    if np.all(np.asarray(vals, dtype=np.float64) == 0.5):
        return out
    import dataclasses

    return dataclasses.replace(out, depends_on=out.depends_on + ("fill",))


def output_fingerprint(out: Output, knobs: dict, method: dict, sweeps: dict | None = None,
                       ties: dict | None = None) -> str:
    doc = {"format": ARCHIVE_FORMAT, "tumblerstudy": __version__, "output": out.name,
           "output_version": out.version, "knobs": knobs, "method": output_method(out, method),
           "depends_on": list(out.depends_on), "sweeps": sweeps or {}}
    ties = {f: lead for f, lead in (ties or {}).items() if f in out.depends_on}
    if ties:
        doc["ties"] = ties                 # absent when untied: older fingerprints unchanged
    blob = json.dumps(canonical(doc), sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def study_fingerprint(spec) -> str:
    """sha256 over the outputs' fingerprints and the grid (identifies a complete result)."""
    h = hashlib.sha256()
    ties = dict(spec.ties)
    for name, knobs in spec.outputs.items():
        out = output_at_fill(get_output(name), spec)
        h.update(output_fingerprint(out, knobs, spec.method, spec.sweeps.of(out), ties).encode())
    if spec.is_product:
        for p in spec.axes:
            h.update(p.encode())
            h.update(np.ascontiguousarray(spec.axes[p], dtype=np.float64).tobytes())
        for f, lead in sorted(ties.items()):
            h.update(f"{f}={lead}".encode())
    else:
        for p in spec.params:
            h.update(p.encode())
            h.update(np.ascontiguousarray(spec.points[p], dtype=np.float64).tobytes())
    return h.hexdigest()


def layout_fingerprint(dims: dict, coords: dict, variables: dict, output_fps: dict) -> str:
    """sha256 of an archive layout (:class:`~.archive.layout.Layout`): ``dims`` ``{name:
    size}``, ``coords`` ``{name: (dims, values, attrs)}``, ``variables`` ``{name: {dims,
    dtype, attrs, ...}}`` and ``output_fps`` ``{output: output_fingerprint}``."""
    h = hashlib.sha256()
    for k, v in dims.items():
        h.update(f"{k}={v};".encode())
    for k, (cdims, vals, _) in coords.items():
        h.update(f"{k}{cdims}".encode())
        h.update(np.ascontiguousarray(vals).tobytes())
    for k, v in variables.items():
        h.update(f"{k}{v['dims']}{v['dtype'].str}{v['attrs'].get('output_knobs', '')}".encode())
    # What produced each output's values (knobs, the method and its settings, sweeps,
    # ties, the output's version): without it a changed [method] would reopen the
    # old work file or finished archive and report the old method's numbers as new.
    for name, fp in output_fps.items():
        h.update(f"{name}:{fp};".encode())
    return h.hexdigest()

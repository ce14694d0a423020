"""The study file's sections as typed records (``StudySpec.run``, ``.sweeps``, ``.ties``)
instead of a string-keyed bag: what the plan, the archive and the budget read."""

import dataclasses

import pytest

from tumblerstudy.scenes.base import get_output
from tumblerstudy.study.spec import (DEFAULT_MAX_POINTS, DEFAULT_MAX_TASK_SECONDS, RunOptions,
                                     StudyError, Sweeps, Ties, spec_from_text)

BASE = """[grid]
eps_z = [0.1, 0.15]
eps_x = "eps_z"
theta_z = "pi"
theta_x = "pi/2"
rbar = 0.7
[outputs]
escape_rate = {tracers = 4, periods = [3, 5]}
"""


def test_defaults_of_run_options():
    spec = spec_from_text(BASE, "s.toml")
    assert spec.run == RunOptions(max_points=DEFAULT_MAX_POINTS)
    assert (spec.run.executor, spec.run.compression) == ("auto", "fast")
    assert spec.run.max_task_seconds == DEFAULT_MAX_TASK_SECONDS and spec.run.max_memory_gb is None
    assert spec.max_points == DEFAULT_MAX_POINTS and spec.chunk_size is None
    assert not hasattr(spec, "extra")
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.run.executor = "inline"


def test_run_options_sweeps_and_ties_are_read_into_records():
    text = BASE + ('[method]\nkind = "rk4"\ndt = [0.1, 0.05]\n[run]\nexecutor = "threads"\n'
                   'compression = "zlib"\nmax_task_seconds = 5\nmax_memory_gb = 2\nchunk_size = 3\n'
                   'max_points = 50\n')
    spec = spec_from_text(text, "s.toml")
    assert spec.run == RunOptions(max_points=50, chunk_size=3, executor="threads",
                                  compression="zlib", max_task_seconds=5.0, max_memory_gb=2.0)
    assert spec.sweeps == Sweeps(knobs={"escape_rate": {"periods": [3, 5]}},
                                 method={"dt": [0.05, 0.1]})       # sorted
    escape = get_output("escape_rate")
    assert spec.sweeps.of(escape) == {"periods": ("knob", [3, 5]), "dt": ("method", [0.05, 0.1])}
    assert isinstance(spec.ties, Ties) and dict(spec.ties) == {"eps_x": "eps_z"}
    assert spec.ties.dims(("eps_z", "eps_x", "rbar")) == ("eps_z", "rbar")
    assert spec.ties.among(("eps_x",)) == {"eps_x": "eps_z"} and spec.ties.among(("rbar",)) == {}


def test_an_unswept_untied_study_has_empty_records():
    spec = spec_from_text(BASE.replace('"eps_z"', "0.15").replace("[3, 5]", "3"), "s.toml")
    assert not spec.sweeps and spec.sweeps.of(get_output("escape_rate")) == {}
    assert len(spec.ties) == 0 and spec.ties == {}


def test_run_errors_name_the_key():
    with pytest.raises(StudyError, match=r"^s.toml: run.compression: got 'lz4'; allowed: fast, zlib, none$"):
        spec_from_text(BASE + '[run]\ncompression = "lz4"\n', "s.toml")
    with pytest.raises(StudyError, match=r"^s.toml: run.max_memory_gb: got -1; expected a positive "
                                         r"finite number$"):
        spec_from_text(BASE + "[run]\nmax_memory_gb = -1\n", "s.toml")

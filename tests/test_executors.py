"""The executor registry and its contract: one registry that the study file, the plan,
the command line and ``run_study`` read; an executor of one file (the worked example of
docs/extending.md, as printed there) writes the archive ``inline`` writes, bit for bit."""

import os
import re
import sys

import pytest
import xarray as xr

import tumblerstudy as ts
from tumblerstudy import cli
from tumblerstudy.study.executors import (Executor, executor_choices, get_executor,
                                          in_process_executors, part_kw, register_executor,
                                          task_args, unregister_executor)
from tumblerstudy.study.plan import make_plan
from tumblerstudy.study.spec import StudyError, spec_from_text

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

STUDY = """[study]
name = "ex"
[grid]
eps_z = 0.15
eps_x = [0.15, 0.2]
theta_z = "pi"
theta_x = ["pi/2", "pi"]
rbar = [0.6, 0.8]
[outputs]
escape_rate = {tracers = 5, periods = [3, 4]}
bowl_depth = {}
"""


class Backwards(Executor):
    """A test executor: the tasks inline, last first (results arrive out of order)."""

    name = "backwards"
    help = "inline, last task first"
    task_overhead_seconds = 0.123
    order = 5

    def start(self, tasks):
        return "backwards"

    def stream(self, tasks):
        for t in reversed(list(tasks)):
            yield t, self.ctx.compute(*task_args(self.ctx.plan, t), **part_kw(self.ctx.plan, t))


@pytest.fixture()
def backwards():
    register_executor(Backwards)
    yield Backwards
    unregister_executor("backwards")


def test_the_builtin_executors_and_their_order():
    assert executor_choices() == ("auto", "threads", "cluster", "inline")
    assert in_process_executors() == ("threads", "inline")
    assert get_executor("cluster").task_overhead_seconds > get_executor("threads").task_overhead_seconds


def test_register_refuses_what_is_not_an_executor():
    with pytest.raises(TypeError):
        register_executor(object)

    class Auto(Executor):
        name = "auto"

    with pytest.raises(ValueError, match="identifier other than 'auto'"):
        register_executor(Auto)

    class Other(Executor):
        name = "threads"

    with pytest.raises(ValueError, match="already registered"):
        register_executor(Other)


def test_study_file_plan_and_run_read_the_registry(tmp_path, backwards):
    text = STUDY + '[run]\nexecutor = "backwards"\n'
    spec = spec_from_text(text, "s.toml")
    assert executor_choices()[1] == "backwards"              # order 5: before threads
    plan = make_plan(spec, 2)
    assert plan.choose_executor() == ("backwards", "forced (backwards)")
    assert plan.task_overhead() == Backwards.task_overhead_seconds
    ds = ts.run_study(spec, tmp_path / "b.nc", quiet=True)
    ref = ts.run_study(spec_from_text(STUDY, "i.toml"), tmp_path / "i.nc", executor="inline",
                       quiet=True)
    assert ds.attrs["scheduler"] == "backwards"
    xr.testing.assert_identical(ds.drop_attrs(), ref.drop_attrs())
    unregister_executor("backwards")
    with pytest.raises(StudyError, match=r"run\.executor: got 'backwards'; allowed: auto, threads, "
                                         r"cluster, inline"):
        spec_from_text(text, "s.toml")


def test_docs_executor_example_runs(tmp_path, monkeypatch, capsys):
    """The worked example of docs/extending.md, as printed there, through the command line."""
    text = open(os.path.join(ROOT, "docs", "extending.md"), encoding="utf-8").read()
    section = text[text.index("## Worked example 3: adding an executor"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    (tmp_path / "docs_example_executors.py").write_text(code)
    (tmp_path / "s.toml").write_text(STUDY)
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        rc = cli.main(["run", "s.toml", "-o", "p.nc", "--workers", "2", "--quiet",
                       "--plugin", "docs_example_executors", "--executor", "processes"])
        assert rc == 0, capsys.readouterr().err
        assert cli.main(["run", "s.toml", "-o", "i.nc", "--quiet", "--executor", "inline"]) == 0
        with xr.open_dataset("p.nc") as p, xr.open_dataset("i.nc") as i:
            assert p.attrs["scheduler"] == "process pool (2 processes)"
            xr.testing.assert_identical(p.load().drop_attrs(), i.load().drop_attrs())
    finally:
        unregister_executor("processes")
        sys.modules.pop("docs_example_executors", None)

"""[grid] ties (``eps_x = "eps_z"``) and the one budget check of plan.py."""

import numpy as np
import pytest

import tumblerstudy
from tumblerstudy import cli
from tumblerstudy.study import make_plan
from tumblerstudy.study.plan import check_budget, describe_plan, method_factor, study_fingerprint
from tumblerstudy.study.spec import StudyError, spec_from_text

TIED = """
[study]
name = "tied"
[grid]
eps_z = [0.1, 0.15, 0.2]
eps_x = "eps_z"
theta_z = "pi"
theta_x = ["pi/2", "pi"]
rbar = 0.8
[outputs]
escape_rate = {tracers = 6, periods = 40}
"""


def test_tie_runs_the_diagonal_only_and_stores_eps_x_along_eps_z(tmp_path):
    spec = spec_from_text(TIED, "t.toml")
    assert spec.n_points == 6 and "eps_x" in spec.params and "eps_x" not in spec.axes
    assert "eps_x follows eps_z" in describe_plan(make_plan(spec, 1))
    tied = tmp_path / "t.toml"
    tied.write_text(TIED)
    ds = tumblerstudy.run_study(tied, tmp_path / "t.nc", executor="inline")
    assert ds.escape_rate.dims == ("eps_z", "theta_z", "theta_x", "rbar")
    assert ds.eps_x.dims == ("eps_z",) and np.array_equal(ds.eps_x.values, ds.eps_z.values)
    assert ds.attrs["tied_parameters"] == "eps_x = eps_z"
    assert (ds.escape_rate_status == 0).all()
    # symmetric case: the shell radius is conserved, no tracer leaves the shell
    assert (ds.escape_never_left == 1.0).all()
    # the same points in the crossed grid (3 x 3): the diagonal, bit for bit; off it tracers leave
    crossed = tmp_path / "c.toml"
    crossed.write_text(TIED.replace('eps_x = "eps_z"', "eps_x = [0.1, 0.15, 0.2]")
                       .replace('"tied"', '"crossed"'))
    dc = tumblerstudy.run_study(crossed, tmp_path / "c.nc", executor="inline")
    for e in (0.1, 0.15, 0.2):
        np.testing.assert_array_equal(dc.escape_rate.sel(eps_z=e, eps_x=e).values,
                                      ds.escape_rate.sel(eps_z=e).values)
    assert float(dc.escape_never_left.sel(eps_z=0.1, eps_x=0.2).min()) < 1.0
    assert study_fingerprint(spec) != study_fingerprint(spec_from_text(crossed.read_text(), "c"))


@pytest.mark.parametrize("grid, match", [
    ('eps_x = "eps_x"', "grid.eps_x: eps_x cannot follow itself"),
    ('eps_x = "theta_z"\ntheta_x = "eps_x"', "grid.theta_x: theta_x follows eps_x, which itself follows"),
    ('eps_x = "rbar"', "grid.eps_x: eps_x follows rbar, which is not in"),
])
def test_bad_ties_are_one_line_errors(grid, match):
    text = ('[grid]\neps_z = 0.15\ntheta_z = "pi"\n' + grid +
            "\n[outputs]\nescape_rate = {tracers = 2, periods = 3}\n")
    if "theta_x" not in grid:
        text = text.replace('theta_z = "pi"', 'theta_z = "pi"\ntheta_x = "pi"')
    if "eps_x" not in grid.split("=")[0]:
        text = text.replace("eps_z = 0.15", "eps_z = 0.15\neps_x = 0.15")
    with pytest.raises(StudyError, match=match) as exc:
        spec_from_text(text, "s.toml")
    assert "\n" not in str(exc.value)


def test_tie_with_cases_and_out_of_range_leader_are_refused():
    cases = ('[grid]\neps_x = "eps_z"\n[[cases]]\neps_z = 0.15\ntheta_z = 1.0\ntheta_x = 1.0\n'
             'rbar = 0.7\n[outputs]\nescape_rate = {tracers = 2, periods = 3}\n')
    with pytest.raises(StudyError, match="grid.eps_x: a tie .* needs a product"):
        spec_from_text(cases, "s.toml")
    # theta_z's values (up to 6) are not layer depths: the follower's range is checked too
    bad = TIED.replace('eps_x = "eps_z"', 'eps_x = "theta_x"')
    with pytest.raises(StudyError, match=r"s.toml: grid.eps_x"):
        spec_from_text(bad, "s.toml")


def test_budget_uses_the_method_registry_and_says_how_to_override(tmp_path, capsys):
    from tumblerstudy.model.integrators import METHODS

    assert method_factor({"kind": "rk4", "dt": 1e-3}) == METHODS["rk4"].cost_factor({"dt": 1e-3})
    assert method_factor({"kind": "rk4", "dt": 1e-3}, theta=4 * np.pi) == \
        pytest.approx(4 * METHODS["rk4"].cost_factor({"dt": 1e-3}))
    slow = TIED.replace("periods = 40", "periods = 100000000") + '[method]\nkind = "rk4"\ndt = 0.001\n'
    with pytest.raises(StudyError, match=r"outputs.escape_rate: one grid point is estimated at "
                                         r".* s .*raise \[run\] max_task_seconds"):
        make_plan(spec_from_text(slow, "s.toml"), 1)
    f = tmp_path / "slow.toml"
    f.write_text(slow)
    assert cli.main(["plan", str(f), "--no-pilot"]) == 2       # before any pilot, one line
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "max_task_seconds" in err
    ok = slow + "[run]\nmax_task_seconds = 1e12\n"
    check_budget(make_plan(spec_from_text(ok, "s.toml"), 1))
    # memory: the worker's share refuses, an explicit [run] max_memory_gb decides instead
    big = TIED.replace("escape_rate = {tracers = 6, periods = 40}",
                       "poincare = {tracers = 100000, periods = 100000}")
    big = big + "[run]\nmax_task_seconds = 1e12\n"
    # (a 320 GB poincare point is split into parts of 10 tracers, 32 MB of results each:
    # a worker share of 64 MiB cannot hold one with its copies)
    with pytest.raises(StudyError, match=r"one part of a point \(10 of its 100000 tracer values\) "
                                         r"needs ~.* MiB of memory, over 64 MiB .*max_memory_gb"):
        make_plan(spec_from_text(big, "s.toml"), 1, worker_memory=2**26)
    make_plan(spec_from_text(big + "max_memory_gb = 1e6\n", "s.toml"), 1, worker_memory=2**26)
    # disk: an archive larger than the free space is refused by run, before anything runs
    p = tmp_path / "big.toml"
    p.write_text(big + "max_memory_gb = 1e6\n")
    plan = make_plan(spec_from_text(p.read_text(), str(p)), 1, worker_memory=2**30)
    with pytest.raises(OSError, match=r"the archive of big.toml needs up to ~.* before compression"):
        check_budget(plan, output_dir=str(tmp_path)) if _free(tmp_path) < 2**43 else \
            pytest.skip("more than 8 TiB free")


def _free(path):
    import shutil

    return shutil.disk_usage(path).free

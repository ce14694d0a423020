"""Points split along their tracer dimension: parts as tasks, per-part status, resume.

The split threshold (:data:`tumblerstudy.study.plan.tasks.SPLIT_TASK_BYTES`) is patched so that
points of a few tracers are split; the reference is the same study run unsplit.
"""

import numpy as np
import netCDF4
import pytest
import xarray as xr

import tumblerstudy
from engine_helpers import Stop, interrupt_after
from tumblerstudy.scenes import Knob, Output, Variable, register_output, unregister_output
from tumblerstudy.scenes.poincare import POINCARE
from tumblerstudy.study import archive, describe_plan, load_spec, make_plan, plan, runner

STUDY = """
[study]
name = "split"
[grid]
eps_z = 0.15
eps_x = [0.15, 0.16]
theta_z = "pi"
theta_x = ["pi", 3.0]
rbar = 0.9
[outputs]
poincare = {{tracers = 23, periods = {periods}}}
{extra}
"""
BOOK = ["poincare_part_status", "poincare_part"]


def write(tmp_path, name="s.toml", periods=6, extra=""):
    p = tmp_path / name
    p.write_text(STUDY.format(periods=periods, extra=extra))
    return p


@pytest.fixture()
def small_parts(monkeypatch):
    """Points of 23 tracers x 7 stored periods (5 KiB) split into parts of 6 tracers."""
    monkeypatch.setattr(plan.tasks, "SPLIT_TASK_BYTES", 1500)


def unsplit(ds):
    return ds.drop_attrs().drop_vars([v for v in BOOK if v in ds.variables])


def counting(monkeypatch):
    calls = []
    real = runner.compute_task

    def fake(*a, **k):
        calls.append(k.get("part"))
        return real(*a, **k)

    monkeypatch.setattr(runner, "compute_task", fake)
    return calls


def test_part_layout_is_deterministic_and_chunks_divide_parts():
    knobs = POINCARE.validate_knobs({"tracers": 10_000, "periods": 1000})
    assert plan.part_layout(POINCARE, [knobs]) == (10, 1000, 500)
    # a small point is not split; neither is an output without split_dim
    assert plan.part_layout(POINCARE, [POINCARE.validate_knobs({"tracers": 100})]) == (1, 0, 0)
    from tumblerstudy.scenes.base import get_output
    esc = get_output("escape_rate")
    assert plan.part_layout(esc, [esc.validate_knobs({"tracers": 100_000, "periods": 10})]) == (1, 0, 0)
    # swept periods: one layout for every combination, sized by the largest
    small = POINCARE.validate_knobs({"tracers": 10_000, "periods": 100})
    assert plan.part_layout(POINCARE, [small, knobs]) == plan.part_layout(POINCARE, [knobs])
    for tr, per in [(10_000, 1000), (40_000, 1000), (3, 10_000_000), (777, 20_000)]:
        k = POINCARE.validate_knobs({"tracers": tr, "periods": per})
        parts, length, chunk = plan.part_layout(POINCARE, [k])
        assert parts == -(-tr // length) and length % chunk == 0
        assert plan.part_bytes(POINCARE, k, length) <= plan.tasks.SPLIT_TASK_BYTES + 32 * (per + 1) * chunk


def test_split_archive_is_bit_identical_to_the_unsplit_one(tmp_path, monkeypatch):
    study = write(tmp_path)
    ref = tumblerstudy.run_study(study, tmp_path / "ref.nc", executor="inline")
    assert "poincare_part_status" not in ref
    monkeypatch.setattr(plan.tasks, "SPLIT_TASK_BYTES", 1500)
    calls = counting(monkeypatch)
    ds = tumblerstudy.run_study(study, tmp_path / "a.nc", executor="inline")
    assert calls == [(0, 6), (6, 12), (12, 18), (18, 23)] * 4
    assert ds.attrs["tasks"] == 16 and ds.attrs["points_computed"] == 4
    xr.testing.assert_identical(unsplit(ds), ref.drop_attrs())
    assert (ds["poincare_part_status"].values == 0).all()
    assert ds["poincare_part"].values.tolist() == [0, 6, 12, 18]
    thr = tumblerstudy.run_study(study, tmp_path / "t.nc", executor="threads", workers=2)
    xr.testing.assert_identical(thr.drop_attrs(), ds.drop_attrs())
    with netCDF4.Dataset(tmp_path / "a.nc") as nc:
        ch = nc["poincare_position"].chunking()
        assert ch[:5] == [1] * 5 and 6 % ch[5] == 0      # whole chunks per part, per point


def test_split_with_an_integrator_a_sweep_and_cases(tmp_path, monkeypatch):
    extra = '[method]\nkind = "rk4"\ndt = [0.02, 0.01]\n'
    study = write(tmp_path, periods=5, extra=extra)
    ref = tumblerstudy.run_study(study, tmp_path / "ref.nc", executor="inline")
    cases = tmp_path / "c.toml"
    cases.write_text('[study]\nname = "c"\n[[cases]]\neps_z = 0.15\neps_x = 0.16\ntheta_z = "pi"\n'
                     'theta_x = 3.0\nrbar = 0.9\n[[cases]]\neps_z = 0.15\neps_x = 0.15\n'
                     'theta_z = "pi"\ntheta_x = "pi"\nrbar = 0.9\n[[cases]]\neps_z = 0.15\n'
                     'eps_x = 0.155\ntheta_z = "pi"\ntheta_x = 3.0\nrbar = 0.9\n'
                     '[outputs]\npoincare = {tracers = 23, periods = 5}\n' + extra)
    cref = tumblerstudy.run_study(cases, tmp_path / "cref.nc", executor="inline")
    monkeypatch.setattr(plan.tasks, "SPLIT_TASK_BYTES", 1000)
    ds = tumblerstudy.run_study(study, tmp_path / "a.nc", executor="inline")
    assert ds.sizes["poincare_part"] > 1 and ds["poincare_part_status"].dims[0] == "dt"
    xr.testing.assert_identical(unsplit(ds), ref.drop_attrs())
    cds = tumblerstudy.run_study(cases, tmp_path / "c.nc", executor="inline")
    assert cds.sizes["poincare_part"] > 1 and cds["poincare_part_status"].dims == ("dt", "case", "poincare_part")
    xr.testing.assert_identical(unsplit(cds), cref.drop_attrs())


def test_resume_mid_point_computes_only_the_missing_parts(tmp_path, monkeypatch, small_parts):
    study = write(tmp_path)
    ref = tumblerstudy.run_study(study, tmp_path / "ref.nc", executor="inline")
    real = runner.compute_task
    for name, fake_rest in (("a.nc", False), ("b.nc", True)):
        out = tmp_path / name
        restore = interrupt_after(monkeypatch, 6)     # point 0 whole, 2 of the 4 parts of point 1
        with pytest.raises(Stop):
            tumblerstudy.run_study(study, out, executor="inline")
        restore()
        work = tmp_path / (name + ".parts") / "work.nc"
        with netCDF4.Dataset(work) as nc:
            assert nc["poincare_status"][:].ravel().tolist() == [0, -1, -1, -1]
            assert nc["poincare_part_status"][:].reshape(4, 4)[:2].tolist() == [[0] * 4, [0, 0, -1, -1]]
        if fake_rest:
            # killed between the last part of point 1 and its status: the parts say done,
            # the point does not; the resume gives it its status without computing it
            with netCDF4.Dataset(work, "a") as nc:
                part = POINCARE.run_chunk({"eps_z": np.array([0.15]), "eps_x": np.array([0.15]),
                                           "theta_z": np.array([np.pi]), "theta_x": np.array([np.pi]),
                                           "rbar": np.array([0.9])},
                                          POINCARE.validate_knobs({"tracers": 23, "periods": 6}),
                                          {"kind": "exact"}, part=(12, 23))
                nc["poincare_position"][0, 0, 0, 1, 0, 12:23] = part["poincare_position"][0]
                nc["poincare_bulk_radius"][0, 0, 0, 1, 0, 12:23] = part["poincare_bulk_radius"][0]
                nc.sync()
                nc["poincare_part_status"][0, 0, 0, 1, 0, 2:] = np.zeros(2, dtype=np.int8)
        calls = counting(monkeypatch)
        ds = tumblerstudy.run_study(study, out, executor="inline")
        rest = [] if fake_rest else [(12, 18), (18, 23)]
        assert calls == rest + [(0, 6), (6, 12), (12, 18), (18, 23)] * 2
        assert ds.attrs["points_computed"] == (2 if fake_rest else 3)
        xr.testing.assert_identical(ds.drop_attrs(), ref.drop_attrs())
        monkeypatch.setattr(runner, "compute_task", real)


def _key(i, sl=slice(None)):
    """The key of point ``i`` (eps_x, theta_x = divmod(i, 2); theta_x = [3.0, pi] sorted)
    and tracers ``sl``."""
    ex, tx = divmod(int(i), 2)
    return (0, ex, 0, tx, 0, sl)


def _damage_chunk(path, i, lo, hi):
    """Flip bytes inside the stored chunk of poincare_position holding point ``i``,
    tracers ``[lo, hi)`` (a whole chunk): found by encoding its values the way the HDF5
    filters do (raw little-endian bytes, or shuffle then zlib level 1) and searching the
    file for them."""
    import zlib

    with netCDF4.Dataset(path) as nc:
        assert nc["poincare_position"].chunking()[5] == hi - lo
        vals = np.ascontiguousarray(nc["poincare_position"][_key(i, slice(lo, hi))], dtype="<f8")
        compressed = bool(nc["poincare_position"].filters().get("zlib"))
    if compressed:
        shuffled = vals.view(np.uint8).reshape(-1, 8).T.tobytes()
        stream = zlib.compress(shuffled, 1)
        probe = stream[:24]          # the deflate stream's head is specific to the chunk
    else:
        stream = probe = vals.tobytes()   # raw values: two points may share their seeds
    raw = bytearray(path.read_bytes())
    at = raw.find(probe)
    assert at > 0 and raw.find(probe, at + 1) == -1
    for k in range(at + 8, at + 24):
        raw[k] ^= 0xFF
    path.write_bytes(bytes(raw))


@pytest.mark.parametrize("compression", ["fast", "zlib"])
def test_damaged_part_is_detected_and_recomputed(tmp_path, monkeypatch, small_parts, compression):
    study = write(tmp_path, extra=f'[run]\ncompression = "{compression}"')
    ref = tumblerstudy.run_study(study, tmp_path / "ref.nc", executor="inline")
    out = tmp_path / "a.nc"
    restore = interrupt_after(monkeypatch, 15)    # every part but the last one
    with pytest.raises(Stop):
        tumblerstudy.run_study(study, out, executor="inline")
    restore()
    work = tmp_path / "a.nc.parts" / "work.nc"
    _damage_chunk(work, 1, 6, 12)               # point 1 (eps_x 0.15, theta_x pi), part 1
    # the checks see the damage, and only where it is: compare with direct reads
    pl = make_plan(load_spec(study), 1)
    op = pl.outputs[0]
    w = archive.ArchiveWriter.open(str(work), pl, archive.Layout(pl))
    assert not w.verify()
    broken = np.zeros((4, 4), dtype=bool)
    for i in range(4):
        for k in range(4):
            try:
                w.nc["poincare_position"][_key(i, slice(*op.part_bounds(k)))]
            except Exception:
                broken[i, k] = True
    assert broken.tolist() == [[False] * 4, [False, True, False, False], [False] * 4, [False] * 4]
    done = w.done_mask(op)
    assert done.tolist() == [True, False, True, False]
    done, todo = w.prepare_parts(op, done)
    w.close()
    expect = broken.copy()
    expect[3, 3] = True                        # the part never computed
    np.testing.assert_array_equal(todo, expect)
    # the run discards the damaged work file (its chunks are not trusted) and recomputes
    calls = counting(monkeypatch)
    ds = tumblerstudy.run_study(study, out, executor="inline")
    assert ds.attrs["parts_rejected"] == 1 and len(calls) == 16
    xr.testing.assert_identical(ds.drop_attrs(), ref.drop_attrs())


def test_a_failing_part_fails_its_point_with_its_message(tmp_path, monkeypatch, small_parts):
    # rk4 with a step too large for the layer: every part fails, as the unsplit point does
    study = write(tmp_path, extra='[method]\nkind = "rk4"\ndt = 0.5\n')
    monkeypatch.setattr(plan.tasks, "SPLIT_TASK_BYTES", 10**9)
    ref = tumblerstudy.run_study(study, tmp_path / "ref.nc", executor="inline")
    monkeypatch.setattr(plan.tasks, "SPLIT_TASK_BYTES", 1500)
    ds = tumblerstudy.run_study(study, tmp_path / "a.nc", executor="inline")
    assert ds.sizes["poincare_part"] == 4
    xr.testing.assert_identical(unsplit(ds), ref.drop_attrs())
    assert (ds["poincare_status"].values == 1).all() and (ds["poincare_part_status"].values == 1).all()
    # one part of one point fails: the point is failed (its data missing, its part's
    # message), the other points are done; a rerun retries the failed point in full
    ok = tumblerstudy.run_study(write(tmp_path, "ok.toml"), tmp_path / "ok.nc", executor="inline")
    real = POINCARE.compute_chunk
    bad = {"on": True}

    def flaky(params, knobs, method, part=None):
        if bad["on"] and part == (12, 18) and float(params["theta_x"][0]) == np.pi \
                and float(params["eps_x"][0]) == 0.16:       # point 3, part 2
            raise RuntimeError("tracer 13 escaped the test")
        return real(params, knobs, method, part=part)

    object.__setattr__(POINCARE, "compute_chunk", flaky)      # a frozen dataclass
    try:
        out = tmp_path / "f.nc"
        ds = tumblerstudy.run_study(write(tmp_path, "ok.toml"), out, executor="inline")
        st = ds["poincare_status"].values.reshape(2, 2)
        assert st.tolist() == [[0, 0], [0, 1]] and ds.attrs["points_failed"] == 1
        err = archive.error_text(ds, "poincare").reshape(2, 2)
        # the kernel patched in here is a test module's code: the message names it as a plugin
        assert err[1, 1] == ("poincare (plugin test_engine_split): RuntimeError: tracer 13 escaped "
                             "the test") and err[0, 0] == ""
        failed = ds["poincare_position"].isel(eps_x=1, theta_x=1)
        assert np.isnan(failed.values).all()
        assert ds["poincare_part_status"].values.reshape(4, 4)[3].tolist() == [1, 1, 1, 1]
        bad["on"] = False
        calls = counting(monkeypatch)
        again = tumblerstudy.run_study(write(tmp_path, "ok.toml"), out, executor="inline")
        assert len(calls) == 4 and again.attrs["points_reused"] == 3
        xr.testing.assert_identical(again.drop_attrs(), ok.drop_attrs())
    finally:
        object.__setattr__(POINCARE, "compute_chunk", real)


def _big_chunk(params, knobs, method):          # the plain contract: no ``part`` argument
    m = len(params["eps_z"])
    return {"plain_big": np.add.outer(params["eps_z"], np.arange(knobs["n"], dtype=float))
            .reshape(m, knobs["n"])}


PLAIN = Output(name="plain_big", description="a plugin output of the plain contract",
               depends_on=("eps_z",), knobs=(Knob("n", 200, int, min=1, max=10**6),),
               kernel="test", variables=(Variable("plain_big", "values", "1", "eps_z + k",
                                                  dims=("k",)),),
               extra_dims=lambda kn: {"k": kn["n"]}, cost=lambda kn, m: float(kn["n"]),
               compute_chunk=_big_chunk)


def test_output_without_split_dim_is_not_split(tmp_path, small_parts, monkeypatch):
    register_output(PLAIN, replace=True)
    try:
        p = tmp_path / "p.toml"
        p.write_text('[grid]\neps_z = [0.1, 0.2, 0.3]\neps_x = 0.15\ntheta_z = "pi"\n'
                     'theta_x = "pi"\nrbar = 0.9\n[run]\nchunk_size = 1\n[outputs]\nplain_big = {}\n')
        pl = make_plan(load_spec(p), 1)
        assert pl.outputs[0].parts == 1 and len(pl.tasks()) == 3
        assert "split along" not in describe_plan(pl) and "tasks of <= 1 points" in describe_plan(pl)
        calls = counting(monkeypatch)
        ds = tumblerstudy.run_study(p, tmp_path / "p.nc", executor="inline")
        assert calls == [None] * 3 and "plain_big_part_status" not in ds
        np.testing.assert_array_equal(ds["plain_big"].values.reshape(3, 200),
                                      np.array([0.1, 0.2, 0.3])[:, None] + np.arange(200))
    finally:
        unregister_output("plain_big")
    with pytest.raises(ValueError, match="split_dim 'tracer' is not a dim"):
        Output(name="bad_split", description="", depends_on=(), variables=PLAIN.variables,
               compute_chunk=_big_chunk, split_dim="tracer")


def test_plan_reports_the_split_and_refuses_only_a_part_too_big(tmp_path):
    p = tmp_path / "big.toml"
    p.write_text(STUDY.format(periods=1000, extra="").replace("tracers = 23", "tracers = 10000"))
    pl = make_plan(load_spec(p), 2, worker_memory=2**30)
    text = describe_plan(pl)
    assert "each point split along tracer into 10 parts of <= 1000 (30.5 MiB" in text
    assert "tasks: 40;" in text and "point 305 MiB" in text
    m = plan.memory_report(pl)
    assert m["task"] == plan.part_bytes(POINCARE, pl.outputs[0].knobs, 1000) < 32 * 2**20
    assert m["client_peak"] < 0.5 * 2**30
    # a worker of 200 MiB holds a part (3 x 30.5 MiB), not a point (3 x 305 MiB)
    make_plan(load_spec(p), 2, worker_memory=200 * 2**20)
    with pytest.raises(tumblerstudy.study.spec.StudyError, match="one part of a point"):
        make_plan(load_spec(p), 2, worker_memory=60 * 2**20)


@pytest.mark.parametrize("method", [{"kind": "exact"}, {"kind": "exact32"},
                                    {"kind": "rk4", "dt": 0.02}])
def test_poincare_part_is_the_slice_of_the_whole_point_across_lane_blocks(method):
    """Against the unsplit call: two rows of 300 tracers (the lane kernel mixes the rows'
    tracers in blocks of 256), parts that start and end inside blocks."""
    kn = POINCARE.validate_knobs({"tracers": 300, "periods": 12, "seeding": "uniform"})
    cols = {"eps_z": np.array([0.15, 0.12]), "eps_x": np.array([0.155, 0.15]),
            "theta_z": np.array([np.pi, 2.0]), "theta_x": np.array([np.pi, 1.5]),
            "rbar": np.array([0.9, 0.8])}
    full = POINCARE.run_chunk(cols, kn, method)
    for a, b in [(0, 1), (250, 300), (17, 283)]:
        part = POINCARE.run_chunk(cols, kn, method, part=(a, b))
        for name, arr in full.items():
            assert part[name].shape == (2, b - a) + arr.shape[2:]
            np.testing.assert_array_equal(part[name], arr[:, a:b])
    with pytest.raises(ValueError, match=r"part \[5, 301\) outside the 300 tracers"):
        POINCARE.run_chunk(cols, kn, method, part=(5, 301))


def test_grown_grid_reuses_split_points_in_bounded_copies(tmp_path, monkeypatch, small_parts):
    """A finished archive is the cache of a bigger grid: its split points are copied in
    blocks (READ_BLOCK_BYTES patched to a few chunks) and marked done part by part."""
    study = write(tmp_path)
    out = tmp_path / "a.nc"
    tumblerstudy.run_study(study, out, executor="inline")
    monkeypatch.setattr(archive.regions, "READ_BLOCK_BYTES", 2000)
    big = tmp_path / "b.toml"
    big.write_text(study.read_text().replace("eps_x = [0.15, 0.16]", "eps_x = [0.15, 0.155, 0.16]"))
    ref = tumblerstudy.run_study(big, tmp_path / "ref.nc", executor="inline")
    calls = counting(monkeypatch)
    ds = tumblerstudy.run_study(big, out, executor="inline")
    assert ds.attrs["points_reused"] == 4 and len(calls) == 2 * 4      # the 2 new points only
    xr.testing.assert_identical(ds.drop_attrs(), ref.drop_attrs())

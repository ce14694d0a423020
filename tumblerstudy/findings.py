"""``tumblerstudy findings``: recompute the numbers the documentation quotes and check the text.

Each :class:`Finding` names the study files it runs (``studies/*.toml``), computes its
numbers from their archives, and renders the exact phrases the docs must contain
(``README.md``, ``docs/GALLERY.md``, ``docs/escape_estimators.md``, ``docs/mixing.md``,
``docs/chaos.md``, ``docs/manifolds.md`` (:mod:`.findings_chaos`, :mod:`.findings_manifolds`),
a docstring).  The command runs the findings, prints each number beside the phrase it
expects, and exits 1 when a quoted phrase is missing (the text no longer says what the
code measures), 0 when every phrase is found.

    tumblerstudy findings                 # the cheap ones (seconds): escape slopes and
                                          # estimators, radial exploration, curve types
    tumblerstudy findings --all           # also the fixed-point sweeps and the mixing
                                          # documentation studies (several minutes)
    tumblerstudy findings --list          # what each finding quotes, and its command
    tumblerstudy findings --archives DIR  # keep (and resume from) the archives in DIR

Run from the repository root (or give ``--root``): the studies and the docs are read
from there.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .cli_parser import Parser

PI = math.pi


def sig(x, digits=1) -> str:
    """``x`` to ``digits`` significant digits in the docs' style: ``4e-5``, ``3e-4``, ``2e-11``."""
    if x == 0 or not np.isfinite(x):
        return str(x)
    m, e = f"{x:.{digits - 1}e}".split("e")
    return f"{m}e{int(e)}"


@dataclass
class Finding:
    name: str
    what: str
    studies: tuple              # study files (relative to the root) whose archives it reads
    cheap: bool
    compute: Callable           # dict name -> Dataset  ->  dict of numbers
    quotes: Callable            # numbers -> list of (file, phrase)
    notes: str = ""
    values: dict = field(default_factory=dict)

    @property
    def command(self):
        return "tumblerstudy findings" + ("" if self.cheap else " --all") + f" --only {self.name}"


# --------------------------------------------------------------------------- escape slopes
def _escape(ds):
    s = ds["escape_slope"]
    ratio = np.round(ds.eps_x.values / float(ds.eps_z.values.ravel()[0]), 4)
    med = {}
    for i, r in enumerate(np.atleast_1d(ratio)):
        sl = s.isel(eps_x=i) if "eps_x" in s.dims else s
        med[float(r)] = float(np.median(np.abs(sl.values)))
    return {"median": med, "steepest": float(np.nanmax(np.abs(s.values)))}


def _escape_compute(arch):
    return _escape(arch["studies/findings_escape_rates.toml"])


def _escape_quotes(v):
    m = v["median"]
    sym = "below 1e-15 (round-off)" if m[1.0] < 1e-15 else sig(m[1.0])
    return [("README.md", f"median |slope| {sym} (εx/εz = 1), {sig(m[1.01])} (1.01), "
                          f"{sig(m[1.1])} (1.1), steepest {sig(v['steepest'])}")]


# --------------------------------------------------------------------------- curve types
def _p1_compute(arch):
    from .scenes.period_one_curves import period_one_curves

    r = period_one_curves((0.2, 0.1, 12 * PI / 11, PI))
    mism, tot = 0, 0
    for c in r.select("layer"):
        ok = np.isfinite(c.trace)
        xz = c.points[ok, 0] * c.points[ok, 2]
        mism += int(np.sum((np.abs(c.trace[ok]) > 2) != (xz > 0)))
        tot += int(ok.sum())
    return {"layer_mismatch_pct": 100.0 * mism / tot, "vertices": tot}


def _p1_quotes(v):
    pct = f"{v['layer_mismatch_pct']:.0f} %"
    return [("docs/GALLERY.md", f"except {pct} of the layer vertices of case (c)"),
            ("tumblerstudy/dynamics/period_one.py", f"all but {pct} of the vertices")]


# --------------------------------------------------------------------------- fixed points
_FP_STUDIES = ("studies/fixed_points_vs_rbar.toml", "studies/fixed_points_unequal_angles.toml")


def _fp_compute(arch):
    from .study.compare import compare_dataset

    n_proven = n_agree = n_inv = n_phantom = n_res = 0
    pe_max = 0.0
    for key in _FP_STUDIES:
        ds = arch[key].copy()
        compare_dataset(ds)
        num, an = ds.n_fixed_points, ds.n_fixed_points_analytic
        proven = ds.fixed_points_analytic_proven == 1
        sym = ds.eps_z == ds.eps_x
        inv = sym & ~proven & np.isfinite(an)
        n_proven += int(proven.sum())
        n_agree += int((proven & (num == an)).sum())
        n_inv += int(inv.sum())
        n_phantom += int((inv & (an > 0) & (num == 0)).sum())
        n_res += int(((ds.n_fixed_points_resonant > 0) & sym).sum())
        tangent = (ds.fixed_point_kind_analytic == 3).any("analytic_fixed_point")
        pe = ds.fixed_points_position_error.where(proven & (num == an) & ~tangent)
        if np.isfinite(pe).any():
            pe_max = max(pe_max, float(pe.max()))
    return {"proven": n_proven, "agree": n_agree, "position_error": pe_max,
            "invalid": n_inv, "phantom": n_phantom, "resonant": n_res}


def _fp_quotes(v):
    agree = (f"agrees at every one of {v['proven']} swept points" if v["agree"] == v["proven"]
             else f"agrees at {v['agree']} of {v['proven']} swept points")
    return [("README.md", f"{agree}, positions to {sig(v['position_error'])}"),
            ("README.md", f"where the map has no such point ({v['phantom']} of {v['invalid']})"),
            ("README.md", f"resonant points (period θ/k) at {v['resonant']} of "
                          f"{v['proven'] + v['invalid']} shells")]


# --------------------------------------------------------------------------- escape estimators
_EST_STUDIES = ("studies/escape_perturbation.toml", "studies/findings_escape_perturbation_200.toml")


def _ratios(ds):
    return np.round(np.atleast_1d(ds.eps_x.values) / float(ds.eps_z.values.ravel()[0]), 4)


def _proportionality(ds):
    """Windowed rate against p = eps_x/eps_z - 1: k of rate = k p (least squares through
    the origin), the standard deviation of rate / (k p) over the perturbations, and the
    log-log slope."""
    rate = np.ravel(ds["escape_window_rate"].values)
    p = _ratios(ds) - 1.0
    k = float(rate @ p / (p @ p))
    return {"k": k, "scatter_pct": 100.0 * float(np.std(rate / (k * p))),
            "loglog": float(np.polyfit(np.log(p), np.log(rate), 1)[0])}


def _est_compute(arch):
    ds = arch[_EST_STUDIES[0]].squeeze()
    rows = {}
    for i, r in enumerate(_ratios(ds)):
        s = ds.isel(eps_x=i)
        rows[float(r)] = {v: float(s[v]) for v in (
            "escape_window_rate", "escape_window_rate_stderr", "escape_slope_rate",
            "escape_diffusion", "escape_diffusion_r2", "escape_msd_exponent",
            "escape_first_passage", "escape_never_left")}
    d = [rows[r]["escape_diffusion"] for r in (1.01, 1.1)]
    return {"rows": rows, "fit20": _proportionality(ds),
            "fit200": _proportionality(arch[_EST_STUDIES[1]].squeeze()),
            "diffusion_ratio": d[1] / d[0],
            "msd_exponent": (min(v["escape_msd_exponent"] for v in rows.values()),
                             max(v["escape_msd_exponent"] for v in rows.values())),
            "never_left": max(v["escape_never_left"] for v in rows.values())}


def _est_quotes(v):
    doc = "docs/escape_estimators.md"
    out = []
    for r, x in v["rows"].items():
        out.append((doc, f"| {r:g} | {sig(x['escape_window_rate'], 2)} "
                         f"({sig(x['escape_window_rate_stderr'], 2)}) | "
                         f"{sig(x['escape_slope_rate'], 2)} | {sig(x['escape_diffusion'], 2)} "
                         f"({x['escape_diffusion_r2']:.2f}) | {x['escape_msd_exponent']:.1f} | "
                         f"{x['escape_first_passage']:g} |"))
    f20, f200 = v["fit20"], v["fit200"]
    lo, hi = v["msd_exponent"]
    out += [(doc, f"with k = {f20['k']:.3g} (least squares through the origin)"),
            (doc, f"{f20['scatter_pct']:.0f} % with 20 tracers; with 200 tracers "
                  f"k = {f200['k']:.3g}, scatter {f200['scatter_pct']:.1f} %"),
            (doc, f"Log-log slope {f20['loglog']:.2f} (20 tracers) and "
                  f"{f200['loglog']:.2f} (200 tracers)"),
            (doc, f"MSD grows like n^{lo:.1f}–{hi:.1f}"),
            (doc, f"(×{v['diffusion_ratio']:.0f} from 1.01 to 1.1)")]
    if v["never_left"] == 0:
        out.append((doc, "Every tracer leaves the band ±0.01 within 500 periods"))
    return out


# --------------------------------------------------------------------------- radial exploration
def _explore_compute(arch):
    from .scenes import escape, poincare

    out = {}
    for ratio, tracers, periods in ((1.1, 200, 2000), (1.2, 200, 500)):
        P = np.array([[0.15, 0.15 * ratio, PI, PI, 0.9]])
        kn = dict(tracers=tracers, periods=periods, every=1, first=0, seeding="transect",
                  points=[])
        r = poincare.poincare_points(P, kn)[1][0]
        lo, hi = np.minimum.accumulate(r, axis=1), np.maximum.accumulate(r, axis=1)
        rows = {}
        for n in (100, 200, 500, 2000):
            if n <= periods:
                span = (hi[:, n] - lo[:, n]) / (1.0 - 0.15)
                rows[n] = (*np.quantile(span, [0.5, 0.1, 0.9]), r[:, :n + 1].min(),
                           r[:, :n + 1].max())
        msd = ((r - r[:, :1]) ** 2).mean(axis=0)
        res = escape._raw_statistics(P, tracers, 500, "transect", 10, 0.01, 50, None)
        out[ratio] = {"rows": rows, "window_rate": escape.window_rate(res["hist"][0], 10)[0],
                      "msd_plateau": (float(msd[150:401].min()), float(msd[150:401].max()))}
    return out


def _explore_quotes(v):
    doc = "docs/escape_estimators.md"
    a, b = v[1.1], v[1.2]
    out = [(doc, f"| {n} | {q50:.2f} ({q10:.2f}, {q90:.2f}) | [{rmin:.2f}, {rmax:.2f}] |")
           for n, (q50, q10, q90, rmin, rmax) in a["rows"].items()]
    lo, hi = a["msd_plateau"]
    w = a["window_rate"]
    out += [(doc, f"({0.85 / w:.0f} at the measured {sig(w, 3)})"),
            (doc, f"stays between {sig(lo, 2)} and {sig(hi, 2)} from 150 to 400 periods"),
            (doc, f"(At εx = 1.2 εz: {b['rows'][100][0]:.2f} of the range after 100 periods")]
    return out


# --------------------------------------------------------------------------- mixing
_MIX_STUDIES = tuple(f"studies/mixing_doc_{k}.toml" for k in ("sym", "eps", "diag", "3d"))


def _mix_shells(ds):
    ds = ds.squeeze()
    out = {}
    for rb in ds.rbar.values:
        s = ds.sel(rbar=rb)
        ok = np.isfinite(s.tau)
        n = int(ok.sum())
        out[float(rb)] = {"tau": float(s.tau.median()), "bias": float(s.bias.median()),
                          "floor": float(s.segregation_floor.median()),
                          "complete": 100.0 * float((s.bias < 2 * s.segregation_floor).sum()) / n,
                          "fast": 100.0 * float((s.tau < 10).sum()) / n}
    return out


def _mix_compute(arch):
    from .analytic import bowl_valid, shell_fixed_point_count

    sym, eps = arch[_MIX_STUDIES[0]].squeeze(), arch[_MIX_STUDIES[1]].squeeze()
    st = sym.mixing_fit_status
    region = {}
    for rb in sym.rbar.values:
        s = sym.sel(rbar=rb).transpose("theta_z", "theta_x")
        TZ, TX = np.meshgrid(s.theta_z, s.theta_x, indexing="ij")
        e = float(s.eps_z)
        reg = ((shell_fixed_point_count(e, TZ, TX, rb) >= 4) & bowl_valid(e, TZ)
               & bowl_valid(e, TX))
        bad = (s.bias > 2 * s.segregation_floor).values
        region[float(rb)] = (int(bad.sum()), int((bad & reg).sum()), int(reg.sum()))
    diag = arch[_MIX_STUDIES[2]]
    opt = {}
    for i in range(diag.sizes["case"]):
        c = diag.isel(case=i)
        if abs(float(c.theta_z) - 0.15 * PI) < 1e-9:
            opt[float(c.rbar)] = (float(c.tau), float(c.bias))
    d3 = arch[_MIX_STUDIES[3]].squeeze()
    vol = {}
    for ex in d3.eps_x.values:
        s = d3.sel(eps_x=ex)
        vol[round(float(ex), 4)] = (float(s.tau.median()), float(s.bias.median()),
                                    100.0 * float((s.bias < 2 * s.segregation_floor).mean()))
    return {"sym": _mix_shells(sym), "eps": _mix_shells(eps), "n_sym": int(np.isfinite(st).sum()),
            "fitted_sym": int(np.isfinite(sym.tau).sum()), "slow_sym": int((st == 3).sum()),
            "region": region, "optimum": opt, "volume": vol}


def _mix_quotes(v):
    doc = "docs/mixing.md"
    S, E = v["sym"], v["eps"]
    j = " / ".join

    def col(d, key, fmt):
        return j(fmt(d[r][key]) for r in sorted(d))

    pct = lambda x: f"{x:.0f} %"                                        # noqa: E731
    g3 = lambda x: f"{x:#.3g}".rstrip(".")                             # noqa: E731
    fitted = "all fitted" if v["fitted_sym"] == v["n_sym"] else f"{v['fitted_sym']} fitted"
    reg = v["region"]
    r0 = min(S)
    (t6, b6), (t8, b8) = v["optimum"][0.6], v["optimum"][0.8]
    sv, nv = v["volume"][0.15], v["volume"][0.165]
    return [
        (doc, f"eps = 0.15 ({v['n_sym']} points, {fitted}; {v['slow_sym']} flagged `slow`)"),
        (doc, f"complete at {col(S, 'complete', pct)} of the angle pairs for rbar = "
              f"{j(f'{r:g}' for r in sorted(S))}, fast at {col(S, 'fast', pct)}. "
              f"eps = 0.25: complete {col(E, 'complete', pct)}."),
        (doc, f"Median tau rises monotonically with rbar: {col(S, 'tau', g3)} periods (eps = "
              f"0.15) and {col(E, 'tau', g3)} (eps = 0.25); median bias {col(S, 'bias', g3)} "
              f"(0.15) and {col(E, 'bias', g3)} (0.25)"),
        (doc, f"the median bias equals the sampling floor ({g3(S[r0]['bias'])} vs "
              f"{g3(S[r0]['floor'])})"),
        (doc, f"of the incomplete points (bias > 2 floor) {j(str(reg[r][0]) for r in sorted(reg))} "
              f"at rbar = {j(f'{r:g}' for r in sorted(reg))}, "
              f"{j(str(reg[r][1]) for r in sorted(reg))} "
              f"lie in the region (the region is small on these shells: it holds "
              f"{j(str(reg[r][2]) for r in sorted(reg))} grid points)"),
        (doc, f"theta = 0.15 pi gives tau = {t6:.1f}, bias {b6:.2g} (rbar = 0.6) and tau = "
              f"{t8:.1f}, bias {b8:.2g} (rbar = 0.8)"),
        (doc, f"eps_x = eps_z = 0.15 gives median tau {sv[0]:.3g}, median bias {sv[1]:.3g}, "
              f"complete {pct(sv[2])}; eps_x = 0.165 (10 % non-symmetric) gives {nv[0]:.3g}, "
              f"{nv[1]:.3g}, {pct(nv[2])}"),
    ]


FINDINGS = [
    Finding("escape_slopes", "median and largest |least-squares slope| of the bulk radius, "
            "Fig. 7 setting (R = 0.9, theta = pi, 20 tracers, 500 periods)",
            ("studies/findings_escape_rates.toml",), True, _escape_compute, _escape_quotes,
            notes="reads the per-tracer escape_slope, whatever the default escape_rate estimator; "
                  "1 significant digit; transect seeds (sqrt only): bit-reproducible on x86-64"),
    Finding("p1_curve_types", "share of the layer vertices of Fig. 5(c) where the "
            "Jacobian's type differs from the xz sign rule", (), True, _p1_compute, _p1_quotes,
            notes="a whole percentage of a vertex count; no orbit (the CPU moves vertices < 1e-15)"),
    Finding("fixed_points", "shell fixed points: numeric search against Eqs. (4.21) / "
            "(4.29) (counts, positions, invalid-bowl domain)", _FP_STUDIES, False,
            _fp_compute, _fp_quotes,
            notes="counts and Newton-converged positions (the CPU moves them < 1e-13)"),
    Finding("escape_estimators", "the escape estimators against eps_x/eps_z = 1.01 .. 1.2 at the "
            "Fig. 7 setting: table, proportionality fit (20 and 200 tracers), "
            "dispersion",
            _EST_STUDIES, True, _est_compute, _est_quotes,
            notes="up to 3 significant digits of statistics of transect tracers (sqrt-only seeds): "
                  "bit-reproducible on x86-64"),
    Finding("escape_exploration", "radial range explored after n periods (200 transect tracers, "
            "eps_x = 1.1 and 1.2 eps_z), the MSD plateau, and the crossing time at the "
            "windowed rate",
            (), True, _explore_compute, _explore_quotes,
            notes="the same computation as benchmarks/escape_exploration.py; transect seeds: "
                  "bit-reproducible on x86-64"),
    Finding("mixing", "docs/mixing.md's comparison with the 2015 study: per-shell medians and "
            "shares, status counts, the §4.2 region, the diagonal at theta = eps pi, "
            "the half-ball",
            _MIX_STUDIES, False, _mix_compute, _mix_quotes,
            notes="about 5 minutes on 2 cores (four documentation studies); the medians are "
                  "chaotic statistics (an ulp in the seeds moves the 3rd digit), bit-reproducible "
                  "on x86-64 since the seeding is CPU-independent (docs/reproducibility.md)"),
]


def _more():
    from .findings_chaos import findings as chaos_findings
    from .findings_manifolds import findings as manifold_findings

    return chaos_findings(Finding) + manifold_findings(Finding)


FINDINGS += _more()


def _archives(findings, root, workdir, quiet):
    import tumblerstudy as ts

    out = {}
    for f in findings:
        for study in f.studies:
            if study in out:
                continue
            path = os.path.join(workdir, os.path.basename(study).replace(".toml", ".nc"))
            if not quiet:
                print(f"running {study} -> {path}", file=sys.stderr)
            kw = {"client": "inline"} if f.cheap else {}
            ts.run_study(os.path.join(root, study), output=path, **kw)
            out[study] = ts.open_archive(path).load()
    return out


def run_findings(names=None, all_=False, root=".", archives=None, quiet=True):
    """Compute the findings; returns ``[(finding, [(file, phrase, found)])]``."""
    chosen = [f for f in FINDINGS if (names and f.name in names)
              or (not names and (all_ or f.cheap))]
    with tempfile.TemporaryDirectory(prefix="tumblerstudy-findings-") as tmp:
        arch = _archives(chosen, root, archives or tmp, quiet)
        results = []
        for f in chosen:
            f.values = f.compute(arch)
            checks = []
            for fname, phrase in f.quotes(f.values):
                with open(os.path.join(root, fname), encoding="utf-8") as fh:
                    text = " ".join(fh.read().split())
                checks.append((fname, phrase, phrase in text))
            results.append((f, checks))
    return results


def main(argv=None) -> int:
    ap = Parser(prog="tumblerstudy findings",
                                 description="Recompute the numbers quoted in the docs and check "
                                             "the text (exit 1 if a phrase is missing).")
    ap.add_argument("--all", action="store_true", help="also the expensive findings (minutes)")
    ap.add_argument("--only", action="append", metavar="NAME",
                    help="only this finding (repeatable): " + ", ".join(f.name for f in FINDINGS))
    ap.add_argument("--root", default=".", help="repository root (studies/ and the docs)")
    ap.add_argument("--archives", metavar="DIR", help="keep the study archives here (resumable)")
    ap.add_argument("--list", action="store_true", help="list the findings and exit")
    args = ap.parse_args(argv)
    if args.list:
        for f in FINDINGS:
            print(f"{f.name} ({'cheap' if f.cheap else 'expensive'}): {f.what}\n"
                  f"    studies: {', '.join(f.studies) or '(model only)'}\n    command: {f.command}"
                  + (f"\n    notes: {f.notes}" if f.notes else ""))
        return 0
    bad_names = [n for n in (args.only or []) if n not in {f.name for f in FINDINGS}]
    if bad_names:
        print(f"tumblerstudy findings: --only {bad_names[0]}: unknown (allowed: "
              f"{', '.join(f.name for f in FINDINGS)})", file=sys.stderr)
        return 2
    if not os.path.isdir(os.path.join(args.root, "studies")):
        print(f"tumblerstudy findings: --root {args.root}: no studies/ directory "
              "(run from the repository root)", file=sys.stderr)
        return 2
    if args.archives:
        os.makedirs(args.archives, exist_ok=True)
    results = run_findings(args.only, args.all, args.root, args.archives, quiet=False)
    missing = 0
    for f, checks in results:
        print(f"{f.name}: {f.what}")
        if f.notes:
            print(f"    notes: {f.notes}")
        print(f"    values: {f.values}")
        for fname, phrase, found in checks:
            missing += not found
            print(f"    {'ok     ' if found else 'MISSING'} {fname}: \"{phrase}\"")
    print(f"{sum(len(c) for _, c in results) - missing} phrases found, {missing} missing")
    return 1 if missing else 0
